//! [`FusedSac`]: the five-network SAC of [`crate::agents::sac::SacAgent`] on the fused
//! backend. Same construction (ChaCha8 stream; actor, V, V̄, Q1, Q2 in that order; V̄ a
//! copy of V), the same policy noise (one `[B, act_dim]` standard-normal draw per update
//! from the agent's RNG), the same four losses at the pre-update parameters, then the Adam
//! steps of Q1+Q2, V, the actor and log α, then the soft update of V̄ — see the candle
//! module's docs for the formulas. Checkpoints use the candle agent's keys.
//!
//! One update (`update.rs`) is written in the order of the math, one function per step,
//! each loss with its backward: `sample_policy` (a_θ, log π), `q_on_policy_sample`
//! (min Q(s, a_θ)), `v_loss`, `q_losses`, `bc_loss` (with `bc_weight`), `actor_loss`,
//! `alpha_loss`, `apply_steps`. Every elementwise
//! expression keeps candle's operation order and rounding (the `·1.0 + 0.0` of its affine
//! ops included), so the results are bit-identical.
//!
//! Gradients computed: Q1, Q2 and V parameter gradients from their MSE losses; the actor's
//! from `L_π`, through the frozen Q nets, of which only the gradient w.r.t. the action
//! columns of `[s, a]` is formed (no parameter gradients, no state columns), each net on
//! only the rows where it is the minimum; the scalar gradient of log α. The target V̄ is
//! forward-only. Each Q net's first-layer product over the state columns is computed
//! once for its `[s, a]` and `[s, a_θ]` passes. Both savings leave every result
//! bit-identical to the candle backend's full computation (see
//! [`FusedMlp::first_layer_splits`], [`FusedMlp::input_grad_rows`]).

#![allow(clippy::needless_range_loop)] // row/column index arithmetic mirrors the formulas

use anyhow::bail;
use candle_core::Tensor;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::adam::FusedAdam;
use super::linear::{BackScratch, FusedMlp, InputGrad, MlpCache, RowSubset, WeightsT};
use super::{
    concat_rows, contiguous, half_mse_grad_scale, half_mse_value, mean_value, td_target, view,
    with_continuous, ContinuousSlices,
};
use crate::agents::ckpt::{Checkpoint, RestoredAgent, SavedAgent, TensorFile, SAC_LAYOUT};
use crate::agents::replay::SacBatch;
use crate::agents::sac::{
    bc_scale, q_abs_stats, split_head, squashed_sample, SacLosses, SacNets, SacParams, HALF_LN_2PI,
    LOG_STD_MAX, LOG_STD_MIN,
};
use crate::agents::{fill_normals, global_norm};
use crate::agents::{Result, DEVICE};

mod update;

