#!/bin/bash
# docs/learning.md §24: the learning check (configs/learning_check.toml, 800 episodes, the
# test stage on its 20 default episodes against random) over 11 training seeds, with the
# WNs' offsets and t/T observed (observe.wn_offsets, observe.slot_index) or not, under
# either speed map, and with the network example's data term and shaping
# (reward.wdc_form = "log", reward.potential_weight = 300) on top (the check's own ξ kept);
# §27: the last with the lasting term and the full owed (reward.potential_lasting_weight =
# 100, reward.potential_owed = "full"), today's defaults on the check.
# Writes observe_by_seed.csv beside this script (the check: MAHDRL > 1.5 ×
# random and > random + 40), replacing the rows of the variants run and keeping the others.
# VARIANTS="…" runs a subset. Runs in runs/lc_observe/. Binary: $MAHDRL (default
# runs/bin/mahdrl_v5; §27's variant needs a binary that knows reward.potential_owed). From
# the repository root.
M=${MAHDRL:-runs/bin/mahdrl_v5}
C=configs/learning_check.toml
O=runs/lc_observe
# The learner defaults before docs/learning.md §25 (the check sets its own ξ and, since §25,
# no validation); each variant's own --set comes after and wins.
PIN="--set sac.speed_map=\"affine\" --set observe.wn_offsets=false --set observe.slot_index=false --set reward.wdc_form=\"cumulative\" --set reward.potential_weight=0"
# §27's defaults, for a binary that knows them
grep -qa potential_owed "$M" && PIN+=" --set reward.potential_lasting_weight=0 --set reward.potential_owed=\"share\""
declare -A SETS=(
  [affine]=""
  [affine_offsets_slot]="--set observe.wn_offsets=true --set observe.slot_index=true"
  [cartesian]="--set sac.speed_map=\"cartesian\""
  [cartesian_offsets_slot]="--set sac.speed_map=\"cartesian\" --set observe.wn_offsets=true --set observe.slot_index=true"
  [affine_offsets_slot_logwdc_pot300]="--set observe.wn_offsets=true --set observe.slot_index=true --set reward.wdc_form=\"log\" --set reward.potential_weight=300"
  [cartesian_offsets_slot_logwdc_pot300]="--set sac.speed_map=\"cartesian\" --set observe.wn_offsets=true --set observe.slot_index=true --set reward.wdc_form=\"log\" --set reward.potential_weight=300"
  [cartesian_offsets_slot_logwdc_pot300_last100_full]="--set sac.speed_map=\"cartesian\" --set observe.wn_offsets=true --set observe.slot_index=true --set reward.wdc_form=\"log\" --set reward.potential_weight=300 --set reward.potential_lasting_weight=100 --set reward.potential_owed=\"full\""
)
VARIANTS=${VARIANTS:-"affine affine_offsets_slot cartesian cartesian_offsets_slot affine_offsets_slot_logwdc_pot300
          cartesian_offsets_slot_logwdc_pot300 cartesian_offsets_slot_logwdc_pot300_last100_full"}
for v in $VARIANTS; do
  for s in $(seq 1 11); do
    r=$O/$v/s$s
    [ -f $r/eval/eval.csv ] && continue
    eval nice -n 19 $M --threads 1 train --config $C $PIN ${SETS[$v]} --seed $s --out $r/train --force > /dev/null 2>&1
    eval nice -n 19 $M --threads 1 eval --config $C $PIN ${SETS[$v]} --checkpoint $r/train \
      --schemes mahdrl,random --episodes 20 --out $r/eval --force > /dev/null 2>&1
  done
done
python3 - <<PY
import pandas as pd
rows = []
for v in """$VARIANTS""".split():
    for s in range(1, 12):
        e = pd.read_csv(f"runs/lc_observe/{v}/s{s}/eval/eval.csv").set_index("scheme").c_total_mean
        m, r = e["mahdrl"], e["random"]
        rows.append({"variant": v, "seed": s, "mahdrl_c_total": m, "random_c_total": r,
                     "passes_check": int(m > 1.5 * r and m > r + 40)})
d = pd.DataFrame(rows)
out = "docs/learning/learning_check/observe_by_seed.csv"
try:
    old = pd.read_csv(out)
    d = pd.concat([old[~old.variant.isin(d.variant)], d], ignore_index=True)
except FileNotFoundError:
    pass
d.to_csv(out, index=False, float_format="%.2f")
g = d.groupby("variant", sort=False).mahdrl_c_total
print(pd.DataFrame({"mean": g.mean(), "ci95": 2.228 * g.std() / 11 ** 0.5, "lowest": g.min(),
                    "failing": d.groupby("variant", sort=False).passes_check.apply(lambda p: (p == 0).sum())}).round(1))
PY
