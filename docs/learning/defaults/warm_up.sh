#!/bin/bash
# docs/learning.md §25: run.sh's cart_pot300_logwdc3_offsets_slot_warm100_val (today's
# defaults with train.random_steps = 30000, 100 episodes of uniform warm-up flights) tested as
# the defaults test (against_defaults.sh): writes gate_warm100_{best,last}_seed77.csv,
# paired_warm100_seed77.csv and each run's files beside this script. Binary: $MAHDRL
# (default runs/bin/mahdrl_v8). From the repository root.
MAHDRL=${MAHDRL:-runs/bin/mahdrl_v8} exec bash "$(dirname "$0")/against_defaults.sh" cart_pot300_logwdc3_offsets_slot_warm100_val warm100
