#!/bin/bash
# docs/learning.md §25, §27: the network example with the defaults, no --set. Usage:
# reproduce.sh SEED... trains each seed's run into $RUNS/seed<S> (one --threads 1 run per
# seed, nice 19, in the background; re-run to resume) unless it is finished. For every
# finished run it then
#   - checks that its train.csv (every column but elapsed_s) and validate.csv equal the study
#     run that the defaults were taken from, of the same seed ($STUDY_seed<S>_*),
#   - tests it as a user would, `eval --config configs/example.toml --checkpoint RUN` on the 10
#     episodes of --seed 77 (the best validated policy, the mutual shield at test), into
#     $RUNS/seed<S>_eval,
# and writes $OUT. Defaults (§27's defaults): STUDY=docs/learning/defaults/
# cart_pot300_logwdc3_offsets_slot_last100_full_val, RUNS=runs/defaults_s27,
# OUT=docs/learning/defaults/reproduce_s27.csv. §25's reproduce.csv was written with
# STUDY=docs/learning/isolated_wn/cart_pot300_logwdc3_offsets_slot_val, RUNS=runs/defaults
# and the binary of that time, when the two equality columns were named *_s24. Binary:
# $MAHDRL (default target/release/mahdrl). From the repository root.
M=${MAHDRL:-target/release/mahdrl}
STUDY=${STUDY:-docs/learning/defaults/cart_pot300_logwdc3_offsets_slot_last100_full_val}
RUNS=${RUNS:-runs/defaults_s27}
OUT=${OUT:-docs/learning/defaults/reproduce_s27.csv}
. docs/learning/example_2000ep_variants/finished.sh
mkdir -p $RUNS
for s in "$@"; do
  r=$RUNS/seed$s
  finished $r 2> /dev/null && continue
  if [ -f $r/train.csv ]; then a=--resume; else a=--force; fi
  nohup nice -n 19 $M --threads 1 train --config configs/example.toml --seed $s --out $r $a \
    >> $r.log 2>&1 &
  echo "training $r in the background; re-run when it is done"
done
rows=()
for s in 1 2 3 4 5 6; do
  r=$RUNS/seed$s
  finished $r 2> /dev/null && [ -f $r/validate.csv ] && [ -f $r/best/best.json ] || continue
  [ -f ${r}_eval/episodes.csv ] || $M --threads 1 eval --config configs/example.toml \
    --checkpoint $r --schemes mahdrl,greedy --seed 77 --episodes 10 --out ${r}_eval --force > /dev/null
  rows+=("$s")
done
python3 - "$STUDY" "$RUNS" "$OUT" "${rows[@]}" <<'PY'
import sys, pandas as pd
study, runs, out, seeds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
def lines(path, drop_elapsed):
    out = []
    for l in open(path).read().splitlines():
        f = l.split(",")
        if drop_elapsed:
            del f[11]
        out.append(",".join(f))
    return out
rows = []
for s in seeds:
    r = f"{runs}/seed{s}"
    e = pd.read_csv(f"{r}_eval/episodes.csv")
    m, g = e[e.scheme == "mahdrl"], e[e.scheme == "greedy"]
    ok = m.wn_cmin_met.eq(4) & m.uav_battery_ok.eq(1) & m.safety_violations.eq(0)
    rows.append({
        "seed": int(s),
        "train_csv_equals_study": int(lines(f"{r}/train.csv", True) == lines(f"{study}_seed{s}_train.csv", True)),
        "validate_csv_equals_study": int(lines(f"{r}/validate.csv", False) == lines(f"{study}_seed{s}_validate.csv", False)),
        "c_total_mean": m.c_total.mean(), "wn_cmin_met_mean": m.wn_cmin_met.mean(),
        "uav_battery_ok_rate": m.uav_battery_ok.mean(),
        "safety_violations_mean": m.safety_violations.mean(),
        "constraints_met_rate": ok.mean(), "greedy_c_total_mean": g.c_total.mean(),
    })
d = pd.DataFrame(rows)
d.to_csv(out, index=False, float_format="%.4f")
print(d.to_string(index=False))
PY
