//! Training: the paper's Algorithm 1 for one learned scheme ([`Trainer`]), its learners
//! ([`learners`]), the run folder's checkpoints and resume ([`checkpoint`]) and the rows
//! of `train.csv` ([`row`]). The trainer plays its slots through
//! [`crate::schemes::play_slot`], the driver evaluation and simulation use, as the
//! controller whose hooks explore, collect the associations, store transitions and learn.

pub mod checkpoint;
pub mod dual;
pub mod learners;
pub mod row;
pub mod validation;

use crate::agents::dqn::DqnStats;
use crate::agents::fused::ContinuousSlices;
use crate::agents::learner::{Mode, Tier1Learner, Tier1Losses, Tier2Learner, ACTION_DIM};
use crate::agents::replay::{ContinuousReplay, ContinuousTransition, DqnReplay, DqnSlices, NStep};
use crate::agents::reward_norm::ReturnNormalizer;
use crate::agents::{exp_decay, linear_decay};
use crate::config::{Config, NextObs, RewardNorm, TargetActions, WarmUpPolicy};
use crate::env::{Env, PreferenceOrders, Tier1Action};
use crate::schemes::greedy::GreedyPolicy;
use crate::schemes::kind::{Mask, Tier2Kind};
use crate::schemes::learned::{learned_tier1, learned_tier2};
use crate::schemes::{episode_seed, play_slot, Controller};
use anyhow::{bail, Context, Result};
use dual::DualAscent;
use learners::Learners;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use row::{Diagnostics, Mean, TrainRow};

/// Algorithm 1 for one learned scheme: the environment and what learns from it.
pub struct Trainer {
    env: Env,
    actions: Vec<Tier1Action>,
    prefs: PreferenceOrders,
    learning: Learning,
}

/// Everything of a run but the environment: the agents, replay memories, schedules and
/// the per-episode accumulators. It is the controller of the training slots.
pub(crate) struct Learning {
    pub(crate) cfg: Config,
    pub(crate) mask: Mask,
    tier2_kind: Tier2Kind,
    pub(crate) learners: Learners,
    pub(crate) sac_replay: Vec<ContinuousReplay>,
    /// Each UAV's tier-1 steps not yet stored (`sac.n_step`; empty between episodes).
    sac_nstep: Vec<NStep>,
    pub(crate) dqn_replay: Vec<DqnReplay>,
    /// Each UAV's discounted tier-1 return and its statistics (`sac.reward_norm`).
    pub(crate) reward_norm: Vec<ReturnNormalizer>,
    /// Warm-up actions, ε-greedy exploration, the random tier-2 rule and batch sampling.
    pub(crate) rng: ChaCha8Rng,
    pub(crate) episodes_done: usize,
    pub(crate) total_episodes: usize,
    pub(crate) seed: u64,
    /// Wall seconds spent in earlier sessions of this run.
    pub(crate) elapsed_before_s: f64,
    /// The warm-up's demonstrator (`train.warm_up_policy = "greedy"`).
    demonstrator: Option<GreedyPolicy>,
    /// The best validation so far (`train.validate_every`).
    pub(crate) best: Option<validation::BestRecord>,
    scratch: Scratch,
}

/// Per-episode buffers and accumulators of the trainer, allocated once.
struct Scratch {
    /// The slot being played, whether it is a warm-up slot, and whether that warm-up is
    /// flown by the greedy reference (its actions stored as demonstrations).
    slot: usize,
    warm_up: bool,
    demonstration: bool,
    state: Vec<f32>,
    next_state: Vec<f32>,
    /// o_u^{D,t}[k] at `((k−1)·U + u)·(W+3)`.
    obs2: Vec<f32>,
    next2: Vec<f32>,
    /// Q-values of one tier-2 observation.
    q: Vec<f32>,
    squashed: Vec<[f32; ACTION_DIM]>,
    /// The separation shield's replacements of the slot (`schemes.separation_shield`).
    replaced: Vec<Option<[f32; ACTION_DIM]>>,
    /// Confirmed associations of the slot: (u, k, w, reward).
    pending: Vec<(usize, usize, usize, f32)>,
    epsilon: f64,
    ret_sac: f64,
    ret_dqn: f64,
    loss_q: Mean,
    loss_v: Mean,
    loss_actor: Mean,
    loss_dqn: Mean,
    diag: Diagnostics,
}

impl Scratch {
    fn new(env: &Env) -> Self {
        let (u_n, k_n) = (env.p.uavs, env.p.subslots);
        Self {
            slot: 0,
            warm_up: false,
            demonstration: false,
            state: vec![0.0; env.state_len()],
            next_state: vec![0.0; env.state_len()],
            obs2: vec![0.0; k_n * u_n * env.tier2_obs_len()],
            next2: vec![0.0; env.tier2_obs_len()],
            q: vec![0.0; env.p.wns],
            squashed: vec![[0.0; ACTION_DIM]; u_n],
            replaced: vec![None; u_n],
            pending: Vec::with_capacity(k_n * u_n),
            epsilon: 0.0,
            ret_sac: 0.0,
            ret_dqn: 0.0,
            loss_q: Mean::default(),
            loss_v: Mean::default(),
            loss_actor: Mean::default(),
            loss_dqn: Mean::default(),
            diag: Diagnostics::default(),
        }
    }

    fn reset_accumulators(&mut self) {
        self.ret_sac = 0.0;
        self.ret_dqn = 0.0;
        self.loss_q = Mean::default();
        self.loss_v = Mean::default();
        self.loss_actor = Mean::default();
        self.loss_dqn = Mean::default();
        self.diag = Diagnostics::default();
    }
}

/// One UAV's share of a slot's gradient steps.
struct UpdateWork<'a> {
    tier1: &'a mut (dyn Tier1Learner + 'static),
    sac: Option<ContinuousSlices<'a>>,
    dqn: Option<(&'a mut (dyn Tier2Learner + 'static), DqnSlices<'a>)>,
}

