//! Tier-2 DQN (MODEL.md §9; paper `loss: Q`): an evaluate Q-net and a target Q-net
//! (obs → hidden → n_actions), loss `½·mean((Q(o,a) − sg[r + γ(1−done)·maxₐ' Q̄(o',a')])²)`,
//! Adam with a settable learning rate (decayed per episode by the caller), and a hard target
//! copy after every `target_sync`-th gradient step. Exploration (ε-greedy over the
//! association procedure) is the caller's business: the trainer draws it from its own
//! checkpointed RNG stream; the agent's RNG seeds the networks and nothing else.
//!
//! Stabilisers ([`DqnStability`], all off in the paper's method):
//! * **Huber loss** `mean(huber_δ(Q(o,a) − y))`: its gradient `clamp(Q − y, −δ, δ)/B` is
//!   obtained as the `½·MSE` gradient against `y' = Q − clamp(Q − y, −δ, δ)`.
//! * **Double DQN** (van Hasselt et al. 2016): `y = r + γ(1−done)·Q̄(o', argmaxₐ' Q(o',a'))`.
//! * **Target restricted to valid actions**: when a batch carries `next_valid`, the max (or
//!   the double-DQN argmax) runs only over the actions valid at `o'`, and a row with none
//!   valid bootstraps 0.
//! * **Gradient-norm clipping**: every gradient scaled by `c/(‖g‖ + 1e−6)` when the global
//!   norm `‖g‖` exceeds `c`, before the Adam step.
//!
//! Every update also records [`DqnStats`] (loss, pre-clip gradient norm, |Q(o,a)| over the
//! batch) for the training diagnostics.

use anyhow::bail;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::adam::Adam;
use super::ckpt::{Checkpoint, RestoredAgent, SavedAgent, TensorFile, DQN_LAYOUT};
use super::mlp::{Mlp, NetBuild};
use super::replay::DqnBatch;
use super::{abs_mean_max, clip_factor, global_norm, half_mse, huber_target, huber_value};
use super::{scalar, Result, DEVICE};
use candle_core::Tensor;

/// Optional stabilisers of the DQN update (module docs); the default is the paper's method.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DqnStability {
    /// Huber threshold δ on the TD error (`None`: ½·MSE).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub huber_delta: Option<f64>,
    /// Global gradient-norm limit (`None`: no clipping).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grad_clip_norm: Option<f64>,
    /// Double-DQN target.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub double: bool,
}

impl DqnStability {
    /// Whether every stabiliser is off (the paper's update).
    pub fn is_paper(&self) -> bool {
        *self == Self::default()
    }
}

/// `Q̄(o', a*)` of one row: `a*` maximises `pick` (the target row itself, or the evaluate
/// net's row for double DQN) over the actions `valid` allows (all when `None`; the first
/// on ties, as candle's max and argmax); 0 when no action is valid.
pub(crate) fn next_value(target: &[f32], pick: Option<&[f32]>, valid: Option<&[f32]>) -> f32 {
    let pick = pick.unwrap_or(target);
    let mut best: Option<usize> = None;
    for (j, &v) in pick.iter().enumerate() {
        if valid.is_some_and(|m| m[j] == 0.0) {
            continue;
        }
        // candle's rule: a later value replaces the best only if `best < value`
        if best.is_none_or(|b| pick[b] < v) {
            best = Some(j);
        }
    }
    best.map_or(0.0, |b| target[b])
}

/// Index of the largest Q-value, the first one on ties (both backends' `greedy`).
pub(crate) fn argmax_first(q: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in q.iter().enumerate() {
        if v > q[best] {
            best = i;
        }
    }
    best
}

/// What one DQN update measured (before its step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqnStats {
    /// The loss: ½·MSE, or the mean Huber loss.
    pub loss: f64,
    /// Global norm of the gradient before clipping.
    pub grad_norm: f64,
    /// Mean and max of |Q(o, a)| over the batch's taken actions.
    pub q_abs_mean: f64,
    pub q_abs_max: f64,
}

impl Default for DqnStats {
    fn default() -> Self {
        Self {
            loss: f64::NAN,
            grad_norm: f64::NAN,
            q_abs_mean: f64::NAN,
            q_abs_max: f64::NAN,
        }
    }
}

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
    /// Stabilisers (absent from a checkpoint's metadata when all are off).
    #[serde(default, skip_serializing_if = "DqnStability::is_paper")]
    pub stability: DqnStability,
}

