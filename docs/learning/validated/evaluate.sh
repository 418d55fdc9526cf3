#!/bin/bash
# Tests every finished run of docs/learning.md §23 (network example, validation during
# training) on the 10 episodes of --seed 77 with the run's own config.toml, twice: the best
# validated policy (the runs' schemes.test_checkpoint = "best") into
# runs/study_var/<variant>/seed<S>_eval_best, and the last one
# (--set 'schemes.test_checkpoint="last"') into …_eval_last (test_best_last.sh, with the
# runs' files, the per-WN data and the gate tables of both). Then the
# check that validation left training unchanged (train.csv against §21's and §22's runs of
# the same variant without validation), summarise.py's tables, and the curves.
# Binary: $MAHDRL (default runs/bin/mahdrl_v4, a copy of this commit's build). From the repository root.
M=${MAHDRL:-runs/bin/mahdrl_v4}
D=docs/learning/validated
RUNS="cart_pot300_logwdc3_val demo50_bc100_cart_pot300_logwdc3_decay500_val
      demo50_bc100_cart_pot300_logwdc3_decay500_shield_val"
. docs/learning/example_2000ep_variants/test_best_last.sh
test_best_last $D $RUNS
cat $D/gate_*_seed77.csv
# The runs without validation of §21 (cartesian/) and §22 (cart_logwdc/): every column of
# train.csv but elapsed_s must be equal, compared as text (a NaN cell equals a NaN cell).
python3 - <<'PY' | tee $D/unchanged_training.txt
import os
import pandas as pd
pairs = {"cart_pot300_logwdc3_val": "docs/learning/cartesian/cart_pot300_logwdc3",
         "demo50_bc100_cart_pot300_logwdc3_decay500_val":
             "docs/learning/cart_logwdc/demo50_bc100_cart_pot300_logwdc3_decay500"}
for run, old in pairs.items():
    for s in range(1, 7):
        new, ref = f"docs/learning/validated/{run}_seed{s}_train.csv", f"{old}_seed{s}_train.csv"
        if not (os.path.exists(new) and os.path.exists(ref)):
            continue
        a, b = (pd.read_csv(p, dtype=str, keep_default_na=False).drop(columns="elapsed_s") for p in (new, ref))
        same = (a == b).all(axis=1) if len(a) == len(b) else pd.Series([False])
        print(f"{run} seed {s}: {same.sum()} of {len(b)} episodes identical to {ref} in every column but elapsed_s")
PY
python3 $D/summarise.py $D $RUNS
# Training curves, one line per variant (mean over seeds, 95 % band).
. docs/learning/example_2000ep_variants/curves.sh
P=$(curves_input $D $RUNS)
$M plot curves --input $P --window 50 --out $D/training_curves.png
# Validation curves (the test stage on the 20 validation episodes every 10 training episodes)
for run in $RUNS; do
  for f in $D/${run}_seed*_validate.csv; do
    [ -f $f ] || continue
    s=${f%_validate.csv}; s=${s##*_seed}
    cp $f $P/${run}_seed$s/validate.csv
  done
done
$M plot curves --source validate --input $P --window 5 --out $D/validation_curves.png
$M plot curves --source validate --input $P --column constraints_met --window 5 \
  --out $D/validation_curves_constraints_met.png
rm -r $P
