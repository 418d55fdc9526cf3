#!/bin/bash
# docs/learning.md §26: layouts.sh VARIANT TAG tests run.sh's layout2_VARIANT and
# layout3_VARIANT (scenario.seed = 2, 3) as the defaults test: the best validated and the last
# policy on the 10 episodes of --seed 77, the mutual shield at test, greedy beside them. The
# gate there is 0.9 × greedy on the same episodes. Writes, beside this script, each finished
# run's train.csv and validate.csv, gate_TAG_layout{2,3}_seed77.csv and
# wn_data_TAG_layouts_seed77.csv (each WN's mean test data, best validated policy). Binary:
# $MAHDRL (default runs/bin/mahdrl_v10). From the repository root.
M=${MAHDRL:-runs/bin/mahdrl_v10}
VARIANT=$1 TAG=$2
D=docs/learning/defaults
. docs/learning/example_2000ep_variants/test_best_last.sh
. docs/learning/example_2000ep_variants/finished.sh
for l in 2 3; do
  run=layout${l}_$VARIANT
  labels=()
  for s in 1 2 3 4 5 6; do
    r=runs/study_var/$run/seed$s
    finished $r 2> /dev/null || continue
    for policy in best last; do
      test_once $r ${r}_eval_${policy}_mshield mahdrl,greedy --set "schemes.test_checkpoint=\"$policy\"" \
        --set schemes.separation_shield=true --set 'schemes.shield_rule="mutual"' 2> /dev/null
      labels+=("${run}_seed${s}_${policy}_mshield=${r}_eval_${policy}_mshield")
    done
    cp $r/train.csv $D/${run}_seed${s}_train.csv
    cp $r/validate.csv $D/${run}_seed${s}_validate.csv
  done
  [ ${#labels[@]} -gt 0 ] || continue
  gate_vs_greedy $D/gate_${TAG}_layout${l}_seed77.csv "${labels[@]}"
done
python3 docs/learning/example_2000ep_variants/wn_data_layouts.py $VARIANT _eval_best_mshield \
  > $D/wn_data_${TAG}_layouts_seed77.csv
