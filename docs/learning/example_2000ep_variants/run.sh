#!/bin/bash
# Network example, 2000 episodes, docs/learning.md §4's settings (the defaults then; today's
# defaults differ in ξ1 = 2e3, so §4's ξ1 = 2e4 is set where a variant keeps it, in
# sac.n_step = 3, so every variant sets sac.n_step = 1 unless it sets its own, and since §25
# in twelve more keys, pinned to their values before it by ../pinned_defaults.sh) plus one
# change per variant. Usage: run.sh VARIANT SEED... (one --threads 1 run per seed, nice 19).
# Re-run to resume. Binary: $MAHDRL, default runs/study_var/mahdrl (a copy, so rebuilding does
# not disturb it).
#   battery20  reward.battery_penalty = 20 (ξ_B·b_BAT while a UAV is below B_U^min)
#   xi1_2e3    reward.xi = [2e3, 0.01, 1e-6, 1] (ξ1 ten times smaller: WET ≈ 2.5/slot, WDC ≈ 1)
#   battery20_xi1_2e3  both
#   battery20_slot     battery20 with observe.slot_index = true (t/T in the tier-1 observation:
#                      how many slots the battery must last)
#   xi1_2e3_tau995     xi1_2e3 with sac.tau = 0.995 (targets follow 5x faster, CleanRL's 0.005)
#   xi1_2e3_nstep3     xi1_2e3 with sac.n_step = 3 (three-step returns for tier 1)
#   xi1_2e3_nstep10    xi1_2e3 with sac.n_step = 10
#   layout2, layout3   xi1_2e3_nstep3 (today's defaults) on another WN layout,
#                      scenario.seed = 2 or 3 (evaluate with the run's own config.toml)
#   nstep3_rect        xi1_2e3_nstep3 (today's defaults) with sac.speed_map = "rectified"
#   xi1_2e3_rect       xi1_2e3 with sac.speed_map = "rectified" (V = V_max·max(a1, 0): hovering is
#                      half the speed output's range, not its edge)
#   xi1_2e3_rect_bat100_slot  xi1_2e3_rect with reward.battery_penalty = 100 and
#                      observe.slot_index = true (the battery weighed, and t/T to plan it by)
#   xi1_2e3_rect_cmin5_res50_slot  xi1_2e3_rect with reward.cmin_penalty = 5,
#                      reward.reserve_penalty = 50 and observe.slot_index = true (every WN's
#                      C_min shortfall and the UAV's battery-reserve shortfall weighed)
#   wdcslot_rect_cmin5_res50_slot  xi1_2e3_rect_cmin5_res50_slot with reward.wdc_form = "slot"
#                      and ξ2 = 0.2 (b_WDC the slot's data: the return is ξ2·C_total, and only
#                      b_CMIN and b_RES weigh the constraints)
#   xi1_2e3_rect_cmin20_res50_slot_offsets  xi1_2e3_rect_cmin5_res50_slot with ξ_C = 20 and
#                      observe.wn_offsets = true (the vector to every WN observed)
#   xi1_2e3_rect_cmin20_res50_slot_offsets_autoalpha  the previous with the temperature tuned
#                      (sac.alpha_lr = 2e-4 from α0 = 0.2) towards sac.target_entropy = -1
#   credit20_rect_res50_slot_offsets_autoalpha  the previous with reward.cmin_form = "credit"
#                      (the data credited up to the schedule: the same optimum, no offset)
#   dual_credit_rect_slot_offsets_autoalpha  credit20_rect_res50_slot_offsets_autoalpha with
#                      ξ_C and ξ_R from 0, moved by dual ascent after each episode
#                      (reward.cmin_dual_lr = 0.1, reward.reserve_dual_lr = 20)
#   dual_credit_slot_offsets  today's defaults (affine map, α fixed) with the same ascent, the
#                      credit form, observe.slot_index and observe.wn_offsets
#   nstep3_dualcap_credit_slot_offsets  xi1_2e3_nstep3 with the credit form from ξ_C = 5 and
#                      ξ_R = 10, moved by small dual steps (reward.cmin_dual_lr = 0.02,
#                      reward.reserve_dual_lr = 2) under reward.dual_max = 50, and
#                      observe.slot_index, observe.wn_offsets
#   pot100             xi1_2e3_nstep3 (today's defaults) with reward.potential_weight = 100
#                      (potential-based shaping towards the WNs still short of C_min)
#   pot100_credit20    pot100 with reward.cmin_form = "credit" and reward.cmin_penalty = 20
#                      (every WN's data credited up to the pro-rata C_min: spreading outbids the hog)
#   pot100_credit20_autoalpha  the previous with the temperature tuned (sac.alpha_lr = 2e-4
#                      from α0 = 0.2) towards sac.target_entropy = -1
#   pot100_credit20_norm200  pot100_credit20 with sac.reward_norm = "return_std" and
#                      sac.reward_scale = 200 (each batch's rewards × 200/σ, σ the running std of
#                      the UAV's discounted return: ≈ 150–240 under the defaults late in
#                      training, ≈ 800 under pot100_credit20, so α = 0.2 weighs the entropy as
#                      it does under the defaults)
#   pot100_logwdc      pot100 with reward.wdc_form = "log" and ξ2 = 1 (b_WDC the slot's rise of
#                      the proportional-fair utility C_min·Σ_w ln(1 + C_w/C_min): spreading the
#                      data is optimal, at the scale of the data)
#   pot100_logwdc3     pot100_logwdc with ξ2 = 3 (the data term three times the WET term's
#                      weight against it)
#   pot300_logwdc3     pot100_logwdc3 with κ = 300 (the shaping three times stronger, to keep the
#                      isolated WN in play against the larger data term)
#   pot100_logwdc3_cmin5  pot100_logwdc3 with reward.cmin_penalty = 5 (the pro-rata C_min
#                      shortfall weighed each slot: a pull towards a neglected WN that lasts until
#                      it is served, and is 0 once it is, so it cannot reward hogging)
#   demo50             xi1_2e3_nstep3 (today's defaults) with train.random_steps = 15000 and
#                      train.warm_up_policy = "greedy" (the first 50 episodes flown by the greedy
#                      reference, stored as demonstrations, no tier-1 step)
#   demo50_bc04, demo50_bc25  demo50 with sac.bc_weight = 0.4 or 2.5 (the actor's
#                      behaviour-cloning term on the demonstrations, λ = β·mean|Q|: TD3+BC's
#                      α = 2.5 and 0.4)
#   demo50_bc100_offsets_slot  demo50 with sac.bc_weight = 100 (the actor all but cloned from
#                      the demonstrations), observe.wn_offsets and observe.slot_index (what the
#                      demonstrator's rules read): can the actor imitate the greedy reference?
#   demo50_bc100_cart_offsets_slot  demo50_bc100_offsets_slot with sac.speed_map = "cartesian"
#                      ((a0, a1) the velocity over V_max: no heading wrap, hovering the centre)
#   cartesian          xi1_2e3_nstep3 (today's defaults) with sac.speed_map = "cartesian"
#   demo50_bc04_cart   demo50_bc04 with sac.speed_map = "cartesian"
#   demo50_bc04_cart_offsets_slot, demo50_bc25_cart_offsets_slot  demo50 with sac.bc_weight =
#                      0.4 or 2.5, sac.speed_map = "cartesian", observe.wn_offsets and
#                      observe.slot_index
#   demo50_bc100_cart_offsets_slot_keep  demo50_bc100_cart_offsets_slot with sac.buffer = 600000
#                      (every transition of 2000 episodes kept: the demonstrations are never
#                      overwritten)
#   cart_pot100_logwdc3, cart_pot300_logwdc3  pot100_logwdc3 or pot300_logwdc3 with
#                      sac.speed_map = "cartesian"
#   cart_pot500_logwdc3  cart_pot300_logwdc3 with κ = 500 (a stronger pull towards the WNs
#                      still short of C_min)
#   cart_pot300_logwdc3_credit1  cart_pot300_logwdc3 with reward.cmin_form = "credit" and
#                      reward.cmin_penalty = 1 (every WN's data credited up to the pro-rata
#                      C_min, at most W = 4 a slot: as large as the data term, not above it)
#   layout2_cart, layout3_cart  layout2 or layout3 with sac.speed_map = "cartesian"
#   demo50_bc100_cart_offsets_slot_keep_decay1000  demo50_bc100_cart_offsets_slot_keep with
#                      sac.bc_decay_episodes = 1000 (β falls linearly to 0 by episode 1001:
#                      the clone released to the Q term gradually)
#   demo50_bc100_cart_pot300_logwdc3_decay500  demo50_bc100_cart_offsets_slot_keep's clone
#                      (50 greedy episodes, β = 100, observe.wn_offsets, observe.slot_index)
#                      released over 500 episodes (sac.bc_decay_episodes = 500) under
#                      cart_pot300_logwdc3's reward (log data term, ξ2 = 3, κ = 300)
#   demo50_bc100_cart_pot300_logwdc3_decay500_sd20  the previous with ξ4 = 20 (a slot with
#                      another UAV closer than d_min costs 20, not 1: about two slots' reward)
#   cart_pot300_logwdc3_keep  cart_pot300_logwdc3 with sac.buffer = 600000 (every transition of
#                      2000 episodes kept: the episodes that served WN 3 early are never
#                      overwritten; the default 131072 holds the last ≈ 437 episodes)
#   cart_pot300_logwdc3_offsets_slot  cart_pot300_logwdc3 with observe.wn_offsets and
#                      observe.slot_index (the vector to every WN and t/T observed, no clone)
#   cart_pot300_logwdc3_offsets_slot_warm100  cart_pot300_logwdc3_offsets_slot (today's defaults)
#                      with train.random_steps = 30000: 100 episodes of uniform warm-up flights
#                      before the first gradient step
#   cart_pot300_logwdc3_offsets_slot_diff  cart_pot300_logwdc3_offsets_slot (today's defaults)
#                      with reward.potential_form = "difference": b_POT = Φ(s[t+1]) − Φ(s[t]),
#                      a lasting pull towards the WNs still short of C_min
#   cart_pot100_logwdc3_offsets_slot_diff  the previous with κ = 100 (the lasting pull a third)
#   cart_pot300_logwdc3_offsets_slot_last100_full  cart_pot300_logwdc3_offsets_slot (today's
#                      defaults) with reward.potential_lasting_weight = 100 (the invariant
#                      shaping at κ = 300 plus κ_L·(Φ(s') − Φ(s)) at κ_L = 100, the difference
#                      form's lasting pull at κ = 100) and reward.potential_owed = "full" (each
#                      WN short of C_min weighs 1 in Φ, so the pull does not fade near C_min)
#   <variant>_shield   any variant above with schemes.separation_shield = true (a UAV that would
#                      come within d_min of a lower-index one is turned or stopped)
#   layout<N>_<variant>  any variant above (but cart) on another WN layout, scenario.seed = N
#                      (evaluate with the run's own config.toml)
#   <variant>_mshield  the same with schemes.shield_rule = "mutual" (a lower-index UAV turns or
#                      stops where a higher-index one is boxed in)
#   <variant>_val      any variant above with a validation every 10 episodes on 20 episodes
#                      (train.validate_every = 10, train.validate_episodes = 20, seeds
#                      2000001–2000020, the constrained score) and schemes.test_checkpoint =
#                      "best": the training is the variant's own, bit for bit; eval with the
#                      run's config.toml plays the best validated policy, and with
#                      --set 'schemes.test_checkpoint="last"' the last one
# EPISODES (default 2000) sets the training episodes.
# Evaluation (10 test episodes, the seeds of §4):
#   mahdrl eval --config runs/study_var/V/seed1/config.toml --checkpoint runs/study_var/V \
#     --seed 77 --episodes 10 --out runs/study_var/V_eval
M=${MAHDRL:-/work/main/runs/study_var/mahdrl}
CFG=/work/main/configs/example.toml
variant=$1; shift
# Prefix layout<N>_; suffixes, in this order: _shield or _mshield, then _val.
base=${variant%_val}
validate=$([ "$base" != "$variant" ] && echo 1)
mutual=${base%_mshield}
if [ "$mutual" != "$base" ]; then shield=mutual; base=$mutual; fi
shielded=${base%_shield}
if [ "$shielded" != "$base" ]; then shield=ordered; base=$shielded; fi
# Prefix layout<N>_ on any variant but the explicit layout cases below: scenario.seed = N.
layout=""
if [[ $base =~ ^layout([0-9]+)_(.+)$ ]] && [ "${BASH_REMATCH[2]}" != cart ]; then
  layout=${BASH_REMATCH[1]}; base=${BASH_REMATCH[2]}
