//! Tier-1 Soft Actor-Critic with the paper's five networks (MODEL.md §9; paper
//! `equ: SAC Loss V`, `equ: SAC Loss Q`, `equ: SAC Loss Policy 2`, `loss: tempture`):
//!
//! * actor π(o) → `[mean, log_std]` (`2·act_dim` outputs, log-std clamped to [−20, 2]) of a
//!   Gaussian squashed by tanh,
//! * V(s) and its target V̄(s) (soft update `V̄ ← τ·V̄ + (1−τ)·V`, τ = keep-fraction),
//! * Q1(s, a), Q2(s, a) with input `concat(state, action)`,
//! * a learned temperature α = exp(log α), log α₀ = ln α0, target entropy H̃ (default −3).
//!
//! ## One gradient step ([`SacAgent::update`])
//! With α the temperature *before* this step (a constant inside the losses) and one fresh
//! reparameterised sample `a_θ = tanh(μ(o) + σ(o)·ε)`, `ε ~ N(0, I)` from the agent's RNG:
//!
//! 1. `L_V = ½·mean((V(s) − sg[min(Q1,Q2)(s, a_θ) − α·log π(a_θ|o)])²)`
//! 2. `L_Qm = ½·mean((Qm(s, a) − sg[r + γ(1−done)·V̄(s')])²)`, m = 1, 2
//! 3. `L_π = mean(α·log π(a_θ|o) − min(Q1,Q2)(s, a_θ))`, the Q nets frozen (their parameters
//!    are detached inside this loss, so it cannot produce a gradient for them)
//! 4. `L_α = mean(−log α·(sg[log π(a_θ|o)] + H̃))`
//!
//! 5. with `bc_weight` β > 0, the behaviour-cloning term on the batch's demonstration rows
//!    (`d_b` = 1; TD3+BC's form, λ = β·sg[mean_b |min(Q1,Q2)(s_b, a_θ,b)|] so that it
//!    keeps its weight against the Q term whatever the reward scale):
//!    `L_BC = λ·mean_b(d_b·Σᵢ(tanh μᵢ(o_b) − a_b,i)²)`, added to the actor's loss
//!    (β = 1/2.5 is TD3+BC's α = 2.5)
//!
//! (`sg` = stop-gradient.) All four gradients are computed at the same (pre-step)
//! parameters, then Adam steps Q1+Q2, V, the actor and log α, each from its own loss only,
//! and finally V̄ is soft-updated from the new V. The sample used for the V target is the
//! same draw as the one in the actor and α losses (as in the original SAC).
//!
//! Log-probability of the tanh-squashed Gaussian (change of variables, stable form):
//! `log π(a) = Σᵢ [log N(uᵢ; μᵢ, σᵢ) − 2(ln2 − uᵢ − softplus(−2uᵢ))]`, `a = tanh(u)`.

