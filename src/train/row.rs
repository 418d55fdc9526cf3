//! One `train.csv` row (MODEL.md §14) and the per-episode accumulators it is made of.

use crate::agents::dqn::DqnStats;
use crate::agents::learner::Tier1Losses;

/// One row of `train.csv` (MODEL.md §14).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainRow {
    pub episode: usize,
    pub c_total: f64,
    pub return_sac: f64,
    pub return_dqn: f64,
    pub alpha: f64,
    pub loss_q: f64,
    pub loss_v: f64,
    pub loss_actor: f64,
    pub loss_dqn: f64,
    pub epsilon: f64,
    /// Diagnostics (after `elapsed_s` in `train.csv`): per-slot means over the episode and
    /// the UAVs of the weighted tier-1 reward terms ξ1·b_WET, ξ2·b_WDC, ξ3·b_ES, ξ4·b_SD.
    pub r_wet: f64,
    pub r_wdc: f64,
    pub r_es: f64,
    pub r_sd: f64,
    /// ξ_B·b_BAT, ξ_C·b_CMIN, ξ_R·b_RES: our constraint terms, means as above.
    pub r_bat: f64,
    pub r_cmin: f64,
    pub r_res: f64,
    /// Means over the episode's tier-1 updates: policy entropy estimate, mean |Q(s,a)| of
    /// the critics; the max |Q| over them.
    pub entropy: f64,
    pub q_abs_mean: f64,
    pub q_abs_max: f64,
    /// The DQN's mean and max |Q(o,a)| over the episode's updates.
    pub dqn_q_abs_mean: f64,
    pub dqn_q_abs_max: f64,
    /// Mean pre-step gradient norms over the episode's updates.
    pub grad_norm_q: f64,
    pub grad_norm_v: f64,
    pub grad_norm_actor: f64,
    pub grad_norm_dqn: f64,
    /// The episode's min_w C_w and min_u B_u[T+1] (its constraints, as `episodes.csv`).
    pub wn_min_data: f64,
    pub uav_min_end_battery_j: f64,
    /// ξ_C and ξ_R the episode was rewarded with (fixed, or moved by the dual ascent).
    pub xi_cmin: f64,
    pub xi_res: f64,
    /// κ·b_POT, the potential-based shaping term, mean as `r_wet`.
    pub r_pot: f64,
    /// The std of the discounted tier-1 return at the episode's end, mean over the UAVs
    /// (`agents::reward_norm`; measured whatever `sac.reward_norm`).
    pub return_std: f64,
    /// Mean `L_BC` over the episode's tier-1 updates (`sac.bc_weight`; 0 once the batches
    /// hold no demonstration, NaN without updates).
    pub loss_bc: f64,
}

/// Running mean (and max) that reports NaN when empty.
#[derive(Default, Clone, Copy)]
pub struct Mean {
    sum: f64,
    n: usize,
    max: f64,
}

impl Mean {
    pub fn add(&mut self, v: f64) {
        self.max = if self.n == 0 { v } else { self.max.max(v) };
        self.sum += v;
        self.n += 1;
    }
    pub fn get(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        }
    }
    pub fn max(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.max
        }
    }
}

/// Per-episode accumulators of the diagnostics in [`TrainRow`].
#[derive(Default, Clone, Copy)]
pub struct Diagnostics {
    /// Weighted reward terms ξ_i·b_i, summed over slots and UAVs.
    /// Sums of ξ1·b_WET, ξ2·b_WDC, ξ3·b_ES, ξ4·b_SD, ξ_B·b_BAT, ξ_C·b_CMIN, ξ_R·b_RES and
    /// κ·b_POT.
    pub reward_terms: [f64; 8],
    pub uav_slots: usize,
    pub entropy: Mean,
    pub q_abs_mean: Mean,
    pub q_abs_max: Mean,
    pub dqn_q_abs_mean: Mean,
    pub dqn_q_abs_max: Mean,
    pub grad_norm_q: Mean,
    pub grad_norm_v: Mean,
    pub grad_norm_actor: Mean,
    pub grad_norm_dqn: Mean,
    pub loss_bc: Mean,
}

impl Diagnostics {
    pub fn add_tier1(&mut self, l: &Tier1Losses) {
        self.entropy.add(l.entropy);
        self.q_abs_mean.add(l.q_abs_mean);
        self.q_abs_max.add(l.q_abs_max);
        self.grad_norm_q.add(l.grad_norm_q);
        self.grad_norm_v.add(l.grad_norm_v);
        self.grad_norm_actor.add(l.grad_norm_actor);
        self.loss_bc.add(l.loss_bc);
    }

    pub fn add_tier2(&mut self, s: &DqnStats) {
        self.dqn_q_abs_mean.add(s.q_abs_mean);
        self.dqn_q_abs_max.add(s.q_abs_max);
        self.grad_norm_dqn.add(s.grad_norm);
    }

    pub fn reward_term(&self, i: usize) -> f64 {
        match self.uav_slots {
            0 => f64::NAN,
            n => self.reward_terms[i] / n as f64,
        }
    }
}