impl UpdateWork<'_> {
    fn run(self) -> Result<(Option<Tier1Losses>, Option<DqnStats>)> {
        let l1 = match &self.sac {
            Some(b) => Some(self.tier1.update(b)?),
            None => None,
        };
        let l2 = match self.dqn {
            Some((agent, b)) => Some(agent.update(&b)?),
            None => None,
        };
        Ok((l1, l2))
    }
}

fn check_finite(what: &str, v: f64, episode: usize, slot: usize, u: usize) -> Result<()> {
    if !v.is_finite() {
        bail!(
            "non-finite {what} ({v}) at episode {episode}, slot {slot}, UAV {}: training stopped",
            u + 1
        );
    }
    Ok(())
}

impl Trainer {
    /// A fresh run. `cfg` is the user's configuration; the scheme's own adjustments
    /// (`no-hoe`) are applied here.
    pub fn new(cfg: &Config, mask: Mask, total_episodes: usize, seed: u64) -> Result<Self> {
        mask.scheme.check(cfg)?;
        let Some(tier2_kind) = mask.scheme.tier2() else {
            bail!("scheme `{}` does not learn", mask.scheme);
        };
        let cfg = mask.scheme.adjust_config(cfg);
        let (u_n, w_n) = (cfg.scenario.uavs, cfg.scenario.wns);
        let obs = crate::env::observe::tier1_len_of(&cfg);
        let obs2 = crate::env::observe::tier2_len(w_n);
        let mut sac_replay = Vec::new();
        let mut sac_nstep = Vec::new();
        let mut dqn_replay = Vec::new();
        for _ in 0..u_n {
            sac_replay.push(ContinuousReplay::new(
                cfg.sac.buffer,
                u_n * obs,
                obs,
                ACTION_DIM,
            )?);
            sac_nstep.push(NStep::new(cfg.sac.n_step, cfg.sac.gamma)?);
            if tier2_kind == Tier2Kind::Dqn {
                let valid_width = match cfg.dqn.target_actions {
                    TargetActions::All => 0,
                    TargetActions::KnownInodes => w_n,
                };
                dqn_replay.push(DqnReplay::with_action_mask(
                    cfg.dqn.buffer,
                    obs2,
                    valid_width,
                )?);
            }
        }
        let reward_norm = vec![ReturnNormalizer::new(cfg.sac.gamma); u_n];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(3);
        let env = Env::new(&cfg);
        Ok(Self {
            actions: vec![Tier1Action::default(); u_n],
            prefs: PreferenceOrders::new(u_n, w_n),
            learning: Learning {
                learners: Learners::new(&cfg, mask.scheme, seed)?,
                scratch: Scratch::new(&env),
                cfg,
                mask,
                tier2_kind,
                sac_replay,
                sac_nstep,
                dqn_replay,
                reward_norm,
                rng,
                episodes_done: 0,
                total_episodes,
                seed,
                elapsed_before_s: 0.0,
                demonstrator: None,
                best: None,
            },
            env,
        })
    }

    /// The configuration the run trains under (the scheme's adjustments applied).
    pub fn cfg(&self) -> &Config {
        &self.learning.cfg
    }

    pub fn mask(&self) -> Mask {
        self.learning.mask
    }

    pub fn episodes_done(&self) -> usize {
        self.learning.episodes_done
    }

    pub fn total_episodes(&self) -> usize {
        self.learning.total_episodes
    }

    pub fn seed(&self) -> u64 {
        self.learning.seed
    }

    /// Wall seconds spent in earlier sessions of this run.
    pub fn elapsed_before_s(&self) -> f64 {
        self.learning.elapsed_before_s
    }

    /// ε of the current episode (0-based index `episodes_done`).
    pub fn epsilon(&self) -> f64 {
        self.learning.epsilon()
    }

    /// Plays and learns one training episode (Algorithm 1, lines 3–11).
    pub fn train_episode(&mut self) -> Result<TrainRow> {
        self.begin_episode();
        while !self.env.done() {
            self.train_slot()?;
        }
        Ok(self.finish_episode())
    }

    /// Starts training episode `episodes_done + 1`: schedules (lr, ε) and the environment.
    pub fn begin_episode(&mut self) {
        let l = &mut self.learning;
        let lr = exp_decay(
            l.cfg.dqn.lr_start,
            l.cfg.dqn.lr_end,
            l.episodes_done,
            l.total_episodes,
        );
        for d in &mut l.learners.tier2 {
            d.set_lr(lr);
        }
        if l.cfg.sac.bc_decay_episodes > 0 {
            let beta = linear_decay(
                l.cfg.sac.bc_weight,
                l.episodes_done,
                l.cfg.sac.bc_decay_episodes,
            );
            for a in &mut l.learners.tier1 {
                a.set_bc_weight(beta);
            }
        }
        l.scratch.epsilon = l.epsilon();
        l.scratch.reset_accumulators();
        for n in &mut l.reward_norm {
            n.end_episode();
        }
        self.env.reset(episode_seed(l.seed, l.episodes_done + 1));
    }

    /// Whether the current training episode has played all its slots.
    pub fn episode_over(&self) -> bool {
        self.env.done()
    }

    /// Slots of the current training episode played so far.
    pub fn slots_played(&self) -> usize {
        self.env.slot() - 1
    }

    /// One slot of Algorithm 1 (lines 6–9): act, step, store, and `updates_per_slot`
    /// gradient steps per UAV for each tier once its replay holds a batch.
    pub fn train_slot(&mut self) -> Result<()> {
        play_slot(
            &mut self.env,
            &mut self.learning,
            &mut self.actions,
            &mut self.prefs,
        )
    }