use anyhow::bail;
use candle_core::{Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::adam::Adam;
use super::ckpt::{Checkpoint, RestoredAgent, SavedAgent, TensorFile, SAC_LAYOUT};
use super::mlp::{to_flat, write_var, Mlp, NetBuild};
use super::replay::SacBatch;
use super::{abs_mean_max, half_mse, normals, scalar, Result, DEVICE};

/// Lower clamp of the actor's log-std.
pub const LOG_STD_MIN: f32 = -20.0;
/// Upper clamp of the actor's log-std.
pub const LOG_STD_MAX: f32 = 2.0;

/// `½·ln(2π)`, the constant of the Gaussian log-density.
pub(crate) const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// `clamp(x, LOG_STD_MIN, LOG_STD_MAX)`: the actor's log-std as the policy uses it.
#[inline]
pub(crate) fn clamp_log_std(x: f32) -> f32 {
    x.clamp(LOG_STD_MIN, LOG_STD_MAX)
}

/// The actor's head `[mean | log_std]` (`2·act_dim` values) of one observation as
/// `(mean, clamped log_std)` (both backends' `policy`).
pub(crate) fn split_head(head: &[f32], act_dim: usize) -> (Vec<f32>, Vec<f32>) {
    let mean = head[..act_dim].to_vec();
    let log_std = head[act_dim..].iter().map(|&x| clamp_log_std(x)).collect();
    (mean, log_std)
}

/// One action component of the tanh-squashed Gaussian policy:
/// `tanh(mean + exp(clamp(log_std))·ε)` (both backends' `act`).
#[inline]
pub(crate) fn squashed_sample(mean: f32, log_std: f32, eps: f32) -> f32 {
    (mean + clamp_log_std(log_std).exp() * eps).tanh()
}

/// SAC hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SacParams {
    pub obs_dim: usize,
    pub state_dim: usize,
    pub act_dim: usize,
    pub hidden: Vec<usize>,
    /// Adam learning rate of the actor, V and Q nets.
    pub lr: f64,
    /// Adam learning rate of log α.
    pub alpha_lr: f64,
    pub alpha0: f64,
    pub target_entropy: f64,
    pub gamma: f64,
    /// Keep-fraction of the target-V soft update.
    pub tau: f64,
    pub batch: usize,
    /// Floor of the temperature: after each α step `log α ← max(log α, ln alpha_min)`
    /// (0: none, the paper's method; absent from a checkpoint's metadata then).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub alpha_min: f64,
    /// β of the behaviour-cloning term on demonstration rows (0: none, the paper's method;
    /// absent from a checkpoint's metadata then). See [`bc_scale`].
    #[serde(default, skip_serializing_if = "is_zero")]
    pub bc_weight: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl SacParams {
    /// `ln alpha_min` in `f32`, the floor both backends clamp `log α` to (`None`: no floor).
    pub fn log_alpha_floor(&self) -> Option<f32> {
        (self.alpha_min > 0.0).then(|| self.alpha_min.ln() as f32)
    }
}

impl SacParams {
    /// Rejects sizes and a temperature no agent can be built with (both backends).
    pub fn validate(&self) -> Result<()> {
        if self.act_dim == 0 || self.obs_dim == 0 || self.state_dim == 0 {
            bail!("sac: zero dimension in {self:?}");
        }
        if self.alpha0 <= 0.0 {
            bail!("sac: alpha0 must be positive");
        }
        if !(self.alpha_min >= 0.0 && self.alpha_min.is_finite()) {
            bail!("sac: alpha_min must be finite and >= 0");
        }
        if !(self.bc_weight >= 0.0 && self.bc_weight.is_finite()) {
            bail!("sac: bc_weight must be finite and >= 0");
        }
        Ok(())
    }

    /// Same network shapes (what a checkpoint must match).
    pub fn same_shape(&self, other: &Self) -> bool {
        (self.obs_dim, self.state_dim, self.act_dim, &self.hidden)
            == (other.obs_dim, other.state_dim, other.act_dim, &other.hidden)
    }
}

/// Losses of one update (values before the step), and the α they used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacLosses {
    /// `½(L_Q1 + L_Q2)`.
    pub loss_q: f64,
    pub loss_q1: f64,
    pub loss_q2: f64,
    pub loss_v: f64,
    pub loss_actor: f64,
    pub loss_alpha: f64,
    /// α used in this update's losses (before the α step); [`SacAgent::alpha`] gives the new one.
    pub alpha: f64,
    /// `mean(log π(a_θ|o))` of the update's sample (−entropy estimate).
    pub log_prob: f64,
    /// Mean and max of |Q_i(s, a)| over the batch's stored actions and both critics.
    pub q_abs_mean: f64,
    pub q_abs_max: f64,
    /// Global gradient norms before the steps: Q1 and Q2 together, V, the actor.
    pub grad_norm_q: f64,
    pub grad_norm_v: f64,
    pub grad_norm_actor: f64,
    /// `L_BC` (0 without `bc_weight` or demonstration rows).
    pub loss_bc: f64,
}

/// λ = β·mean_b |min(Q1,Q2)(s_b, a_θ,b)|, the weight of `L_BC` (both backends; a constant
/// inside the loss).
pub(crate) fn bc_scale(bc_weight: f64, q_min: &[f32]) -> f64 {
    bc_weight * abs_mean_max(q_min).0
}

