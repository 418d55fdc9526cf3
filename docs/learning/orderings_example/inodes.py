#!/usr/bin/env python3
"""How much choice tier 2 has: per test stage (an eval folder), the share of slots with 0, 1, 2
or 3+ I-nodes (slots.csv's `inodes`, network-wide), the share of UAV sub-slots in which a WN
was scheduled, and how many distinct WNs a UAV scheduled in a slot where it scheduled any.
Usage: inodes.py OUT.csv LABEL=EVAL_DIR..."""
import sys
import pandas as pd

rows = []
for arg in sys.argv[2:]:
    label, path = arg.split("=", 1)
    slots = pd.read_csv(f"{path}/slots.csv")
    sched = pd.read_csv(f"{path}/schedule.csv")
    share = slots.inodes.clip(upper=3).value_counts(normalize=True)
    busy = sched[sched.wn > 0]
    rows.append(
        dict(
            run=label,
            slots_0_inodes=share.get(0, 0.0),
            slots_1_inode=share.get(1, 0.0),
            slots_2_inodes=share.get(2, 0.0),
            slots_3plus_inodes=share.get(3, 0.0),
            subslots_scheduled=(sched.wn > 0).mean(),
            distinct_wns_per_busy_uav_slot=busy.groupby(["episode", "slot", "uav"]).wn.nunique().mean(),
            data_per_scheduled_subslot=busy.data.mean(),
        )
    )
out = pd.DataFrame(rows)
out.to_csv(sys.argv[1], index=False, float_format="%.4f")
print(out.round(3).to_string(index=False))