/// Preallocated buffers of one update (`B` rows; `[B, A]`: one value per row and action
/// component).
#[derive(Debug, Clone, Default)]
struct Work {
    batch: usize,
    /// The policy noise ε, `[B, A]`.
    eps: Vec<f32>,
    /// `[s, a_θ]` and `[s, a]`, `[B, S+A]` (`state_policy_action` only where the first
    /// layer does not split, see [`FusedMlp::first_layer_splits`]).
    state_policy_action: Vec<f32>,
    state_action: Vec<f32>,
    /// `s·W₀[..S]` of Q1 and Q2, `[B, h₁]`: shared by their `[s, a]` and `[s, a_θ]` passes.
    q1_state_part: Vec<f32>,
    q2_state_part: Vec<f32>,
    /// Rows whose actor-loss gradient flows through Q1 (resp. Q2): min(Q1, Q2) picks one,
    /// both on a tie.
    q1_min_rows: Vec<usize>,
    q2_min_rows: Vec<usize>,
    row_subset: RowSubset,
    /// Forward caches: actor(o), Qm(s, a_θ), Qm(s, a), V(s), V̄(s').
    actor: MlpCache,
    q1_policy: MlpCache,
    q2_policy: MlpCache,
    q1: MlpCache,
    q2: MlpCache,
    v: MlpCache,
    v_target_next: MlpCache,
    // The sample a_θ = tanh(u), u = μ + σ·ε, and what its backward reads, `[B, A]`:
    /// `max(ℓ_raw, LOG_STD_MIN)`, the lower clamp of the actor's raw log-std output.
    log_std_floored: Vec<f32>,
    /// `ℓ = min(max(ℓ_raw, LOG_STD_MIN), LOG_STD_MAX)`.
    log_std: Vec<f32>,
    /// `σ = exp(ℓ)`.
    std: Vec<f32>,
    /// `a_θ = tanh(u)`.
    policy_action: Vec<f32>,
    /// `x = −2u`, the argument of the softplus in `log(1 − tanh²u)`.
    neg_2u: Vec<f32>,
    /// `exp(−|x|)` and `1 + exp(−|x|)`.
    exp_neg_abs: Vec<f32>,
    one_plus_exp: Vec<f32>,
    // `[B]`:
    /// `log π(a_θ|o)`.
    log_prob: Vec<f32>,
    /// `min(Q1, Q2)(s, a_θ)`.
    q_min: Vec<f32>,
    /// `Qm(s, a) − y` and `V(s) − y_V`.
    q1_error: Vec<f32>,
    q2_error: Vec<f32>,
    v_error: Vec<f32>,
    /// The per-row terms of the actor and α losses (one at a time).
    loss_terms: Vec<f32>,
    /// `∂L_Qm/∂Qm(s, a)`, `∂L_V/∂V(s)`.
    d_q1: Vec<f32>,
    d_q2: Vec<f32>,
    d_v: Vec<f32>,
    /// `∂L_π/∂Qm(s, a_θ)`.
    d_q1_policy: Vec<f32>,
    d_q2_policy: Vec<f32>,
    /// `∂L_π/∂a_θ` through Q1 and through Q2, `[B, A]`.
    d_action_q1: Vec<f32>,
    d_action_q2: Vec<f32>,
    /// `∂L_BC/∂tanh μ · (tanh²μ − 1)`, `[B, A]`: subtracted from `∂L/∂μ` (candle's tanh
    /// backward); only written with `bc_weight` and demonstration rows.
    d_bc: Vec<f32>,
    /// `∂L_π/∂[μ | ℓ_raw]`, the gradient at the actor's output, `[B, 2A]`.
    d_actor_head: Vec<f32>,
    scratch: BackScratch,
    /// Q1's and Q2's transposed weights, shared by their trained and frozen backward passes.
    q1_weights_t: WeightsT,
    q2_weights_t: WeightsT,
}

/// Gradients of the last update, one flat vector per trained network.
#[derive(Debug, Clone)]
struct Grads {
    actor: Vec<f32>,
    v: Vec<f32>,
    q1: Vec<f32>,
    q2: Vec<f32>,
    log_alpha: f32,
}

/// The five-network SAC learner of one UAV (fused backend).
#[derive(Debug, Clone)]
pub struct FusedSac {
    params: SacParams,
    actor: FusedMlp,
    v: FusedMlp,
    v_target: FusedMlp,
    q1: FusedMlp,
    q2: FusedMlp,
    log_alpha: f32,
    opt_actor: FusedAdam,
    opt_v: FusedAdam,
    opt_q: FusedAdam,
    opt_alpha: FusedAdam,
    rng: ChaCha8Rng,
    updates: u64,
    grads: Grads,
    work: Work,
}