/// `(mean, max)` of |Q| over the rows of both critics (each `[B]`).
pub(crate) fn q_abs_stats(q1: &[f32], q2: &[f32]) -> (f64, f64) {
    let ((m1, x1), (m2, x2)) = (abs_mean_max(q1), abs_mean_max(q2));
    (0.5 * (m1 + m2), x1.max(x2))
}

/// Samples a tanh-squashed Gaussian by reparameterisation: `u = mean + exp(log_std)·eps`,
/// `a = tanh(u)`; returns `(a [B,A], log π(a) [B,1])`. `log_std` must already be clamped.
pub fn tanh_gaussian_sample(
    mean: &Tensor,
    log_std: &Tensor,
    eps: &Tensor,
) -> Result<(Tensor, Tensor)> {
    let u = (mean + log_std.exp()?.mul(eps)?)?;
    let a = u.tanh()?;
    // log N(u; μ, σ) with (u − μ)/σ = ε
    let log_n = ((eps.sqr()? * -0.5)?.sub(log_std)? - HALF_LN_2PI)?;
    // log(1 − tanh²u) = 2(ln2 − u − softplus(−2u)); softplus(x) = relu(x) + ln(1 + e^{−|x|})
    let x = (&u * -2.0)?;
    let softplus = (x.relu()? + ((x.abs()?.neg()?.exp()? + 1.0)?.log()?))?;
    let log_det = ((u.neg()? - softplus)? + std::f64::consts::LN_2)? * 2.0;
    let logp = (log_n - log_det)?.sum_keepdim(D::Minus1)?;
    Ok((a, logp))
}

/// Scalar (f64) log-density of the tanh-squashed Gaussian at pre-tanh point `u`
/// (same stable formula; for checks and tools).
pub fn tanh_gaussian_log_prob_f64(mean: &[f64], log_std: &[f64], u: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..u.len() {
        let sigma = log_std[i].exp();
        let z = (u[i] - mean[i]) / sigma;
        let log_n = -0.5 * z * z - log_std[i] - HALF_LN_2PI;
        let x = -2.0 * u[i];
        let softplus = x.max(0.0) + (-x.abs()).exp().ln_1p();
        s += log_n - 2.0 * (std::f64::consts::LN_2 - u[i] - softplus);
    }
    s
}

/// SAC's five networks, drawn from the agent's stream in this order (both backends, so
/// their initial weights agree): the actor `o → 2·act_dim`, V `s → 1`, V̄ (drawn, then set
/// to a copy of V), Q1 and Q2 `[s, a] → 1`.
pub(crate) struct SacNets<N> {
    pub(crate) actor: N,
    pub(crate) v: N,
    pub(crate) v_target: N,
    pub(crate) q1: N,
    pub(crate) q2: N,
}

impl<N: NetBuild> SacNets<N> {
    pub(crate) fn build(p: &SacParams, rng: &mut ChaCha8Rng) -> Result<Self> {
        let (o, s, a, h) = (p.obs_dim, p.state_dim, p.act_dim, &p.hidden);
        let actor = N::build("actor", o, h, 2 * a, rng)?;
        let v = N::build("v", s, h, 1, rng)?;
        let mut v_target = N::build("v_target", s, h, 1, rng)?;
        v_target.copy_params(&v)?;
        let q1 = N::build("q1", s + a, h, 1, rng)?;
        let q2 = N::build("q2", s + a, h, 1, rng)?;
        Ok(Self {
            actor,
            v,
            v_target,
            q1,
            q2,
        })
    }
}

/// The five-network SAC learner of one UAV.
#[derive(Debug)]
pub struct SacAgent {
    params: SacParams,
    actor: Mlp,
    v: Mlp,
    v_target: Mlp,
    q1: Mlp,
    q2: Mlp,
    log_alpha: Var,
    opt_actor: Adam,
    opt_v: Adam,
    opt_q: Adam,
    opt_alpha: Adam,
    rng: ChaCha8Rng,
    updates: u64,
}

