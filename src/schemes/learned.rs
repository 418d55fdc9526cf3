//! Learned schemes: the per-UAV tier-1 (SAC or DDPG) and tier-2 (DQN) agents, the training
//! loop of the paper's Algorithm 1, the test-stage controller and exact-resume checkpoints.

use super::kind::{Mask, Scheme, Tier1Kind};
use super::{episode_seed, Controller};
use crate::agents::ckpt::Checkpoint;
use crate::agents::ddpg::{DdpgAgent, DdpgParams};
use crate::agents::dqn::{DqnAgent, DqnParams, DqnStats};
use crate::agents::exp_decay;
use crate::agents::fused::{ContinuousSlices, FusedDdpg, FusedDqn, FusedSac};
use crate::agents::replay::{ContinuousBatch, DqnBatch, DqnSlices};
use crate::agents::replay::{ContinuousReplay, ContinuousTransition, DqnReplay};
use crate::agents::sac::{SacAgent, SacParams};
use crate::config::{Backend, Config, NextObs, TargetActions};
use crate::env::{Env, PreferenceOrders, Tier1Action};
use crate::output::write_atomic;
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Tier-1 learner of one UAV, on either backend (`train.backend`).
pub enum Tier1Agent {
    Sac(Box<SacAgent>),
    Ddpg(Box<DdpgAgent>),
    FusedSac(Box<FusedSac>),
    FusedDdpg(Box<FusedDdpg>),
}

/// Losses and diagnostics of one tier-1 update (`loss_v`, the entropy and V's gradient
/// norm are NaN for DDPG, whose critic counts as Q).
#[derive(Debug, Clone, Copy)]
pub struct Tier1Losses {
    pub loss_q: f64,
    pub loss_v: f64,
    pub loss_actor: f64,
    /// `−mean(log π(a_θ|o))` of the update's sample.
    pub entropy: f64,
    pub q_abs_mean: f64,
    pub q_abs_max: f64,
    pub grad_norm_q: f64,
    pub grad_norm_v: f64,
    pub grad_norm_actor: f64,
}

impl From<crate::agents::sac::SacLosses> for Tier1Losses {
    fn from(l: crate::agents::sac::SacLosses) -> Self {
        Self {
            loss_q: l.loss_q,
            loss_v: l.loss_v,
            loss_actor: l.loss_actor,
            entropy: -l.log_prob,
            q_abs_mean: l.q_abs_mean,
            q_abs_max: l.q_abs_max,
            grad_norm_q: l.grad_norm_q,
            grad_norm_v: l.grad_norm_v,
            grad_norm_actor: l.grad_norm_actor,
        }
    }
}

impl From<crate::agents::ddpg::DdpgLosses> for Tier1Losses {
    fn from(l: crate::agents::ddpg::DdpgLosses) -> Self {
        Self {
            loss_q: l.loss_q,
            loss_v: f64::NAN,
            loss_actor: l.loss_actor,
            entropy: f64::NAN,
            q_abs_mean: l.q_abs_mean,
            q_abs_max: l.q_abs_max,
            grad_norm_q: l.grad_norm_critic,
            grad_norm_v: f64::NAN,
            grad_norm_actor: l.grad_norm_actor,
        }
    }
}

impl Tier1Agent {
    /// Squashed action in (−1, 1)³: stochastic/noisy when `explore`, else the test-stage
    /// action (SAC: tanh(mean); DDPG: μ(o)).
    pub fn act(&mut self, obs: &[f32], explore: bool) -> Result<[f32; 3]> {
        let mut a = [0f32; 3];
        match self {
            Tier1Agent::Sac(s) => a.copy_from_slice(&s.act(obs, !explore)?),
            Tier1Agent::Ddpg(d) => a.copy_from_slice(&d.act(obs, explore)?),
            Tier1Agent::FusedSac(s) => s.act_into(obs, !explore, &mut a)?,
            Tier1Agent::FusedDdpg(d) => d.act_into(obs, explore, &mut a)?,
        }
        Ok(a)
    }

    pub fn update(
        &mut self,
        batch: &crate::agents::replay::ContinuousBatch,
    ) -> Result<Tier1Losses> {
        Ok(match self {
            Tier1Agent::Sac(s) => s.update(batch)?.into(),
            Tier1Agent::FusedSac(s) => s.update(batch)?.into(),
            Tier1Agent::Ddpg(d) => d.update(batch)?.into(),
            Tier1Agent::FusedDdpg(d) => d.update(batch)?.into(),
        })
    }

    /// An update from borrowed slices (the fused agents read them directly; the candle ones
    /// get tensors built from them).
    pub fn update_slices(&mut self, b: &ContinuousSlices<'_>) -> Result<Tier1Losses> {
        Ok(match self {
            Tier1Agent::FusedSac(s) => s.update_slices(b)?.into(),
            Tier1Agent::FusedDdpg(d) => d.update_slices(b)?.into(),
            Tier1Agent::Sac(_) | Tier1Agent::Ddpg(_) => {
                let t = ContinuousBatch::from_slices(
                    b.len(),
                    b.state,
                    b.obs,
                    b.action,
                    b.reward,
                    b.next_state,
                    b.next_obs,
                    b.done,
                )?;
                self.update(&t)?
            }
        })
    }

    /// Whether the learner has a V network (SAC) whose loss is reported.
    pub fn has_v(&self) -> bool {
        matches!(self, Tier1Agent::Sac(_) | Tier1Agent::FusedSac(_))
    }

    /// The SAC temperature α (NaN for DDPG).
    pub fn alpha(&self) -> f64 {
        match self {
            Tier1Agent::Sac(s) => s.alpha(),
            Tier1Agent::FusedSac(s) => s.alpha(),
            Tier1Agent::Ddpg(_) | Tier1Agent::FusedDdpg(_) => f64::NAN,
        }
    }

