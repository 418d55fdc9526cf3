#!/bin/bash
# The 2000-episode example probe of run_long.sh plus the [observe] extras (t/T, UAV-to-WN vectors).
M=${M:-/tmp/study/mahdrl_long}
CFG=/work/main/configs/example.toml
ARGS=(--set 'sac.hidden=[64,64]' --set 'dqn.hidden=[64,64]' --set train.checkpoint_every=50
      --set dqn.huber_delta=1.0 --set dqn.grad_clip_norm=10.0 --set dqn.double=true --set 'dqn.target_actions="known_inodes"'
      --set 'reward.xi=[20000,0.01,1e-6,1]' --set sac.alpha0=0.2 --set sac.alpha_lr=1e-9
      --set observe.slot_index=true --set observe.wn_offsets=true)
for pair in "1 2" "3 4"; do
  for s in $pair; do
    out=/work/main/runs/study_long/xi_alpha_observe/seed$s
    if [ -d $out/checkpoints ]; then R=--resume; else R=""; fi
    mkdir -p $(dirname $out)
    $M --threads 1 train --config $CFG "${ARGS[@]}" --episodes 2000 --seed $s --out $out $R > $out.log 2>&1 &
  done
  wait
done
