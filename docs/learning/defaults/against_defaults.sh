#!/bin/bash
# docs/learning.md §25–§27: against_defaults.sh VARIANT TAG tests run.sh's VARIANT (a
# `_val` variant) as the defaults test: the best validated and the last policy on the 10
# episodes of --seed 77, the mutual shield at test, for seeds 1–6 (or $SEEDS). Writes, beside
# this script, each finished run's train.csv, validate.csv and both eval.csv,
# gate_TAG_{best,last}_seed77.csv and paired_TAG_seed77.csv (each of seeds 1–6 against §24's
# run, the defaults' training, tested the same way, with WN 3's mean test data). Binary: $MAHDRL (default runs/bin/mahdrl_v10, which reads
# reward.potential_form). From the repository root.
M=${MAHDRL:-runs/bin/mahdrl_v10}
VARIANT=$1 TAG=$2
D=docs/learning/defaults
G=docs/learning/example_2000ep_variants/gate.py
. docs/learning/example_2000ep_variants/test_best_last.sh
for policy in best last; do
  test_mshield_runs $policy $VARIANT
  for l in "${labels[@]}"; do
    name=${l%%=*} o=${l#*=}
    r=${o%_eval_*}
    cp $r/train.csv $D/${name}_train.csv
    cp $r/validate.csv $D/${name}_validate.csv
    cp $o/eval.csv $D/${name}_eval_${policy}_mshield_seed77.csv
  done
  [ ${#labels[@]} -gt 0 ] && python3 $G 4 2123 "${labels[@]}" > $D/gate_${TAG}_${policy}_seed77.csv
done
python3 - "$VARIANT" "$TAG" <<'PY'
import os
import sys
import pandas as pd
variant, tag = sys.argv[1:]
D = "docs/learning/defaults"
ref = pd.read_csv("docs/learning/isolated_wn/gate_best_mshield_at_test_seed77.csv").set_index("run")
new = pd.read_csv(f"{D}/gate_{tag}_best_seed77.csv")
def wn3(path):
    t = pd.read_csv(f"{path}/wn_trace.csv")
    t = t[(t.scheme == "mahdrl") & (t.wn == 3)]
    return t.groupby("episode").data.sum().mean()
def wn3_s24(s):
    # §24's test, or (runs/ lost) the value §26 recorded from it
    path = f"runs/study_var/cart_pot300_logwdc3_offsets_slot_val/seed{s}_eval_best_mshield"
    if os.path.exists(f"{path}/wn_trace.csv"):
        return wn3(path)
    old = pd.read_csv(f"{D}/paired_diff100_seed77.csv").set_index("seed")
    return old.loc[s, "wn3_data_s24"]
rows = []
for _, r in new.iterrows():
    s = int(r.run.rsplit("seed", 1)[1])
    if f"cart_pot300_logwdc3_offsets_slot_val_seed{s}" not in ref.index:
        continue  # no §24 run of this seed to pair with
    base = ref.loc[f"cart_pot300_logwdc3_offsets_slot_val_seed{s}"]
    rows.append({
        "seed": s,
        f"c_total_{tag}": r.c_total_mean, "c_total_s24": base.c_total_mean,
        "c_total_paired": r.c_total_mean - base.c_total_mean,
        f"wn_cmin_met_{tag}": r.wn_cmin_met_mean, "wn_cmin_met_s24": base.wn_cmin_met_mean,
        f"constraints_met_rate_{tag}": r.constraints_met_rate,
        "constraints_met_rate_s24": base.constraints_met_rate,
        f"wn3_data_{tag}": wn3(f"runs/study_var/{variant}/seed{s}_eval_best_mshield"),
        "wn3_data_s24": wn3_s24(s),
    })
d = pd.DataFrame(rows)
d.to_csv(f"{D}/paired_{tag}_seed77.csv", index=False, float_format="%.2f")
print(d.round(1).to_string(index=False))
PY