    /// The agent as a checkpointable object (both backends write the same keys).
    fn checkpoint(&self) -> &dyn Checkpoint {
        match self {
            Tier1Agent::Sac(s) => s.as_ref(),
            Tier1Agent::Ddpg(d) => d.as_ref(),
            Tier1Agent::FusedSac(s) => s.as_ref(),
            Tier1Agent::FusedDdpg(d) => d.as_ref(),
        }
    }

    fn checkpoint_mut(&mut self) -> &mut dyn Checkpoint {
        match self {
            Tier1Agent::Sac(s) => s.as_mut(),
            Tier1Agent::Ddpg(d) => d.as_mut(),
            Tier1Agent::FusedSac(s) => s.as_mut(),
            Tier1Agent::FusedDdpg(d) => d.as_mut(),
        }
    }
}

/// Tier-2 learner of one UAV, on either backend.
pub enum DqnLearner {
    Candle(Box<DqnAgent>),
    Fused(Box<FusedDqn>),
}

impl DqnLearner {
    /// Q-values of one observation into `out` (length W).
    pub fn q_values_into(&self, obs: &[f32], out: &mut [f32]) -> Result<()> {
        match self {
            DqnLearner::Candle(d) => {
                out.copy_from_slice(&d.q_values(obs)?);
                Ok(())
            }
            DqnLearner::Fused(d) => d.q_values_into(obs, out),
        }
    }

    /// One update; returns what it measured.
    pub fn update(&mut self, batch: &crate::agents::replay::DqnBatch) -> Result<DqnStats> {
        match self {
            DqnLearner::Candle(d) => d.update(batch).map(|_| d.last_stats()),
            DqnLearner::Fused(d) => d.update(batch).map(|_| d.last_stats()),
        }
    }

    /// An update from borrowed slices.
    pub fn update_slices(&mut self, b: &DqnSlices<'_>) -> Result<DqnStats> {
        match self {
            DqnLearner::Fused(d) => d.update_batch(b).map(|_| d.last_stats()),
            DqnLearner::Candle(d) => {
                let mut batch = DqnBatch::from_slices(
                    b.reward.len(),
                    b.obs,
                    b.action,
                    b.reward,
                    b.next_obs,
                    b.done,
                )?;
                if let Some(valid) = b.next_valid {
                    batch = batch.with_next_valid(valid)?;
                }
                d.update(&batch).map(|_| d.last_stats())
            }
        }
    }

    pub fn set_lr(&mut self, lr: f64) {
        match self {
            DqnLearner::Candle(d) => d.set_lr(lr),
            DqnLearner::Fused(d) => d.set_lr(lr),
        }
    }

    fn checkpoint(&self) -> &dyn Checkpoint {
        match self {
            DqnLearner::Candle(d) => d.as_ref(),
            DqnLearner::Fused(d) => d.as_ref(),
        }
    }

    fn checkpoint_mut(&mut self) -> &mut dyn Checkpoint {
        match self {
            DqnLearner::Candle(d) => d.as_mut(),
            DqnLearner::Fused(d) => d.as_mut(),
        }
    }
}

/// The scenario shape a checkpoint is tied to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shape {
    pub uavs: usize,
    pub wns: usize,
    pub subslots: usize,
    pub sac_hidden: Vec<usize>,
    pub dqn_hidden: Vec<usize>,
    /// The tier-1 observation extras (absent from `state.json` when off).
    #[serde(default, skip_serializing_if = "is_default")]
    pub observe: crate::config::ObserveConfig,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

impl Shape {
    pub fn of(cfg: &Config) -> Self {
        Self {
            uavs: cfg.scenario.uavs,
            wns: cfg.scenario.wns,
            subslots: cfg.scenario.subslots,
            sac_hidden: cfg.sac.hidden.clone(),
            dqn_hidden: cfg.dqn.hidden.clone(),
            observe: cfg.observe,
        }
    }

    /// A message naming every difference, or `None` when equal.
    pub fn differences(&self, other: &Shape) -> Option<String> {
        let mut d = Vec::new();
        if self.uavs != other.uavs {
            d.push(format!("scenario.uavs {} vs {}", self.uavs, other.uavs));
        }
        if self.wns != other.wns {
            d.push(format!("scenario.wns {} vs {}", self.wns, other.wns));
        }
        if self.subslots != other.subslots {
            d.push(format!(
                "scenario.subslots {} vs {}",
                self.subslots, other.subslots
            ));
        }
        if self.sac_hidden != other.sac_hidden {
            d.push(format!(
                "sac.hidden {:?} vs {:?}",
                self.sac_hidden, other.sac_hidden
            ));
        }
        for (key, a, b) in [
            (
                "observe.slot_index",
                self.observe.slot_index,
                other.observe.slot_index,
            ),
            (
                "observe.wn_offsets",
                self.observe.wn_offsets,
                other.observe.wn_offsets,
            ),
        ] {
            if a != b {
                d.push(format!("{key} {a} vs {b}"));
            }
        }
        if self.dqn_hidden != other.dqn_hidden {
            d.push(format!(
                "dqn.hidden {:?} vs {:?}",
                self.dqn_hidden, other.dqn_hidden
            ));
        }
        (!d.is_empty()).then(|| d.join(", "))
    }
}

/// The agents of one learned scheme (one tier-1 and, unless `random-wdc`, one DQN per UAV).
pub struct Learners {
    pub mask: Mask,
    pub tier1: Vec<Tier1Agent>,
    pub dqn: Vec<DqnLearner>,
}

fn sac_params(cfg: &Config, obs: usize, state: usize) -> SacParams {
    let s = &cfg.sac;
    SacParams {
        obs_dim: obs,
        state_dim: state,
        act_dim: 3,
        hidden: s.hidden.clone(),
        lr: s.lr,
        alpha_lr: s.alpha_lr,
        alpha0: s.alpha0,
        target_entropy: s.target_entropy,
        gamma: s.gamma,
        tau: s.tau,
        batch: s.batch,
        alpha_min: s.alpha_min,
    }
}