/// The policy terms shared by the V, actor, α and behaviour-cloning losses.
struct PolicyTerms {
    /// The actor's mean μ(o), `[B, A]` (the node the sample was drawn from).
    mean: Tensor,
    logp: Tensor,
    qmin: Tensor,
}

impl SacAgent {
    /// Builds the networks (actor, V, V̄, Q1, Q2, in that order, from a ChaCha8 stream seeded
    /// with `seed`; V̄ starts as a copy of V). The same stream then drives all policy noise.
    pub fn new(params: SacParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let SacNets {
            actor,
            v,
            v_target,
            q1,
            q2,
        } = SacNets::<Mlp>::build(&params, &mut rng)?;
        let log_alpha = Var::from_vec(vec![params.alpha0.ln() as f32], 1, &DEVICE)?;
        let opt_actor = Adam::new(actor.named_vars(), params.lr);
        let opt_v = Adam::new(v.named_vars(), params.lr);
        let mut qv = q1.named_vars();
        qv.extend(q2.named_vars());
        let opt_q = Adam::new(qv, params.lr);
        let opt_alpha = Adam::new(
            vec![("log_alpha".into(), log_alpha.clone())],
            params.alpha_lr,
        );
        Ok(Self {
            params,
            actor,
            v,
            v_target,
            q1,
            q2,
            log_alpha,
            opt_actor,
            opt_v,
            opt_q,
            opt_alpha,
            rng,
            updates: 0,
        })
    }

