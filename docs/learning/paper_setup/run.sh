#!/bin/bash
# The paper's setup (configs/paper.toml: 4 UAVs, 10 WNs, 400 m × 400 m, T = 300), 2000
# episodes. Usage: run.sh VARIANT SEED... (one --threads 1 run per seed, nice 19, outputs
# runs/paper/seedS for the defaults, runs/paper/VARIANT/seedS otherwise). Re-run to resume
# from the newest checkpoint. Binary: $MAHDRL, default target/release/mahdrl. EPISODES
# (default 2000) sets the budget.
#   defaults             the default learners before docs/learning.md §25 (§22's run):
#                        ../pinned_defaults.sh
#   (every variant starts from those pins; cart_pot300_logwdc3_offsets_slot_val is §25's
#   defaults, so its run is what `train --config configs/paper.toml` trains today)
#   cart_pot300_logwdc3  the network example's best setting of §21: reward.xi = [2e3, 3, 1e-6, 1],
#                        reward.wdc_form = "log", reward.potential_weight = 300,
#                        sac.speed_map = "cartesian"
#   cart_pot300_logwdc3_offsets_slot  cart_pot300_logwdc3 with observe.wn_offsets and
#                        observe.slot_index (the vector to every WN and t/T observed)
#   cart_pot300_logwdc3_offsets_slot_last100_full  the previous with
#                        reward.potential_lasting_weight = 100 and reward.potential_owed = "full"
#                        (docs/learning.md §27)
#   <variant>_val        the variant with a validation every 10 episodes on 20 episodes
#                        (train.validate_every = 10, train.validate_episodes = 20, seeds
#                        2000001–2000020) and schemes.test_checkpoint = "best" (docs/learning.md
#                        §23): the variant's training, bit for bit
# Evaluation: evaluate.sh.
set -u
M=${MAHDRL:-target/release/mahdrl}
EPISODES=${EPISODES:-2000}
variant=$1; shift
base=${variant%_val}
case $base in
  defaults) SETS=(); dir=runs/paper ;;
  cart_pot300_logwdc3) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"'); dir=runs/paper/$variant ;;
  cart_pot300_logwdc3_offsets_slot) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true); dir=runs/paper/$variant ;;
  cart_pot300_logwdc3_offsets_slot_last100_full) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true --set reward.potential_lasting_weight=100 --set 'reward.potential_owed="full"'); dir=runs/paper/$variant ;;
  *) echo "unknown variant $variant" >&2; exit 2 ;;
esac
source "$(dirname "$0")/../pinned_defaults.sh"
pinned_defaults "$M"
SETS=("${DEFAULTS_BEFORE_S25[@]}" "${SETS[@]}")
if [ "$base" != "$variant" ]; then
  SETS+=(--set train.validate_every=10 --set train.validate_episodes=20 --set 'schemes.test_checkpoint="best"')
  dir=runs/paper/$variant
fi
mkdir -p $dir
for s in "$@"; do
  out=$dir/seed$s
  if [ -f "$out/train.csv" ]; then args=(--resume); else args=(--force); fi
  nohup nice -n 19 "$M" --threads 1 train --config configs/paper.toml "${SETS[@]}" \
    --episodes "$EPISODES" --seed "$s" --out "$out" "${args[@]}" > "$out.log" 2>&1 &
done
