#!/bin/bash
# docs/learning.md §27: tests run.sh's cart_pot300_logwdc3_offsets_slot_last100_full_val run
# (seed 1), which trains what `train --config configs/paper.toml` trains since §27, as a user
# would: `eval --config configs/paper.toml` (the best validated policy, the mutual shield at
# test), and the last policy, on the 10 episodes of --seed 77 with greedy and random beside
# it. Writes gate_s27_seed77.csv (0.8 × greedy's mean C_total), s27_defaults_seed1_wn_data_seed77.csv
# and copies of train.csv, validate.csv and both eval.csv beside this script. Binary: $MAHDRL
# (default target/release/mahdrl). From the repository root.
M=${MAHDRL:-target/release/mahdrl}
D=docs/learning/paper_setup
G=docs/learning/example_2000ep_variants/gate.py
. docs/learning/example_2000ep_variants/finished.sh
r=runs/paper/cart_pot300_logwdc3_offsets_slot_last100_full_val/seed1
finished $r || exit 1
for policy in best last; do
  [ -f ${r}_eval_$policy/episodes.csv ] || $M --threads 1 eval --config configs/paper.toml \
    --set "schemes.test_checkpoint=\"$policy\"" --checkpoint $r --schemes mahdrl,greedy,random \
    --seed 77 --episodes 10 --out ${r}_eval_$policy --force > /dev/null
  cp ${r}_eval_$policy/eval.csv $D/s27_defaults_seed1_eval_${policy}_seed77.csv
done
cp $r/train.csv $D/s27_defaults_seed1_train.csv
cp $r/validate.csv $D/s27_defaults_seed1_validate.csv
target=$(python3 -c "
import csv; r=[float(x['c_total']) for x in csv.DictReader(open('${r}_eval_best/episodes.csv')) if x['scheme']=='greedy']
print(0.8*sum(r)/len(r))")
python3 $G 10 $target "s27_defaults_seed1=${r}_eval_best" "s27_defaults_seed1_last=${r}_eval_last" \
  "greedy=${r}_eval_best@greedy" "random=${r}_eval_best@random" > $D/gate_s27_seed77.csv
python3 - $r > $D/s27_defaults_seed1_wn_data_seed77.csv <<'PY'
import sys, pandas as pd
print("policy," + ",".join(f"wn{w}" for w in range(1, 11)))
for policy in ("best", "last"):
    t = pd.read_csv(f"{sys.argv[1]}_eval_{policy}/wn_trace.csv")
    t = t[t.scheme == "mahdrl"].groupby(["episode", "wn"]).data.sum().groupby("wn").mean()
    print(policy + "," + ",".join(f"{t[w]:.1f}" for w in range(1, 11)))
PY
cat $D/gate_s27_seed77.csv
