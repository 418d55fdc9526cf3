#!/bin/bash
# Tests every run of run.sh (docs/learning.md §22, §23's cart_pot300_logwdc3_val and §24–§25's
# cart_pot300_logwdc3_offsets_slot_val, whose test stage plays the best validated policy,
# the latter also with today's defaults, configs/paper.toml) on the 10 episodes of
# --seed 77, deterministic test stage, with greedy and random on the same episodes, into
# runs/paper/…/seed<S>_eval (an unfinished run at its newest checkpoint, into …_eval_ep<N>);
# then the gate table (0.8 × greedy's mean C_total, and the share of test episodes that meet
# every constraint: all 10 WNs at C_min, every UAV above B_U^min, no safety violation) and
# copies of train.csv and eval.csv. Binary: $MAHDRL (default target/release/mahdrl). From the
# repository root.
M=${MAHDRL:-target/release/mahdrl}
D=docs/learning/paper_setup
G=docs/learning/example_2000ep_variants/gate.py
labels=()
for variant in defaults cart_pot300_logwdc3 cart_pot300_logwdc3_val cart_pot300_logwdc3_offsets_slot_val; do
 dir=runs/paper/$variant; [ $variant = defaults ] && dir=runs/paper
 for s in 1 2 3 4 5 6; do
  r=$dir/seed$s
  [ -f $r/train.csv ] || continue
  done_=$(tail -1 $r/train.csv | cut -d, -f2)
  ev=${r}_eval tag=""
  # an unfinished run is tested as it stands, at its newest checkpoint
  [ "$done_" = "${EPISODES:-2000}" ] || { ev=${r}_eval_ep$done_; tag=_ep$done_; }
  [ -f $ev/episodes.csv ] || $M --threads 1 eval --config $r/config.toml --checkpoint $r \
    --schemes mahdrl,greedy,random --seed 77 --episodes 10 --out $ev --force > /dev/null
  cp $r/train.csv $D/${variant}_seed${s}_train.csv
  [ -f $r/validate.csv ] && cp $r/validate.csv $D/${variant}_seed${s}_validate.csv
  cp $ev/eval.csv $D/${variant}_seed${s}${tag}_eval_seed77.csv
  labels+=("${variant}_seed$s$tag=$ev")
  first=$ev
 done
done
# §25: the offsets run is what today's defaults train (the shield keys aside, which act at test
# only); tested as a user would, with configs/paper.toml (the mutual shield at test).
. docs/learning/example_2000ep_variants/finished.sh
r=runs/paper/cart_pot300_logwdc3_offsets_slot_val/seed1
if finished $r 2> /dev/null; then
  [ -f ${r}_eval_defaults/episodes.csv ] || $M --threads 1 eval --config configs/paper.toml \
    --checkpoint $r --schemes mahdrl --seed 77 --episodes 10 --out ${r}_eval_defaults --force > /dev/null
  [ -f ${r}_eval_defaults_last/episodes.csv ] || $M --threads 1 eval --config configs/paper.toml \
    --set 'schemes.test_checkpoint="last"' --checkpoint $r --schemes mahdrl --seed 77 \
    --episodes 10 --out ${r}_eval_defaults_last --force > /dev/null
  cp ${r}_eval_defaults/eval.csv $D/defaults_s25_seed1_eval_seed77.csv
  cp ${r}_eval_defaults_last/eval.csv $D/defaults_s25_seed1_eval_last_seed77.csv
  labels+=("defaults_s25_seed1=${r}_eval_defaults" "defaults_s25_seed1_last=${r}_eval_defaults_last")
  # each WN's mean test data, best validated and last policy
  python3 - $r > $D/defaults_s25_seed1_wn_data_seed77.csv <<'PY'
import sys, pandas as pd
print("policy," + ",".join(f"wn{w}" for w in range(1, 11)))
for policy, ev in (("best", "_eval_defaults"), ("last", "_eval_defaults_last")):
    t = pd.read_csv(sys.argv[1] + ev + "/wn_trace.csv")
    t = t[t.scheme == "mahdrl"].groupby(["episode", "wn"]).data.sum().groupby("wn").mean()
    print(policy + "," + ",".join(f"{t[w]:.1f}" for w in range(1, 11)))
PY
fi
# §25: the defaults themselves (no --set), runs/paper_defaults/<run>, where finished.
for name in seed2 4000ep_seed1; do
  r=runs/paper_defaults/$name
  finished $r 2> /dev/null || continue
  [ -f ${r}_eval/episodes.csv ] || $M --threads 1 eval --config configs/paper.toml --checkpoint $r \
    --schemes mahdrl --seed 77 --episodes 10 --out ${r}_eval --force > /dev/null
  cp $r/train.csv $D/s25_defaults_${name}_train.csv
  cp $r/validate.csv $D/s25_defaults_${name}_validate.csv
  cp ${r}_eval/eval.csv $D/s25_defaults_${name}_eval_seed77.csv
  labels+=("s25_defaults_$name=${r}_eval")
done
[ ${#labels[@]} -gt 0 ] || exit 0
target=$(python3 -c "
import csv; r=[float(x['c_total']) for x in csv.DictReader(open('$first/episodes.csv')) if x['scheme']=='greedy']
print(0.8*sum(r)/len(r))")
python3 $G 10 $target "${labels[@]}" "greedy=$first@greedy" "random=$first@random" > $D/gate_seed77.csv
cat $D/gate_seed77.csv