    pub fn params(&self) -> &SacParams {
        &self.params
    }
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }
    pub fn v(&self) -> &Mlp {
        &self.v
    }
    pub fn v_target(&self) -> &Mlp {
        &self.v_target
    }
    pub fn q1(&self) -> &Mlp {
        &self.q1
    }
    pub fn q2(&self) -> &Mlp {
        &self.q2
    }
    /// Number of completed [`SacAgent::update`] calls.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Current temperature α = exp(log α).
    pub fn alpha(&self) -> f64 {
        self.log_alpha_value().exp()
    }

    pub fn log_alpha_value(&self) -> f64 {
        to_flat(self.log_alpha.as_tensor())
            .map(|v| v[0] as f64)
            .unwrap_or(f64::NAN)
    }

    /// Actor head for one observation: `(mean, clamped log_std)`.
    pub fn policy(&self, obs: &[f32]) -> Result<(Vec<f32>, Vec<f32>)> {
        Ok(split_head(
            &self.actor.forward_vec(obs)?,
            self.params.act_dim,
        ))
    }

    /// Action for one observation: `tanh(mean)` when `deterministic`, otherwise
    /// `tanh(mean + std·ε)` with ε drawn from the agent's RNG. Each component in (−1, 1).
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        let (mean, log_std) = self.policy(obs)?;
        if deterministic {
            return Ok(mean.iter().map(|m| m.tanh()).collect());
        }
        let eps = normals(&mut self.rng, mean.len());
        Ok(mean
            .iter()
            .zip(&log_std)
            .zip(&eps)
            .map(|((&m, &l), &e)| squashed_sample(m, l, e))
            .collect())
    }

    /// Draws the `[B, act_dim]` standard-normal noise an update of a `b`-row batch uses.
    pub fn draw_noise(&mut self, b: usize) -> Result<Tensor> {
        let n = normals(&mut self.rng, b * self.params.act_dim);
        Ok(Tensor::from_vec(n, (b, self.params.act_dim), &DEVICE)?)
    }

    /// Batch policy sample: `(a [B,A], log π [B,1])` for `obs [B,O]` and noise `eps [B,A]`.
    pub fn sample_actions(&self, obs: &Tensor, eps: &Tensor) -> Result<(Tensor, Tensor)> {
        let (_, a, logp) = self.sample_with_mean(obs, eps)?;
        Ok((a, logp))
    }

    /// `(μ(o) [B,A], a [B,A], log π(a) [B,1])`.
    fn sample_with_mean(&self, obs: &Tensor, eps: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let out = self.actor.forward(obs)?;
        let a = self.params.act_dim;
        let mean = out.narrow(1, 0, a)?;
        let log_std = out.narrow(1, a, a)?.clamp(LOG_STD_MIN, LOG_STD_MAX)?;
        let (action, logp) = tanh_gaussian_sample(&mean, &log_std, eps)?;
        Ok((mean, action, logp))
    }

    fn policy_terms(&self, batch: &SacBatch, eps: &Tensor) -> Result<PolicyTerms> {
        let (mean, a_pi, logp) = self.sample_with_mean(&batch.obs, eps)?;
        let sa = Tensor::cat(&[&batch.state, &a_pi], 1)?;
        let q1 = self.q1.forward_frozen(&sa)?;
        let q2 = self.q2.forward_frozen(&sa)?;
        Ok(PolicyTerms {
            mean,
            logp,
            qmin: q1.minimum(&q2)?,
        })
    }

    /// `L_BC = λ·mean_b(d_b·Σᵢ(tanh μᵢ(o_b) − a_b,i)²)` with λ from [`bc_scale`]; `None`
    /// without `bc_weight` or demonstration flags.
    fn bc_loss(&self, batch: &SacBatch, pt: &PolicyTerms) -> Result<Option<Tensor>> {
        let Some(demo) = batch.demo.as_ref().filter(|_| self.params.bc_weight > 0.0) else {
            return Ok(None);
        };
        let lambda = bc_scale(
            self.params.bc_weight,
            &pt.qmin.flatten_all()?.to_vec1::<f32>()?,
        );
        let diff = (pt.mean.tanh()? - &batch.action)?;
        let per_row = diff.sqr()?.sum_keepdim(D::Minus1)?;
        Ok(Some((per_row.mul(demo)?.mean_all()? * lambda)?))
    }

    /// `(L_Q1, L_Q2)`.
    fn q_losses(&self, batch: &SacBatch) -> Result<(Tensor, Tensor)> {
        let (l1, l2, _) = self.q_losses_and_values(batch)?;
        Ok((l1, l2))
    }

    /// `(L_Q1, L_Q2, (Q1(s,a), Q2(s,a)))`.
    fn q_losses_and_values(&self, batch: &SacBatch) -> Result<(Tensor, Tensor, (Tensor, Tensor))> {
        let v_next = self.v_target.forward_frozen(&batch.next_state)?;
        let not_done = (batch.done.neg()? + 1.0)?;
        let y = (&batch.reward + (not_done.mul(&v_next)? * self.params.gamma)?)?.detach();
        let sa = Tensor::cat(&[&batch.state, &batch.action], 1)?;
        let (q1, q2) = (self.q1.forward(&sa)?, self.q2.forward(&sa)?);
        let l1 = half_mse(&q1, &y)?;
        let l2 = half_mse(&q2, &y)?;
        Ok((l1, l2, (q1, q2)))
    }

    fn v_loss(&self, batch: &SacBatch, pt: &PolicyTerms, alpha: f64) -> Result<Tensor> {
        let target = (&pt.qmin - (&pt.logp * alpha)?)?.detach();
        half_mse(&self.v.forward(&batch.state)?, &target)
    }

    fn actor_loss(pt: &PolicyTerms, alpha: f64) -> Result<Tensor> {
        Ok(((&pt.logp * alpha)? - &pt.qmin)?.mean_all()?)
    }

    fn alpha_loss(&self, pt: &PolicyTerms) -> Result<Tensor> {
        let lp = (pt.logp.detach() + self.params.target_entropy)?;
        Ok(lp
            .broadcast_mul(self.log_alpha.as_tensor())?
            .neg()?
            .mean_all()?)
    }

    /// One full SAC gradient step on `batch` with fresh noise from the agent's RNG
    /// (see the module docs for the exact order).
    pub fn update(&mut self, batch: &SacBatch) -> Result<SacLosses> {
        let eps = self.draw_noise(batch.len())?;
        self.update_with_noise(batch, &eps)
    }

    /// [`SacAgent::update`] with caller-supplied policy noise `eps [B, act_dim]`.
    pub fn update_with_noise(&mut self, batch: &SacBatch, eps: &Tensor) -> Result<SacLosses> {
        let alpha = self.alpha();
        let pt = self.policy_terms(batch, eps)?;
        let (lq1, lq2, (q1_sa, q2_sa)) = self.q_losses_and_values(batch)?;
        let lv = self.v_loss(batch, &pt, alpha)?;
        let lpi = Self::actor_loss(&pt, alpha)?;
        let la = self.alpha_loss(&pt)?;
        let lbc = self.bc_loss(batch, &pt)?;
        // Every gradient at the pre-step parameters, from ONE backward pass over the sum of
        // the five losses (six with L_BC, which only the actor shares): their parameter sets
        // are disjoint (the critics are frozen inside the actor loss, every target is
        // detached), so each network's gradient is exactly that of its own loss. Then the
        // steps.
        let mut total = ((((&lq1 + &lq2)? + &lv)? + &lpi)? + &la)?;
        if let Some(l) = &lbc {
            total = (total + l)?;
        }
        let grads = total.backward()?;
        let grad_norm_q = self.opt_q.grad_norm(&grads)?;
        let grad_norm_v = self.opt_v.grad_norm(&grads)?;
        let grad_norm_actor = self.opt_actor.grad_norm(&grads)?;
        self.opt_q.step(&grads)?;
        self.opt_v.step(&grads)?;
        self.opt_actor.step(&grads)?;
        self.opt_alpha.step(&grads)?;
        self.apply_alpha_floor()?;
        self.v_target.soft_update_from(&self.v, self.params.tau)?;
        self.updates += 1;
        let (q1, q2) = (scalar(&lq1)?, scalar(&lq2)?);
        let (q_abs_mean, q_abs_max) = q_abs_stats(
            &q1_sa.flatten_all()?.to_vec1::<f32>()?,
            &q2_sa.flatten_all()?.to_vec1::<f32>()?,
        );
        Ok(SacLosses {
            loss_q: 0.5 * (q1 + q2),
            loss_q1: q1,
            loss_q2: q2,
            loss_v: scalar(&lv)?,
            loss_actor: scalar(&lpi)?,
            loss_alpha: scalar(&la)?,
            alpha,
            log_prob: scalar(&pt.logp.mean_all()?)?,
            q_abs_mean,
            q_abs_max,
            grad_norm_q,
            grad_norm_v,
            grad_norm_actor,
            loss_bc: lbc.as_ref().map(scalar).transpose()?.unwrap_or(0.0),
        })
    }

    /// Only the Q1/Q2 step of an update (nothing else changes); returns `½(L_Q1 + L_Q2)`.
    #[doc(hidden)] // a test seam: tests/agents_sac.rs checks each loss's step on its own
    pub fn q_step(&mut self, batch: &SacBatch) -> Result<f64> {
        let (l1, l2) = self.q_losses(batch)?;
        let g = (&l1 + &l2)?.backward()?;
        self.opt_q.step(&g)?;
        Ok(0.5 * (scalar(&l1)? + scalar(&l2)?))
    }

    /// Only the V step of an update (V̄ is not touched); returns `L_V`.
    #[doc(hidden)] // a test seam: tests/agents_sac.rs checks each loss's step on its own
    pub fn v_step(&mut self, batch: &SacBatch, eps: &Tensor) -> Result<f64> {
        let pt = self.policy_terms(batch, eps)?;
        let l = self.v_loss(batch, &pt, self.alpha())?;
        self.opt_v.backward_step(&l)?;
        scalar(&l)
    }

    /// Only the actor step of an update (Q, V, V̄ and α unchanged); returns `L_π`.
    #[doc(hidden)] // a test seam: tests/agents_sac.rs checks each loss's step on its own
    pub fn actor_step(&mut self, batch: &SacBatch, eps: &Tensor) -> Result<f64> {
        let pt = self.policy_terms(batch, eps)?;
        let l = Self::actor_loss(&pt, self.alpha())?;
        self.opt_actor.backward_step(&l)?;
        scalar(&l)
    }

    /// Only the temperature step of an update; returns `L_α`.
    #[doc(hidden)] // a test seam: tests/agents_sac.rs checks each loss's step on its own
    pub fn alpha_step(&mut self, batch: &SacBatch, eps: &Tensor) -> Result<f64> {
        let pt = self.policy_terms(batch, eps)?;
        let l = self.alpha_loss(&pt)?;
        self.opt_alpha.backward_step(&l)?;
        self.apply_alpha_floor()?;
        scalar(&l)
    }

    /// `log α ← max(log α, ln alpha_min)` when a floor is set.
    fn apply_alpha_floor(&mut self) -> Result<()> {
        if let Some(floor) = self.params.log_alpha_floor() {
            let v = to_flat(self.log_alpha.as_tensor())?[0];
            if v < floor {
                write_var(&self.log_alpha, &[floor])?;
            }
        }
        Ok(())
    }
}

