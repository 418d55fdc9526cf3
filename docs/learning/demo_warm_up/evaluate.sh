#!/bin/bash
# Tests every run of docs/learning.md §20 that has finished: 10 episodes of --seed 77, the
# deterministic test stage, into runs/study_var/<run folder>/seed<S>_eval, then the gate table
# (every constraint met and C_total >= 2123, per test episode) into bc_gate_seed77.csv, and
# summarise.py. Binary: $MAHDRL (default runs/study_var/mahdrl). From the repository root.
M=${MAHDRL:-runs/study_var/mahdrl}
D=docs/learning/demo_warm_up
args=()
for run in demo50_bc04_500ep demo50_bc100_offsets_slot_150ep demo50_bc100_cart_offsets_slot_150ep \
           demo50_bc04_cart_offsets_slot_500ep demo50_bc25_cart_offsets_slot_500ep \
           demo50_bc100_cart_offsets_slot cartesian demo50_bc100_cart_offsets_slot_keep; do
  for s in 1 2 3 4; do
    r=runs/study_var/$run/seed$s
    [ -f $r/train.csv ] || continue
    planned=$(python3 -c "import json;print(json.load(open('$r/checkpoints/'+open('$r/checkpoints/LATEST').read().strip()+'/state.json'))['total_episodes'])" 2>/dev/null)
    done_=$(tail -1 $r/train.csv | cut -d, -f2)
    [ "$done_" = "$planned" ] || { echo "skip $run seed $s: $done_ of $planned episodes" >&2; continue; }
    [ -f ${r}_eval/episodes.csv ] || $M --threads 1 eval --config $r/config.toml --checkpoint $r \
      --schemes mahdrl --seed 77 --episodes 10 --out ${r}_eval --force > /dev/null
    args+=("${run}_seed$s=${r}_eval")
  done
done
python3 docs/learning/example_2000ep_variants/gate.py 4 2123 "${args[@]}" > $D/bc_gate_seed77.csv
cat $D/bc_gate_seed77.csv
python3 $D/summarise.py > /dev/null
