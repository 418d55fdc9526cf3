#!/bin/bash
# Tests every finished run of docs/learning.md §22 (network example) on the 10 episodes of
# --seed 77 with the run's own config.toml, twice: the deterministic test stage (the mean
# action) into runs/study_var/<variant>/seed<S>_eval and the sampled one
# (schemes.test_tier1 = "sample") into …_eval_sample; then the gate tables of both, the
# reproduction check of cart_pot300_logwdc3 against §21's train.csv, summarise.py and the
# training curves.
# Binary: $MAHDRL (default runs/study_var/mahdrl). From the repository root.
M=${MAHDRL:-runs/study_var/mahdrl}
D=docs/learning/cart_logwdc
G=docs/learning/example_2000ep_variants/gate.py
RUNS="cart_pot300_logwdc3 cart_pot300_logwdc3_credit1 demo50_bc100_cart_pot300_logwdc3_decay500
      demo50_bc100_cart_pot300_logwdc3_decay500_sd20"
. docs/learning/example_2000ep_variants/finished.sh
mean=() sample=() refs=()
for run in $RUNS; do
  for s in 1 2 3 4 5 6; do
    r=runs/study_var/$run/seed$s
    finished $r || continue
    [ -f ${r}_eval/episodes.csv ] || $M --threads 1 eval --config $r/config.toml --checkpoint $r \
      --schemes mahdrl --seed 77 --episodes 10 --out ${r}_eval --force > /dev/null
    [ -f ${r}_eval_sample/episodes.csv ] || $M --threads 1 eval --config $r/config.toml \
      --set 'schemes.test_tier1="sample"' --checkpoint $r --schemes mahdrl --seed 77 \
      --episodes 10 --out ${r}_eval_sample --force > /dev/null
    mean+=("${run}_seed$s=${r}_eval")
    sample+=("${run}_seed$s=${r}_eval_sample")
  done
  refs+=("${run}@sample=runs/study_var/$run/seed{s}_eval_sample")
done
python3 $G 4 2123 "${mean[@]}" > $D/gate_mean_seed77.csv
python3 $G 4 2123 "${sample[@]}" > $D/gate_sample_seed77.csv
cat $D/gate_*_seed77.csv
# §21's runs of cart_pot300_logwdc3, trained again by the same binary on the same kind of CPU:
# every column but elapsed_s must be equal, compared as text (so a NaN cell equals a NaN cell)
python3 - <<'PY' | tee $D/reproduction.txt
import os
import pandas as pd
for s in range(1, 7):
    new = f"runs/study_var/cart_pot300_logwdc3/seed{s}/train.csv"
    old = f"docs/learning/cartesian/cart_pot300_logwdc3_seed{s}_train.csv"
    if not os.path.exists(new):
        continue
    a, b = (pd.read_csv(p, dtype=str, keep_default_na=False).drop(columns="elapsed_s") for p in (new, old))
    n = min(len(a), len(b))
    same = (a.head(n) == b.head(n)).all(axis=1)
    print(f"seed {s}: {same.sum()} of {n} episodes identical in every column but elapsed_s")
PY
python3 docs/learning/cartesian/summarise.py --here $D --runs $RUNS --refs "${refs[@]}"
# Training curves, one line per variant (mean over seeds, 95 % band).
. docs/learning/example_2000ep_variants/curves.sh
P=$(curves_input $D $RUNS)
$M plot curves --input $P --window 50 --out $D/training_curves.png
$M plot curves --input $P --column wn_min_data --window 50 --out $D/training_curves_wn_min_data.png
rm -r $P