impl Checkpoint for SacAgent {
    /// Everything needed to resume exactly ([`SAC_LAYOUT`]): the five networks, the four
    /// Adam states, log α, the RNG and the update counter.
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        let log_alpha = to_flat(self.log_alpha.as_tensor())?[0];
        SAC_LAYOUT.export(
            SavedAgent {
                params: &self.params,
                nets: &[&self.actor, &self.v, &self.v_target, &self.q1, &self.q2],
                optimizers: &[&self.opt_actor, &self.opt_v, &self.opt_q, &self.opt_alpha],
                scalars: &[log_alpha],
                rng: &self.rng,
                counter: self.updates,
            },
            file,
        )
    }
    /// Restores [`SacAgent::export`]; the network shapes must match this agent's.
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        let mut log_alpha = [0.0f32];
        (self.rng, self.updates) = SAC_LAYOUT.import(
            RestoredAgent {
                params: &self.params,
                same_shape: SacParams::same_shape,
                nets: &mut [
                    &mut self.actor,
                    &mut self.v,
                    &mut self.v_target,
                    &mut self.q1,
                    &mut self.q2,
                ],
                optimizers: &mut [
                    &mut self.opt_actor,
                    &mut self.opt_v,
                    &mut self.opt_q,
                    &mut self.opt_alpha,
                ],
                scalars: &mut log_alpha,
            },
            file,
        )?;
        write_var(&self.log_alpha, &log_alpha)
    }
}