impl Learners {
    /// Fresh agents; UAV u's networks are initialised from `seed` with distinct streams.
    pub fn new(cfg: &Config, mask: Mask, seed: u64) -> Result<Self> {
        let (u_n, w_n) = (cfg.scenario.uavs, cfg.scenario.wns);
        let obs = crate::env::observe::tier1_len_of(cfg);
        let state = u_n * obs;
        let mut tier1 = Vec::with_capacity(u_n);
        let mut dqn = Vec::new();
        let fused = cfg.train.backend == Backend::Fused;
        for u in 0..u_n as u64 {
            let agent_seed = seed.wrapping_mul(1_000_003).wrapping_add(2 * u);
            tier1.push(match mask.scheme.tier1() {
                Tier1Kind::Sac if fused => Tier1Agent::FusedSac(Box::new(FusedSac::new(
                    sac_params(cfg, obs, state),
                    agent_seed,
                )?)),
                Tier1Kind::Sac => Tier1Agent::Sac(Box::new(SacAgent::new(
                    sac_params(cfg, obs, state),
                    agent_seed,
                )?)),
                Tier1Kind::Ddpg => {
                    let s = &cfg.sac;
                    let p = DdpgParams {
                        obs_dim: obs,
                        state_dim: state,
                        act_dim: 3,
                        hidden: s.hidden.clone(),
                        lr: s.lr,
                        gamma: s.gamma,
                        tau: s.tau,
                        batch: s.batch,
                        noise_std: 0.1,
                    };
                    if fused {
                        Tier1Agent::FusedDdpg(Box::new(FusedDdpg::new(p, agent_seed)?))
                    } else {
                        Tier1Agent::Ddpg(Box::new(DdpgAgent::new(p, agent_seed)?))
                    }
                }
            });
            if mask.scheme.uses_dqn() {
                let d = &cfg.dqn;
                let p = DqnParams {
                    obs_dim: crate::env::observe::tier2_len(w_n),
                    n_actions: w_n,
                    hidden: d.hidden.clone(),
                    gamma: d.gamma,
                    target_sync: d.target_sync as u64,
                    batch: d.batch,
                    lr: d.lr_start,
                    stability: d.stability(),
                };
                dqn.push(if fused {
                    DqnLearner::Fused(Box::new(FusedDqn::new(p, agent_seed + 1)?))
                } else {
                    DqnLearner::Candle(Box::new(DqnAgent::new(p, agent_seed + 1)?))
                });
            }
        }
        Ok(Self { mask, tier1, dqn })
    }

    /// Every agent of UAV u as `uav{u}_tier1.safetensors` / `uav{u}_dqn.safetensors`.
    fn files(&self, dir: &Path) -> Vec<(PathBuf, &dyn Checkpoint)> {
        let tier1 = self.tier1.iter().enumerate().map(|(u, a)| {
            (
                dir.join(format!("uav{}_tier1.safetensors", u + 1)),
                a.checkpoint(),
            )
        });
        let dqn = self.dqn.iter().enumerate().map(|(u, a)| {
            (
                dir.join(format!("uav{}_dqn.safetensors", u + 1)),
                a.checkpoint(),
            )
        });
        tier1.chain(dqn).collect()
    }

    fn save(&self, dir: &Path) -> Result<()> {
        for (path, agent) in self.files(dir) {
            agent
                .save(&path)
                .with_context(|| path.display().to_string())?;
        }
        Ok(())
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        let paths: Vec<PathBuf> = self.files(dir).into_iter().map(|(p, _)| p).collect();
        let agents = self
            .tier1
            .iter_mut()
            .map(|a| a.checkpoint_mut())
            .chain(self.dqn.iter_mut().map(|a| a.checkpoint_mut()));
        for (path, agent) in paths.iter().zip(agents) {
            agent
                .load(path)
                .with_context(|| path.display().to_string())?;
        }
        Ok(())
    }
}

/// The test stage of a learned scheme: a = tanh(mean) (DDPG: μ(o)), greedy DQN, masks.
pub struct LearnedController {
    pub learners: Learners,
    obs: Vec<f32>,
    q: Vec<f32>,
    rng: ChaCha8Rng,
    error: Option<anyhow::Error>,
}

impl LearnedController {
    pub fn new(learners: Learners) -> Self {
        Self {
            learners,
            obs: Vec::new(),
            q: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            error: None,
        }
    }
}

impl super::FallibleController for LearnedController {
    /// The first inference error of the last episode, if any.
    fn take_error(&mut self) -> Option<anyhow::Error> {
        self.error.take()
    }
}

impl Controller for LearnedController {
    fn begin_episode(&mut self, _env: &Env, episode_seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(episode_seed);
        self.rng.set_stream(1);
    }

    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) {
        self.obs.resize(env.tier1_obs_len(), 0.0);
        for (u, a) in actions.iter_mut().enumerate() {
            env.tier1_obs(u, &mut self.obs);
            match self.learners.tier1[u].act(&self.obs, false) {
                Ok(sq) => *a = Tier1Action::from_squashed(sq, env.p.v_max),
                Err(e) => {
                    self.error.get_or_insert(e);
                    *a = Tier1Action::default();
                }
            }
        }
        self.learners.mask.tier1(env, actions);
    }

    fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders) {
        self.obs.resize(env.tier2_obs_len(), 0.0);
        for u in 0..env.p.uavs {
            if self.learners.dqn.is_empty() {
                prefs.set_random(u, &mut self.rng);
                continue;
            }
            env.tier2_obs(u, k, &mut self.obs);
            self.q.resize(env.p.wns, 0.0);
            match self.learners.dqn[u].q_values_into(&self.obs, &mut self.q) {
                Ok(()) => prefs.set_by_scores(u, &self.q),
                Err(e) => {
                    self.error.get_or_insert(e);
                    prefs.clear(u);
                }
            }
        }
        self.learners.mask.tier2(env, prefs);
    }
}

