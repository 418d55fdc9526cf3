#!/bin/bash
# The paper's setup (configs/paper.toml: 4 UAVs, 10 WNs, 400 m × 400 m, T = 300) with the
# default learners, 2000 episodes. Usage: run.sh SEED... (one --threads 1 run per seed,
# outputs runs/paper/seedS). Re-run to resume from the newest checkpoint.
# Binary: $MAHDRL, default target/release/mahdrl. EPISODES (default 2000) sets the budget.
# Evaluation (10 test episodes, the seeds of §4), with greedy and random on the same episodes:
#   mahdrl --threads 1 eval --config configs/paper.toml --checkpoint runs/paper/seed1 \
#     --schemes mahdrl,greedy,random --seed 77 --episodes 10 --out runs/paper/seed1_eval
set -u
M=${MAHDRL:-target/release/mahdrl}
EPISODES=${EPISODES:-2000}
for s in "$@"; do
  out=runs/paper/seed$s
  mkdir -p runs/paper
  if [ -f "$out/train.csv" ]; then
    args=(--resume)
  else
    args=(--force)
  fi
  nohup nice -n 19 "$M" --threads 1 train --config configs/paper.toml --episodes "$EPISODES" \
    --seed "$s" --out "$out" "${args[@]}" > "runs/paper/seed$s.log" 2>&1 &
done