impl DqnParams {
    /// Rejects sizes no agent can be built with (both backends).
    pub fn validate(&self) -> Result<()> {
        if self.n_actions == 0 || self.obs_dim == 0 {
            bail!("dqn: zero dimension in {self:?}");
        }
        let st = &self.stability;
        if st.huber_delta.is_some_and(|d| !(d > 0.0 && d.is_finite())) {
            bail!("dqn: the Huber threshold must be positive and finite ({st:?})");
        }
        if st
            .grad_clip_norm
            .is_some_and(|c| !(c > 0.0 && c.is_finite()))
        {
            bail!("dqn: the gradient-norm limit must be positive and finite ({st:?})");
        }
        Ok(())
    }

    /// Same network shapes (what a checkpoint must match).
    pub fn same_shape(&self, other: &Self) -> bool {
        (self.obs_dim, self.n_actions, &self.hidden)
            == (other.obs_dim, other.n_actions, &other.hidden)
    }
}

/// DQN's evaluate net `o → n_actions` and its target (drawn, then set to a copy), in this
/// order from the agent's stream (both backends).
pub(crate) fn build_dqn_nets<N: NetBuild>(p: &DqnParams, rng: &mut ChaCha8Rng) -> Result<(N, N)> {
    let eval = N::build("q_eval", p.obs_dim, &p.hidden, p.n_actions, rng)?;
    let mut target = N::build("q_target", p.obs_dim, &p.hidden, p.n_actions, rng)?;
    target.copy_params(&eval)?;
    Ok((eval, target))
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
    last: DqnStats,
}

