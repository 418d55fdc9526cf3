# Each WN's mean test data on layouts 2 and 3, one row per finished test: for S = 1–6 the
# wn_trace.csv of runs/study_var/layout<L>_<RUN>/seed<S><EVAL_SUFFIX>. Usage:
#   python3 wn_data_layouts.py RUN EVAL_SUFFIX > table.csv   (e.g. RUN_val _eval_best)
import os
import sys

import pandas as pd

run, suffix = sys.argv[1:]
print("layout,seed,wn1,wn2,wn3,wn4")
for layout in (2, 3):
    for s in range(1, 7):
        f = f"runs/study_var/layout{layout}_{run}/seed{s}{suffix}/wn_trace.csv"
        if not os.path.exists(f):
            continue
        t = pd.read_csv(f)
        per_wn = t[t.scheme == "mahdrl"].groupby(["episode", "wn"]).data.sum().groupby("wn").mean()
        print(layout, s, *(f"{per_wn.get(w, 0.0):.2f}" for w in range(1, 5)), sep=",")
