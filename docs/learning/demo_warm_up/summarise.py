#!/usr/bin/env python3
"""Rebuilds this folder's CSVs of docs/learning.md §20 from the runs under runs/study_var/.

For each (variant, episodes) below and seeds 1, 2, 4: blocks of 50 training episodes
(`bc_blocks_of_50.csv`, the columns of §19's `blocks_of_50.csv` plus wn_min_data and loss_bc),
the test stage of `seed{s}_eval` (`bc_test_seed77.csv`, from eval.csv) and each run's
train.csv copied as `{variant}_{episodes}ep_seed{s}_train.csv`. Runs or evaluations that do
not exist are skipped. pandas only. Usage: summarise.py (from the repository root).
"""
import os
import shutil

import pandas as pd

RUNS = [
    ("demo50_bc04", 500),
    ("demo50_bc25", 500),
    ("demo50_bc100_offsets_slot", 150),
    ("demo50_bc100_cart_offsets_slot", 150),
    ("demo50_bc04_cart_offsets_slot", 500),
    ("demo50_bc25_cart_offsets_slot", 500),
    ("demo50_bc100_cart_offsets_slot", 2000),
    ("cartesian", 2000),
    ("demo50_bc100_cart_offsets_slot_keep", 2000),
]
HERE = "docs/learning/demo_warm_up"
COLS = ["c_total", "return_sac", "r_wet", "r_wdc", "entropy", "q_abs_mean", "q_abs_max",
        "uav_min_end_battery_j", "wn_min_data", "loss_bc"]


def folder(variant, episodes):
    suffix = "" if episodes == 2000 else f"_{episodes}ep"
    return f"runs/study_var/{variant}{suffix}"


blocks, tests = [], []
for variant, episodes in RUNS:
    for seed in (1, 2, 3, 4):
        run = f"{folder(variant, episodes)}/seed{seed}"
        if not os.path.exists(f"{run}/train.csv"):
            continue
        d = pd.read_csv(f"{run}/train.csv")
        shutil.copy(f"{run}/train.csv", f"{HERE}/{variant}_{episodes}ep_seed{seed}_train.csv")
        d["block"] = (d.episode - 1) // 50
        g = d.groupby("block")
        b = g[COLS].mean()
        b.insert(0, "last_episode", g.episode.max())
        b.insert(0, "first_episode", g.episode.min())
        b.insert(0, "seed", seed)
        b.insert(0, "episodes_planned", episodes)
        b.insert(0, "run", variant)
        blocks.append(b)
        ev = f"{run}_eval/eval.csv"
        if os.path.exists(ev):
            e = pd.read_csv(ev)
            e = e.drop(columns=["run"])
            e.insert(0, "seed", seed)
            e.insert(0, "run", variant)
            tests.append(e[["run", "episodes_planned", "seed", "scheme", "episodes_trained",
                            "c_total_mean", "wn_cmin_met_mean", "uav_battery_ok_rate",
                            "safety_violations_mean"]])
pd.concat(blocks).to_csv(f"{HERE}/bc_blocks_of_50.csv", index=False, float_format="%.4f")
pd.concat(tests).to_csv(f"{HERE}/bc_test_seed77.csv", index=False, float_format="%.4f")
print(pd.concat(tests).to_string())

# mean ± 95 % Student-t half-width over the seeds of each run (bc_test_summary.csv)
T975 = {2: 12.706, 3: 4.303, 4: 3.182}
t = pd.concat(tests)
rows = []
for (run, planned), g in t.groupby(["run", "episodes_planned"], sort=False):
    n = len(g)
    row = {"run": run, "episodes_planned": planned, "seeds": n}
    for k in ["c_total_mean", "wn_cmin_met_mean", "uav_battery_ok_rate", "safety_violations_mean"]:
        row[k] = g[k].mean()
        row[k + "_ci95"] = T975.get(n, float("nan")) * g[k].std(ddof=1) / n ** 0.5
    row["per_seed_c_total"] = " ".join(f"{v:.1f}" for v in g.c_total_mean)
    rows.append(row)
pd.DataFrame(rows).to_csv(f"{HERE}/bc_test_summary.csv", index=False, float_format="%.4f")
print(pd.DataFrame(rows).round(2).to_string())