/// One row of `train.csv` (MODEL.md §14).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainRow {
    pub episode: usize,
    pub c_total: f64,
    pub return_sac: f64,
    pub return_dqn: f64,
    pub alpha: f64,
    pub loss_q: f64,
    pub loss_v: f64,
    pub loss_actor: f64,
    pub loss_dqn: f64,
    pub epsilon: f64,
    /// Diagnostics (after `elapsed_s` in `train.csv`): per-slot means over the episode and
    /// the UAVs of the weighted tier-1 reward terms ξ1·b_WET, ξ2·b_WDC, ξ3·b_ES, ξ4·b_SD.
    pub r_wet: f64,
    pub r_wdc: f64,
    pub r_es: f64,
    pub r_sd: f64,
    /// Means over the episode's tier-1 updates: policy entropy estimate, mean |Q(s,a)| of
    /// the critics; the max |Q| over them.
    pub entropy: f64,
    pub q_abs_mean: f64,
    pub q_abs_max: f64,
    /// The DQN's mean and max |Q(o,a)| over the episode's updates.
    pub dqn_q_abs_mean: f64,
    pub dqn_q_abs_max: f64,
    /// Mean pre-step gradient norms over the episode's updates.
    pub grad_norm_q: f64,
    pub grad_norm_v: f64,
    pub grad_norm_actor: f64,
    pub grad_norm_dqn: f64,
}

/// One UAV's share of a slot's gradient steps.
struct UpdateWork<'a> {
    tier1: &'a mut Tier1Agent,
    sac: Option<SacInput<'a>>,
    dqn: Option<(&'a mut DqnLearner, DqnInput<'a>)>,
}

/// A tier-1 batch: tensors for candle, borrowed replay slices for the fused backend.
enum SacInput<'a> {
    Tensors(ContinuousBatch),
    Slices(ContinuousSlices<'a>),
}

/// A tier-2 batch, likewise.
enum DqnInput<'a> {
    Tensors(DqnBatch),
    Slices(DqnSlices<'a>),
}

impl UpdateWork<'_> {
    fn run(self) -> Result<(Option<Tier1Losses>, Option<DqnStats>)> {
        let l1 = match &self.sac {
            Some(SacInput::Tensors(b)) => Some(self.tier1.update(b)?),
            Some(SacInput::Slices(b)) => Some(self.tier1.update_slices(b)?),
            None => None,
        };
        let l2 = match self.dqn {
            Some((agent, DqnInput::Tensors(b))) => Some(agent.update(&b)?),
            Some((agent, DqnInput::Slices(b))) => Some(agent.update_slices(&b)?),
            None => None,
        };
        Ok((l1, l2))
    }
}

/// Resumable training state stored beside the weights (`state.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrainState {
    scheme: String,
    phase_split: Option<usize>,
    episodes_done: usize,
    total_episodes: usize,
    seed: u64,
    elapsed_s: f64,
    shape: Shape,
    rng: ChaCha8Rng,
    /// SHA-256 (hex) of every other file of the checkpoint folder, by file name.
    #[serde(default)]
    sha256: BTreeMap<String, String>,
}

/// Running mean (and max) that reports NaN when empty.
#[derive(Default, Clone, Copy)]
struct Mean {
    sum: f64,
    n: usize,
    max: f64,
}

impl Mean {
    fn add(&mut self, v: f64) {
        self.max = if self.n == 0 { v } else { self.max.max(v) };
        self.sum += v;
        self.n += 1;
    }
    fn get(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        }
    }
    fn max(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.max
        }
    }
}

/// Per-episode accumulators of the diagnostics in [`TrainRow`].
#[derive(Default, Clone, Copy)]
struct Diagnostics {
    /// Weighted reward terms ξ_i·b_i, summed over slots and UAVs.
    reward_terms: [f64; 4],
    uav_slots: usize,
    entropy: Mean,
    q_abs_mean: Mean,
    q_abs_max: Mean,
    dqn_q_abs_mean: Mean,
    dqn_q_abs_max: Mean,
    grad_norm_q: Mean,
    grad_norm_v: Mean,
    grad_norm_actor: Mean,
    grad_norm_dqn: Mean,
}

impl Diagnostics {
    fn add_tier1(&mut self, l: &Tier1Losses) {
        self.entropy.add(l.entropy);
        self.q_abs_mean.add(l.q_abs_mean);
        self.q_abs_max.add(l.q_abs_max);
        self.grad_norm_q.add(l.grad_norm_q);
        self.grad_norm_v.add(l.grad_norm_v);
        self.grad_norm_actor.add(l.grad_norm_actor);
    }

    fn add_tier2(&mut self, s: &DqnStats) {
        self.dqn_q_abs_mean.add(s.q_abs_mean);
        self.dqn_q_abs_max.add(s.q_abs_max);
        self.grad_norm_dqn.add(s.grad_norm);
    }

    fn reward_term(&self, i: usize) -> f64 {
        match self.uav_slots {
            0 => f64::NAN,
            n => self.reward_terms[i] / n as f64,
        }
    }
}