impl FusedSac {
    /// Same networks and RNG stream as `SacAgent::new(params, seed)`.
    pub fn new(params: SacParams, seed: u64) -> Result<Self> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let SacNets {
            actor,
            v,
            v_target,
            q1,
            q2,
        } = SacNets::<FusedMlp>::build(&params, &mut rng)?;
        let log_alpha = params.alpha0.ln() as f32;
        let opt_actor = FusedAdam::new(actor.named_shapes(), params.lr);
        let opt_v = FusedAdam::new(v.named_shapes(), params.lr);
        let mut qv = q1.named_shapes();
        qv.extend(q2.named_shapes());
        let opt_q = FusedAdam::new(qv, params.lr);
        let opt_alpha = FusedAdam::new(vec![("log_alpha".into(), vec![1])], params.alpha_lr);
        let grads = Grads {
            actor: vec![0.0; actor.num_params()],
            v: vec![0.0; v.num_params()],
            q1: vec![0.0; q1.num_params()],
            q2: vec![0.0; q2.num_params()],
            log_alpha: 0.0,
        };
        let mut agent = Self {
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
            grads,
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
        let per_component = vec![0.0; b * a];
        let per_row = vec![0.0; b];
        // one scratch serves every net
        let scratch = BackScratch::for_nets(&[&self.actor, &self.v, &self.q1], b);
        self.work = Work {
            batch: b,
            eps: per_component.clone(),
            state_policy_action: vec![0.0; b * (s + a)],
            state_action: vec![0.0; b * (s + a)],
            q1_state_part: vec![0.0; b * self.q1.sizes()[1]],
            q2_state_part: vec![0.0; b * self.q2.sizes()[1]],
            q1_min_rows: Vec::with_capacity(b),
            q2_min_rows: Vec::with_capacity(b),
            row_subset: RowSubset::default(),
            actor: self.actor.cache(b),
            q1_policy: self.q1.cache(b),
            q2_policy: self.q2.cache(b),
            q1: self.q1.cache(b),
            q2: self.q2.cache(b),
            v: self.v.cache(b),
            v_target_next: self.v_target.cache(b),
            log_std_floored: per_component.clone(),
            log_std: per_component.clone(),
            std: per_component.clone(),
            policy_action: per_component.clone(),
            neg_2u: per_component.clone(),
            exp_neg_abs: per_component.clone(),
            one_plus_exp: per_component.clone(),
            log_prob: per_row.clone(),
            q_min: per_row.clone(),
            q1_error: per_row.clone(),
            q2_error: per_row.clone(),
            v_error: per_row.clone(),
            loss_terms: per_row.clone(),
            d_q1: per_row.clone(),
            d_q2: per_row.clone(),
            d_v: per_row.clone(),
            d_q1_policy: per_row.clone(),
            d_q2_policy: per_row,
            d_action_q1: per_component.clone(),
            d_action_q2: per_component.clone(),
            d_bc: per_component,
            d_actor_head: vec![0.0; b * 2 * a],
            scratch,
            q1_weights_t: WeightsT::default(),
            q2_weights_t: WeightsT::default(),
        };
    }

    pub fn params(&self) -> &SacParams {
        &self.params
    }
    pub fn actor(&self) -> &FusedMlp {
        &self.actor
    }
    pub fn v(&self) -> &FusedMlp {
        &self.v
    }
    pub fn v_target(&self) -> &FusedMlp {
        &self.v_target
    }
    pub fn q1(&self) -> &FusedMlp {
        &self.q1
    }
    pub fn q2(&self) -> &FusedMlp {
        &self.q2
    }
    /// Number of completed updates.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Current temperature α = exp(log α).
    pub fn alpha(&self) -> f64 {
        self.log_alpha_value().exp()
    }

    pub fn log_alpha_value(&self) -> f64 {
        self.log_alpha as f64
    }

    /// Gradients of the last update per parameter name (actor, v, q1, q2, then
    /// `log_alpha`); zeros before the first update.
    #[doc(hidden)] // for the backend gate (tests/fused_gate.rs)
    pub fn last_grads(&self) -> Vec<(String, &[f32])> {
        let mut out = self.actor.split_named(&self.grads.actor);
        out.extend(self.v.split_named(&self.grads.v));
        out.extend(self.q1.split_named(&self.grads.q1));
        out.extend(self.q2.split_named(&self.grads.q2));
        out.push((
            "log_alpha".into(),
            std::slice::from_ref(&self.grads.log_alpha),
        ));
        out
    }

    /// Actor head for one observation: `(mean, clamped log_std)`.
    pub fn policy(&self, obs: &[f32]) -> Result<(Vec<f32>, Vec<f32>)> {
        Ok(split_head(
            &self.actor.forward_vec(obs)?,
            self.params.act_dim,
        ))
    }

    /// Action for one observation into `out` (length `act_dim`), without allocating:
    /// `tanh(mean)` when `deterministic`, else `tanh(mean + std·ε)` with ε from the RNG.
    pub fn act_into(&mut self, obs: &[f32], deterministic: bool, out: &mut [f32]) -> Result<()> {
        let a = self.params.act_dim;
        if out.len() != a {
            bail!("sac: action buffer of length {}, expected {a}", out.len());
        }
        let mut head = [0.0f32; 64];
        let mut heap;
        let head: &mut [f32] = if 2 * a <= head.len() {
            &mut head[..2 * a]
        } else {
            heap = vec![0.0; 2 * a];
            &mut heap
        };
        self.actor.forward_into(obs, head)?;
        if deterministic {
            for (o, m) in out.iter_mut().zip(&head[..a]) {
                *o = m.tanh();
            }
            return Ok(());
        }
        // ε drawn before use, in component order (as candle's `normals`)
        fill_normals(&mut self.rng, out);
        for i in 0..a {
            out[i] = squashed_sample(head[i], head[a + i], out[i]);
        }
        Ok(())
    }

