//! [`FusedDqn`]: the tier-2 DQN of [`crate::agents::dqn::DqnAgent`] on the fused backend.
//! Same construction (ChaCha8 stream, evaluate net `q_eval` then `q_target`, the target a
//! copy), same loss `½·mean((Q(o,a) − sg[r + γ(1−done)·maxₐ' Q̄(o',a')])²)`, same Adam
//! step and hard target copy after every `target_sync`-th step, same checkpoint keys, and
//! the same stabilisers ([`crate::agents::dqn::DqnStability`]) in the same `f32` order.

#![allow(clippy::needless_range_loop)] // row/column index arithmetic mirrors the formulas

use anyhow::bail;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::adam::FusedAdam;
use super::linear::{BackScratch, FusedMlp, MlpCache};
use super::{contiguous, half_mse_grad_scale, half_mse_value, td_target, view};
use crate::agents::ckpt::{Checkpoint, RestoredAgent, SavedAgent, TensorFile, DQN_LAYOUT};
use crate::agents::dqn::{argmax_first, build_dqn_nets, next_value, DqnParams, DqnStats};
use crate::agents::replay::{check_rows, DqnBatch, DqnSlices};
use crate::agents::Result;
use crate::agents::{abs_mean_max, clip_factor, global_norm, huber_target, huber_value};

/// Preallocated buffers of one update.
#[derive(Debug, Clone, Default)]
struct Work {
    batch: usize,
    next: MlpCache,
    /// Evaluate net on `o'` (double DQN only).
    next_eval: MlpCache,
    cur: MlpCache,
    /// `Q(o, a)` per row.
    q_taken: Vec<f32>,
    /// `Q(o, a) − y` per row.
    diff: Vec<f32>,
    /// `Q(o, a) − y'`, the error the gradient is taken of (`= diff` without Huber).
    grad_diff: Vec<f32>,
    /// `∂L/∂Q(o, ·)`, `[B, n_actions]`.
    d_q: Vec<f32>,
    scratch: BackScratch,
}

/// The evaluate/target Q-network pair of one UAV (fused backend).
#[derive(Debug, Clone)]
pub struct FusedDqn {
    params: DqnParams,
    eval: FusedMlp,
    target: FusedMlp,
    opt: FusedAdam,
    rng: ChaCha8Rng,
    grad_steps: u64,
    grads: Vec<f32>,
    work: Work,
    last: DqnStats,
}

impl FusedDqn {
    /// Same networks as `DqnAgent::new(params, seed)` (bit-identical initial weights).
    pub fn new(params: DqnParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (eval, target) = build_dqn_nets::<FusedMlp>(&params, &mut rng)?;
        let opt = FusedAdam::new(eval.named_shapes(), params.lr);
        let grads = vec![0.0; eval.num_params()];
        let mut agent = Self {
            params,
            eval,
            target,
            opt,
            rng,
            grad_steps: 0,
            grads,
            work: Work::default(),
            last: DqnStats::default(),
        };
        agent.ensure_work(agent.params.batch.max(1));
        Ok(agent)
    }

    fn ensure_work(&mut self, b: usize) {
        if self.work.batch == b {
            return;
        }
        let na = self.params.n_actions;
        self.work = Work {
            batch: b,
            next: self.target.cache(b),
            next_eval: if self.params.stability.double {
                self.eval.cache(b)
            } else {
                MlpCache::default()
            },
            cur: self.eval.cache(b),
            q_taken: vec![0.0; b],
            diff: vec![0.0; b],
            grad_diff: vec![0.0; b],
            d_q: vec![0.0; b * na],
            scratch: self.eval.back_scratch(b),
        };
    }

    pub fn params(&self) -> &DqnParams {
        &self.params
    }
    pub fn eval_net(&self) -> &FusedMlp {
        &self.eval
    }
    pub fn target_net(&self) -> &FusedMlp {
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
    pub fn optimizer(&self) -> &FusedAdam {
        &self.opt
    }

    /// Gradients of the last update per parameter name (zeros before the first one).
    #[doc(hidden)] // for the backend gate (tests/fused_gate.rs)
    pub fn last_grads(&self) -> Vec<(String, &[f32])> {
        self.eval.split_named(&self.grads)
    }

    /// Evaluate-net Q-vector for one observation.
    pub fn q_values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        self.eval.forward_vec(obs)
    }

    /// [`FusedDqn::q_values`] into `out` (length `n_actions`), without allocating.
    pub fn q_values_into(&self, obs: &[f32], out: &mut [f32]) -> Result<()> {
        self.eval.forward_into(obs, out)
    }

    /// Index of the largest Q-value (first one on ties).
    pub fn greedy(&self, obs: &[f32]) -> Result<usize> {
        Ok(argmax_first(&self.q_values(obs)?))
    }

    /// One gradient step on a replay batch; returns the loss before the step.
    pub fn update(&mut self, batch: &DqnBatch) -> Result<f64> {
        let (o, a, r, no, d) = (
            contiguous(&batch.obs)?,
            contiguous(&batch.action)?,
            contiguous(&batch.reward)?,
            contiguous(&batch.next_obs)?,
            contiguous(&batch.done)?,
        );
        let (o, a, r, no, d) = (view(&o)?, view(&a)?, view(&r)?, view(&no)?, view(&d)?);
        let valid = batch.next_valid.as_ref().map(contiguous).transpose()?;
        let valid = valid.as_ref().map(view).transpose()?;
        self.update_batch(&DqnSlices {
            obs: o.f32()?,
            action: a.u32()?,
            reward: r.f32()?,
            next_obs: no.f32()?,
            done: d.f32()?,
            next_valid: valid.as_ref().map(|v| v.f32()).transpose()?,
        })
    }

