//! The learner interface of the two-tier trainer (MODEL.md §9): one trait per tier, so the
//! trainer and the test-stage controller never see which backend (`train.backend`) runs
//! the networks. The backend is chosen once, by the factory in `train::learners`.

use super::ckpt::Checkpoint;
use super::dqn::DqnStats;
use super::fused::ContinuousSlices;
use super::replay::DqnSlices;
use super::Result;

/// Tier-1 action dimension: heading, speed and the WET bit, each squashed to (−1, 1)
/// (MODEL.md §9).
pub const ACTION_DIM: usize = 3;

/// How a tier-1 learner acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Training: SAC samples `tanh(mean + std·ε)`; DDPG adds N(0, σ²) noise to μ(o).
    Explore,
    /// Test stage: SAC takes `tanh(mean)`; DDPG takes μ(o).
    Test,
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
    /// The behaviour-cloning loss `L_BC` (SAC with `sac.bc_weight`; NaN for DDPG).
    pub loss_bc: f64,
}

impl From<super::sac::SacLosses> for Tier1Losses {
    fn from(l: super::sac::SacLosses) -> Self {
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
            loss_bc: l.loss_bc,
        }
    }
}

impl From<super::ddpg::DdpgLosses> for Tier1Losses {
    fn from(l: super::ddpg::DdpgLosses) -> Self {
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
            loss_bc: f64::NAN,
        }
    }
}

/// A UAV's tier-1 learner (SAC or DDPG, on either backend).
pub trait Tier1Learner: Send {
    /// The squashed action in (−1, 1)^[`ACTION_DIM`] for one observation.
    fn act(&mut self, obs: &[f32], mode: Mode, out: &mut [f32; ACTION_DIM]) -> Result<()>;
    /// One update from a replay batch.
    fn update(&mut self, batch: &ContinuousSlices<'_>) -> Result<Tier1Losses>;
    /// Restarts the stream [`Mode::Explore`]'s noise is drawn from (a sampled test stage
    /// reseeds it per episode, so results do not depend on how episodes share workers).
    fn reseed_exploration(&mut self, seed: u64);
    /// Sets β of the behaviour-cloning term (SAC; `sac.bc_decay_episodes` moves it per
    /// episode). A learner without the term ignores it.
    fn set_bc_weight(&mut self, _bc_weight: f64) {}
    /// The SAC temperature α (NaN where the learner has none).
    fn alpha(&self) -> f64 {
        f64::NAN
    }
    /// Whether the learner has a V network (SAC) whose loss is reported.
    fn has_v(&self) -> bool;
    /// The learner as a checkpointable object (both backends write the same keys).
    fn as_checkpoint(&self) -> &dyn Checkpoint;
    fn as_checkpoint_mut(&mut self) -> &mut dyn Checkpoint;
}

/// A UAV's tier-2 learner (DQN, on either backend).
pub trait Tier2Learner: Send {
    /// Q-values of one observation into `out` (length W).
    fn q_values_into(&self, obs: &[f32], out: &mut [f32]) -> Result<()>;
    /// One update from a replay batch; returns what it measured.
    fn update(&mut self, batch: &DqnSlices<'_>) -> Result<DqnStats>;
    fn set_lr(&mut self, lr: f64);
    fn as_checkpoint(&self) -> &dyn Checkpoint;
    fn as_checkpoint_mut(&mut self) -> &mut dyn Checkpoint;
}
