#!/bin/bash
# Tests every finished run of docs/learning.md §24 (network example, the isolated WN 3:
# cart_pot300_logwdc3 with the replay kept whole, or with the WNs' offsets and t/T
# observed; validation as in §23) on the 10 episodes of --seed 77, the best validated and
# the last policy (test_best_last.sh: files, per-WN data, gate tables), both again with the
# mutual separation shield applied at test time only (gate_*_mshield_at_test_seed77.csv), and
# the same on layouts 2 and 3 (gate_layout*_seed77.csv), then
# summarise.py's tables with §23's cart_pot300_logwdc3_val as the paired reference, and the
# curves. Binary: $MAHDRL (default runs/bin/mahdrl_v6, a build of commit 0ca5c0d or later). From
# the repository root.
M=${MAHDRL:-runs/bin/mahdrl_v6}
D=docs/learning/isolated_wn
RUNS="cart_pot300_logwdc3_keep_val cart_pot300_logwdc3_offsets_slot_val
      cart_pot300_logwdc3_offsets_slot_mshield_val"
. docs/learning/example_2000ep_variants/test_best_last.sh
test_best_last $D cart_pot300_logwdc3_val $RUNS
rm -f $D/cart_pot300_logwdc3_val_seed*_train.csv   # in validated/
# The mutual shield at test time only (the policies trained without it): best and last.
. docs/learning/example_2000ep_variants/finished.sh
for policy in best last; do
  test_mshield_runs $policy cart_pot300_logwdc3_val cart_pot300_logwdc3_offsets_slot_val
  python3 docs/learning/example_2000ep_variants/gate.py 4 2123 "${labels[@]}" \
    > $D/gate_${policy}_mshield_at_test_seed77.csv
done
# The other layouts (scenario.seed = 2, 3; the gate there: 0.9 × greedy on the same test
# episodes), best and last policy, each with greedy beside it, and the mutual shield at test.
for l in 2 3; do
  run=layout${l}_cart_pot300_logwdc3_offsets_slot_val
  labels=()
  for s in 1 2 3 4 5 6; do
    r=runs/study_var/$run/seed$s
    finished $r 2> /dev/null || continue
    for policy in best last; do
      for shield in "" _mshield; do
        o=${r}_eval_${policy}$shield
        sets=(--set "schemes.test_checkpoint=\"$policy\"")
        [ -n "$shield" ] && sets+=(--set schemes.separation_shield=true --set 'schemes.shield_rule="mutual"')
        test_once $r $o mahdrl,greedy "${sets[@]}" 2> /dev/null
        labels+=("${run}_seed${s}_$policy$shield=$o")
      done
    done
    cp $r/train.csv $D/${run}_seed${s}_train.csv
    cp $r/validate.csv $D/${run}_seed${s}_validate.csv
  done
  [ ${#labels[@]} -gt 0 ] || continue
  gate_vs_greedy $D/gate_layout${l}_seed77.csv "${labels[@]}"
done
# Each WN's mean test data on the layouts (best validated policy).
python3 docs/learning/example_2000ep_variants/wn_data_layouts.py cart_pot300_logwdc3_offsets_slot_val \
  _eval_best > $D/wn_data_layouts_seed77.csv
cat $D/gate_*_seed77.csv
python3 docs/learning/validated/summarise.py $D cart_pot300_logwdc3_val $RUNS
python3 $D/paired.py
. docs/learning/example_2000ep_variants/curves.sh
P=$(curves_input docs/learning/validated cart_pot300_logwdc3_val)
P2=$(curves_input $D $RUNS); mv $P2/* $P/; rmdir $P2
$M plot curves --input $P --window 50 --out $D/training_curves.png
$M plot curves --input $P --column wn_min_data --window 50 --out $D/training_curves_wn_min_data.png
rm -r $P