    /// [`FusedDqn::update`] on plain row-major slices: `obs [B, O]`, `action [B]`,
    /// `reward [B]`, `next_obs [B, O]`, `done [B]` (1.0 = terminal). Same result.
    pub fn update_slices(
        &mut self,
        obs: &[f32],
        action: &[u32],
        reward: &[f32],
        next_obs: &[f32],
        done: &[f32],
    ) -> Result<f64> {
        self.update_batch(&DqnSlices {
            obs,
            action,
            reward,
            next_obs,
            done,
            next_valid: None,
        })
    }

    /// [`FusedDqn::update_slices`] on a replay's slices, `next_valid [B·A]` included.
    pub fn update_batch(&mut self, batch: &DqnSlices<'_>) -> Result<f64> {
        let (obs, action, reward, next_obs, done) = (
            batch.obs,
            batch.action,
            batch.reward,
            batch.next_obs,
            batch.done,
        );
        let b = reward.len();
        let (od, na) = (self.params.obs_dim, self.params.n_actions);
        if b == 0 {
            bail!("dqn: empty batch");
        }
        check_rows("obs", obs.len(), b, od)?;
        check_rows("next_obs", next_obs.len(), b, od)?;
        check_rows("action", action.len(), b, 1)?;
        check_rows("done", done.len(), b, 1)?;
        if let Some(v) = batch.next_valid {
            check_rows("next_valid", v.len(), b, na)?;
        }
        if let Some(&bad) = action.iter().find(|&&a| a as usize >= na) {
            bail!("dqn: action index {bad} out of range ({na} actions)");
        }
        self.ensure_work(b);
        let gamma = self.params.gamma as f32;
        let st = self.params.stability;
        let w = &mut self.work;

        // target: r + γ(1−done)·Q̄(o', a*), a* = argmax Q̄(o', ·) (or argmax Q(o', ·) for
        // double DQN; the first one on ties, as candle's argmax)
        self.target.forward_batch(next_obs, b, &mut w.next);
        if st.double {
            self.eval.forward_batch(next_obs, b, &mut w.next_eval);
        }
        self.eval.forward_batch(obs, b, &mut w.cur);
        let (q_next, q) = (w.next.output(), w.cur.output());
        for i in 0..b {
            let row = i * na..(i + 1) * na;
            let next_q = next_value(
                &q_next[row.clone()],
                st.double.then(|| &w.next_eval.output()[row.clone()]),
                batch.next_valid.map(|v| &v[row.clone()]),
            );
            let y = td_target(reward[i], done[i], next_q, gamma);
            let q_taken = q[i * na + action[i] as usize];
            w.q_taken[i] = q_taken;
            w.diff[i] = q_taken - y;
            w.grad_diff[i] = match st.huber_delta {
                Some(delta) => q_taken - huber_target(q_taken, y, delta as f32),
                None => w.diff[i],
            };
        }
        let loss = match st.huber_delta {
            Some(delta) => huber_value(&w.diff, delta as f32),
            None => half_mse_value(&w.diff),
        };

        // ∂L/∂Q(o, a) = ((Q − y')·c)·2, scattered into the taken actions' columns
        let c = half_mse_grad_scale(b);
        w.d_q.fill(0.0);
        for i in 0..b {
            w.d_q[i * na + action[i] as usize] = (w.grad_diff[i] * c) * 2.0 + 0.0;
        }
        self.eval.backward(
            obs,
            &w.cur,
            &w.d_q,
            &mut w.scratch,
            Some(&mut self.grads),
            None,
        );
        let grad_norm = global_norm([self.grads.as_slice()]);
        if let Some(c) = clip_factor(grad_norm, st.grad_clip_norm) {
            self.grads.iter_mut().for_each(|x| *x *= c);
        }
        self.opt.step(self.eval.params_mut(), &self.grads)?;
        self.grad_steps += 1;
        if self.params.target_sync > 0 && self.grad_steps % self.params.target_sync == 0 {
            self.target.copy_from(&self.eval)?;
        }
        let (q_abs_mean, q_abs_max) = abs_mean_max(&w.q_taken);
        self.last = DqnStats {
            loss,
            grad_norm,
            q_abs_mean,
            q_abs_max,
        };
        Ok(loss)
    }
}

impl Checkpoint for FusedDqn {
    /// Same keys and metadata as `DqnAgent::export` ([`DQN_LAYOUT`]).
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
    /// Restores a checkpoint written by either backend.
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

impl crate::agents::learner::Tier2Learner for FusedDqn {
    fn q_values_into(&self, obs: &[f32], out: &mut [f32]) -> Result<()> {
        FusedDqn::q_values_into(self, obs, out)
    }

    fn update(&mut self, batch: &DqnSlices<'_>) -> Result<DqnStats> {
        self.update_batch(batch)?;
        Ok(self.last_stats())
    }

    fn set_lr(&mut self, lr: f64) {
        FusedDqn::set_lr(self, lr)
    }

    fn as_checkpoint(&self) -> &dyn Checkpoint {
        self
    }

    fn as_checkpoint_mut(&mut self) -> &mut dyn Checkpoint {
        self
    }
}
