#!/bin/bash
# Network example, 2000 episodes, three gradient steps per slot (train.updates_per_slot = 3),
# otherwise the settings of docs/learning.md §4: ξ1 = 2e4, α fixed at 0.2, stabilised DQN,
# [64, 64] networks. Usage: run.sh SEED... (one --threads 1 run per seed). Re-run to resume.
M=/work/main/runs/study_upd/mahdrl
CFG=/work/main/configs/example.toml
ARGS=(--set 'sac.hidden=[64,64]' --set 'dqn.hidden=[64,64]' --set train.checkpoint_every=50
      --set dqn.huber_delta=1.0 --set dqn.grad_clip_norm=10.0 --set dqn.double=true --set 'dqn.target_actions="known_inodes"'
      --set 'reward.xi=[20000,0.01,1e-6,1]' --set sac.alpha0=0.2 --set sac.alpha_lr=1e-9
      --set train.updates_per_slot=3)
for s in "$@"; do
  out=/work/main/runs/study_upd/upd3/seed$s
  if [ -d $out/checkpoints ]; then R=--resume; else R=""; fi
  mkdir -p $(dirname $out)
  nice -n 19 $M --threads 1 train --config $CFG "${ARGS[@]}" --episodes 2000 --seed $s --out $out $R >> $out.log 2>&1 &
done
wait