    /// Closes the episode and returns its `train.csv` row.
    pub fn finish_episode(&mut self) -> TrainRow {
        let l = &mut self.learning;
        let sc = &l.scratch;
        let u_n = self.env.p.uavs as f64;
        let alpha = l.learners.tier1.iter().map(|a| a.alpha()).sum::<f64>() / u_n;
        l.episodes_done += 1;
        let summary = self.env.summary();
        // The weights this episode was rewarded with, then the dual step for the next one.
        let weights = self.env.p.constraints;
        let mut next = weights;
        DualAscent::of(&l.cfg.reward).step(&mut next, &summary, &self.env.p);
        self.env.p.constraints = next;
        TrainRow {
            episode: l.episodes_done,
            c_total: summary.c_total,
            return_sac: sc.ret_sac / u_n,
            return_dqn: sc.ret_dqn / u_n,
            alpha,
            loss_q: sc.loss_q.get(),
            loss_v: sc.loss_v.get(),
            loss_actor: sc.loss_actor.get(),
            loss_dqn: sc.loss_dqn.get(),
            epsilon: match l.tier2_kind {
                Tier2Kind::Dqn => sc.epsilon,
                Tier2Kind::Fixed(_) => f64::NAN,
            },
            r_wet: sc.diag.reward_term(0),
            r_wdc: sc.diag.reward_term(1),
            r_es: sc.diag.reward_term(2),
            r_sd: sc.diag.reward_term(3),
            r_bat: sc.diag.reward_term(4),
            r_cmin: sc.diag.reward_term(5),
            r_res: sc.diag.reward_term(6),
            entropy: sc.diag.entropy.get(),
            q_abs_mean: sc.diag.q_abs_mean.get(),
            q_abs_max: sc.diag.q_abs_max.max(),
            dqn_q_abs_mean: sc.diag.dqn_q_abs_mean.get(),
            dqn_q_abs_max: sc.diag.dqn_q_abs_max.max(),
            grad_norm_q: sc.diag.grad_norm_q.get(),
            grad_norm_v: sc.diag.grad_norm_v.get(),
            grad_norm_actor: sc.diag.grad_norm_actor.get(),
            grad_norm_dqn: sc.diag.grad_norm_dqn.get(),
            wn_min_data: summary.wn_min_data,
            uav_min_end_battery_j: summary.uav_min_end_battery_j,
            xi_cmin: weights.cmin,
            xi_res: weights.reserve,
            r_pot: sc.diag.reward_term(7),
            return_std: l.reward_norm.iter().map(|n| n.std()).sum::<f64>() / u_n,
            loss_bc: sc.diag.loss_bc.get(),
        }
    }

    /// ξ_C and ξ_R for the next training episode (moved by `reward.*_dual_lr`).
    pub fn constraint_weights(&self) -> [f64; 2] {
        let w = &self.env.p.constraints;
        [w.cmin, w.reserve]
    }
}

impl Learning {
    fn epsilon(&self) -> f64 {
        exp_decay(
            self.cfg.dqn.eps_start,
            self.cfg.dqn.eps_end,
            self.episodes_done,
            self.total_episodes,
        )
    }

    /// Stores the DQN transitions of the slot's confirmed associations (Algorithm 1,
    /// line 8); `done`: the slot was the episode's last.
    fn store_tier2(&mut self, env: &Env, done: bool) -> Result<()> {
        let sc = &mut self.scratch;
        let (u_n, k_n, w_n) = (env.p.uavs, env.p.subslots, env.p.wns);
        let (o1, o2) = (env.tier1_obs_len(), env.tier2_obs_len());
        for &(u, k, w, r) in &sc.pending {
            let at = |k: usize| ((k - 1) * u_n + u) * o2;
            // Only the last sub-slot's successor is the next slot, which may be terminal.
            let (within_slot, terminal) = match self.cfg.dqn.next_obs {
                NextObs::SameSubslot => {
                    env.tier2_obs(u, k, &mut sc.next2);
                    (false, done)
                }
                NextObs::NextSubslot if k < k_n => {
                    sc.next2
                        .copy_from_slice(&sc.obs2[at(k + 1)..at(k + 1) + o2]);
                    (true, false)
                }
                NextObs::NextSubslot => {
                    env.tier2_obs(u, 1, &mut sc.next2);
                    (false, done)
                }
            };
            let obs = &sc.obs2[at(k)..at(k) + o2];
            let replay = &mut self.dqn_replay[u];
            if replay.mask_dim() == 0 {
                replay.push(obs, w, r, &sc.next2, terminal)?;
            } else {
                // u's view of the I-nodes at the next observation: F in its tier-1
                // observation of this slot or of the next one.
                let view = if within_slot {
                    &sc.state
                } else {
                    &sc.next_state
                };
                let inode_flags = &view[u * o1..u * o1 + w_n];
                replay.push_masked(obs, w, r, &sc.next2, inode_flags, terminal)?;
            }
        }
        Ok(())
    }

