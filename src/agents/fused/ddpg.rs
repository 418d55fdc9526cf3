//! [`FusedDdpg`]: the DDPG benchmark of [`crate::agents::ddpg::DdpgAgent`] on the fused
//! backend. Same construction (actor, critic, actor target, critic target drawn in that
//! order; targets copies), critic loss `½·mean((Q(s,a) − sg[r + γ(1−done)·Q̄(s', μ̄(o'))])²)`
//! and actor loss `−mean(Q(s, μ(o)))` (critic frozen: only the gradient w.r.t. its action
//! inputs is formed) at the pre-step parameters, then the critic and actor Adam steps and
//! the two soft target updates. The critic's first-layer product over the state columns
//! is computed once for its `[s, a]` and `[s, μ(o)]` passes and its weights transposed
//! once for both backward passes (bit-identical, see [`FusedMlp::first_layer_splits`]).
//! Checkpoints use the candle agent's keys.

#![allow(clippy::needless_range_loop)] // row/column index arithmetic mirrors the formulas

use rand_chacha::ChaCha8Rng;

use rand::SeedableRng;

use super::adam::FusedAdam;
use super::linear::{BackScratch, FusedMlp, InputGrad, MlpCache, WeightsT};
use super::{
    concat_rows, half_mse_grad_scale, half_mse_value, mean_value, td_target, with_continuous,
    ContinuousSlices,
};
use crate::agents::ckpt::{Checkpoint, RestoredAgent, SavedAgent, TensorFile, DDPG_LAYOUT};
use crate::agents::ddpg::{add_exploration_noise, DdpgLosses, DdpgNets, DdpgParams};
use crate::agents::replay::ContinuousBatch;
use crate::agents::Result;
use crate::agents::{abs_mean_max, fill_normals, global_norm};

/// Preallocated buffers of one update (`B` rows; `[B, A]`: one value per row and action
/// component).
#[derive(Debug, Clone, Default)]
struct Work {
    batch: usize,
    /// The target actor on `o'` (before the tanh), `μ̄(o')` `[B, A]`, `[s', μ̄(o')]`, and
    /// the target critic on it.
    actor_next: MlpCache,
    next_action: Vec<f32>,
    next_state_action: Vec<f32>,
    q_next: MlpCache,
    /// `[s, a]` and the critic on it.
    state_action: Vec<f32>,
    q: MlpCache,
    /// The actor on `o` (before the tanh) and `μ(o)`, `[B, A]`.
    actor: MlpCache,
    policy_action: Vec<f32>,
    /// `[s, μ(o)]`, only where the critic's first layer does not split.
    state_policy_action: Vec<f32>,
    /// The critic on `[s, μ(o)]`.
    q_policy: MlpCache,
    /// `s·W₀[..S]` of the critic, shared by its `[s, a]` and `[s, μ(o)]` passes.
    critic_lead: Vec<f32>,
    /// The critic's transposed weights, shared by its two backward passes.
    critic_t: WeightsT,
    /// `Q(s, a) − y` `[B]`, `∂L_Q/∂Q(s, a)` `[B]`, `∂L_π/∂Q(s, μ(o))` `[B]`.
    q_error: Vec<f32>,
    d_q: Vec<f32>,
    d_q_policy: Vec<f32>,
    /// `∂L_π/∂μ(o)` `[B, A]` and `∂L_π/∂(actor output)` `[B, A]`.
    d_action: Vec<f32>,
    d_actor_out: Vec<f32>,
    scratch: BackScratch,
}

/// DDPG learner of one UAV (fused backend).
#[derive(Debug, Clone)]
pub struct FusedDdpg {
    params: DdpgParams,
    actor: FusedMlp,
    critic: FusedMlp,
    actor_target: FusedMlp,
    critic_target: FusedMlp,
    opt_actor: FusedAdam,
    opt_critic: FusedAdam,
    rng: ChaCha8Rng,
    updates: u64,
    g_actor: Vec<f32>,
    g_critic: Vec<f32>,
    work: Work,
}

impl FusedDdpg {
    /// Same networks and RNG stream as `DdpgAgent::new(params, seed)`.
    pub fn new(params: DdpgParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let DdpgNets {
            actor,
            critic,
            actor_target,
            critic_target,
        } = DdpgNets::<FusedMlp>::build(&params, &mut rng)?;
        let opt_actor = FusedAdam::new(actor.named_shapes(), params.lr);
        let opt_critic = FusedAdam::new(critic.named_shapes(), params.lr);
        let (g_actor, g_critic) = (
            vec![0.0; actor.num_params()],
            vec![0.0; critic.num_params()],
        );
        let mut agent = Self {
            params,
            actor,
            critic,
            actor_target,
            critic_target,
            opt_actor,
            opt_critic,
            rng,
            updates: 0,
            g_actor,
            g_critic,
            work: Work::default(),
        };
        agent.ensure_work(agent.params.batch.max(1));
        Ok(agent)
    }

