#!/bin/bash
# Which tier makes the difference between MAHDRL and Random WDC on the network example?
# Each of the sweep's trained seeds is tested (the sweep's 20 episodes, --seed 1000001) in the
# four combinations of tier 1 (MAHDRL's SAC or Random WDC's SAC) and tier 2 (MAHDRL's DQN or
# random orders):
#   MAHDRL's SAC + random orders: schemes.test_tier2 = "random" on the MAHDRL run;
#   Random WDC's SAC + MAHDRL's DQN: a copy of the Random WDC checkpoint with the same seed's
#   DQN files added and state.json naming mahdrl (its sha256 list extended by them).
# Usage: tier_swap.sh [SWEEP_DIR] [OUT_DIR]   (default runs/orderings_example, runs/tier_swap)
# Writes OUT_DIR/tier_swap.csv (seed, tier1, tier2, c_total, wn_cmin_met, uav_battery_ok).
set -euo pipefail
M=${MAHDRL:-target/release/mahdrl}
S=${1:-runs/orderings_example}; O=${2:-runs/tier_swap}; T=$S/tasks
mkdir -p "$O"
task() { awk -F, -v s="$1" -v k="$2" '$3==s && $4==k {print $2}' "$S/manifest.csv"; }
echo "seed,tier1,tier2,c_total,wn_cmin_met,uav_battery_ok" > "$O/tier_swap.csv"
row() { tail -n 1 "$4/eval.csv" | awk -F, -v s="$1" -v a="$2" -v b="$3" '{print s "," a "," b "," $3 "," $6 "," $7}' >> "$O/tier_swap.csv"; }
for seed in $(awk -F, '$3=="mahdrl" {print $4}' "$S/manifest.csv"); do
  m=$T/$(task mahdrl "$seed"); r=$T/$(task random-wdc "$seed")
  ev() { "$M" --threads 1 eval --config "$m/config.toml" --checkpoint "$1" --schemes "$2" \
           --episodes 20 --seed 1000001 --out "$3" --force "${@:4}" 2> /dev/null; }
  ev "$m/train" mahdrl "$O/sac_mahdrl_random_s$seed" --set 'schemes.test_tier2="random"'
  ck=$(cat "$r/train/checkpoints/LATEST"); d=$O/sac_rwdc_dqn_mahdrl_s$seed/checkpoints/$ck
  rm -rf "$O/sac_rwdc_dqn_mahdrl_s$seed"; mkdir -p "$d"
  cp "$r/train/checkpoints/$ck"/{config.toml,uav*_tier1*.safetensors} "$d/"
  cp "$m/train/checkpoints/$ck"/uav*_dqn*.safetensors "$d/"
  printf %s "$ck" > "$O/sac_rwdc_dqn_mahdrl_s$seed/checkpoints/LATEST"
  python3 - "$r/train/checkpoints/$ck/state.json" "$m/train/checkpoints/$ck/state.json" "$d/state.json" <<'PY'
import json, sys
rwdc, mahdrl = (json.load(open(f)) for f in sys.argv[1:3])
rwdc["scheme"] = "mahdrl"
rwdc["sha256"].update({k: v for k, v in mahdrl["sha256"].items() if "dqn" in k})
json.dump(rwdc, open(sys.argv[3], "w"))
PY
  ev "$O/sac_rwdc_dqn_mahdrl_s$seed" mahdrl "$O/sac_rwdc_dqn_mahdrl_s${seed}_eval"
  row "$seed" mahdrl dqn "$m/eval"
  row "$seed" mahdrl random "$O/sac_mahdrl_random_s$seed"
  row "$seed" random-wdc dqn "$O/sac_rwdc_dqn_mahdrl_s${seed}_eval"
  row "$seed" random-wdc random "$r/eval"
done
cat "$O/tier_swap.csv"