/// Per-episode buffers and accumulators of the trainer, allocated once.
struct Scratch {
    state: Vec<f32>,
    next_state: Vec<f32>,
    /// o_u^{D,t}[k] at `((k−1)·U + u)·(W+3)`.
    obs2: Vec<f32>,
    next2: Vec<f32>,
    /// Q-values of one tier-2 observation.
    q: Vec<f32>,
    squashed: Vec<[f32; 3]>,
    actions: Vec<Tier1Action>,
    prefs: PreferenceOrders,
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
            state: vec![0.0; env.state_len()],
            next_state: vec![0.0; env.state_len()],
            obs2: vec![0.0; k_n * u_n * env.tier2_obs_len()],
            next2: vec![0.0; env.tier2_obs_len()],
            q: vec![0.0; env.p.wns],
            squashed: vec![[0.0; 3]; u_n],
            actions: vec![Tier1Action::default(); u_n],
            prefs: PreferenceOrders::new(u_n, env.p.wns),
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

/// Algorithm 1 for one learned scheme: agents, replay memories and schedules.
pub struct Trainer {
    pub cfg: Config,
    pub learners: Learners,
    sac_replay: Vec<ContinuousReplay>,
    dqn_replay: Vec<DqnReplay>,
    rng: ChaCha8Rng,
    pub episodes_done: usize,
    pub total_episodes: usize,
    pub seed: u64,
    /// Wall seconds spent in earlier sessions of this run.
    pub elapsed_before_s: f64,
    env: Env,
    scratch: Scratch,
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
        let cfg = mask.scheme.adjust_config(cfg);
        let (u_n, w_n) = (cfg.scenario.uavs, cfg.scenario.wns);
        let obs = crate::env::observe::tier1_len_of(&cfg);
        let obs2 = crate::env::observe::tier2_len(w_n);
        let mut sac_replay = Vec::new();
        let mut dqn_replay = Vec::new();
        for _ in 0..u_n {
            sac_replay.push(ContinuousReplay::new(cfg.sac.buffer, u_n * obs, obs, 3)?);
            if mask.scheme.uses_dqn() {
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
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(3);
        let env = Env::new(&cfg);
        Ok(Self {
            learners: Learners::new(&cfg, mask, seed)?,
            scratch: Scratch::new(&env),
            env,
            cfg,
            sac_replay,
            dqn_replay,
            rng,
            episodes_done: 0,
            total_episodes,
            seed,
            elapsed_before_s: 0.0,
        })
    }

    pub fn scheme(&self) -> Scheme {
        self.learners.mask.scheme
    }

    /// ε of the current episode (0-based index `episodes_done`).
    pub fn epsilon(&self) -> f64 {
        exp_decay(
            self.cfg.dqn.eps_start,
            self.cfg.dqn.eps_end,
            self.episodes_done,
            self.total_episodes,
        )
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
        let lr = exp_decay(
            self.cfg.dqn.lr_start,
            self.cfg.dqn.lr_end,
            self.episodes_done,
            self.total_episodes,
        );
        for d in &mut self.learners.dqn {
            d.set_lr(lr);
        }
        self.scratch.epsilon = self.epsilon();
        self.scratch.reset_accumulators();
        self.env
            .reset(episode_seed(self.seed, self.episodes_done + 1));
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
        let e = self.episodes_done + 1;
        let env = &mut self.env;
        let sc = &mut self.scratch;
        let (u_n, k_n) = (env.p.uavs, env.p.subslots);
        let (o1, o2) = (env.tier1_obs_len(), env.tier2_obs_len());
        let v_max = env.p.v_max;
        let mask = self.learners.mask;
        let t = env.slot();
        // The run's 0-based slot count: episodes are T slots long, so it needs no state.
        let run_slot = self.episodes_done * env.p.slots + (t - 1);
        let warm_up = run_slot < self.cfg.train.random_steps;
        env.central_state(&mut sc.state);
        for u in 0..u_n {
            sc.squashed[u] = if warm_up {
                std::array::from_fn(|_| self.rng.random_range(-1.0f32..1.0))
            } else {
                self.learners.tier1[u].act(&sc.state[u * o1..(u + 1) * o1], true)?
            };
            sc.actions[u] = Tier1Action::from_squashed(sc.squashed[u], v_max);
        }
        mask.tier1(env, &mut sc.actions);
        env.begin_slot(&sc.actions);
        sc.pending.clear();
        for k in 1..=k_n {
            for u in 0..u_n {
                let at = ((k - 1) * u_n + u) * o2;
                let o = &mut sc.obs2[at..at + o2];
                env.tier2_obs(u, k, o);
                if self.learners.dqn.is_empty() || self.rng.random::<f64>() < sc.epsilon {
                    sc.prefs.set_random(u, &mut self.rng);
                } else {
                    self.learners.dqn[u].q_values_into(o, &mut sc.q)?;
                    sc.prefs.set_by_scores(u, &sc.q);
                }
            }
            mask.tier2(env, &mut sc.prefs);
            env.subslot(&sc.prefs);
            for u in 0..u_n {
                let entry = env.subslot_entry(k, u);
                sc.ret_dqn += entry.dqn_reward;
                if let Some(w) = entry.wn {
                    sc.pending.push((u, k, w, entry.dqn_reward as f32));
                }
            }
        }
        env.end_slot();
        let done = env.done();
        env.central_state(&mut sc.next_state);
        for u in 0..u_n {
            let r = env.record().reward[u];
            if !(r as f32).is_finite() {
                bail!(
                    "non-finite tier-1 reward ({r}) at episode {e}, slot {t}, UAV {}: check reward.xi; training stopped",
                    u + 1
                );
            }
            sc.ret_sac += r;
            let parts = env.record().parts[u];
            let xi = &self.cfg.reward.xi;
            for (i, b) in [parts.b_wet, parts.b_wdc, parts.b_es, parts.b_sd]
                .into_iter()
                .enumerate()
            {
                sc.diag.reward_terms[i] += xi[i] * b;
            }
            sc.diag.uav_slots += 1;
            self.sac_replay[u].push(ContinuousTransition {
                state: &sc.state,
                obs: &sc.state[u * o1..(u + 1) * o1],
                action: &sc.squashed[u],
                reward: r as f32,
                next_state: &sc.next_state,
                next_obs: &sc.next_state[u * o1..(u + 1) * o1],
                done,
            })?;
        }
        if !self.learners.dqn.is_empty() {
            let w_n = env.p.wns;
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
        }
        let (sac_batch, dqn_batch) = (self.cfg.sac.batch, self.cfg.dqn.batch);
        for _ in 0..self.cfg.train.updates_per_slot {
            // Batches are drawn in UAV order from the one trainer RNG, then the U
            // independent updates run in parallel: results do not depend on the thread count.
            let mut work: Vec<UpdateWork<'_>> = Vec::with_capacity(u_n);
            let fused = self.cfg.train.backend == Backend::Fused;
            let rng = &mut self.rng;
            let mut dqn_agents = self.learners.dqn.iter_mut().zip(self.dqn_replay.iter_mut());
            for (tier1, replay) in self
                .learners
                .tier1
                .iter_mut()
                .zip(self.sac_replay.iter_mut())
            {
                let sac = match !warm_up && replay.len() >= sac_batch {
                    true if fused => Some(SacInput::Slices(replay.sample_slices(sac_batch, rng)?)),
                    true => Some(SacInput::Tensors(replay.sample(sac_batch, rng)?)),
                    false => None,
                };
                let dqn = match dqn_agents.next() {
                    Some((agent, replay)) if replay.len() >= dqn_batch => Some((
                        agent,
                        if fused {
                            DqnInput::Slices(replay.sample_slices(dqn_batch, rng)?)
                        } else {
                            DqnInput::Tensors(replay.sample(dqn_batch, rng)?)
                        },
                    )),
                    _ => None,
                };
                work.push(UpdateWork { tier1, sac, dqn });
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

    /// Closes the episode and returns its `train.csv` row.
    pub fn finish_episode(&mut self) -> TrainRow {
        let sc = &self.scratch;
        let u_n = self.env.p.uavs as f64;
        let alpha = self.learners.tier1.iter().map(|a| a.alpha()).sum::<f64>() / u_n;
        self.episodes_done += 1;
        TrainRow {
            episode: self.episodes_done,
            c_total: self.env.summary().c_total,
            return_sac: sc.ret_sac / u_n,
            return_dqn: sc.ret_dqn / u_n,
            alpha,
            loss_q: sc.loss_q.get(),
            loss_v: sc.loss_v.get(),
            loss_actor: sc.loss_actor.get(),
            loss_dqn: sc.loss_dqn.get(),
            epsilon: if self.learners.dqn.is_empty() {
                f64::NAN
            } else {
                sc.epsilon
            },
            r_wet: sc.diag.reward_term(0),
            r_wdc: sc.diag.reward_term(1),
            r_es: sc.diag.reward_term(2),
            r_sd: sc.diag.reward_term(3),
            entropy: sc.diag.entropy.get(),
            q_abs_mean: sc.diag.q_abs_mean.get(),
            q_abs_max: sc.diag.q_abs_max.max(),
            dqn_q_abs_mean: sc.diag.dqn_q_abs_mean.get(),
            dqn_q_abs_max: sc.diag.dqn_q_abs_max.max(),
            grad_norm_q: sc.diag.grad_norm_q.get(),
            grad_norm_v: sc.diag.grad_norm_v.get(),
            grad_norm_actor: sc.diag.grad_norm_actor.get(),
            grad_norm_dqn: sc.diag.grad_norm_dqn.get(),
        }
    }

    /// Fills every replay memory to capacity with uniform random transitions (for
    /// benchmarks that need the steady-state cost of sampling from full buffers).
    pub fn fill_replay_with_noise(&mut self, seed: u64) -> Result<()> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut noise = |n: usize| (0..n).map(|_| rng.random::<f32>()).collect::<Vec<f32>>();
        let (o1, o2) = (self.env.tier1_obs_len(), self.env.tier2_obs_len());
        let s_len = self.env.state_len();
        for r in &mut self.sac_replay {
            while r.len() < r.capacity() {
                let (s, s2, a) = (noise(s_len), noise(s_len), noise(3));
                r.push(ContinuousTransition {
                    state: &s,
                    obs: &s[..o1],
                    action: &a,
                    reward: 0.5,
                    next_state: &s2,
                    next_obs: &s2[..o1],
                    done: false,
                })?;
            }
        }
        let w_n = self.env.p.wns;
        for (i, r) in self.dqn_replay.iter_mut().enumerate() {
            while r.len() < r.capacity() {
                let (o, o_next) = (noise(o2), noise(o2));
                r.push(&o, (r.len() + i) % w_n, 0.5, &o_next, false)?;
            }
        }
        Ok(())
    }

    /// Writes a complete checkpoint under `run_dir/checkpoints/` atomically: a new folder
    /// is filled, renamed into place, then `LATEST` is switched to it and older ones removed.
    pub fn save_checkpoint(&self, run_dir: &Path, elapsed_s: f64) -> Result<PathBuf> {
        let root = run_dir.join("checkpoints");
        std::fs::create_dir_all(&root)
            .with_context(|| format!("{}: cannot create", root.display()))?;
        let name = checkpoint_name(self.episodes_done);
        let tmp = root.join(format!("{name}.tmp"));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir_all(&tmp)?;
        self.learners.save(&tmp)?;
        for (u, r) in self.sac_replay.iter().enumerate() {
            r.save(&tmp.join(format!("uav{}_tier1_replay.safetensors", u + 1)))?;
        }
        for (u, r) in self.dqn_replay.iter().enumerate() {
            r.save(&tmp.join(format!("uav{}_dqn_replay.safetensors", u + 1)))?;
        }
        write_atomic(
            &tmp.join("config.toml"),
            self.cfg.to_toml_string().as_bytes(),
        )?;
        let mut sha256 = BTreeMap::new();
        for entry in std::fs::read_dir(&tmp)? {
            let path = entry?.path();
            if let Some(file) = path.file_name().and_then(|n| n.to_str()) {
                sha256.insert(file.to_string(), sha256_of(&path)?);
            }
        }
        let state = TrainState {
            scheme: self.scheme().name().to_string(),
            phase_split: self.learners.mask.phase_split,
            episodes_done: self.episodes_done,
            total_episodes: self.total_episodes,
            seed: self.seed,
            elapsed_s,
            shape: Shape::of(&self.cfg),
            rng: self.rng.clone(),
            sha256,
        };
        write_atomic(
            &tmp.join("state.json"),
            serde_json::to_string_pretty(&state)?.as_bytes(),
        )?;
        let dest = root.join(&name);
        if dest.exists() {
            std::fs::remove_dir_all(&dest)?;
        }
        std::fs::rename(&tmp, &dest)?;
        write_atomic(&root.join("LATEST"), name.as_bytes())?;
        for entry in std::fs::read_dir(&root)? {
            let p = entry?.path();
            if p.is_dir() && p.file_name().is_some_and(|n| n != name.as_str()) {
                std::fs::remove_dir_all(&p)?;
            }
        }
        Ok(dest)
    }

    /// Restores a run from a verified checkpoint; `cfg` must have the same shape.
    pub fn resume(ckpt: &VerifiedCheckpoint, cfg: &Config, mask: Mask) -> Result<Self> {
        let dir = ckpt.dir.clone();
        let state = ckpt.state.clone();
        if state.scheme != mask.scheme.name() || state.phase_split != mask.phase_split {
            bail!(
                "{}: checkpoint is for scheme {}{}, not {}",
                dir.display(),
                state.scheme,
                state
                    .phase_split
                    .map(|t| format!(" (T̄ = {t})"))
                    .unwrap_or_default(),
                mask.scheme.name()
            );
        }
        if let Some(diff) = state.shape.differences(&Shape::of(cfg)) {
            bail!(
                "{}: checkpoint shape differs from the configuration: {diff}",
                dir.display()
            );
        }
        let stored_path = dir.join("config.toml");
        let stored = std::fs::read_to_string(&stored_path)
            .with_context(|| format!("{}: cannot read", stored_path.display()))?;
        let stored = Config::from_toml_str(&stored, &stored_path.display().to_string())?;
        let changed = stored.differing_keys(
            &mask.scheme.adjust_config(cfg),
            &[
                "train.episodes",
                "train.checkpoint_every",
                "train.seed",
                "train.backend",
            ],
        );
        if !changed.is_empty() {
            bail!(
                "{}: the configuration differs from the one the run was started with ({}); resume with the run's own config.toml",
                dir.display(),
                changed.join(", ")
            );
        }
        let mut t = Trainer::new(cfg, mask, state.total_episodes, state.seed)?;
        t.learners.load(&dir)?;
        for (u, r) in t.sac_replay.iter_mut().enumerate() {
            r.load(&dir.join(format!("uav{}_tier1_replay.safetensors", u + 1)))?;
        }
        for (u, r) in t.dqn_replay.iter_mut().enumerate() {
            r.load(&dir.join(format!("uav{}_dqn_replay.safetensors", u + 1)))?;
        }
        t.rng = state.rng;
        t.episodes_done = state.episodes_done;
        t.elapsed_before_s = state.elapsed_s;
        Ok(t)
    }
}

/// The folder `LATEST` points to under `run_dir/checkpoints/`.
pub fn latest_checkpoint(run_dir: &Path) -> Result<PathBuf> {
    let latest = run_dir.join("checkpoints").join("LATEST");
    let name = std::fs::read_to_string(&latest)
        .with_context(|| format!("{}: no checkpoint (cannot read)", latest.display()))?;
    Ok(run_dir.join("checkpoints").join(name.trim()))
}

fn read_state(dir: &Path) -> Result<TrainState> {
    let p = dir.join("state.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("{}: cannot read", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: malformed", p.display()))
}

/// Lower-case hex SHA-256 of a file's contents.
fn sha256_of(path: &Path) -> Result<String> {
    let mut file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut hash = Sha256::new();
    std::io::copy(&mut file, &mut hash)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(format!("{:x}", hash.finalize()))
}

/// The checkpoint folder name of `episodes_done` episodes.
fn checkpoint_name(episodes_done: usize) -> String {
    format!("ep{episodes_done:06}")
}

/// Which files of a checkpoint [`verify_checkpoint`] hashes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Coverage {
    /// The agents' weights (what `eval` loads).
    Agents,
    /// Everything `--resume` loads: agents, replay memories and config.toml.
    Resume,
}

/// A checkpoint whose state.json is consistent and whose files match their checksums.
#[derive(Debug, Clone)]
pub struct VerifiedCheckpoint {
    pub dir: PathBuf,
    state: TrainState,
}

/// Reads `dir/state.json`, checks it against the folder name and the run's length, and
/// checks the SHA-256 of every file `coverage` needs.
fn verify_checkpoint(dir: &Path, coverage: Coverage) -> Result<TrainState> {
    let state = read_state(dir)?;
    let state_path = dir.join("state.json");
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if state.episodes_done > state.total_episodes {
        bail!(
            "{}: episodes_done {} exceeds the run's {} episodes",
            state_path.display(),
            state.episodes_done,
            state.total_episodes
        );
    }
    if name != checkpoint_name(state.episodes_done) {
        bail!(
            "{}: episodes_done {} does not match the folder name {name}",
            state_path.display(),
            state.episodes_done
        );
    }
    if state.sha256.is_empty() {
        // Written before checkpoints carried checksums: usable, but nothing to verify.
        eprintln!(
            "note: {}: no `sha256` checksums (written by an older mahdrl); the checkpoint files are not verified",
            state_path.display()
        );
        return Ok(state);
    }
    let scheme: Scheme = state
        .scheme
        .parse()
        .with_context(|| format!("{}: scheme", state_path.display()))?;
    let mut files = Vec::new();
    for u in 1..=state.shape.uavs {
        files.push(format!("uav{u}_tier1.safetensors"));
        if scheme.uses_dqn() {
            files.push(format!("uav{u}_dqn.safetensors"));
        }
        if coverage == Coverage::Resume {
            files.push(format!("uav{u}_tier1_replay.safetensors"));
            if scheme.uses_dqn() {
                files.push(format!("uav{u}_dqn_replay.safetensors"));
            }
        }
    }
    if coverage == Coverage::Resume {
        files.push("config.toml".to_string());
    }
    for file in files {
        let path = dir.join(&file);
        let Some(want) = state.sha256.get(&file) else {
            bail!(
                "{}: not covered by a checksum in {}",
                path.display(),
                state_path.display()
            );
        };
        if !path.is_file() {
            bail!("{}: missing", path.display());
        }
        let got = sha256_of(&path)?;
        if &got != want {
            bail!(
                "{}: damaged: its SHA-256 is {got}, state.json records {want}",
                path.display()
            );
        }
    }
    Ok(state)
}

/// Whether `run_dir` holds a checkpoint of a run (`LATEST` or any `epNNNNNN/` folder).
pub fn holds_checkpoint(run_dir: &Path) -> bool {
    let root = run_dir.join("checkpoints");
    root.join("LATEST").exists() || !checkpoint_folders(&root).is_empty()
}

/// The `epNNNNNN/` folders under `root`, newest (most episodes) first.
fn checkpoint_folders(root: &Path) -> Vec<(usize, PathBuf)> {
    let mut found: Vec<(usize, PathBuf)> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let digits = name.strip_prefix("ep")?;
            if digits.len() < 6 || !digits.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            Some((digits.parse().ok()?, p))
        })
        .collect();
    found.sort_by(|a, b| b.cmp(a));
    found
}

