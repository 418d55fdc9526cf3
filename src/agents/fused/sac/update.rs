//! One SAC update of [`FusedSac`] in the order of the math (see the parent module and
//! [`crate::agents::sac`]'s docs): the policy sample, the four losses each with its
//! backward at the pre-step parameters, then the Adam steps and the soft update of V̄.

#![allow(clippy::needless_range_loop)] // row/column index arithmetic mirrors the formulas

use super::*;

impl FusedSac {
    /// The update proper (noise already in `work.eps`), in the order of the module docs of
    /// [`crate::agents::sac`]: the policy sample, the four losses each with its backward
    /// (all at the pre-step parameters), then the Adam steps and the soft update of V̄.
    pub(super) fn step_core(&mut self, batch: &ContinuousSlices<'_>) -> Result<SacLosses> {
        // α before its step: a constant inside the losses
        let alpha = self.alpha();
        self.sample_policy(batch.obs);
        self.q_on_policy_sample(batch.state);
        let loss_v = self.v_loss(batch.state, alpha);
        let (loss_q1, loss_q2) = self.q_losses(batch);
        let loss_bc = self.bc_loss(batch);
        let loss_actor = self.actor_loss(batch.obs, alpha, loss_bc.is_some());
        let loss_alpha = self.alpha_loss();
        let log_prob = mean_value(&self.work.log_prob);
        let (q_abs_mean, q_abs_max) = q_abs_stats(self.work.q1.output(), self.work.q2.output());
        let [grad_norm_q, grad_norm_v, grad_norm_actor] = self.apply_steps()?;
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
            loss_bc: loss_bc.unwrap_or(0.0),
        })
    }

    /// The reparameterised sample of every row, from the actor head `[μ | ℓ_raw]`:
    /// `ℓ = clamp(ℓ_raw, LOG_STD_MIN, LOG_STD_MAX)`, `σ = exp(ℓ)`, `u = μ + σ·ε`,
    /// `a_θ = tanh(u)` and
    /// `log π(a_θ|o) = Σᵢ [log N(uᵢ; μᵢ, σᵢ) − log(1 − tanh²uᵢ)]` with
    /// `log N = −½ε² − ℓ − ½ln 2π` and `log(1 − tanh²u) = 2(ln 2 − u − softplus(−2u))`,
    /// `softplus(x) = max(x, 0) + ln(1 + e^{−|x|})`; each in candle's operation order and
    /// rounding. Keeps what [`FusedSac::actor_loss`]'s backward reads.
    fn sample_policy(&mut self, obs: &[f32]) {
        let w = &mut self.work;
        let (b, a) = (w.batch, self.params.act_dim);
        self.actor.forward_batch(obs, b, &mut w.actor);
        let head = w.actor.output();
        let ln_2 = std::f64::consts::LN_2 as f32;
        let neg_half_ln_2pi = (-HALF_LN_2PI) as f32;
        for r in 0..b {
            let mut log_prob = 0.0f32;
            for i in 0..a {
                let k = r * a + i;
                let mean = head[r * 2 * a + i];
                let raw_log_std = head[r * 2 * a + a + i];
                let log_std_floored = if raw_log_std < LOG_STD_MIN {
                    LOG_STD_MIN
                } else {
                    raw_log_std
                };
                let log_std = if log_std_floored > LOG_STD_MAX {
                    LOG_STD_MAX
                } else {
                    log_std_floored
                };
                let std = log_std.exp();
                let eps = w.eps[k];
                let u = mean + std * eps;
                let action = u.tanh();
                let log_normal = (((eps * eps) * -0.5 + 0.0) - log_std) * 1.0 + neg_half_ln_2pi;
                let neg_2u = u * -2.0 + 0.0;
                let exp_neg_abs = (-neg_2u.abs()).exp();
                let one_plus_exp = exp_neg_abs * 1.0 + 1.0;
                let softplus = neg_2u.max(0.0) + one_plus_exp.ln();
                let log_det = ((-u - softplus) * 1.0 + ln_2) * 2.0 + 0.0;
                log_prob += log_normal - log_det;
                w.log_std_floored[k] = log_std_floored;
                w.log_std[k] = log_std;
                w.std[k] = std;
                w.policy_action[k] = action;
                w.neg_2u[k] = neg_2u;
                w.exp_neg_abs[k] = exp_neg_abs;
                w.one_plus_exp[k] = one_plus_exp;
            }
            w.log_prob[r] = log_prob;
        }
    }

    /// `Q1(s, a_θ)`, `Q2(s, a_θ)` (frozen: no parameter gradient is ever taken of them) and
    /// their minimum. Where the first layer splits, each Q net's state part `s·W₀[..S]` is
    /// computed here once and reused by [`FusedSac::q_losses`] for `Q(s, a)`.
    fn q_on_policy_sample(&mut self, state: &[f32]) {
        let w = &mut self.work;
        let (b, s, a) = (w.batch, self.params.state_dim, self.params.act_dim);
        let action = &w.policy_action;
        if self.q1.first_layer_splits(b, s) {
            let (q1_state, q2_state) = (&mut w.q1_state_part, &mut w.q2_state_part);
            self.q1.first_layer_lead(state, s, s, b, q1_state);
            self.q2.first_layer_lead(state, s, s, b, q2_state);
            self.q1
                .forward_batch_from_lead(q1_state, action, b, &mut w.q1_policy);
            self.q2
                .forward_batch_from_lead(q2_state, action, b, &mut w.q2_policy);
        } else {
            let state_action = &mut w.state_policy_action;
            concat_rows(state_action, state, s, action, a);
            self.q1.forward_batch(state_action, b, &mut w.q1_policy);
            self.q2.forward_batch(state_action, b, &mut w.q2_policy);
        }
        let (q1, q2) = (w.q1_policy.output(), w.q2_policy.output());
        for r in 0..b {
            w.q_min[r] = if q1[r] > q2[r] { q2[r] } else { q1[r] };
        }
    }

    /// `L_V = ½·mean((V(s) − y_V)²)`, `y_V = sg[min(Q1,Q2)(s, a_θ) − α·log π(a_θ|o)]`, and
    /// V's parameter gradient from `∂L_V/∂V(s) = (V(s) − y_V)/B` (candle's
    /// `((V − y_V)·c)·2`, `c = ½·(1/B)`).
    fn v_loss(&mut self, state: &[f32], alpha: f64) -> f64 {
        let w = &mut self.work;
        let b = w.batch;
        let alpha = alpha as f32;
        self.v.forward_batch(state, b, &mut w.v);
        let v = w.v.output();
        for r in 0..b {
            w.v_error[r] = v[r] - (w.q_min[r] - (w.log_prob[r] * alpha + 0.0));
        }
        let loss = half_mse_value(&w.v_error);
        let c = half_mse_grad_scale(b);
        for r in 0..b {
            w.d_v[r] = (w.v_error[r] * c) * 2.0 + 0.0;
        }
        self.v.backward(
            state,
            &w.v,
            &w.d_v,
            &mut w.scratch,
            Some(&mut self.grads.v),
            None,
        );
        loss
    }

    /// `L_Qm = ½·mean((Qm(s, a) − y)²)`, `y = sg[r + γ(1 − done)·V̄(s')]`, m = 1, 2, and
    /// each Q net's parameter gradient from `∂L_Qm/∂Qm(s, a) = (Qm(s, a) − y)/B` (as in
    /// [`FusedSac::v_loss`]). Transposes the Q weights for [`FusedSac::actor_loss`] too.
    fn q_losses(&mut self, batch: &ContinuousSlices<'_>) -> (f64, f64) {
        let w = &mut self.work;
        let (b, s, a) = (w.batch, self.params.state_dim, self.params.act_dim);
        let gamma = self.params.gamma as f32;
        self.v_target
            .forward_batch(batch.next_state, b, &mut w.v_target_next);
        concat_rows(&mut w.state_action, batch.state, s, batch.action, a);
        if self.q1.first_layer_splits(b, s) {
            self.q1
                .forward_batch_from_lead(&w.q1_state_part, batch.action, b, &mut w.q1);
            self.q2
                .forward_batch_from_lead(&w.q2_state_part, batch.action, b, &mut w.q2);
        } else {
            self.q1.forward_batch(&w.state_action, b, &mut w.q1);
            self.q2.forward_batch(&w.state_action, b, &mut w.q2);
        }
        let (v_next, q1, q2) = (w.v_target_next.output(), w.q1.output(), w.q2.output());
        for r in 0..b {
            let y = td_target(batch.reward[r], batch.done[r], v_next[r], gamma);
            w.q1_error[r] = q1[r] - y;
            w.q2_error[r] = q2[r] - y;
        }
        let losses = (half_mse_value(&w.q1_error), half_mse_value(&w.q2_error));
        let c = half_mse_grad_scale(b);
        for r in 0..b {
            w.d_q1[r] = (w.q1_error[r] * c) * 2.0 + 0.0;
            w.d_q2[r] = (w.q2_error[r] * c) * 2.0 + 0.0;
        }
        self.q1.transpose_weights(&mut w.q1_weights_t);
        self.q1.backward_transposed(
            &w.state_action,
            &w.q1,
            &w.d_q1,
            &mut w.scratch,
            &w.q1_weights_t,
            Some(&mut self.grads.q1),
            None,
        );
        self.q2.transpose_weights(&mut w.q2_weights_t);
        self.q2.backward_transposed(
            &w.state_action,
            &w.q2,
            &w.d_q2,
            &mut w.scratch,
            &w.q2_weights_t,
            Some(&mut self.grads.q2),
            None,
        );
        losses
    }

    /// `L_BC = λ·mean_b(d_b·Σᵢ(tanh μᵢ(o_b) − a_b,i)²)`, λ = [`bc_scale`] (a constant), and
    /// its gradient at μ in candle's graph order: from `(x·(1/B))·λ`,
    /// `g_b = ((λ·1)·(1/B))·d_b`; the square's `(diff·g_b)·2`; tanh's `·(tanh²μ − 1)`, kept
    /// in `d_bc` for [`FusedSac::actor_loss`] to subtract. `None` (nothing written) without
    /// `bc_weight` or demonstration flags.
    fn bc_loss(&mut self, batch: &ContinuousSlices<'_>) -> Option<f64> {
        if self.params.bc_weight == 0.0 || batch.demo.is_empty() {
            return None;
        }
        let w = &mut self.work;
        let (b, a) = (w.batch, self.params.act_dim);
        let lambda = bc_scale(self.params.bc_weight, &w.q_min) as f32;
        let head = w.actor.output();
        let inv_b = (1.0 / b as f64) as f32;
        let d_row_mean = (1.0f32 * lambda + 0.0) * inv_b + 0.0;
        for r in 0..b {
            let mut squares = 0.0f32;
            let d_row = d_row_mean * batch.demo[r];
            for i in 0..a {
                let k = r * a + i;
                let tanh_mean = head[r * 2 * a + i].tanh();
                let diff = tanh_mean - batch.action[k];
                squares += diff * diff;
                let d_tanh = (diff * d_row) * 2.0 + 0.0;
                w.d_bc[k] = d_tanh * ((tanh_mean * tanh_mean) * 1.0 + -1.0);
            }
            w.loss_terms[r] = squares * batch.demo[r];
        }
        Some((mean_value(&w.loss_terms) as f32 * lambda + 0.0) as f64)
    }

    /// `L_π = mean(α·log π(a_θ|o) − min(Q1,Q2)(s, a_θ))` with the Q nets frozen, and the
    /// actor's parameter gradient:
    ///
    /// * `∂L_π/∂log π = α/B`; `∂L_π/∂min = −1/B`, passed to the Q net that is the minimum
    ///   (half to each on a tie, candle's `minimum` backward), then through that frozen net
    ///   to the action columns of `[s, a_θ]`: `g_a = ∂L_π/∂a_θ`, on only its rows;
    /// * through the sample ([`FusedSac::sample_policy`]):
    ///   `∂L/∂u = g_a·(1 − a²) − (α/B)·∂log(1 − tanh²u)/∂u` (the latter through candle's
    ///   softplus graph), `∂L/∂μ = ∂L/∂u`,
    ///   `∂L/∂ℓ = ∂L/∂u·ε·σ − α/B` (from `log N`'s `−ℓ`), passed back through the two
    ///   clamps to `ℓ_raw` (zero outside `[LOG_STD_MIN, LOG_STD_MAX]`, halved at a bound);
    /// * with `with_bc`, `∂L_BC/∂μ` of [`FusedSac::bc_loss`] added to `∂L/∂μ`;
    /// * the actor's backward from `[∂L/∂μ | ∂L/∂ℓ_raw]`.
    ///
    /// Needs the transposed Q weights of [`FusedSac::q_losses`].
    fn actor_loss(&mut self, obs: &[f32], alpha: f64, with_bc: bool) -> f64 {
        let w = &mut self.work;
        let (b, s, a) = (w.batch, self.params.state_dim, self.params.act_dim);
        let alpha = alpha as f32;
        for r in 0..b {
            w.loss_terms[r] = (w.log_prob[r] * alpha + 0.0) - w.q_min[r];
        }
        let loss = mean_value(&w.loss_terms);

        // ∂L_π/∂min Q = −1/B, split by candle's minimum mask (ties halve)
        let inv_b = 1.0f32 * (1.0 / b as f64) as f32 + 0.0;
        let (q1, q2) = (w.q1_policy.output(), w.q2_policy.output());
        w.q1_min_rows.clear();
        w.q2_min_rows.clear();
        for r in 0..b {
            let q1_is_min = if w.q_min[r] == q1[r] { 1.0f32 } else { 0.0 };
            let q2_is_min = if w.q_min[r] == q2[r] { 1.0f32 } else { 0.0 };
            if q1_is_min != 0.0 {
                w.q1_min_rows.push(r);
            }
            if q2_is_min != 0.0 {
                w.q2_min_rows.push(r);
            }
            let d_min = 0.0 - inv_b;
            w.d_q1_policy[r] = (q1_is_min * d_min) / (q2_is_min * 1.0 + 1.0);
            w.d_q2_policy[r] = (q2_is_min * d_min) / (q1_is_min * 1.0 + 1.0);
        }
        // the frozen Q nets: gradient w.r.t. the action columns of [s, a_θ] only, each on
        // the rows whose minimum it is (the others' gradient is zero)
        self.q2.input_grad_rows(
            &w.q2_policy,
            &w.d_q2_policy,
            &w.q2_min_rows,
            &mut w.scratch,
            &w.q2_weights_t,
            &mut w.row_subset,
            InputGrad {
                first_col: s,
                out: &mut w.d_action_q2,
            },
        );
        self.q1.input_grad_rows(
            &w.q1_policy,
            &w.d_q1_policy,
            &w.q1_min_rows,
            &mut w.scratch,
            &w.q1_weights_t,
            &mut w.row_subset,
            InputGrad {
                first_col: s,
                out: &mut w.d_action_q1,
            },
        );

        // back through the sample to the actor head, in candle's graph order
        let d_log_prob = inv_b * alpha + 0.0;
        let head = w.actor.output();
        for r in 0..b {
            for i in 0..a {
                let k = r * a + i;
                let d_action = (0.0 + w.d_action_q2[k]) + w.d_action_q1[k];
                // log π = log N − log_det
                let d_log_normal = d_log_prob;
                let d_log_det = 0.0 - d_log_prob;
                // log_det = ((−u − softplus) + ln 2)·2
                let d_neg_u = (d_log_det * 2.0 + 0.0) * 1.0 + 0.0;
                let d_softplus = 0.0 - d_neg_u;
                // softplus = max(x, 0) + ln(1 + e^{−|x|}), x = −2u
                let d_exp_neg_abs = (d_softplus / w.one_plus_exp[k]) * 1.0 + 0.0;
                let d_abs = 0.0 - d_exp_neg_abs * w.exp_neg_abs[k];
                let x = w.neg_2u[k];
                let sign_x = if x >= 0.0 { 1.0f32 } else { -1.0 };
                let x_positive = if x >= 0.0 { 1.0f32 } else { 0.0 };
                let d_x = (0.0 + d_abs * sign_x) + d_softplus * x_positive;
                // a = tanh(u): ∂a/∂u = 1 − a², written −(a² − 1)
                let action = w.policy_action[k];
                let tanh_grad_neg = (action * action) * 1.0 + -1.0;
                let d_u = ((0.0 - d_action * tanh_grad_neg) + (d_x * -2.0 + 0.0)) - d_neg_u;
                // u = μ + σ·ε, σ = exp(ℓ); log N = −½ε² − ℓ − ½ln 2π
                let d_std = d_u * w.eps[k];
                let d_log_std = (0.0 + d_std * w.std[k]) - (d_log_normal * 1.0 + 0.0);
                // ℓ = min(ℓ_floored, MAX), ℓ_floored = max(ℓ_raw, MIN)
                let (floored, log_std) = (w.log_std_floored[k], w.log_std[k]);
                let raw_log_std = head[r * 2 * a + a + i];
                let through_min = if log_std == floored { 1.0f32 } else { 0.0 };
                let at_max = if log_std == LOG_STD_MAX { 1.0f32 } else { 0.0 };
                let d_floored = (through_min * d_log_std) / (at_max * 1.0 + 1.0);
                let through_max = if floored == raw_log_std { 1.0f32 } else { 0.0 };
                let at_min = if floored == LOG_STD_MIN { 1.0f32 } else { 0.0 };
                let d_raw_log_std = (through_max * d_floored) / (at_min * 1.0 + 1.0);
                w.d_actor_head[r * 2 * a + i] = if with_bc { d_u - w.d_bc[k] } else { d_u };
                w.d_actor_head[r * 2 * a + a + i] = d_raw_log_std;
            }
        }
        self.actor.backward(
            obs,
            &w.actor,
            &w.d_actor_head,
            &mut w.scratch,
            Some(&mut self.grads.actor),
            None,
        );
        loss
    }

    /// `L_α = mean(−log α·(sg[log π(a_θ|o)] + H̃))` and its gradient
    /// `∂L_α/∂log α = Σ_b (−1/B)·(log π_b + H̃)`, summed in row order.
    fn alpha_loss(&mut self) -> f64 {
        let w = &mut self.work;
        let b = w.batch;
        let target_entropy = self.params.target_entropy as f32;
        for r in 0..b {
            w.loss_terms[r] = -((w.log_prob[r] * 1.0 + target_entropy) * self.log_alpha);
        }
        let loss = mean_value(&w.loss_terms);
        let inv_b = 1.0f32 * (1.0 / b as f64) as f32 + 0.0;
        let mut d_log_alpha = 0.0f32;
        for r in 0..b {
            d_log_alpha += (0.0 - inv_b) * (w.log_prob[r] * 1.0 + target_entropy);
        }
        self.grads.log_alpha = 0.0 + d_log_alpha;
        loss
    }

    /// The global gradient norms `[Q1+Q2, V, actor]` before the steps, then the Adam steps
    /// of Q1+Q2, V, the actor and log α (with its floor), then `V̄ ← τ·V̄ + (1 − τ)·V`.
    fn apply_steps(&mut self) -> Result<[f64; 3]> {
        let g = &self.grads;
        let norms = [
            global_norm([g.q1.as_slice(), g.q2.as_slice()]),
            global_norm([g.v.as_slice()]),
            global_norm([g.actor.as_slice()]),
        ];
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
        Ok(norms)
    }
}