fi
case $base in
  battery20) SETS=(--set 'reward.xi=[20000,0.01,1e-6,1]' --set reward.battery_penalty=20) ;;
  xi1_2e3)   SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]') ;;
  battery20_slot) SETS=(--set 'reward.xi=[20000,0.01,1e-6,1]' --set reward.battery_penalty=20 --set observe.slot_index=true) ;;
  xi1_2e3_tau995) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.tau=0.995) ;;
  xi1_2e3_rect) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"') ;;
  xi1_2e3_rect_bat100_slot) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"' --set reward.battery_penalty=100 --set observe.slot_index=true) ;;
  xi1_2e3_rect_cmin5_res50_slot) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"' --set reward.cmin_penalty=5 --set reward.reserve_penalty=50 --set observe.slot_index=true) ;;
  wdcslot_rect_cmin5_res50_slot) SETS=(--set 'reward.xi=[2000,0.2,1e-6,1]' --set 'reward.wdc_form="slot"' --set 'sac.speed_map="rectified"' --set reward.cmin_penalty=5 --set reward.reserve_penalty=50 --set observe.slot_index=true) ;;
  xi1_2e3_rect_cmin20_res50_slot_offsets) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"' --set reward.cmin_penalty=20 --set reward.reserve_penalty=50 --set observe.slot_index=true --set observe.wn_offsets=true) ;;
  xi1_2e3_rect_cmin20_res50_slot_offsets_autoalpha) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"' --set reward.cmin_penalty=20 --set reward.reserve_penalty=50 --set observe.slot_index=true --set observe.wn_offsets=true --set sac.alpha_lr=2e-4 --set sac.target_entropy=-1) ;;
  credit20_rect_res50_slot_offsets_autoalpha) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"' --set reward.cmin_penalty=20 --set 'reward.cmin_form="credit"' --set reward.reserve_penalty=50 --set observe.slot_index=true --set observe.wn_offsets=true --set sac.alpha_lr=2e-4 --set sac.target_entropy=-1) ;;
  dual_credit_rect_slot_offsets_autoalpha) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set 'sac.speed_map="rectified"' --set 'reward.cmin_form="credit"' --set reward.cmin_dual_lr=0.1 --set reward.reserve_dual_lr=20 --set observe.slot_index=true --set observe.wn_offsets=true --set sac.alpha_lr=2e-4 --set sac.target_entropy=-1) ;;
  dual_credit_slot_offsets) SETS=(--set 'reward.cmin_form="credit"' --set reward.cmin_dual_lr=0.1 --set reward.reserve_dual_lr=20 --set observe.slot_index=true --set observe.wn_offsets=true) ;;
  xi1_2e3_nstep10) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=10) ;;
  nstep3_dualcap_credit_slot_offsets) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set 'reward.cmin_form="credit"' --set reward.cmin_penalty=5 --set reward.cmin_dual_lr=0.02 --set reward.reserve_penalty=10 --set reward.reserve_dual_lr=2 --set reward.dual_max=50 --set observe.slot_index=true --set observe.wn_offsets=true) ;;
  layout2) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set scenario.seed=2) ;;
  layout3) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set scenario.seed=3) ;;
  nstep3_rect) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set 'sac.speed_map="rectified"') ;;
  pot100) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100) ;;
  pot100_credit20) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.cmin_form="credit"' --set reward.cmin_penalty=20) ;;
  pot100_credit20_autoalpha) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.cmin_form="credit"' --set reward.cmin_penalty=20 --set sac.alpha_lr=2e-4 --set sac.target_entropy=-1) ;;
  pot100_credit20_norm200) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.cmin_form="credit"' --set reward.cmin_penalty=20 --set 'sac.reward_norm="return_std"' --set sac.reward_scale=200) ;;
  pot100_logwdc) SETS=(--set 'reward.xi=[2000,1,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.wdc_form="log"') ;;
  pot100_logwdc3) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.wdc_form="log"') ;;
  pot100_logwdc3_cmin5) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.wdc_form="log"' --set reward.cmin_penalty=5) ;;
  demo50) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"') ;;
  demo50_bc04) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=0.4) ;;
  demo50_bc25) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=2.5) ;;
  demo50_bc100_offsets_slot) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=100 --set observe.wn_offsets=true --set observe.slot_index=true) ;;
  demo50_bc100_cart_offsets_slot) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=100 --set observe.wn_offsets=true --set observe.slot_index=true --set 'sac.speed_map="cartesian"') ;;
  cartesian) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set 'sac.speed_map="cartesian"') ;;
  demo50_bc04_cart) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=0.4 --set 'sac.speed_map="cartesian"') ;;
  demo50_bc04_cart_offsets_slot) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=0.4 --set observe.wn_offsets=true --set observe.slot_index=true --set 'sac.speed_map="cartesian"') ;;
  demo50_bc25_cart_offsets_slot) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=2.5 --set observe.wn_offsets=true --set observe.slot_index=true --set 'sac.speed_map="cartesian"') ;;
  demo50_bc100_cart_offsets_slot_keep) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=100 --set observe.wn_offsets=true --set observe.slot_index=true --set 'sac.speed_map="cartesian"' --set sac.buffer=600000) ;;
  demo50_bc100_cart_offsets_slot_keep_decay1000) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=100 --set observe.wn_offsets=true --set observe.slot_index=true --set 'sac.speed_map="cartesian"' --set sac.buffer=600000 --set sac.bc_decay_episodes=1000) ;;
  pot300_logwdc3) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"') ;;
  cart_pot100_logwdc3) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"') ;;
  cart_pot300_logwdc3) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"') ;;
  cart_pot300_logwdc3_credit1) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set 'reward.cmin_form="credit"' --set reward.cmin_penalty=1) ;;
  demo50_bc100_cart_pot300_logwdc3_decay500) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=100 --set observe.wn_offsets=true --set observe.slot_index=true --set sac.buffer=600000 --set sac.bc_decay_episodes=500) ;;
  demo50_bc100_cart_pot300_logwdc3_decay500_sd20) SETS=(--set 'reward.xi=[2000,3,1e-6,20]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set train.random_steps=15000 --set 'train.warm_up_policy="greedy"' --set sac.bc_weight=100 --set observe.wn_offsets=true --set observe.slot_index=true --set sac.buffer=600000 --set sac.bc_decay_episodes=500) ;;
  cart_pot300_logwdc3_keep) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set sac.buffer=600000) ;;
  cart_pot300_logwdc3_offsets_slot) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true) ;;
  cart_pot300_logwdc3_offsets_slot_warm100) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true --set train.random_steps=30000) ;;
  cart_pot300_logwdc3_offsets_slot_diff) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true --set 'reward.potential_form="difference"') ;;
  cart_pot100_logwdc3_offsets_slot_diff) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=100 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true --set 'reward.potential_form="difference"') ;;
  cart_pot300_logwdc3_offsets_slot_last100_full) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=300 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"' --set observe.wn_offsets=true --set observe.slot_index=true --set reward.potential_lasting_weight=100 --set 'reward.potential_owed="full"') ;;
  cart_pot500_logwdc3) SETS=(--set 'reward.xi=[2000,3,1e-6,1]' --set sac.n_step=3 --set reward.potential_weight=500 --set 'reward.wdc_form="log"' --set 'sac.speed_map="cartesian"') ;;
  layout2_cart) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set scenario.seed=2 --set 'sac.speed_map="cartesian"') ;;
  layout3_cart) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3 --set scenario.seed=3 --set 'sac.speed_map="cartesian"') ;;
  xi1_2e3_nstep3) SETS=(--set 'reward.xi=[2000,0.01,1e-6,1]' --set sac.n_step=3) ;;
  battery20_xi1_2e3) SETS=(--set reward.battery_penalty=20 --set 'reward.xi=[2000,0.01,1e-6,1]') ;;
  *) echo "unknown variant $variant" >&2; exit 2 ;;
esac
if [ -n "$layout" ]; then
  SETS+=(--set scenario.seed=$layout)
fi
if [ -n "$shield" ]; then
  SETS+=(--set schemes.separation_shield=true --set "schemes.shield_rule=\"$shield\"")
fi
if [ -n "$validate" ]; then
  SETS+=(--set train.validate_every=10 --set train.validate_episodes=20 --set 'schemes.test_checkpoint="best"')
fi
# sac.n_step = 1 (the default until §13) and the defaults before §25 unless the variant sets
# them: a later --set wins.
source "$(dirname "$0")/../pinned_defaults.sh"
pinned_defaults "$M"
SETS=(--set sac.n_step=1 "${DEFAULTS_BEFORE_S25[@]}" "${SETS[@]}")
for s in "$@"; do
  out=/work/main/runs/study_var/$variant${EPISODES:+_${EPISODES}ep}/seed$s
  if [ -d $out/checkpoints ]; then R=--resume; else R=""; fi
  mkdir -p $(dirname $out)
  nice -n 19 $M --threads 1 train --config $CFG "${SETS[@]}" --episodes ${EPISODES:-2000} --seed $s --out $out $R >> $out.log 2>&1 &
done
wait