/// Where `--resume` continues: the newest intact checkpoint under `run_dir/checkpoints/`
/// (normally the one `LATEST` names), with a note for each one passed over. `None` when no
/// checkpoint was ever written; an error when there are checkpoints but none is intact.
pub fn resume_checkpoint(run_dir: &Path) -> Result<Option<(VerifiedCheckpoint, Vec<String>)>> {
    let root = run_dir.join("checkpoints");
    let latest_path = root.join("LATEST");
    let latest = std::fs::read_to_string(&latest_path)
        .ok()
        .map(|s| s.trim().to_string());
    let folders = checkpoint_folders(&root);
    let mut notes = Vec::new();
    match &latest {
        None if !folders.is_empty() => {
            notes.push(format!("{}: missing", latest_path.display()));
        }
        Some(name) if !folders.iter().any(|(_, p)| p.ends_with(name)) => notes.push(format!(
            "{} names {name}, which is not there",
            latest_path.display()
        )),
        _ => {}
    }
    for (_, dir) in &folders {
        match verify_checkpoint(dir, Coverage::Resume) {
            Ok(state) => {
                let ckpt = VerifiedCheckpoint {
                    dir: dir.clone(),
                    state,
                };
                return Ok(Some((ckpt, notes)));
            }
            Err(e) => notes.push(format!("{e:#}")),
        }
    }
    if latest.is_none() && folders.is_empty() {
        return Ok(None);
    }
    bail!(
        "{}: no intact checkpoint to resume from ({}); train.csv and checkpoints/ were left as they are",
        root.display(),
        notes.join("; ")
    )
}