    /// `updates_per_slot` gradient steps per UAV for each tier whose replay holds a batch
    /// (Algorithm 1, line 9; tier 1 not during the warm-up).
    fn learn(&mut self) -> Result<()> {
        let sc = &mut self.scratch;
        let (e, t) = (self.episodes_done + 1, sc.slot);
        let (sac_batch, dqn_batch) = (self.cfg.sac.batch, self.cfg.dqn.batch);
        let u_n = self.sac_replay.len();
        let scale = self.cfg.sac.reward_scale;
        let reward_factor = |norm: &ReturnNormalizer| match self.cfg.sac.reward_norm {
            RewardNorm::None => scale as f32,
            RewardNorm::ReturnStd => norm.factor(scale),
        };
        for _ in 0..self.cfg.train.updates_per_slot {
            // Batches are drawn in UAV order from the one trainer RNG, then the U
            // independent updates run in parallel: results do not depend on the thread count.
            let mut work: Vec<UpdateWork<'_>> = Vec::with_capacity(u_n);
            let rng = &mut self.rng;
            let mut dqn_agents = (self.learners.tier2.iter_mut()).zip(self.dqn_replay.iter_mut());
            let tier1_replays = (self.sac_replay.iter_mut()).zip(&self.reward_norm);
            for (tier1, (replay, norm)) in (self.learners.tier1.iter_mut()).zip(tier1_replays) {
                let sac = match !sc.warm_up && replay.len() >= sac_batch {
                    true => {
                        Some(replay.sample_slices_scaled(sac_batch, rng, reward_factor(norm))?)
                    }
                    false => None,
                };
                let dqn = match dqn_agents.next() {
                    Some((agent, replay)) if replay.len() >= dqn_batch => {
                        Some((agent.as_mut(), replay.sample_slices(dqn_batch, rng)?))
                    }
                    _ => None,
                };
                work.push(UpdateWork {
                    tier1: tier1.as_mut(),
                    sac,
                    dqn,
                });
            }
            let results: Vec<Result<(Option<Tier1Losses>, Option<DqnStats>)>> =
                work.into_par_iter().map(UpdateWork::run).collect();
            for (u, r) in results.into_iter().enumerate() {
                let (l1, l2) = r?;
                if let Some(l) = l1 {
                    sc.diag.add_tier1(&l);
                    check_finite("loss_q", l.loss_q, e, t, u)?;
                    check_finite("loss_actor", l.loss_actor, e, t, u)?;
                    sc.loss_q.add(l.loss_q);
                    sc.loss_actor.add(l.loss_actor);
                    if self.learners.tier1[u].has_v() {
                        check_finite("loss_v", l.loss_v, e, t, u)?;
                        sc.loss_v.add(l.loss_v);
                    }
                }
                if let Some(l) = l2 {
                    check_finite("loss_dqn", l.loss, e, t, u)?;
                    sc.loss_dqn.add(l.loss);
                    sc.diag.add_tier2(&l);
                }
            }
        }
        Ok(())
    }
}

/// The training side of a slot: exploration (random warm-up, SAC sampling or DDPG noise;
/// ε-greedy tier 2), then storing and learning once the slot has closed.
impl Controller for Learning {
    /// Algorithm 1, line 6: the central state, then each UAV's exploring action (during the
    /// first `train.random_steps` slots of the run a uniform draw in (−1, 1)³ from the
    /// trainer's RNG, or the greedy reference's action as its squashed pre-image), then the
    /// scheme's mask and, where on, the separation shield (its replacement is stored).
    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> Result<()> {
        let sc = &mut self.scratch;
        let o1 = env.tier1_obs_len();
        sc.slot = env.slot();
        // The run's 0-based slot count: episodes are T slots long, so it needs no state.
        let run_slot = self.episodes_done * env.p.slots + (sc.slot - 1);
        sc.warm_up = run_slot < self.cfg.train.random_steps;
        sc.demonstration = sc.warm_up && self.cfg.train.warm_up_policy == WarmUpPolicy::Greedy;
        env.central_state(&mut sc.state);
        if sc.demonstration {
            let greedy = self.demonstrator.get_or_insert_with(GreedyPolicy::new);
            if sc.slot == 1 {
                greedy.begin_episode(env, 0)?;
            }
            greedy.tier1(env, actions)?;
            for (u, a) in actions.iter_mut().enumerate() {
                // Flown as the stored action maps, so the transition is the one stored.
                sc.squashed[u] = a.to_squashed(env.p.v_max, env.p.speed_map);
                *a = Tier1Action::from_squashed(sc.squashed[u], env.p.v_max, env.p.speed_map);
            }
        } else {
            for (u, a) in actions.iter_mut().enumerate() {
                *a = if sc.warm_up {
                    sc.squashed[u] = std::array::from_fn(|_| self.rng.random_range(-1.0f32..1.0));
                    Tier1Action::from_squashed(sc.squashed[u], env.p.v_max, env.p.speed_map)
                } else {
                    learned_tier1(
                        self.learners.tier1[u].as_mut(),
                        &sc.state[u * o1..(u + 1) * o1],
                        Mode::Explore,
                        &env.p,
                        &mut sc.squashed[u],
                    )
                    .with_context(|| format!("episode {}, UAV {}", self.episodes_done + 1, u + 1))?
                };
            }
        }
        self.mask.tier1(env, actions);
        if let Some(rule) = self.cfg.schemes.shield_in_training() {
            crate::schemes::shield::separate(env, actions, &mut sc.replaced, rule);
            for (u, r) in sc.replaced.iter().enumerate() {
                if let Some(s) = r {
                    // The flown replacement is stored, with the actor's own WET entry.
                    sc.squashed[u] = [s[0], s[1], sc.squashed[u][2]];
                }
            }
        }
        sc.pending.clear();
        Ok(())
    }

