//! DDPG tier-1 benchmark (MODEL.md §9): deterministic actor `μ(o) = tanh(mlp(o))`, critic
//! `Q(s, a)` on `concat(state, action)`, target actor and target critic soft-updated with
//! the keep-fraction τ, Gaussian exploration noise (σ = 0.1) clipped to [−1, 1].
//!
//! One update ([`DdpgAgent::update`]): critic loss
//! `½·mean((Q(s,a) − sg[r + γ(1−done)·Q̄(s', μ̄(o'))])²)` and actor loss
//! `−mean(Q(s, μ(o)))` with the critic frozen (detached parameters) are both evaluated at
//! the pre-step parameters; then Adam steps the critic and the actor, and finally both
//! targets are soft-updated.

use anyhow::bail;
use candle_core::Tensor;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::adam::Adam;
use super::ckpt::{Checkpoint, RestoredAgent, SavedAgent, TensorFile, DDPG_LAYOUT};
use super::mlp::{Mlp, NetBuild};
use super::replay::ContinuousBatch;
use super::{abs_mean_max, half_mse, normals, scalar, Result};

/// DDPG hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DdpgParams {
    pub obs_dim: usize,
    pub state_dim: usize,
    pub act_dim: usize,
    pub hidden: Vec<usize>,
    /// Adam learning rate of actor and critic.
    pub lr: f64,
    pub gamma: f64,
    /// Keep-fraction of the target soft updates.
    pub tau: f64,
    pub batch: usize,
    /// Std of the Gaussian exploration noise.
    pub noise_std: f64,
}

impl DdpgParams {
    /// Rejects sizes no agent can be built with (both backends).
    pub fn validate(&self) -> Result<()> {
        if self.act_dim == 0 || self.obs_dim == 0 || self.state_dim == 0 {
            bail!("ddpg: zero dimension in {self:?}");
        }
        Ok(())
    }

    /// Same network shapes (what a checkpoint must match).
    pub fn same_shape(&self, other: &Self) -> bool {
        (self.obs_dim, self.state_dim, self.act_dim, &self.hidden)
            == (other.obs_dim, other.state_dim, other.act_dim, &other.hidden)
    }
}

/// `a ← clamp(a + σ·ε, −1, 1)` componentwise: the Gaussian exploration noise on `μ(o)`
/// (both backends' `act`).
pub(crate) fn add_exploration_noise(action: &mut [f32], noise: &[f32], sigma: f32) {
    for (x, &e) in action.iter_mut().zip(noise) {
        *x = (*x + sigma * e).clamp(-1.0, 1.0);
    }
}

/// Losses of one update (before the step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DdpgLosses {
    pub loss_q: f64,
    pub loss_actor: f64,
    /// Mean and max of |Q(s, a)| over the batch's stored actions.
    pub q_abs_mean: f64,
    pub q_abs_max: f64,
    /// Global gradient norms before the steps.
    pub grad_norm_critic: f64,
    pub grad_norm_actor: f64,
}

/// DDPG's networks, drawn from the agent's stream in this order (both backends): the actor
/// `o → act_dim`, the critic `[s, a] → 1`, then the two targets (drawn, then set to
/// copies).
pub(crate) struct DdpgNets<N> {
    pub(crate) actor: N,
    pub(crate) critic: N,
    pub(crate) actor_target: N,
    pub(crate) critic_target: N,
}

impl<N: NetBuild> DdpgNets<N> {
    pub(crate) fn build(p: &DdpgParams, rng: &mut ChaCha8Rng) -> Result<Self> {
        let (o, s, a, h) = (p.obs_dim, p.state_dim, p.act_dim, &p.hidden);
        let actor = N::build("actor", o, h, a, rng)?;
        let critic = N::build("critic", s + a, h, 1, rng)?;
        let mut actor_target = N::build("actor_target", o, h, a, rng)?;
        let mut critic_target = N::build("critic_target", s + a, h, 1, rng)?;
        actor_target.copy_params(&actor)?;
        critic_target.copy_params(&critic)?;
        Ok(Self {
            actor,
            critic,
            actor_target,
            critic_target,
        })
    }
}