    /// As `SacAgent::act`.
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<Vec<f32>> {
        let mut out = vec![0.0; self.params.act_dim];
        self.act_into(obs, deterministic, &mut out)?;
        Ok(out)
    }

    /// Draws the `[B, act_dim]` noise an update of a `b`-row batch uses (as candle's).
    pub fn draw_noise(&mut self, b: usize) -> Result<Tensor> {
        let mut n = vec![0.0; b * self.params.act_dim];
        fill_normals(&mut self.rng, &mut n);
        Ok(Tensor::from_vec(n, (b, self.params.act_dim), &DEVICE)?)
    }

    /// One full SAC step on `batch` with fresh noise from the agent's RNG.
    pub fn update(&mut self, batch: &SacBatch) -> Result<SacLosses> {
        with_continuous(batch, |s| self.update_slices(&s))
    }

    /// [`FusedSac::update`] on plain slices (same result).
    pub fn update_slices(&mut self, batch: &ContinuousSlices<'_>) -> Result<SacLosses> {
        let p = &self.params;
        batch.check(p.state_dim, p.obs_dim, p.act_dim)?;
        self.ensure_work(batch.len());
        fill_normals(&mut self.rng, &mut self.work.eps);
        self.step_core(batch)
    }

    /// [`FusedSac::update`] with caller-supplied noise `eps [B, act_dim]`.
    pub fn update_with_noise(&mut self, batch: &SacBatch, eps: &Tensor) -> Result<SacLosses> {
        let eps = contiguous(eps)?;
        let eps = view(&eps)?;
        let eps = eps.f32()?;
        with_continuous(batch, |s| self.update_slices_with_noise(&s, eps))
    }

    /// [`FusedSac::update_slices`] with caller-supplied noise `eps [B, act_dim]`.
    fn update_slices_with_noise(
        &mut self,
        batch: &ContinuousSlices<'_>,
        eps: &[f32],
    ) -> Result<SacLosses> {
        let p = &self.params;
        batch.check(p.state_dim, p.obs_dim, p.act_dim)?;
        if eps.len() != batch.len() * p.act_dim {
            bail!(
                "sac: noise of length {}, expected {}",
                eps.len(),
                batch.len() * p.act_dim
            );
        }
        self.ensure_work(batch.len());
        self.work.eps.copy_from_slice(eps);
        self.step_core(batch)
    }
}

impl Checkpoint for FusedSac {
    /// Same keys and metadata as `SacAgent::export` ([`SAC_LAYOUT`]).
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        SAC_LAYOUT.export(
            SavedAgent {
                params: &self.params,
                nets: &[&self.actor, &self.v, &self.v_target, &self.q1, &self.q2],
                optimizers: &[&self.opt_actor, &self.opt_v, &self.opt_q, &self.opt_alpha],
                scalars: &[self.log_alpha],
                rng: &self.rng,
                counter: self.updates,
            },
            file,
        )
    }
    /// Restores a checkpoint written by either backend (shapes must match).
    fn import(&mut self, file: &TensorFile) -> Result<()> {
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
                scalars: std::slice::from_mut(&mut self.log_alpha),
            },
            file,
        )?;
        Ok(())
    }
}

impl crate::agents::learner::Tier1Learner for FusedSac {
    fn reseed_exploration(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(
        &mut self,
        obs: &[f32],
        mode: crate::agents::learner::Mode,
        out: &mut [f32; crate::agents::learner::ACTION_DIM],
    ) -> Result<()> {
        self.act_into(obs, mode == crate::agents::learner::Mode::Test, out)
    }

    fn update(
        &mut self,
        batch: &crate::agents::fused::ContinuousSlices<'_>,
    ) -> Result<crate::agents::learner::Tier1Losses> {
        Ok(self.update_slices(batch)?.into())
    }

    fn set_bc_weight(&mut self, bc_weight: f64) {
        self.params.bc_weight = bc_weight;
    }

    fn alpha(&self) -> f64 {
        FusedSac::alpha(self)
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