    /// ε-greedy over the DQN's Q-values (or the scheme's fixed rule), then the mask.
    fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders) -> Result<()> {
        let sc = &mut self.scratch;
        let (u_n, o2) = (env.p.uavs, env.tier2_obs_len());
        for u in 0..u_n {
            let at = ((k - 1) * u_n + u) * o2;
            let o = &mut sc.obs2[at..at + o2];
            env.tier2_obs(u, k, o);
            match self.tier2_kind {
                Tier2Kind::Fixed(rule) => rule.fill(env, u, &mut self.rng, prefs),
                Tier2Kind::Dqn if self.rng.random::<f64>() < sc.epsilon => {
                    prefs.set_random(u, &mut self.rng)
                }
                Tier2Kind::Dqn => {
                    learned_tier2(self.learners.tier2[u].as_ref(), o, u, &mut sc.q, prefs)
                        .with_context(|| {
                            format!("episode {}, UAV {}", self.episodes_done + 1, u + 1)
                        })?
                }
            }
        }
        self.mask.tier2(env, prefs);
        Ok(())
    }

    /// Collects the sub-slot's DQN rewards and confirmed associations.
    fn after_subslot(&mut self, env: &Env, k: usize) -> Result<()> {
        let sc = &mut self.scratch;
        for u in 0..env.p.uavs {
            let entry = env.subslot_entry(k, u);
            sc.ret_dqn += entry.dqn_reward;
            if let Some(w) = entry.wn {
                sc.pending.push((u, k, w, entry.dqn_reward as f32));
            }
        }
        Ok(())
    }

    /// Algorithm 1, lines 7–9: the tier-1 rewards and transitions, the DQN transitions,
    /// then the gradient steps.
    fn after_slot(&mut self, env: &Env) -> Result<()> {
        let (e, t) = (self.episodes_done + 1, self.scratch.slot);
        let o1 = env.tier1_obs_len();
        let done = env.done();
        let sc = &mut self.scratch;
        env.central_state(&mut sc.next_state);
        for u in 0..env.p.uavs {
            let r = env.record().reward[u];
            if !(r as f32).is_finite() {
                bail!(
                    "non-finite tier-1 reward ({r}) at episode {e}, slot {t}, UAV {}: check reward.xi; training stopped",
                    u + 1
                );
            }
            sc.ret_sac += r;
            self.reward_norm[u].push(r);
            let parts = env.record().parts[u];
            let terms = parts.weighted_terms(&self.cfg.reward.xi, &env.p.constraints);
            for (sum, term) in sc.diag.reward_terms.iter_mut().zip(terms) {
                *sum += term;
            }
            sc.diag.uav_slots += 1;
            self.sac_nstep[u].push(
                ContinuousTransition {
                    state: &sc.state,
                    obs: &sc.state[u * o1..(u + 1) * o1],
                    action: &sc.squashed[u],
                    reward: r as f32,
                    next_state: &sc.next_state,
                    next_obs: &sc.next_state[u * o1..(u + 1) * o1],
                    done,
                    demo: sc.demonstration,
                },
                &mut self.sac_replay[u],
            )?;
        }
        if self.tier2_kind == Tier2Kind::Dqn {
            self.store_tier2(env, done)?;
        }
        self.learn()
    }
}