#[derive(Debug)]
pub struct DdpgAgent {
    params: DdpgParams,
    actor: Mlp,
    critic: Mlp,
    actor_target: Mlp,
    critic_target: Mlp,
    opt_actor: Adam,
    opt_critic: Adam,
    rng: ChaCha8Rng,
    updates: u64,
}

impl DdpgAgent {
    /// Networks drawn in the order actor, critic (targets start as copies) from a ChaCha8
    /// stream seeded with `seed`; the same stream drives the exploration noise.
    pub fn new(params: DdpgParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let DdpgNets {
            actor,
            critic,
            actor_target,
            critic_target,
        } = DdpgNets::<Mlp>::build(&params, &mut rng)?;
        let opt_actor = Adam::new(actor.named_vars(), params.lr);
        let opt_critic = Adam::new(critic.named_vars(), params.lr);
        Ok(Self {
            params,
            actor,
            critic,
            actor_target,
            critic_target,
            opt_actor,
            opt_critic,
            rng,
            updates: 0,
        })
    }

    pub fn params(&self) -> &DdpgParams {
        &self.params
    }
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }
    pub fn critic(&self) -> &Mlp {
        &self.critic
    }
    pub fn actor_target(&self) -> &Mlp {
        &self.actor_target
    }
    pub fn critic_target(&self) -> &Mlp {
        &self.critic_target
    }
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// `μ(o)`, plus (when `explore`) N(0, σ²) noise from the agent's RNG, clipped to [−1, 1].
    pub fn act(&mut self, obs: &[f32], explore: bool) -> Result<Vec<f32>> {
        let mut a: Vec<f32> = self
            .actor
            .forward_vec(obs)?
            .iter()
            .map(|x| x.tanh())
            .collect();
        if explore {
            let noise = normals(&mut self.rng, a.len());
            add_exploration_noise(&mut a, &noise, self.params.noise_std as f32);
        }
        Ok(a)
    }

    fn critic_loss(&self, b: &ContinuousBatch) -> Result<Tensor> {
        Ok(self.critic_loss_and_q(b)?.0)
    }

    /// The critic loss and Q(s, a).
    fn critic_loss_and_q(&self, b: &ContinuousBatch) -> Result<(Tensor, Tensor)> {
        let a_next = self.actor_target.forward_frozen(&b.next_obs)?.tanh()?;
        let q_next = self
            .critic_target
            .forward_frozen(&Tensor::cat(&[&b.next_state, &a_next], 1)?)?;
        let not_done = (b.done.neg()? + 1.0)?;
        let y = (&b.reward + (not_done.mul(&q_next)? * self.params.gamma)?)?.detach();
        let q = self
            .critic
            .forward(&Tensor::cat(&[&b.state, &b.action], 1)?)?;
        Ok((half_mse(&q, &y)?, q))
    }

    fn actor_loss(&self, b: &ContinuousBatch) -> Result<Tensor> {
        let a = self.actor.forward(&b.obs)?.tanh()?;
        let q = self
            .critic
            .forward_frozen(&Tensor::cat(&[&b.state, &a], 1)?)?;
        Ok(q.mean_all()?.neg()?)
    }

    /// One DDPG step (see the module docs for the order).
    pub fn update(&mut self, batch: &ContinuousBatch) -> Result<DdpgLosses> {
        let (lq, q) = self.critic_loss_and_q(batch)?;
        let lpi = self.actor_loss(batch)?;
        // One backward pass over both losses: the critic is frozen inside the actor loss and
        // the target is detached, so each network gets exactly its own loss's gradient.
        let grads = (&lq + &lpi)?.backward()?;
        let grad_norm_critic = self.opt_critic.grad_norm(&grads)?;
        let grad_norm_actor = self.opt_actor.grad_norm(&grads)?;
        self.opt_critic.step(&grads)?;
        self.opt_actor.step(&grads)?;
        self.actor_target
            .soft_update_from(&self.actor, self.params.tau)?;
        self.critic_target
            .soft_update_from(&self.critic, self.params.tau)?;
        self.updates += 1;
        let (q_abs_mean, q_abs_max) = abs_mean_max(&q.flatten_all()?.to_vec1::<f32>()?);
        Ok(DdpgLosses {
            loss_q: scalar(&lq)?,
            loss_actor: scalar(&lpi)?,
            q_abs_mean,
            q_abs_max,
            grad_norm_critic,
            grad_norm_actor,
        })
    }

    /// Only the critic step (nothing else changes); returns the critic loss.
    #[doc(hidden)] // a test seam: tests/agents_ddpg.rs checks each loss's step on its own
    pub fn critic_step(&mut self, batch: &ContinuousBatch) -> Result<f64> {
        let l = self.critic_loss(batch)?;
        self.opt_critic.backward_step(&l)?;
        scalar(&l)
    }

    /// Only the actor step (critic and targets unchanged); returns the actor loss.
    #[doc(hidden)] // a test seam: tests/agents_ddpg.rs checks each loss's step on its own
    pub fn actor_step(&mut self, batch: &ContinuousBatch) -> Result<f64> {
        let l = self.actor_loss(batch)?;
        self.opt_actor.backward_step(&l)?;
        scalar(&l)
    }
}

