//! Tier-2 DQN (MODEL.md §9; paper `loss: Q`): an evaluate Q-net and a target Q-net
//! (obs → hidden → n_actions), loss `½·mean((Q(o,a) − sg[r + γ(1−done)·maxₐ' Q̄(o',a')])²)`,
//! Adam with a settable learning rate (decayed per episode by the caller), and a hard target
//! copy after every `target_sync`-th gradient step. Exploration (ε-greedy over the
//! association procedure) is the caller's business; the agent's RNG is available for it
//! through [`DqnAgent::rng_mut`] so that it is checkpointed with the agent.

use crate::agents::ckpt::check_agent_header;
use anyhow::bail;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::adam::Adam;
use super::ckpt::{get_rng, put_rng, Checkpoint, TensorFile};
use super::mlp::Mlp;
use super::replay::DqnBatch;
use super::{half_mse, scalar, Result};

/// DQN hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DqnParams {
    pub obs_dim: usize,
    pub n_actions: usize,
    pub hidden: Vec<usize>,
    pub gamma: f64,
    /// Hard target copy every this many gradient steps (0 = never after construction).
    pub target_sync: u64,
    pub batch: usize,
    /// Initial Adam learning rate (see [`DqnAgent::set_lr`]).
    pub lr: f64,
}

impl DqnParams {
    /// Rejects sizes no agent can be built with (both backends).
    pub fn validate(&self) -> Result<()> {
        if self.n_actions == 0 || self.obs_dim == 0 {
            bail!("dqn: zero dimension in {self:?}");
        }
        Ok(())
    }

    /// Same network shapes (what a checkpoint must match).
    pub fn same_shape(&self, other: &Self) -> bool {
        (self.obs_dim, self.n_actions, &self.hidden)
            == (other.obs_dim, other.n_actions, &other.hidden)
    }

    /// MODEL.md §9 defaults: hidden [256, 256, 256], γ 0.99, sync 100, batch 128, lr 0.01.
    pub fn paper(obs_dim: usize, n_actions: usize) -> Self {
        Self {
            obs_dim,
            n_actions,
            hidden: vec![256, 256, 256],
            gamma: 0.99,
            target_sync: 100,
            batch: 128,
            lr: 0.01,
        }
    }
}

/// The evaluate/target Q-network pair of one UAV.
#[derive(Debug)]
pub struct DqnAgent {
    params: DqnParams,
    eval: Mlp,
    target: Mlp,
    opt: Adam,
    rng: ChaCha8Rng,
    grad_steps: u64,
}

impl DqnAgent {
    /// Builds the evaluate net from a ChaCha8 stream seeded with `seed`; the target starts
    /// as a copy of it.
    pub fn new(params: DqnParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let eval = Mlp::new(
            "q_eval",
            params.obs_dim,
            &params.hidden,
            params.n_actions,
            &mut rng,
        )?;
        let target = Mlp::new(
            "q_target",
            params.obs_dim,
            &params.hidden,
            params.n_actions,
            &mut rng,
        )?;
        target.copy_from(&eval)?;
        let opt = Adam::new(eval.named_vars(), params.lr);
        Ok(Self {
            params,
            eval,
            target,
            opt,
            rng,
            grad_steps: 0,
        })
    }

    pub fn params(&self) -> &DqnParams {
        &self.params
    }
    pub fn eval_net(&self) -> &Mlp {
        &self.eval
    }
    pub fn target_net(&self) -> &Mlp {
        &self.target
    }
    /// Gradient steps taken so far.
    pub fn grad_steps(&self) -> u64 {
        self.grad_steps
    }
    pub fn lr(&self) -> f64 {
        self.opt.lr()
    }
    /// Sets the Adam learning rate (Adam moments are kept).
    pub fn set_lr(&mut self, lr: f64) {
        self.opt.set_lr(lr);
    }
    /// The agent's RNG (for ε-greedy exploration by the caller).
    pub fn rng_mut(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Evaluate-net Q-vector for one observation.
    pub fn q_values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        self.eval.forward_vec(obs)
    }

    /// Index of the largest Q-value (first one on ties).
    pub fn greedy(&self, obs: &[f32]) -> Result<usize> {
        let q = self.q_values(obs)?;
        let mut best = 0;
        for (i, &v) in q.iter().enumerate() {
            if v > q[best] {
                best = i;
            }
        }
        Ok(best)
    }

    /// One gradient step; returns the loss before the step. The target is hard-copied from
    /// the evaluate net after every `target_sync`-th step.
    pub fn update(&mut self, batch: &DqnBatch) -> Result<f64> {
        let q_next = self
            .target
            .forward_frozen(&batch.next_obs)?
            .max_keepdim(1)?;
        let not_done = (batch.done.neg()? + 1.0)?;
        let y = (&batch.reward + (not_done.mul(&q_next)? * self.params.gamma)?)?.detach();
        let q = self.eval.forward(&batch.obs)?.gather(&batch.action, 1)?;
        let loss = half_mse(&q, &y)?;
        self.opt.backward_step(&loss)?;
        self.grad_steps += 1;
        if self.params.target_sync > 0 && self.grad_steps % self.params.target_sync == 0 {
            self.target.copy_from(&self.eval)?;
        }
        scalar(&loss)
    }
}

impl Checkpoint for DqnAgent {
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        file.set_meta("kind", "dqn");
        file.set_meta("params", serde_json::to_string(&self.params)?);
        self.eval.export(file)?;
        self.target.export(file)?;
        self.opt.export("opt.q", file)?;
        put_rng(file, "rng", &self.rng)?;
        file.set_meta("grad_steps", self.grad_steps.to_string());
        Ok(())
    }
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        check_agent_header(file, "dqn", &self.params, DqnParams::same_shape)?;
        self.eval.import(file)?;
        self.target.import(file)?;
        self.opt.import("opt.q", file)?;
        self.rng = get_rng(file, "rng")?;
        self.grad_steps = file.meta_parse("grad_steps")?;
        Ok(())
    }
}
