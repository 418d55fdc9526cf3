//! [`FusedSac`]: the five-network SAC of [`crate::agents::sac::SacAgent`] on the fused
//! backend. Same construction (ChaCha8 stream; actor, V, V̄, Q1, Q2 in that order; V̄ a
//! copy of V), the same policy noise (one `[B, act_dim]` standard-normal draw per update
//! from the agent's RNG), the same four losses at the pre-update parameters, then the Adam
//! steps of Q1+Q2, V, the actor and log α, then the soft update of V̄ — see the candle
//! module's docs for the formulas. Checkpoints use the candle agent's keys.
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

use crate::agents::ckpt::check_agent_header;
use anyhow::bail;
use candle_core::Tensor;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::adam::FusedAdam;
use super::linear::{BackScratch, FusedMlp, InputGrad, MlpCache, RowSubset, WeightsT};
use super::{
    concat_rows, contiguous, fill_normals, half_mse_grad_scale, half_mse_value, mean_value,
    td_target, view, with_continuous, ContinuousSlices,
};
use crate::agents::ckpt::{get_rng, put_rng, Checkpoint, TensorFile};
use crate::agents::global_norm;
use crate::agents::replay::SacBatch;
use crate::agents::sac::{q_abs_stats, SacLosses, SacParams, LOG_STD_MAX, LOG_STD_MIN};
use crate::agents::{Result, DEVICE};

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// Preallocated buffers of one update (`B` rows).
#[derive(Debug, Clone, Default)]
struct Work {
    batch: usize,
    eps: Vec<f32>,
    /// `[s, a_θ]` and `[s, a]`, `[B, S+A]` (`sa_pi` only where the first layer does not
    /// split, see [`FusedMlp::first_layer_splits`]).
    sa_pi: Vec<f32>,
    sa: Vec<f32>,
    /// `s·W₀[..S]` of Q1 and Q2, `[B, h₁]`: shared by their `[s, a]` and `[s, a_θ]` passes.
    q1_lead: Vec<f32>,
    q2_lead: Vec<f32>,
    /// Rows whose actor-loss gradient flows through Q1 (resp. Q2): min(Q1, Q2) picks one,
    /// both on a tie.
    rows1: Vec<usize>,
    rows2: Vec<usize>,
    sub: RowSubset,
    actor: MlpCache,
    q1_pi: MlpCache,
    q2_pi: MlpCache,
    q1: MlpCache,
    q2: MlpCache,
    v: MlpCache,
    v_next: MlpCache,
    // per (row, action component), `[B, A]`: the sampling intermediates the backward needs
    mx: Vec<f32>,
    ls: Vec<f32>,
    std: Vec<f32>,
    act: Vec<f32>,
    x: Vec<f32>,
    qe: Vec<f32>,
    q1e: Vec<f32>,
    // per row
    logp: Vec<f32>,
    qmin: Vec<f32>,
    d_q1: Vec<f32>,
    d_q2: Vec<f32>,
    d_v: Vec<f32>,
    tmp: Vec<f32>,
    g_q1: Vec<f32>,
    g_q2: Vec<f32>,
    g_v: Vec<f32>,
    g_q1_pi: Vec<f32>,
    g_q2_pi: Vec<f32>,
    da1: Vec<f32>,
    da2: Vec<f32>,
    g_actor: Vec<f32>,
    scratch: BackScratch,
    /// Q1's and Q2's transposed weights, shared by their trained and frozen backward passes.
    q1_t: WeightsT,
    q2_t: WeightsT,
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
        let (o, s, a, h) = (
            params.obs_dim,
            params.state_dim,
            params.act_dim,
            &params.hidden,
        );
        let actor = FusedMlp::new("actor", o, h, 2 * a, &mut rng)?;
        let v = FusedMlp::new("v", s, h, 1, &mut rng)?;
        let mut v_target = FusedMlp::new("v_target", s, h, 1, &mut rng)?;
        v_target.copy_from(&v)?;
        let q1 = FusedMlp::new("q1", s + a, h, 1, &mut rng)?;
        let q2 = FusedMlp::new("q2", s + a, h, 1, &mut rng)?;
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
        let ba = vec![0.0; b * a];
        let row = vec![0.0; b];
        // one scratch serves every net
        let scratch = BackScratch::for_nets(&[&self.actor, &self.v, &self.q1], b);
        self.work = Work {
            batch: b,
            eps: ba.clone(),
            sa_pi: vec![0.0; b * (s + a)],
            sa: vec![0.0; b * (s + a)],
            q1_lead: vec![0.0; b * self.q1.sizes()[1]],
            q2_lead: vec![0.0; b * self.q2.sizes()[1]],
            rows1: Vec::with_capacity(b),
            rows2: Vec::with_capacity(b),
            sub: RowSubset::default(),
            actor: self.actor.cache(b),
            q1_pi: self.q1.cache(b),
            q2_pi: self.q2.cache(b),
            q1: self.q1.cache(b),
            q2: self.q2.cache(b),
            v: self.v.cache(b),
            v_next: self.v_target.cache(b),
            mx: ba.clone(),
            ls: ba.clone(),
            std: ba.clone(),
            act: ba.clone(),
            x: ba.clone(),
            qe: ba.clone(),
            q1e: ba.clone(),
            logp: row.clone(),
            qmin: row.clone(),
            d_q1: row.clone(),
            d_q2: row.clone(),
            d_v: row.clone(),
            tmp: row.clone(),
            g_q1: row.clone(),
            g_q2: row.clone(),
            g_v: row.clone(),
            g_q1_pi: row.clone(),
            g_q2_pi: row,
            da1: ba.clone(),
            da2: ba,
            g_actor: vec![0.0; b * 2 * a],
            scratch,
            q1_t: WeightsT::default(),
            q2_t: WeightsT::default(),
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
    /// Mutable access to the actor (tests, tools).
    pub fn actor_mut(&mut self) -> &mut FusedMlp {
        &mut self.actor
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

    /// Sets the learning rate of the actor, V and Q optimisers (moments kept).
    pub fn set_lr(&mut self, lr: f64) {
        self.opt_actor.set_lr(lr);
        self.opt_v.set_lr(lr);
        self.opt_q.set_lr(lr);
    }

    /// Sets the learning rate of the temperature optimiser.
    pub fn set_alpha_lr(&mut self, lr: f64) {
        self.opt_alpha.set_lr(lr);
    }

    /// The agent's RNG (policy noise).
    pub fn rng_mut(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Gradients of the last update per parameter name (actor, v, q1, q2, then
    /// `log_alpha`); zeros before the first update.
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
        let out = self.actor.forward_vec(obs)?;
        let a = self.params.act_dim;
        let mean = out[..a].to_vec();
        let log_std = out[a..]
            .iter()
            .map(|x| x.clamp(LOG_STD_MIN, LOG_STD_MAX))
            .collect();
        Ok((mean, log_std))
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
            let l = head[a + i].clamp(LOG_STD_MIN, LOG_STD_MAX);
            out[i] = (head[i] + l.exp() * out[i]).tanh();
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
    pub fn update_slices_with_noise(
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

    /// The update proper (noise already in `work.eps`).
    fn step_core(&mut self, bt: &ContinuousSlices<'_>) -> Result<SacLosses> {
        let b = bt.len();
        let (s, a) = (self.params.state_dim, self.params.act_dim);
        let alpha = self.alpha();
        let alpha_f = alpha as f32;
        let gamma = self.params.gamma as f32;
        let inv_b = (1.0 / b as f64) as f32;
        let w = &mut self.work;

        // ---- policy terms: a_θ = tanh(μ + σ·ε), log π(a_θ|o) (candle's op order)
        self.actor.forward_batch(bt.obs, b, &mut w.actor);
        let out = w.actor.output();
        let ln2 = std::f64::consts::LN_2 as f32;
        let neg_half_ln_2pi = (-HALF_LN_2PI) as f32;
        for r in 0..b {
            let mut logp = 0.0f32;
            for i in 0..a {
                let k = r * a + i;
                let mean = out[r * 2 * a + i];
                let raw = out[r * 2 * a + a + i];
                let mx = if raw < LOG_STD_MIN { LOG_STD_MIN } else { raw };
                let ls = if mx > LOG_STD_MAX { LOG_STD_MAX } else { mx };
                let std = ls.exp();
                let e = w.eps[k];
                let u = mean + std * e;
                let act = u.tanh();
                let log_n = (((e * e) * -0.5 + 0.0) - ls) * 1.0 + neg_half_ln_2pi;
                let x = u * -2.0 + 0.0;
                let qe = (-x.abs()).exp();
                let q1e = qe * 1.0 + 1.0;
                let sp = x.max(0.0) + q1e.ln();
                let log_det = ((-u - sp) * 1.0 + ln2) * 2.0 + 0.0;
                logp += log_n - log_det;
                w.mx[k] = mx;
                w.ls[k] = ls;
                w.std[k] = std;
                w.act[k] = act;
                w.x[k] = x;
                w.qe[k] = qe;
                w.q1e[k] = q1e;
            }
            w.logp[r] = logp;
        }
        // Q(s, a_θ) and, below, Q(s, a) share their first layer's state part s·W₀[..S]
        let split = self.q1.first_layer_splits(b, s);
        if split {
            self.q1.first_layer_lead(bt.state, s, s, b, &mut w.q1_lead);
            self.q2.first_layer_lead(bt.state, s, s, b, &mut w.q2_lead);
            self.q1
                .forward_batch_from_lead(&w.q1_lead, &w.act, b, &mut w.q1_pi);
            self.q2
                .forward_batch_from_lead(&w.q2_lead, &w.act, b, &mut w.q2_pi);
        } else {
            concat_rows(&mut w.sa_pi, bt.state, s, &w.act, a);
            self.q1.forward_batch(&w.sa_pi, b, &mut w.q1_pi);
            self.q2.forward_batch(&w.sa_pi, b, &mut w.q2_pi);
        }
        {
            let (q1p, q2p) = (w.q1_pi.output(), w.q2_pi.output());
            for r in 0..b {
                w.qmin[r] = if q1p[r] > q2p[r] { q2p[r] } else { q1p[r] };
            }
        }

        // ---- L_Q1, L_Q2 against r + γ(1−done)·V̄(s')
        self.v_target.forward_batch(bt.next_state, b, &mut w.v_next);
        concat_rows(&mut w.sa, bt.state, s, bt.action, a);
        if split {
            self.q1
                .forward_batch_from_lead(&w.q1_lead, bt.action, b, &mut w.q1);
            self.q2
                .forward_batch_from_lead(&w.q2_lead, bt.action, b, &mut w.q2);
        } else {
            self.q1.forward_batch(&w.sa, b, &mut w.q1);
            self.q2.forward_batch(&w.sa, b, &mut w.q2);
        }
        {
            let (vn, q1, q2) = (w.v_next.output(), w.q1.output(), w.q2.output());
            for r in 0..b {
                let y = td_target(bt.reward[r], bt.done[r], vn[r], gamma);
                w.d_q1[r] = q1[r] - y;
                w.d_q2[r] = q2[r] - y;
            }
        }
        let loss_q1 = half_mse_value(&w.d_q1);
        let loss_q2 = half_mse_value(&w.d_q2);

        // ---- L_V against min Q(s, a_θ) − α·log π
        self.v.forward_batch(bt.state, b, &mut w.v);
        {
            let v = w.v.output();
            for r in 0..b {
                w.d_v[r] = v[r] - (w.qmin[r] - (w.logp[r] * alpha_f + 0.0));
            }
        }
        let loss_v = half_mse_value(&w.d_v);

        // ---- L_π = mean(α·log π − min Q), L_α = mean(−log α·(log π + H̃))
        for r in 0..b {
            w.tmp[r] = (w.logp[r] * alpha_f + 0.0) - w.qmin[r];
        }
        let loss_actor = mean_value(&w.tmp);
        let h = self.params.target_entropy as f32;
        let la = self.log_alpha;
        for r in 0..b {
            w.tmp[r] = -((w.logp[r] * 1.0 + h) * la);
        }
        let loss_alpha = mean_value(&w.tmp);
        let log_prob = mean_value(&w.logp);
        let (q_abs_mean, q_abs_max) = q_abs_stats(w.q1.output(), w.q2.output());

        // ---- gradients, all at the pre-step parameters
        // Q1, Q2, V: ((pred − target)·c)·2
        let c = half_mse_grad_scale(b);
        for r in 0..b {
            w.g_q1[r] = (w.d_q1[r] * c) * 2.0 + 0.0;
            w.g_q2[r] = (w.d_q2[r] * c) * 2.0 + 0.0;
            w.g_v[r] = (w.d_v[r] * c) * 2.0 + 0.0;
        }
        let g = &mut self.grads;
        self.q1.transpose_weights(&mut w.q1_t);
        self.q1.backward_transposed(
            &w.sa,
            &w.q1,
            &w.g_q1,
            &mut w.scratch,
            &w.q1_t,
            Some(&mut g.q1),
            None,
        );
        self.q2.transpose_weights(&mut w.q2_t);
        self.q2.backward_transposed(
            &w.sa,
            &w.q2,
            &w.g_q2,
            &mut w.scratch,
            &w.q2_t,
            Some(&mut g.q2),
            None,
        );
        self.v
            .backward(bt.state, &w.v, &w.g_v, &mut w.scratch, Some(&mut g.v), None);

        // actor: ∂L_π/∂min Q = −1/B, split by candle's minimum mask (ties halve)
        let gm = 1.0f32 * inv_b + 0.0;
        {
            let (q1p, q2p) = (w.q1_pi.output(), w.q2_pi.output());
            w.rows1.clear();
            w.rows2.clear();
            for r in 0..b {
                let m1 = if w.qmin[r] == q1p[r] { 1.0f32 } else { 0.0 };
                let m2 = if w.qmin[r] == q2p[r] { 1.0f32 } else { 0.0 };
                if m1 != 0.0 {
                    w.rows1.push(r);
                }
                if m2 != 0.0 {
                    w.rows2.push(r);
                }
                let dq = 0.0 - gm;
                w.g_q1_pi[r] = (m1 * dq) / (m2 * 1.0 + 1.0);
                w.g_q2_pi[r] = (m2 * dq) / (m1 * 1.0 + 1.0);
            }
        }
        // the frozen Q nets: gradient w.r.t. the action columns of [s, a_θ] only, each on
        // the rows whose minimum it is (the others' gradient is zero)
        self.q2.input_grad_rows(
            &w.q2_pi,
            &w.g_q2_pi,
            &w.rows2,
            &mut w.scratch,
            &w.q2_t,
            &mut w.sub,
            InputGrad {
                first_col: s,
                out: &mut w.da2,
            },
        );
        self.q1.input_grad_rows(
            &w.q1_pi,
            &w.g_q1_pi,
            &w.rows1,
            &mut w.scratch,
            &w.q1_t,
            &mut w.sub,
            InputGrad {
                first_col: s,
                out: &mut w.da1,
            },
        );
        // back through the sample to the actor head
        let dlogp_all = gm * alpha_f + 0.0;
        let out = w.actor.output();
        for r in 0..b {
            for i in 0..a {
                let k = r * a + i;
                let (x, qe, q1e, act) = (w.x[k], w.qe[k], w.q1e[k], w.act[k]);
                let da = (0.0 + w.da2[k]) + w.da1[k];
                let dlog_n = dlogp_all;
                let dlog_det = 0.0 - dlogp_all;
                let dd = (dlog_det * 2.0 + 0.0) * 1.0 + 0.0;
                let dn = dd;
                let dsp = 0.0 - dd;
                let dq = (dsp / q1e) * 1.0 + 0.0;
                let dab = 0.0 - dq * qe;
                let sgn = if x >= 0.0 { 1.0f32 } else { -1.0 };
                let relu_m = if x >= 0.0 { 1.0f32 } else { 0.0 };
                let dx = (0.0 + dab * sgn) + dsp * relu_m;
                let mdt = (act * act) * 1.0 + -1.0;
                let du = ((0.0 - da * mdt) + (dx * -2.0 + 0.0)) - dn;
                let dstd = du * w.eps[k];
                let dls = (0.0 + dstd * w.std[k]) - (dlog_n * 1.0 + 0.0);
                let (mx, ls) = (w.mx[k], w.ls[k]);
                let raw = out[r * 2 * a + a + i];
                let ml = if ls == mx { 1.0f32 } else { 0.0 };
                let mr = if ls == LOG_STD_MAX { 1.0f32 } else { 0.0 };
                let dmx = (ml * dls) / (mr * 1.0 + 1.0);
                let ml2 = if mx == raw { 1.0f32 } else { 0.0 };
                let mr2 = if mx == LOG_STD_MIN { 1.0f32 } else { 0.0 };
                let draw = (ml2 * dmx) / (mr2 * 1.0 + 1.0);
                w.g_actor[r * 2 * a + i] = du;
                w.g_actor[r * 2 * a + a + i] = draw;
            }
        }
        self.actor.backward(
            bt.obs,
            &w.actor,
            &w.g_actor,
            &mut w.scratch,
            Some(&mut g.actor),
            None,
        );
        // log α: Σ_b (−1/B)·(log π + H̃), summed in row order
        let mut dla = 0.0f32;
        for r in 0..b {
            dla += (0.0 - gm) * (w.logp[r] * 1.0 + h);
        }
        g.log_alpha = 0.0 + dla;

        // ---- the steps, then the soft target update
        let grad_norm_q = global_norm([g.q1.as_slice(), g.q2.as_slice()]);
        let grad_norm_v = global_norm([g.v.as_slice()]);
        let grad_norm_actor = global_norm([g.actor.as_slice()]);
        self.opt_q
            .step_groups([(self.q1.params_mut(), &g.q1), (self.q2.params_mut(), &g.q2)])?;
        self.opt_v.step(self.v.params_mut(), &g.v)?;
        self.opt_actor.step(self.actor.params_mut(), &g.actor)?;
        self.opt_alpha.step(
            std::slice::from_mut(&mut self.log_alpha),
            std::slice::from_ref(&g.log_alpha),
        )?;
        if let Some(floor) = self.params.log_alpha_floor() {
            if self.log_alpha < floor {
                self.log_alpha = floor;
            }
        }
        self.v_target.soft_update_from(&self.v, self.params.tau)?;
        self.updates += 1;
        Ok(SacLosses {
            loss_q: 0.5 * (loss_q1 + loss_q2),
            loss_q1,
            loss_q2,
            loss_v,
            loss_actor,
            loss_alpha,
            alpha,
            log_prob,
            q_abs_mean,
            q_abs_max,
            grad_norm_q,
            grad_norm_v,
            grad_norm_actor,
        })
    }
}

impl Checkpoint for FusedSac {
    /// Same keys and metadata as `SacAgent::export`.
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        file.set_meta("kind", "sac");
        file.set_meta("params", serde_json::to_string(&self.params)?);
        for net in [&self.actor, &self.v, &self.v_target, &self.q1, &self.q2] {
            net.export(file)?;
        }
        file.put_f32("log_alpha", &[1], vec![self.log_alpha])?;
        self.opt_actor.export("opt.actor", file)?;
        self.opt_v.export("opt.v", file)?;
        self.opt_q.export("opt.q", file)?;
        self.opt_alpha.export("opt.alpha", file)?;
        put_rng(file, "rng", &self.rng)?;
        file.set_meta("updates", self.updates.to_string());
        Ok(())
    }
    /// Restores a checkpoint written by either backend (shapes must match).
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        check_agent_header(file, "sac", &self.params, SacParams::same_shape)?;
        for net in [
            &mut self.actor,
            &mut self.v,
            &mut self.v_target,
            &mut self.q1,
            &mut self.q2,
        ] {
            net.import(file)?;
        }
        self.log_alpha = file.f32_shaped("log_alpha", &[1])?[0];
        self.opt_actor.import("opt.actor", file)?;
        self.opt_v.import("opt.v", file)?;
        self.opt_q.import("opt.q", file)?;
        self.opt_alpha.import("opt.alpha", file)?;
        self.rng = get_rng(file, "rng")?;
        self.updates = file.meta_parse("updates")?;
        Ok(())
    }
}

impl crate::agents::learner::Tier1Learner for FusedSac {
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
