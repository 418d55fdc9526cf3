"""docs/learning.md §24: each variant against §23's cart_pot300_logwdc3_val on the same
training seeds (the same test episodes, --seed 77), from test_summary.csv and
wn_data_seed77.csv beside this script.

Writes paired_summary.csv: per variant and policy (best validated, last), the seeds, the
variant's and the reference's mean C_total, the paired difference with its 95 % Student-t
half-width, the share of test episodes meeting every constraint (both), the seeds on which
the isolated WN 3 gets at least C_min = 100 bits/Hz on average (both), and the seeds
passing the gate (mean C_total >= 2123 with every constraint met in every test episode).
Usage: python3 docs/learning/isolated_wn/paired.py (from the repository root).
"""
import math

import pandas as pd

HERE = "docs/learning/isolated_wn"
REF = "cart_pot300_logwdc3_val"
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447}

t = pd.read_csv(f"{HERE}/test_summary.csv")
wn = pd.read_csv(f"{HERE}/wn_data_seed77.csv")
wn["seed"] = wn.run.str.rsplit("_seed", n=1).str[1].astype(int)
wn["variant"] = wn.run.str.rsplit("_seed", n=1).str[0]
rows = []
for variant in [v for v in t.variant.unique() if v != REF]:
    for policy in ["best", "last"]:
        a = t[t.variant == variant].set_index("seed")
        b = t[t.variant == REF].set_index("seed")
        seeds = sorted(set(a.index) & set(b.index))
        d = [a.loc[s, f"{policy}_c_total"] - b.loc[s, f"{policy}_c_total"] for s in seeds]
        n = len(d)
        m = sum(d) / n
        h = (T975[n - 1] * math.sqrt(sum((x - m) ** 2 for x in d) / (n - 1)) / math.sqrt(n)
             if n > 1 else float("nan"))
        w3 = wn[wn.policy == policy].set_index(["variant", "seed"]).wn3
        rows.append({
            "variant": variant, "policy": policy, "seeds": " ".join(map(str, seeds)),
            "c_total": a.loc[seeds, f"{policy}_c_total"].mean(),
            "ref_c_total": b.loc[seeds, f"{policy}_c_total"].mean(),
            "paired_diff": m, "paired_diff_ci95": h,
            "constraints_met_rate": a.loc[seeds, f"{policy}_constraints_met_rate"].mean(),
            "ref_constraints_met_rate": b.loc[seeds, f"{policy}_constraints_met_rate"].mean(),
            "wn3_data_per_seed": " ".join(f"{w3[(variant, s)]:.0f}" for s in seeds),
            "ref_wn3_data_per_seed": " ".join(f"{w3[(REF, s)]:.0f}" for s in seeds),
            "seeds_wn3_at_cmin": sum(w3[(variant, s)] >= 100 for s in seeds),
            "ref_seeds_wn3_at_cmin": sum(w3[(REF, s)] >= 100 for s in seeds),
            "seeds_passing": sum(a.loc[s, f"{policy}_c_total"] >= 2123
                                 and a.loc[s, f"{policy}_constraints_met_rate"] == 1.0 for s in seeds),
        })
out = pd.DataFrame(rows)
out.to_csv(f"{HERE}/paired_summary.csv", index=False, float_format="%.4f")
with pd.option_context("display.width", 250, "display.max_columns", 30):
    print(out.round(2).to_string(index=False))