impl crate::agents::learner::Tier1Learner for SacAgent {
    fn reseed_exploration(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(
        &mut self,
        obs: &[f32],
        mode: crate::agents::learner::Mode,
        out: &mut [f32; crate::agents::learner::ACTION_DIM],
    ) -> Result<()> {
        let a = SacAgent::act(self, obs, mode == crate::agents::learner::Mode::Test)?;
        if a.len() != out.len() {
            bail!("sac: action of length {}, expected {}", a.len(), out.len());
        }
        out.copy_from_slice(&a);
        Ok(())
    }

    /// Candle needs tensors: they are built from the slices here.
    fn update(
        &mut self,
        b: &crate::agents::fused::ContinuousSlices<'_>,
    ) -> Result<crate::agents::learner::Tier1Losses> {
        let batch = super::replay::ContinuousBatch::from_slices(
            b.len(),
            b.state,
            b.obs,
            b.action,
            b.reward,
            b.next_state,
            b.next_obs,
            b.done,
        )?
        .with_demo(b.demo)?;
        Ok(SacAgent::update(self, &batch)?.into())
    }

    fn set_bc_weight(&mut self, bc_weight: f64) {
        self.params.bc_weight = bc_weight;
    }

    fn alpha(&self) -> f64 {
        SacAgent::alpha(self)
    }

    fn has_v(&self) -> bool {
        true
    }

    fn as_checkpoint(&self) -> &dyn Checkpoint {
        self
    }

    fn as_checkpoint_mut(&mut self) -> &mut dyn Checkpoint {
        self
    }
}
