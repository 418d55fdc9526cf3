#!/bin/bash
# Tests every finished run of docs/learning.md §24 (network example, the isolated WN 3:
# cart_pot300_logwdc3 with the replay kept whole, or with the WNs' offsets and t/T
# observed; validation as in §23) on the 10 episodes of --seed 77, the best validated and
# the last policy (test_best_last.sh: files, per-WN data, gate tables), then
# summarise.py's tables with §23's cart_pot300_logwdc3_val as the paired reference, and the
# curves. Binary: $MAHDRL (default runs/bin/mahdrl_v5, a copy of this commit's build). From
# the repository root.
M=${MAHDRL:-runs/bin/mahdrl_v5}
D=docs/learning/isolated_wn
RUNS="cart_pot300_logwdc3_keep_val cart_pot300_logwdc3_offsets_slot_val
      cart_pot300_logwdc3_offsets_slot_mshield_val"
. docs/learning/example_2000ep_variants/test_best_last.sh
test_best_last $D cart_pot300_logwdc3_val $RUNS
for f in train validate; do rm -f $D/cart_pot300_logwdc3_val_seed*_$f.csv; done   # in validated/
cat $D/gate_*_seed77.csv
python3 docs/learning/validated/summarise.py $D cart_pot300_logwdc3_val $RUNS
python3 $D/paired.py
. docs/learning/example_2000ep_variants/curves.sh
P=$(curves_input docs/learning/validated cart_pot300_logwdc3_val)
P2=$(curves_input $D $RUNS); mv $P2/* $P/; rmdir $P2
$M plot curves --input $P --window 50 --out $D/training_curves.png
$M plot curves --input $P --column wn_min_data --window 50 --out $D/training_curves_wn_min_data.png
rm -r $P