/// Fills every replay memory of `trainer` to capacity with uniform random transitions, for
/// benchmarks that need the steady-state cost of sampling from full memories.
#[doc(hidden)]
pub fn fill_replay_with_noise(trainer: &mut Trainer, seed: u64) -> Result<()> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut noise = |n: usize| (0..n).map(|_| rng.random::<f32>()).collect::<Vec<f32>>();
    let env = &trainer.env;
    let (o1, o2) = (env.tier1_obs_len(), env.tier2_obs_len());
    let (s_len, w_n) = (env.state_len(), env.p.wns);
    let l = &mut trainer.learning;
    for r in &mut l.sac_replay {
        while r.len() < r.capacity() {
            let (s, s2, a) = (noise(s_len), noise(s_len), noise(ACTION_DIM));
            r.push(ContinuousTransition {
                state: &s,
                obs: &s[..o1],
                action: &a,
                reward: 0.5,
                next_state: &s2,
                next_obs: &s2[..o1],
                done: false,
                demo: false,
            })?;
        }
    }
    for (i, r) in l.dqn_replay.iter_mut().enumerate() {
        while r.len() < r.capacity() {
            let (o, o_next) = (noise(o2), noise(o2));
            r.push(&o, (r.len() + i) % w_n, 0.5, &o_next, false)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schemes::kind::Scheme;

    /// configs/example.toml (2 UAVs, 4 WNs, K = 4) in a 30 m × 30 m area, so that WNs turn
    /// into I-nodes and associations are confirmed, with tiny networks.
    fn tiny(extra: &[&str]) -> Config {
        let mut sets: Vec<String> = [
            "scenario.uavs=2",
            "scenario.wns=4",
            "scenario.area_m=[30.0,30.0]",
            "scenario.slots=6",
            "sac.hidden=[8]",
            "dqn.hidden=[8]",
            "sac.batch=4",
            "dqn.batch=4",
            "sac.buffer=200",
            "dqn.buffer=400",
            // the flights these tests were worked out on: the paper's o_u^S (the extras change
            // the actor's initialisation and so where the UAVs fly)
            "observe.wn_offsets=false",
            "observe.slot_index=false",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        sets.extend(extra.iter().map(|s| s.to_string()));
        Config::load(None, &sets).unwrap()
    }

    /// Every stored DQN transition as (k/K from its observation, done, next_valid row).
    fn stored(t: &mut Trainer, u: usize) -> Vec<(f32, f32, Option<Vec<f32>>)> {
        let r = &mut t.learning.dqn_replay[u];
        let idx: Vec<usize> = (0..r.len()).collect();
        let b = r.gather(&idx).unwrap();
        let obs = b.obs.to_vec2::<f32>().unwrap();
        let done = b.done.to_vec2::<f32>().unwrap();
        let valid = b.next_valid.map(|v| v.to_vec2::<f32>().unwrap());
        (0..idx.len())
            .map(|i| {
                let k = *obs[i].last().unwrap();
                (k, done[i][0], valid.as_ref().map(|v| v[i].clone()))
            })
            .collect()
    }

    #[test]
    fn only_the_last_subslot_of_the_last_slot_is_terminal_with_next_subslot() {
        // One slot, every WN an I-node from the start (battery B_I): each UAV associates in
        // every sub-slot k = 1..4, and every transition belongs to the last slot.
        for next_obs in ["next_subslot", "same_subslot"] {
            let cfg = tiny(&[
                &format!("dqn.next_obs=\"{next_obs}\""),
                "scenario.slots=1",
                "wn.battery0_range_j=[4e-3,4e-3]",
            ]);
            let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 1, 3).unwrap();
            t.train_episode().unwrap();
            for u in 0..2 {
                let rows = stored(&mut t, u);
                let ks: Vec<f32> = rows.iter().map(|r| r.0).collect();
                assert_eq!(ks, [0.25, 0.5, 0.75, 1.0], "UAV {u}: k/K of the rows");
                let done: Vec<f32> = rows.iter().map(|r| r.1).collect();
                // next_subslot: o^{D,t}[k+1] for k < K lies in the same slot (not terminal);
                // only k = K's successor is the next slot, past T. same_subslot: o^{D,t+1}[k]
                // is past T for every k.
                let want = match next_obs {
                    "next_subslot" => [0.0, 0.0, 0.0, 1.0],
                    _ => [1.0; 4],
                };
                assert_eq!(done, want, "{next_obs}, UAV {u}");
            }
        }
    }

    #[test]
    fn known_inodes_stores_each_uavs_view_of_the_inodes_with_its_transitions() {
        // One slot; WNs 1, 2 start at B_I (I-nodes), WNs 3, 4 at 1 mJ ≤ B_E (E-nodes). Every
        // UAV associates with an I-node in each sub-slot; the successors of k = 1..3 are in
        // slot 1 and k = 4's after it, where WNs 1, 2 (4 mJ minus at most 4·P_W·θ, above
        // B_E) are still I-nodes and 3, 4 (below B_I) still E-nodes: next_valid = [1,1,0,0].
        let cfg = tiny(&[
            "dqn.target_actions=\"known_inodes\"",
            "dqn.next_obs=\"next_subslot\"",
            "scenario.slots=1",
            "scenario.wn_battery0_j=[4e-3,4e-3,1e-3,1e-3]",
        ]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 1, 3).unwrap();
        t.train_episode().unwrap();
        for u in 0..2 {
            let rows = stored(&mut t, u);
            assert_eq!(rows.len(), 4, "UAV {u}: one association per sub-slot");
            for (i, (_, _, valid)) in rows.iter().enumerate() {
                let v = valid.as_ref().expect("next_valid stored");
                assert_eq!(v, &[1.0, 1.0, 0.0, 0.0], "UAV {u}, row {i}");
            }
        }
        // With the paper's target no mask is stored.
        let cfg = tiny(&["dqn.target_actions=\"all\""]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 1, 3).unwrap();
        t.train_episode().unwrap();
        assert!(stored(&mut t, 0).iter().all(|(_, _, v)| v.is_none()));
    }

    /// Every stored tier-1 transition as (state, reward, next_state, done).
    fn stored_tier1(t: &mut Trainer, u: usize) -> Vec<(Vec<f32>, f32, Vec<f32>, f32)> {
        let r = &mut t.learning.sac_replay[u];
        let idx: Vec<usize> = (0..r.len()).collect();
        let b = r.gather(&idx).unwrap();
        let state = b.state.to_vec2::<f32>().unwrap();
        let reward = b.reward.to_vec2::<f32>().unwrap();
        let next = b.next_state.to_vec2::<f32>().unwrap();
        let done = b.done.to_vec2::<f32>().unwrap();
        (0..idx.len())
            .map(|i| (state[i].clone(), reward[i][0], next[i].clone(), done[i][0]))
            .collect()
    }

    #[test]
    fn n_step_stores_each_slot_with_the_discounted_sum_of_the_next_n_rewards() {
        // Warm-up slots only (uniform tier-1 actions from the trainer's stream, no tier-1
        // step), so n = 1 and n = 3 play the same episode of T = 6 slots; row t of n = 3
        // must be r_t + γ r_{t+1} + γ² r_{t+2} (fewer terms past T), bootstrapping from
        // s_{t+3}, done for t ≥ T − 3 (its window reaches the terminal slot).
        let play = |n: &str| {
            let cfg = tiny(&["train.random_steps=1000", &format!("sac.n_step={n}")]);
            let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 1, 3).unwrap();
            t.train_episode().unwrap();
            assert!(t.learning.sac_nstep.iter().all(|a| a.held() == 0));
            t
        };
        let (mut one, mut three) = (play("1"), play("3"));
        let gamma = 0.99f64;
        for u in 0..2 {
            let (a, b) = (stored_tier1(&mut one, u), stored_tier1(&mut three, u));
            assert_eq!((a.len(), b.len()), (6, 6), "UAV {u}");
            for t in 0..6 {
                let want: f64 = (t..(t + 3).min(6))
                    .map(|i| gamma.powi((i - t) as i32) * f64::from(a[i].1))
                    .sum();
                assert_eq!(b[t].0, a[t].0, "UAV {u}, slot {t}: state");
                assert!(
                    (f64::from(b[t].1) - want).abs() <= 1e-6 * want.abs().max(1.0),
                    "UAV {u}, slot {t}: reward {} vs {want}",
                    b[t].1
                );
                let last = (t + 2).min(5);
                assert_eq!(b[t].2, a[last].2, "UAV {u}, slot {t}: next state");
                assert_eq!(b[t].3, if t >= 3 { 1.0 } else { 0.0 }, "UAV {u}, slot {t}");
            }
            assert!(
                a.iter().map(|r| r.1).any(|r| r != 0.0),
                "UAV {u}: rewards all 0"
            );
        }
        // The bootstrap of the stored transitions is discounted by γ³.
        let cfg = tiny(&["sac.n_step=3"]);
        let obs = crate::env::observe::tier1_len_of(&cfg);
        let sac = super::learners::sac_params(&cfg, obs, 2 * obs);
        assert_eq!(sac.gamma, 0.99 * 0.99 * 0.99);
        assert_eq!(
            super::learners::ddpg_params(&cfg, obs, 2 * obs).gamma,
            sac.gamma
        );
        let err = Config::load(None, &["sac.n_step=0".to_string()]).unwrap_err();
        assert!(format!("{err:#}").contains("sac.n_step"), "{err:#}");
    }

    /// The return statistics are those of the stored rewards (n = 1): per UAV, G = r + γ·G
    /// over each episode's slots, restarted with every episode, then the population variance
    /// of all 2·T returns; `return_std` is the UAVs' mean σ.
    #[test]
    fn return_statistics_follow_the_stored_rewards_restarted_each_episode() {
        let cfg = tiny(&["sac.n_step=1"]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 2, 3).unwrap();
        t.train_episode().unwrap();
        let row = t.train_episode().unwrap();
        let mut sigma_sum = 0.0;
        for u in 0..2 {
            let rewards: Vec<f64> = stored_tier1(&mut t, u)
                .iter()
                .map(|r| f64::from(r.1))
                .collect();
            assert_eq!(rewards.len(), 12, "UAV {u}: two episodes of T = 6");
            let mut returns = Vec::new();
            for episode in rewards.chunks(6) {
                let mut g = 0.0;
                for r in episode {
                    g = r + 0.99 * g;
                    returns.push(g);
                }
            }
            let mean = returns.iter().sum::<f64>() / 12.0;
            let var = returns.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / 12.0;
            let stats = t.learning.reward_norm[u].stats();
            assert_eq!(stats.count, 12);
            // The stored rewards are f32; the statistics saw the f64 rewards.
            assert!(
                (stats.mean - mean).abs() <= 1e-6 * mean.abs(),
                "UAV {u}: {stats:?} vs {mean}"
            );
            assert!(
                (stats.variance() - var).abs() <= 1e-5 * var,
                "UAV {u}: {stats:?} vs {var}"
            );
            assert!(var > 0.0, "UAV {u}");
            sigma_sum += stats.variance().sqrt();
        }
        assert_eq!(row.return_std, sigma_sum / 2.0);
    }

    /// Doubling every reward weight doubles each tier-1 reward exactly (a power of two), and
    /// `sac.reward_scale = 2` doubles each batch's rewards: the learners see the same
    /// batches, so every loss, the flights and C_total agree to the bit, while the return
    /// and its σ are doubled in the first run only. Both keys change the losses.
    #[test]
    fn reward_scale_multiplies_the_batches_like_doubled_weights() {
        let run = |extra: &[&str]| {
            let cfg = tiny(extra);
            let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 2, 3).unwrap();
            [t.train_episode().unwrap(), t.train_episode().unwrap()]
        };
        let doubled = run(&[
            "reward.xi=[4e3,6.0,2e-6,2.0]",
            "reward.potential_weight=600",
            "reward.potential_lasting_weight=200",
        ]);
        let scaled = run(&["sac.reward_scale=2"]);
        let plain = run(&[]);
        for ((d, s), p) in doubled.iter().zip(&scaled).zip(&plain) {
            assert!(d.loss_q.is_finite() && d.loss_actor.is_finite(), "{d:?}");
            let same = |r: &TrainRow| {
                [
                    r.loss_q,
                    r.loss_v,
                    r.loss_actor,
                    r.q_abs_mean,
                    r.entropy,
                    r.loss_dqn,
                    r.c_total,
                ]
            };
            assert_eq!(same(d), same(s), "episode {}", d.episode);
            assert_eq!(d.return_sac, 2.0 * s.return_sac);
            // σ is of the raw rewards: with σ of the batches' the two would be equal.
            assert_eq!(d.return_std, 2.0 * s.return_std);
            assert!(s.return_std.is_finite() && p.return_std.is_finite());
        }
        assert_ne!(
            scaled[1].loss_q, plain[1].loss_q,
            "the scale reaches the batches"
        );
        let normed = run(&["sac.reward_norm=\"return_std\""]);
        assert_ne!(
            normed[1].loss_q, plain[1].loss_q,
            "the normalisation reaches the batches"
        );
        let err = Config::load(None, &["sac.reward_scale=0".to_string()]).unwrap_err();
        assert!(
            format!("{err:#}").contains("sac.reward_scale = 0 must be > 0"),
            "{err:#}"
        );
    }

    #[test]
    fn random_warm_up_makes_no_tier1_step_for_its_slots_and_counts_across_episodes() {
        // T = 6, random_steps = 9: episode 1 (slots 0–5 of the run) and slots 6–8 of
        // episode 2 are warm-up; tier 1's first step is at run slot 9 (episode 2, slot 4),
        // its replay holding 9 ≥ batch 4 transitions by then.
        let cfg = tiny(&["train.random_steps=9"]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 3, 3).unwrap();
        let first = t.train_episode().unwrap();
        assert!(
            first.loss_q.is_nan() && first.loss_actor.is_nan(),
            "{first:?}"
        );
        assert!(first.entropy.is_nan());
        let second = t.train_episode().unwrap();
        assert!(second.loss_q.is_finite(), "{second:?}");
        // Episode 2 averages 3 tier-1 steps (slots 4–6) per UAV; without the warm-up the
        // same run steps from slot 4 of episode 1 on.
        let mut plain = Trainer::new(&tiny(&[]), Mask::new(Scheme::Mahdrl, None), 3, 3).unwrap();
        assert!(plain.train_episode().unwrap().loss_q.is_finite());
        // the stored warm-up actions are draws in (−1, 1)³ from the trainer's RNG, not the
        // policy's actions of the same seed
        let idx: Vec<usize> = (0..6).collect();
        let actions = |t: &mut Trainer| {
            t.learning.sac_replay[0]
                .gather(&idx)
                .unwrap()
                .action
                .to_vec2::<f32>()
                .unwrap()
        };
        let (warm, policy) = (actions(&mut t), actions(&mut plain));
        assert!(
            warm.iter().flatten().all(|x| (-1.0..1.0).contains(x)),
            "{warm:?}"
        );
        for (w, p) in warm.iter().zip(&policy) {
            assert_ne!(w, p);
        }
    }

    #[test]
    fn a_greedy_warm_up_flies_and_stores_the_greedy_references_actions() {
        // T = 6, random_steps = 8: episode 1 and slots 1–2 of episode 2 are flown by the
        // greedy reference. Before each slot the same reference, given the trainer's
        // environment, must choose what the trainer flies (via its squashed pre-image), and
        // that pre-image is the stored action; no tier-1 step is made in those slots.
        let cfg = tiny(&[
            "train.random_steps=8",
            "train.warm_up_policy=\"greedy\"",
            "sac.n_step=1",
        ]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 3, 5).unwrap();
        let mut greedy = GreedyPolicy::new();
        let mut expected: Vec<[f32; ACTION_DIM]> = Vec::new();
        let mut rows = Vec::new();
        for episode in 0..2 {
            t.begin_episode();
            greedy.begin_episode(&t.env, 0).unwrap();
            while !t.episode_over() {
                let warm = episode * 6 + t.slots_played() < 8;
                let before = t.env.uav_positions().to_vec();
                let mut chosen = vec![Tier1Action::default(); 2];
                greedy.tier1(&t.env, &mut chosen).unwrap();
                t.train_slot().unwrap();
                if warm {
                    for (u, a) in chosen.iter().enumerate() {
                        let squashed = a.to_squashed(t.env.p.v_max, t.env.p.speed_map);
                        let flown =
                            Tier1Action::from_squashed(squashed, t.env.p.v_max, t.env.p.speed_map);
                        let q = crate::env::uav::next_position(
                            before[u],
                            &flown,
                            t.env.p.slot_s,
                            t.env.p.area_m,
                        );
                        assert_eq!(t.env.uav_positions()[u], q, "UAV {u}");
                        if u == 0 {
                            expected.push(squashed);
                        }
                    }
                }
            }
            rows.push(t.finish_episode());
        }
        assert!(rows[0].loss_q.is_nan(), "no tier-1 step in episode 1");
        assert!(
            rows[1].loss_q.is_finite(),
            "tier 1 learns from slot 3 of episode 2"
        );
        // Greedy switches WET on and off and moves at several speeds: not a constant action.
        assert!(expected.iter().any(|a| a != &expected[0]), "{expected:?}");
        let idx: Vec<usize> = (0..8).collect();
        let stored = t.learning.sac_replay[0]
            .gather(&idx)
            .unwrap()
            .action
            .to_vec2::<f32>()
            .unwrap();
        let expected: Vec<Vec<f32>> = expected.iter().map(|a| a.to_vec()).collect();
        assert_eq!(stored, expected);
        // the 8 warm-up slots are stored as demonstrations, the 4 flown by SAC are not
        for r in &mut t.learning.sac_replay {
            let all: Vec<usize> = (0..12).collect();
            let demo = r.gather(&all).unwrap().demo.unwrap().flatten_all().unwrap();
            let want: Vec<f32> = (0..12).map(|i| if i < 8 { 1.0 } else { 0.0 }).collect();
            assert_eq!(demo.to_vec1::<f32>().unwrap(), want);
        }
    }

    /// With `sac.bc_weight`, the episode after a greedy warm-up reports a positive mean
    /// `L_BC` (its batches hold the demonstrations); with a uniform warm-up the key is
    /// refused, naming it.
    #[test]
    fn behaviour_cloning_reads_the_greedy_warm_up_and_needs_it() {
        let cfg = tiny(&[
            "train.random_steps=8",
            "train.warm_up_policy=\"greedy\"",
            "sac.bc_weight=0.4",
        ]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 3, 5).unwrap();
        let rows: Vec<TrainRow> = (0..2).map(|_| t.train_episode().unwrap()).collect();
        assert!(rows[0].loss_bc.is_nan(), "no update in the warm-up");
        assert!(rows[1].loss_bc > 0.0, "{:?}", rows[1]);
        let plain = tiny(&["train.random_steps=8", "train.warm_up_policy=\"greedy\""]);
        let mut t = Trainer::new(&plain, Mask::new(Scheme::Mahdrl, None), 3, 5).unwrap();
        let rows: Vec<TrainRow> = (0..2).map(|_| t.train_episode().unwrap()).collect();
        assert_eq!(rows[1].loss_bc, 0.0);
        let err = Config::from_toml_str(
            "[sac]\nbc_weight = 0.4\n[train]\nrandom_steps = 8\n",
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("sac.bc_weight")
                && err.contains("warm_up_policy")
                && err.contains("(now \"uniform\", 8)"),
            "{err}"
        );
    }

    /// `sac.bc_decay_episodes = 2`: β is β·(1 − 0/2), β·(1 − 1/2) and 0 in episodes 1–3, so
    /// episode 3's `L_BC` is exactly 0 where the constant β's is positive; without β the
    /// key is refused, naming both keys.
    #[test]
    fn the_behaviour_cloning_weight_decays_to_zero() {
        let keys = [
            "train.random_steps=8",
            "train.warm_up_policy=\"greedy\"",
            "sac.bc_weight=0.4",
        ];
        let rows = |extra: &[&str]| -> Vec<TrainRow> {
            let cfg = tiny(&[&keys[..], extra].concat());
            let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 3, 5).unwrap();
            (0..3).map(|_| t.train_episode().unwrap()).collect()
        };
        let constant = rows(&[]);
        let decayed = rows(&["sac.bc_decay_episodes=2"]);
        assert!(constant[1].loss_bc > 0.0 && decayed[1].loss_bc > 0.0);
        assert!(constant[2].loss_bc > 0.0, "{:?}", constant[2]);
        assert_eq!(decayed[2].loss_bc, 0.0, "{:?}", decayed[2]);
        let err = Config::from_toml_str("[sac]\nbc_decay_episodes = 100\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("sac.bc_decay_episodes") && err.contains("sac.bc_weight = 0"),
            "{err}"
        );
    }
}
