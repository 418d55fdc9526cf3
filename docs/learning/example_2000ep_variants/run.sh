#!/bin/bash
# Network example, 2000 episodes, the defaults (= docs/learning.md §4's settings) plus one
# change per variant. Usage: run.sh VARIANT SEED... (one --threads 1 run per seed, nice 19).
# Re-run to resume. Binary: runs/study_var/mahdrl (a copy, so rebuilding does not disturb it).
#   battery20  reward.battery_penalty = 20 (ξ_B·b_BAT while a UAV is below B_U^min)
#   xi1_2e3    reward.xi = [2e3, 0.01, 1e-6, 1] (ξ1 ten times smaller: WET ≈ 2.5/slot, WDC ≈ 1)
M=/work/main/runs/study_var/mahdrl
CFG=/work/main/configs/example.toml
variant=$1; shift
case $variant in
  battery20) SETS=(--set reward.battery_penalty=20) ;;
  xi1_2e3)   SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]') ;;
  *) echo "unknown variant $variant" >&2; exit 2 ;;
esac
for s in "$@"; do
  out=/work/main/runs/study_var/$variant/seed$s
  if [ -d $out/checkpoints ]; then R=--resume; else R=""; fi
  mkdir -p $(dirname $out)
  nice -n 19 $M --threads 1 train --config $CFG "${SETS[@]}" --episodes 2000 --seed $s --out $out $R >> $out.log 2>&1 &
done
wait
