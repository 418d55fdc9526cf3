#!/usr/bin/env python3
"""Rebuilds this folder's CSVs of docs/learning.md §21 from the runs under runs/study_var/.

For every run of RUNS (its own) and REFS (the affine-map runs it is paired with, evaluated in
earlier sections), seeds 1-6 where they exist:
  test_seed77.csv     the test stage per run and scheme (eval.csv of its seed{s}_eval)
  wn_data_seed77.csv  each WN's mean data over the 10 test episodes (from wn_trace.csv)
  test_summary.csv    mean ± 95 % Student-t half-width over seeds, per run (mahdrl rows)
  blocks_of_200.csv   training means over blocks of 200 episodes (own runs)
and copies each own run's train.csv as {variant}_seed{s}_train.csv. pandas only.
Usage: summarise.py (from the repository root). Other sections reuse it with their own folder,
runs and test folders: summarise.py --here DIR --runs V... [--refs LABEL=PATTERN...], PATTERN
a test folder with {s} for the seed (e.g. runs/study_var/V/seed{s}_eval_sample).
"""
import argparse
import os
import shutil

import pandas as pd

HERE = "docs/learning/cartesian"
RUNS = ["cart_pot100_logwdc3", "cart_pot300_logwdc3", "cart_pot500_logwdc3", "layout2_cart", "layout3_cart",
        "demo50_bc100_cart_offsets_slot_keep_decay1000"]
# affine-map (or undecayed) counterparts: variant -> test folder pattern
REFS = {
    "pot100_logwdc3": "runs/study_var/pot100_logwdc3_seed{s}_eval_mean",
    "pot300_logwdc3": "runs/study_var/pot300_logwdc3_seed{s}_eval_mean",
    "layout2": "runs/study_var/layout2_seed{s}_eval_mean",
    "layout3": "runs/study_var/layout3_seed{s}_eval_mean",
    "cartesian": "runs/study_var/cartesian/seed{s}_eval",
    "demo50_bc100_cart_offsets_slot_keep": "runs/study_var/demo50_bc100_cart_offsets_slot_keep/seed{s}_eval",
}
COLS = ["c_total", "return_sac", "r_wet", "r_wdc", "entropy", "q_abs_mean",
        "uav_min_end_battery_j", "wn_min_data", "loss_bc"]
T975 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571}

cli = argparse.ArgumentParser()
cli.add_argument("--here", default=HERE)
cli.add_argument("--runs", nargs="+", default=RUNS)
cli.add_argument("--refs", nargs="*", metavar="LABEL=PATTERN")
args = cli.parse_args()
if args.here != HERE:
    HERE, RUNS = args.here, args.runs
    REFS = dict(r.split("=", 1) for r in args.refs or [])

tests, wns, blocks = [], [], []
runs = [(v, f"runs/study_var/{v}/seed{{s}}_eval") for v in RUNS] + list(REFS.items())
for variant, pattern in runs:
    for seed in (1, 2, 3, 4, 5, 6):
        ev = pattern.format(s=seed)
        if os.path.exists(f"{ev}/eval.csv"):
            e = pd.read_csv(f"{ev}/eval.csv").drop(columns=["run"], errors="ignore")
            e.insert(0, "seed", seed)
            e.insert(0, "run", variant)
            tests.append(e[["run", "seed", "scheme", "episodes_trained", "c_total_mean",
                            "wn_cmin_met_mean", "uav_battery_ok_rate",
                            "safety_violations_mean"]])
            w = pd.read_csv(f"{ev}/wn_trace.csv")
            per_ep = w.groupby(["scheme", "episode", "wn"]).data.sum().reset_index()
            m = per_ep.groupby(["scheme", "wn"]).data.mean().unstack("wn")
            m.columns = [f"wn{c}" for c in m.columns]
            m = m.reset_index()
            m.insert(0, "seed", seed)
            m.insert(0, "run", variant)
            wns.append(m)
        tr = f"runs/study_var/{variant}/seed{seed}/train.csv"
        if variant in RUNS and os.path.exists(tr):
            d = pd.read_csv(tr)
            shutil.copy(tr, f"{HERE}/{variant}_seed{seed}_train.csv")
            d["block"] = (d.episode - 1) // 200
            g = d.groupby("block")
            b = g[COLS].mean()
            b.insert(0, "last_episode", g.episode.max())
            b.insert(0, "first_episode", g.episode.min())
            b.insert(0, "seed", seed)
            b.insert(0, "run", variant)
            blocks.append(b)

t = pd.concat(tests)
t.to_csv(f"{HERE}/test_seed77.csv", index=False, float_format="%.4f")
pd.concat(wns).to_csv(f"{HERE}/wn_data_seed77.csv", index=False, float_format="%.2f")
pd.concat(blocks).to_csv(f"{HERE}/blocks_of_200.csv", index=False, float_format="%.4f")
rows = []
for run, g in t[t.scheme == "mahdrl"].groupby("run", sort=False):
    n = len(g)
    row = {"run": run, "seeds": " ".join(str(s) for s in g.seed)}
    for k in ["c_total_mean", "wn_cmin_met_mean", "uav_battery_ok_rate", "safety_violations_mean"]:
        row[k] = g[k].mean()
        row[k + "_ci95"] = T975.get(n, float("nan")) * g[k].std(ddof=1) / n ** 0.5
    row["per_seed_c_total"] = " ".join(f"{v:.1f}" for v in g.c_total_mean)
    rows.append(row)
s = pd.DataFrame(rows)
s.to_csv(f"{HERE}/test_summary.csv", index=False, float_format="%.4f")
print(s.round(2).to_string())
print(pd.concat(wns).round(1).to_string())