impl DqnAgent {
    /// Builds the evaluate net from a ChaCha8 stream seeded with `seed`; the target starts
    /// as a copy of it.
    pub fn new(params: DqnParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (eval, target) = build_dqn_nets::<Mlp>(&params, &mut rng)?;
        let opt = Adam::new(eval.named_vars(), params.lr);
        Ok(Self {
            params,
            eval,
            target,
            opt,
            rng,
            grad_steps: 0,
            last: DqnStats::default(),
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
    /// What the last update measured (NaN before the first).
    pub fn last_stats(&self) -> DqnStats {
        self.last
    }
    pub fn lr(&self) -> f64 {
        self.opt.lr()
    }
    /// Sets the Adam learning rate (Adam moments are kept).
    pub fn set_lr(&mut self, lr: f64) {
        self.opt.set_lr(lr);
    }
    /// The agent's RNG: no update draws from it (ε-greedy exploration is the trainer's,
    /// from its own stream); it is checkpointed with the agent.
    #[doc(hidden)] // for the checkpoint tests, which check that it round-trips
    pub fn rng_mut(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Evaluate-net Q-vector for one observation.
    pub fn q_values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        self.eval.forward_vec(obs)
    }

    /// Index of the largest Q-value (first one on ties).
    pub fn greedy(&self, obs: &[f32]) -> Result<usize> {
        Ok(argmax_first(&self.q_values(obs)?))
    }

    /// One gradient step; returns the loss before the step. The target is hard-copied from
    /// the evaluate net after every `target_sync`-th step.
    pub fn update(&mut self, batch: &DqnBatch) -> Result<f64> {
        let st = self.params.stability;
        let next_target = self.target.forward_frozen(&batch.next_obs)?;
        let q_next = if let Some(valid) = &batch.next_valid {
            let na = self.params.n_actions;
            let valid = valid.flatten_all()?.to_vec1::<f32>()?;
            let target = next_target.flatten_all()?.to_vec1::<f32>()?;
            let pick = match st.double {
                true => Some(
                    self.eval
                        .forward_frozen(&batch.next_obs)?
                        .flatten_all()?
                        .to_vec1::<f32>()?,
                ),
                false => None,
            };
            let b = batch.len();
            let rows = |x: &[f32], i: usize| x[i * na..(i + 1) * na].to_vec();
            let v: Vec<f32> = (0..b)
                .map(|i| {
                    next_value(
                        &rows(&target, i),
                        pick.as_ref().map(|p| rows(p, i)).as_deref(),
                        Some(&valid[i * na..(i + 1) * na]),
                    )
                })
                .collect();
            Tensor::from_slice(&v, (b, 1), &DEVICE)?
        } else if st.double {
            let pick = self
                .eval
                .forward_frozen(&batch.next_obs)?
                .argmax_keepdim(1)?;
            next_target.gather(&pick, 1)?
        } else {
            next_target.max_keepdim(1)?
        };
        let not_done = (batch.done.neg()? + 1.0)?;
        let y = (&batch.reward + (not_done.mul(&q_next)? * self.params.gamma)?)?.detach();
        let q = self.eval.forward(&batch.obs)?.gather(&batch.action, 1)?;
        let q_taken = q.flatten_all()?.to_vec1::<f32>()?;
        let (y, huber_loss) = match st.huber_delta {
            None => (y, None),
            Some(delta) => {
                let delta = delta as f32;
                let y = y.flatten_all()?.to_vec1::<f32>()?;
                let diff: Vec<f32> = q_taken.iter().zip(&y).map(|(q, y)| q - y).collect();
                let clipped: Vec<f32> = q_taken
                    .iter()
                    .zip(&y)
                    .map(|(&q, &y)| huber_target(q, y, delta))
                    .collect();
                let clipped = Tensor::from_slice(&clipped, (y.len(), 1), &DEVICE)?;
                (clipped, Some(huber_value(&diff, delta)))
            }
        };
        let loss = half_mse(&q, &y)?;
        let store = loss.backward()?;
        let mut grads = Vec::with_capacity(self.opt.vars().len());
        for v in self.opt.vars() {
            let Some(g) = store.get(v.as_tensor()) else {
                bail!("dqn: no gradient for a parameter");
            };
            grads.push((g.dims().to_vec(), g.flatten_all()?.to_vec1::<f32>()?));
        }
        let grad_norm = global_norm(grads.iter().map(|(_, g)| g.as_slice()));
        if let Some(c) = clip_factor(grad_norm, st.grad_clip_norm) {
            for (_, g) in &mut grads {
                g.iter_mut().for_each(|x| *x *= c);
            }
        }
        let grads = grads
            .iter()
            .map(|(shape, g)| Tensor::from_slice(g, shape.as_slice(), &DEVICE))
            .collect::<candle_core::Result<Vec<_>>>()?;
        self.opt.step_with(&grads)?;
        self.grad_steps += 1;
        if self.params.target_sync > 0 && self.grad_steps % self.params.target_sync == 0 {
            self.target.copy_from(&self.eval)?;
        }
        let (q_abs_mean, q_abs_max) = abs_mean_max(&q_taken);
        self.last = DqnStats {
            loss: match huber_loss {
                Some(l) => l,
                None => scalar(&loss)?,
            },
            grad_norm,
            q_abs_mean,
            q_abs_max,
        };
        Ok(self.last.loss)
    }
}

impl Checkpoint for DqnAgent {
    /// Everything needed to resume exactly ([`DQN_LAYOUT`]).
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        DQN_LAYOUT.export(
            SavedAgent {
                params: &self.params,
                nets: &[&self.eval, &self.target],
                optimizers: &[&self.opt],
                scalars: &[],
                rng: &self.rng,
                counter: self.grad_steps,
            },
            file,
        )
    }
    /// Restores [`DqnAgent::export`]; the network shapes must match this agent's.
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        (self.rng, self.grad_steps) = DQN_LAYOUT.import(
            RestoredAgent {
                params: &self.params,
                same_shape: DqnParams::same_shape,
                nets: &mut [&mut self.eval, &mut self.target],
                optimizers: &mut [&mut self.opt],
                scalars: &mut [],
            },
            file,
        )?;
        Ok(())
    }
}

impl crate::agents::learner::Tier2Learner for DqnAgent {
    fn q_values_into(&self, obs: &[f32], out: &mut [f32]) -> Result<()> {
        let q = DqnAgent::q_values(self, obs)?;
        if q.len() != out.len() {
            bail!("dqn: {} Q-values, expected {}", q.len(), out.len());
        }
        out.copy_from_slice(&q);
        Ok(())
    }

    /// Candle needs tensors: they are built from the slices here.
    fn update(&mut self, b: &super::replay::DqnSlices<'_>) -> Result<DqnStats> {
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
        DqnAgent::update(self, &batch)?;
        Ok(self.last_stats())
    }

    fn set_lr(&mut self, lr: f64) {
        DqnAgent::set_lr(self, lr)
    }

    fn as_checkpoint(&self) -> &dyn Checkpoint {
        self
    }

    fn as_checkpoint_mut(&mut self) -> &mut dyn Checkpoint {
        self
    }
}