impl Checkpoint for DdpgAgent {
    /// Everything needed to resume exactly ([`DDPG_LAYOUT`]).
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        DDPG_LAYOUT.export(
            SavedAgent {
                params: &self.params,
                nets: &[
                    &self.actor,
                    &self.critic,
                    &self.actor_target,
                    &self.critic_target,
                ],
                optimizers: &[&self.opt_actor, &self.opt_critic],
                scalars: &[],
                rng: &self.rng,
                counter: self.updates,
            },
            file,
        )
    }
    /// Restores [`DdpgAgent::export`]; the network shapes must match this agent's.
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        (self.rng, self.updates) = DDPG_LAYOUT.import(
            RestoredAgent {
                params: &self.params,
                same_shape: DdpgParams::same_shape,
                nets: &mut [
                    &mut self.actor,
                    &mut self.critic,
                    &mut self.actor_target,
                    &mut self.critic_target,
                ],
                optimizers: &mut [&mut self.opt_actor, &mut self.opt_critic],
                scalars: &mut [],
            },
            file,
        )?;
        Ok(())
    }
}

impl crate::agents::learner::Tier1Learner for DdpgAgent {
    fn reseed_exploration(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(
        &mut self,
        obs: &[f32],
        mode: crate::agents::learner::Mode,
        out: &mut [f32; crate::agents::learner::ACTION_DIM],
    ) -> Result<()> {
        let a = DdpgAgent::act(self, obs, mode == crate::agents::learner::Mode::Explore)?;
        if a.len() != out.len() {
            bail!("ddpg: action of length {}, expected {}", a.len(), out.len());
        }
        out.copy_from_slice(&a);
        Ok(())
    }

    /// Candle needs tensors: they are built from the slices here.
    fn update(
        &mut self,
        b: &crate::agents::fused::ContinuousSlices<'_>,
    ) -> Result<crate::agents::learner::Tier1Losses> {
        let batch = ContinuousBatch::from_slices(
            b.len(),
            b.state,
            b.obs,
            b.action,
            b.reward,
            b.next_state,
            b.next_obs,
            b.done,
        )?;
        Ok(DdpgAgent::update(self, &batch)?.into())
    }

    fn has_v(&self) -> bool {
        false
    }

    fn as_checkpoint(&self) -> &dyn Checkpoint {
        self
    }

    fn as_checkpoint_mut(&mut self) -> &mut dyn Checkpoint {
        self
    }
}