/// A trained scheme found on disk.
#[derive(Debug, Clone)]
pub struct TrainedRun {
    pub run_dir: PathBuf,
    pub scheme: Scheme,
    pub phase_split: Option<usize>,
    pub episodes_done: usize,
    /// The episodes the run was started for (more than `episodes_done`: unfinished).
    pub episodes_planned: usize,
    pub shape: Shape,
}

impl TrainedRun {
    pub fn is_finished(&self) -> bool {
        self.episodes_done >= self.episodes_planned
    }
}

/// Reads the scheme, T̄, progress and shape of the run in `run_dir`.
pub fn inspect_run(run_dir: &Path) -> Result<TrainedRun> {
    let dir = latest_checkpoint(run_dir)?;
    let state = verify_checkpoint(&dir, Coverage::Agents)?;
    Ok(TrainedRun {
        run_dir: run_dir.to_path_buf(),
        scheme: state.scheme.parse()?,
        phase_split: state.phase_split,
        episodes_done: state.episodes_done,
        episodes_planned: state.total_episodes,
        shape: state.shape,
    })
}

/// Every trained run at or below `dir`, up to three folders down (`DIR`, `DIR/<scheme>`,
/// `DIR/<scheme>/T<n>`, and one level above such a folder).
pub fn find_runs(dir: &Path) -> Result<Vec<TrainedRun>> {
    fn walk(dir: &Path, depth: usize, out: &mut Vec<TrainedRun>) -> Result<()> {
        if dir.join("checkpoints").join("LATEST").is_file() {
            out.push(inspect_run(dir)?);
            return Ok(());
        }
        if depth == 0 {
            return Ok(());
        }
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot read", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        entries.sort();
        for p in entries {
            walk(&p, depth - 1, out)?;
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, 3, &mut out)?;
    Ok(out)
}

/// Loads the test-stage controller of a trained run, refusing a different shape.
pub fn load_controller(run: &TrainedRun, cfg: &Config) -> Result<LearnedController> {
    if let Some(diff) = run.shape.differences(&Shape::of(cfg)) {
        bail!(
            "{}: checkpoint was trained on a different scenario shape: {diff} (checkpoint vs --config)",
            run.run_dir.display()
        );
    }
    let cfg = run.scheme.adjust_config(cfg);
    let mut learners = Learners::new(&cfg, Mask::new(run.scheme, run.phase_split), 0)?;
    let dir = latest_checkpoint(&run.run_dir)?;
    verify_checkpoint(&dir, Coverage::Agents)?;
    learners.load(&dir)?;
    Ok(LearnedController::new(learners))
}

#[cfg(test)]
mod tests {
    use super::*;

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
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        sets.extend(extra.iter().map(|s| s.to_string()));
        Config::load(None, &sets).unwrap()
    }

    /// Every stored DQN transition as (k/K from its observation, done, next_valid row).
    fn stored(t: &mut Trainer, u: usize) -> Vec<(f32, f32, Option<Vec<f32>>)> {
        let r = &mut t.dqn_replay[u];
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
        let cfg = tiny(&[]);
        let mut t = Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 1, 3).unwrap();
        t.train_episode().unwrap();
        assert!(stored(&mut t, 0).iter().all(|(_, _, v)| v.is_none()));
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
            t.sac_replay[0]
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
}