    fn ensure_work(&mut self, b: usize) {
        if self.work.batch == b {
            return;
        }
        let (s, a) = (self.params.state_dim, self.params.act_dim);
        self.work = Work {
            batch: b,
            actor_next: self.actor_target.cache(b),
            next_action: vec![0.0; b * a],
            next_state_action: vec![0.0; b * (s + a)],
            q_next: self.critic_target.cache(b),
            state_action: vec![0.0; b * (s + a)],
            q: self.critic.cache(b),
            actor: self.actor.cache(b),
            policy_action: vec![0.0; b * a],
            state_policy_action: vec![0.0; b * (s + a)],
            q_policy: self.critic.cache(b),
            critic_lead: vec![0.0; b * self.critic.sizes()[1]],
            critic_t: WeightsT::default(),
            q_error: vec![0.0; b],
            d_q: vec![0.0; b],
            d_q_policy: vec![0.0; b],
            d_action: vec![0.0; b * a],
            d_actor_out: vec![0.0; b * a],
            scratch: BackScratch::for_nets(&[&self.actor, &self.critic], b),
        };
    }

    pub fn params(&self) -> &DdpgParams {
        &self.params
    }
    pub fn actor(&self) -> &FusedMlp {
        &self.actor
    }
    pub fn critic(&self) -> &FusedMlp {
        &self.critic
    }
    pub fn actor_target(&self) -> &FusedMlp {
        &self.actor_target
    }
    pub fn critic_target(&self) -> &FusedMlp {
        &self.critic_target
    }
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Gradients of the last update per parameter name (actor, then critic).
    #[doc(hidden)] // for the backend gate (tests/fused_gate.rs)
    pub fn last_grads(&self) -> Vec<(String, &[f32])> {
        let mut out = self.actor.split_named(&self.g_actor);
        out.extend(self.critic.split_named(&self.g_critic));
        out
    }

    /// `μ(o)` into `out` (length `act_dim`), plus (when `explore`) N(0, σ²) noise from the
    /// agent's RNG, clipped to [−1, 1]; no allocation.
    pub fn act_into(&mut self, obs: &[f32], explore: bool, out: &mut [f32]) -> Result<()> {
        self.actor.forward_into(obs, out)?;
        for x in out.iter_mut() {
            *x = x.tanh();
        }
        if explore {
            let sigma = self.params.noise_std as f32;
            let mut on_stack = [0.0f32; 64];
            let mut on_heap;
            let noise: &mut [f32] = if out.len() <= on_stack.len() {
                &mut on_stack[..out.len()]
            } else {
                on_heap = vec![0.0; out.len()];
                &mut on_heap
            };
            fill_normals(&mut self.rng, noise);
            add_exploration_noise(out, noise, sigma);
        }
        Ok(())
    }

    /// As `DdpgAgent::act`.
    pub fn act(&mut self, obs: &[f32], explore: bool) -> Result<Vec<f32>> {
        let mut out = vec![0.0; self.params.act_dim];
        self.act_into(obs, explore, &mut out)?;
        Ok(out)
    }

    /// One DDPG step on a replay batch.
    pub fn update(&mut self, batch: &ContinuousBatch) -> Result<DdpgLosses> {
        with_continuous(batch, |s| self.update_slices(&s))
    }

