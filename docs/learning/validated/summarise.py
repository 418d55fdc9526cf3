"""docs/learning.md §23's tables from the files evaluate.sh wrote beside this script.

Usage: python3 summarise.py DIR VARIANT...  (run from the repository root; DIR the folder
of the files, docs/learning/validated for §23)

Writes test_summary.csv (one row per run: the test stage of the last and of the best
validated policy on the 10 episodes of --seed 77, the best validation's episode and score)
and variant_summary.csv (per variant: means over seeds with 95 % Student-t half-widths, the
paired best - last difference, and the seeds that pass the gate: mean C_total >= 2123 with
every constraint met in every test episode).
"""
import csv
import math
import sys

HERE = sys.argv[1]
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447}
TARGET = 2123.0


def gate_rows(name):
    with open(f"{HERE}/{name}") as f:
        return {r["run"]: r for r in csv.DictReader(f)}


def interval(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, float("nan")
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    return m, T975[n - 1] * sd / math.sqrt(n)


best, last = gate_rows("gate_best_seed77.csv"), gate_rows("gate_last_seed77.csv")
runs = []
for variant in sys.argv[2:]:
    for s in range(1, 7):
        key = f"{variant}_seed{s}"
        if key not in best:
            continue
        with open(f"{HERE}/{key}_validate.csv") as f:
            val = list(csv.DictReader(f))
        chosen = [r for r in val if r["best"] == "1"][-1]
        with open(f"{HERE}/{key}_eval_best_seed77.csv") as f:
            policy_episode = next(csv.DictReader(f))["policy_episode"]
        assert policy_episode == chosen["episode"], (key, policy_episode, chosen["episode"])
        b, l = best[key], last[key]
        runs.append({
            "variant": variant, "seed": s,
            "last_c_total": float(l["c_total_mean"]), "best_c_total": float(b["c_total_mean"]),
            "best_episode": int(chosen["episode"]), "best_validation_score": float(chosen["score"]),
            "best_validation_c_total": float(chosen["c_total"]),
            "last_constraints_met_rate": float(l["constraints_met_rate"]),
            "best_constraints_met_rate": float(b["constraints_met_rate"]),
            "last_gate_met_rate": float(l["gate_met_rate"]),
            "best_gate_met_rate": float(b["gate_met_rate"]),
            "last_safety_violations": float(l["safety_violations_mean"]),
            "best_safety_violations": float(b["safety_violations_mean"]),
            "best_wn_cmin_met": float(b["wn_cmin_met_mean"]),
            "best_uav_battery_ok_rate": float(b["uav_battery_ok_rate"]),
        })
with open(f"{HERE}/test_summary.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(runs[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(runs)
rows = []
for variant in sys.argv[2:]:
    rs = [r for r in runs if r["variant"] == variant]
    if not rs:
        continue
    row = {"variant": variant, "seeds": " ".join(str(r["seed"]) for r in rs)}
    for k in ["last_c_total", "best_c_total", "last_constraints_met_rate",
              "best_constraints_met_rate", "last_gate_met_rate", "best_gate_met_rate"]:
        m, h = interval([r[k] for r in rs])
        row[k], row[k + "_ci95"] = m, h
    m, h = interval([r["best_c_total"] - r["last_c_total"] for r in rs])
    row["best_minus_last"], row["best_minus_last_ci95"] = m, h
    for which in ["last", "best"]:
        row[f"{which}_seeds_passing"] = sum(
            r[f"{which}_c_total"] >= TARGET and r[f"{which}_constraints_met_rate"] == 1.0 for r in rs)
    rows.append(row)
with open(f"{HERE}/variant_summary.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
for r in runs:
    print(f"{r['variant']} seed {r['seed']}: last {r['last_c_total']:.1f} "
          f"(all constraints {r['last_constraints_met_rate']:.1f}, gate {r['last_gate_met_rate']:.1f}), "
          f"best@{r['best_episode']} {r['best_c_total']:.1f} "
          f"(all constraints {r['best_constraints_met_rate']:.1f}, gate {r['best_gate_met_rate']:.1f}; "
          f"validation score {r['best_validation_score']:.1f})")
for r in rows:
    print(f"{r['variant']} (seeds {r['seeds']}): last {r['last_c_total']:.1f} ± {r['last_c_total_ci95']:.1f}, "
          f"best {r['best_c_total']:.1f} ± {r['best_c_total_ci95']:.1f}, "
          f"best - last {r['best_minus_last']:.1f} ± {r['best_minus_last_ci95']:.1f}; "
          f"seeds passing: last {r['last_seeds_passing']}, best {r['best_seeds_passing']}")
