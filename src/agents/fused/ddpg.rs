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

use crate::agents::ckpt::check_agent_header;
use rand_chacha::ChaCha8Rng;

use rand::SeedableRng;

use super::adam::FusedAdam;
use super::linear::{BackScratch, FusedMlp, InputGrad, MlpCache, WeightsT};
use super::{
    concat_rows, fill_normals, half_mse_grad_scale, half_mse_value, mean_value, td_target,
    with_continuous, ContinuousSlices,
};
use crate::agents::ckpt::{get_rng, put_rng, Checkpoint, TensorFile};
use crate::agents::ddpg::{DdpgLosses, DdpgParams};
use crate::agents::replay::ContinuousBatch;
use crate::agents::Result;
use crate::agents::{abs_mean_max, global_norm};

#[derive(Debug, Clone, Default)]
struct Work {
    batch: usize,
    actor_next: MlpCache,
    a_next: Vec<f32>,
    sa_next: Vec<f32>,
    q_next: MlpCache,
    sa: Vec<f32>,
    q: MlpCache,
    actor: MlpCache,
    act: Vec<f32>,
    /// `[s, μ(o)]`, only where the critic's first layer does not split.
    sa_pi: Vec<f32>,
    q_pi: MlpCache,
    /// `s·W₀[..S]` of the critic, shared by its `[s, a]` and `[s, μ(o)]` passes.
    critic_lead: Vec<f32>,
    /// The critic's transposed weights, shared by its two backward passes.
    critic_t: WeightsT,
    diff: Vec<f32>,
    g_q: Vec<f32>,
    g_q_pi: Vec<f32>,
    da: Vec<f32>,
    g_actor: Vec<f32>,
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
        let (o, s, a, h) = (
            params.obs_dim,
            params.state_dim,
            params.act_dim,
            &params.hidden,
        );
        let actor = FusedMlp::new("actor", o, h, a, &mut rng)?;
        let critic = FusedMlp::new("critic", s + a, h, 1, &mut rng)?;
        let mut actor_target = FusedMlp::new("actor_target", o, h, a, &mut rng)?;
        let mut critic_target = FusedMlp::new("critic_target", s + a, h, 1, &mut rng)?;
        actor_target.copy_from(&actor)?;
        critic_target.copy_from(&critic)?;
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
            a_next: vec![0.0; b * a],
            sa_next: vec![0.0; b * (s + a)],
            q_next: self.critic_target.cache(b),
            sa: vec![0.0; b * (s + a)],
            q: self.critic.cache(b),
            actor: self.actor.cache(b),
            act: vec![0.0; b * a],
            sa_pi: vec![0.0; b * (s + a)],
            q_pi: self.critic.cache(b),
            critic_lead: vec![0.0; b * self.critic.sizes()[1]],
            critic_t: WeightsT::default(),
            diff: vec![0.0; b],
            g_q: vec![0.0; b],
            g_q_pi: vec![0.0; b],
            da: vec![0.0; b * a],
            g_actor: vec![0.0; b * a],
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
    pub fn rng_mut(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Sets the learning rate of both optimisers (moments kept).
    pub fn set_lr(&mut self, lr: f64) {
        self.opt_actor.set_lr(lr);
        self.opt_critic.set_lr(lr);
    }

    /// Gradients of the last update per parameter name (actor, then critic).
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
            let mut noise = [0.0f32; 64];
            if out.len() <= noise.len() {
                let n = &mut noise[..out.len()];
                fill_normals(&mut self.rng, n);
                for (x, e) in out.iter_mut().zip(n.iter()) {
                    *x = (*x + sigma * e).clamp(-1.0, 1.0);
                }
            } else {
                let mut n = vec![0.0; out.len()];
                fill_normals(&mut self.rng, &mut n);
                for (x, e) in out.iter_mut().zip(n) {
                    *x = (*x + sigma * e).clamp(-1.0, 1.0);
                }
            }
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
        for (d, &z) in w.a_next.iter_mut().zip(w.actor_next.output()) {
            *d = z.tanh();
        }
        concat_rows(&mut w.sa_next, bt.next_state, s, &w.a_next, a);
        self.critic_target
            .forward_batch(&w.sa_next, b, &mut w.q_next);
        concat_rows(&mut w.sa, bt.state, s, bt.action, a);
        // Q(s, a) and Q(s, μ(o)) share the state part of the critic's first layer
        let split = self.critic.first_layer_splits(b, s);
        if split {
            self.critic
                .first_layer_lead(bt.state, s, s, b, &mut w.critic_lead);
            self.critic
                .forward_batch_from_lead(&w.critic_lead, bt.action, b, &mut w.q);
        } else {
            self.critic.forward_batch(&w.sa, b, &mut w.q);
        }
        {
            let (qn, q) = (w.q_next.output(), w.q.output());
            for r in 0..b {
                w.diff[r] = q[r] - td_target(bt.reward[r], bt.done[r], qn[r], gamma);
            }
        }
        let loss_q = half_mse_value(&w.diff);

        // actor loss −mean(Q(s, tanh(actor(o))))
        self.actor.forward_batch(bt.obs, b, &mut w.actor);
        for (d, &z) in w.act.iter_mut().zip(w.actor.output()) {
            *d = z.tanh();
        }
        if split {
            self.critic
                .forward_batch_from_lead(&w.critic_lead, &w.act, b, &mut w.q_pi);
        } else {
            concat_rows(&mut w.sa_pi, bt.state, s, &w.act, a);
            self.critic.forward_batch(&w.sa_pi, b, &mut w.q_pi);
        }
        let loss_actor = -mean_value(w.q_pi.output());

        // gradients at the pre-step parameters
        let c = half_mse_grad_scale(b);
        for r in 0..b {
            w.g_q[r] = (w.diff[r] * c) * 2.0 + 0.0;
        }
        self.critic.transpose_weights(&mut w.critic_t);
        self.critic.backward_transposed(
            &w.sa,
            &w.q,
            &w.g_q,
            &mut w.scratch,
            &w.critic_t,
            Some(&mut self.g_critic),
            None,
        );
        let gq = (0.0f32 - 1.0) * (1.0 / b as f64) as f32 + 0.0;
        w.g_q_pi.fill(gq);
        self.critic.backward_transposed(
            &[],
            &w.q_pi,
            &w.g_q_pi,
            &mut w.scratch,
            &w.critic_t,
            None,
            Some(InputGrad {
                first_col: s,
                out: &mut w.da,
            }),
        );
        for ((g, &da), &y) in w.g_actor.iter_mut().zip(&w.da).zip(&w.act) {
            *g = 0.0 - da * ((y * y) * 1.0 + -1.0);
        }
        self.actor.backward(
            bt.obs,
            &w.actor,
            &w.g_actor,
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
    /// Same keys and metadata as `DdpgAgent::export`.
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        file.set_meta("kind", "ddpg");
        file.set_meta("params", serde_json::to_string(&self.params)?);
        for net in [
            &self.actor,
            &self.critic,
            &self.actor_target,
            &self.critic_target,
        ] {
            net.export(file)?;
        }
        self.opt_actor.export("opt.actor", file)?;
        self.opt_critic.export("opt.critic", file)?;
        put_rng(file, "rng", &self.rng)?;
        file.set_meta("updates", self.updates.to_string());
        Ok(())
    }
    /// Restores a checkpoint written by either backend.
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        check_agent_header(file, "ddpg", &self.params, DdpgParams::same_shape)?;
        for net in [
            &mut self.actor,
            &mut self.critic,
            &mut self.actor_target,
            &mut self.critic_target,
        ] {
            net.import(file)?;
        }
        self.opt_actor.import("opt.actor", file)?;
        self.opt_critic.import("opt.critic", file)?;
        self.rng = get_rng(file, "rng")?;
        self.updates = file.meta_parse("updates")?;
        Ok(())
    }
}

impl crate::agents::learner::Tier1Learner for FusedDdpg {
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