    /// [`FusedDdpg::update`] on plain slices (same result).
    pub fn update_slices(&mut self, bt: &ContinuousSlices<'_>) -> Result<DdpgLosses> {
        let (s, o, a) = (
            self.params.state_dim,
            self.params.obs_dim,
            self.params.act_dim,
        );
        bt.check(s, o, a)?;
        let b = bt.len();
        self.ensure_work(b);
        let gamma = self.params.gamma as f32;
        let w = &mut self.work;

        // critic loss
        self.actor_target
            .forward_batch(bt.next_obs, b, &mut w.actor_next);
        for (d, &z) in w.next_action.iter_mut().zip(w.actor_next.output()) {
            *d = z.tanh();
        }
        concat_rows(
            &mut w.next_state_action,
            bt.next_state,
            s,
            &w.next_action,
            a,
        );
        self.critic_target
            .forward_batch(&w.next_state_action, b, &mut w.q_next);
        concat_rows(&mut w.state_action, bt.state, s, bt.action, a);
        // Q(s, a) and Q(s, μ(o)) share the state part of the critic's first layer
        let split = self.critic.first_layer_splits(b, s);
        if split {
            self.critic
                .first_layer_lead(bt.state, s, s, b, &mut w.critic_lead);
            self.critic
                .forward_batch_from_lead(&w.critic_lead, bt.action, b, &mut w.q);
        } else {
            self.critic.forward_batch(&w.state_action, b, &mut w.q);
        }
        {
            let (qn, q) = (w.q_next.output(), w.q.output());
            for r in 0..b {
                w.q_error[r] = q[r] - td_target(bt.reward[r], bt.done[r], qn[r], gamma);
            }
        }
        let loss_q = half_mse_value(&w.q_error);

        // actor loss −mean(Q(s, tanh(actor(o))))
        self.actor.forward_batch(bt.obs, b, &mut w.actor);
        for (d, &z) in w.policy_action.iter_mut().zip(w.actor.output()) {
            *d = z.tanh();
        }
        if split {
            self.critic.forward_batch_from_lead(
                &w.critic_lead,
                &w.policy_action,
                b,
                &mut w.q_policy,
            );
        } else {
            concat_rows(&mut w.state_policy_action, bt.state, s, &w.policy_action, a);
            self.critic
                .forward_batch(&w.state_policy_action, b, &mut w.q_policy);
        }
        let loss_actor = -mean_value(w.q_policy.output());

        // gradients at the pre-step parameters
        let c = half_mse_grad_scale(b);
        for r in 0..b {
            w.d_q[r] = (w.q_error[r] * c) * 2.0 + 0.0;
        }
        self.critic.transpose_weights(&mut w.critic_t);
        self.critic.backward_transposed(
            &w.state_action,
            &w.q,
            &w.d_q,
            &mut w.scratch,
            &w.critic_t,
            Some(&mut self.g_critic),
            None,
        );
        // ∂L_π/∂Q(s, μ(o)) = −1/B
        let d_q_policy = (0.0f32 - 1.0) * (1.0 / b as f64) as f32 + 0.0;
        w.d_q_policy.fill(d_q_policy);
        self.critic.backward_transposed(
            &[],
            &w.q_policy,
            &w.d_q_policy,
            &mut w.scratch,
            &w.critic_t,
            None,
            Some(InputGrad {
                first_col: s,
                out: &mut w.d_action,
            }),
        );
        // μ(o) = tanh(z): ∂L/∂z = ∂L/∂μ·(1 − μ²), in candle's order −(∂L/∂μ·(μ² − 1))
        for ((d_out, &d_action), &mu) in w
            .d_actor_out
            .iter_mut()
            .zip(&w.d_action)
            .zip(&w.policy_action)
        {
            *d_out = 0.0 - d_action * ((mu * mu) * 1.0 + -1.0);
        }
        self.actor.backward(
            bt.obs,
            &w.actor,
            &w.d_actor_out,
            &mut w.scratch,
            Some(&mut self.g_actor),
            None,
        );

        let (q_abs_mean, q_abs_max) = abs_mean_max(w.q.output());
        let grad_norm_critic = global_norm([self.g_critic.as_slice()]);
        let grad_norm_actor = global_norm([self.g_actor.as_slice()]);
        // steps, then the soft target updates
        self.opt_critic
            .step(self.critic.params_mut(), &self.g_critic)?;
        self.opt_actor
            .step(self.actor.params_mut(), &self.g_actor)?;
        self.actor_target
            .soft_update_from(&self.actor, self.params.tau)?;
        self.critic_target
            .soft_update_from(&self.critic, self.params.tau)?;
        self.updates += 1;
        Ok(DdpgLosses {
            loss_q,
            loss_actor,
            q_abs_mean,
            q_abs_max,
            grad_norm_critic,
            grad_norm_actor,
        })
    }
}

impl Checkpoint for FusedDdpg {
    /// Same keys and metadata as `DdpgAgent::export` ([`DDPG_LAYOUT`]).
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
    /// Restores a checkpoint written by either backend.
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

impl crate::agents::learner::Tier1Learner for FusedDdpg {
    fn reseed_exploration(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(
        &mut self,
        obs: &[f32],
        mode: crate::agents::learner::Mode,
        out: &mut [f32; crate::agents::learner::ACTION_DIM],
    ) -> Result<()> {
        self.act_into(obs, mode == crate::agents::learner::Mode::Explore, out)
    }

    fn update(
        &mut self,
        batch: &crate::agents::fused::ContinuousSlices<'_>,
    ) -> Result<crate::agents::learner::Tier1Losses> {
        Ok(self.update_slices(batch)?.into())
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
