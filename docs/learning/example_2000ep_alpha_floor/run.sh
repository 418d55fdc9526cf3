#!/bin/bash
# Network example, 2000 episodes: ξ1 = 2e4, stabilised DQN, a LEARNED α starting at 0.2 with
# the floor sac.alpha_min = 0.05 (sac.alpha_lr = 2e-4, the paper's), and 3000 random warm-up
# steps (train.random_steps).
# Compare with runs/study_long/xi_alpha (α fixed at 0.2): docs/learning.md. Re-run to resume.
M=/work/main/runs/study_next/mahdrl
CFG=/work/main/configs/example.toml
ARGS=(--set 'sac.hidden=[64,64]' --set 'dqn.hidden=[64,64]' --set train.checkpoint_every=50
      --set dqn.huber_delta=1.0 --set dqn.grad_clip_norm=10.0 --set dqn.double=true --set 'dqn.target_actions="known_inodes"'
      --set 'reward.xi=[20000,0.01,1e-6,1]' --set sac.alpha0=0.2 --set sac.alpha_lr=2e-4 --set sac.alpha_min=0.05 --set train.random_steps=3000)
for s in 1 2; do
  out=/work/main/runs/study_next/alpha_floor/seed$s
  if [ -d $out/checkpoints ]; then R=--resume; else R=""; fi
  mkdir -p $(dirname $out)
  nice -n 19 $M --threads 1 train --config $CFG "${ARGS[@]}" --episodes 2000 --seed $s --out $out $R >> $out.log 2>&1 &
done
wait
