//! Tier-1 reward parts and tier-2 reward (MODEL.md §8, `equ: reward for charge`,
//! `equ: reward for information`, `equ: dqn reward`).

use crate::config::{PotentialOwed, WetRatio};

/// Unweighted parts of UAV u's tier-1 reward for one slot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardParts {
    pub b_wet: f64,
    pub b_wdc: f64,
    pub b_es: f64,
    pub b_sd: f64,
    /// Our addition: `b_BAT = −1` if `B_u[t+1] < B_U^min`, else 0 (the constraint the paper
    /// states but b_ES only weighs linearly).
    pub b_bat: f64,
    /// Our addition: `b_CMIN`, minus the WNs' summed shortfall below the pro-rata C_min,
    /// in units of C_min ([`b_cmin`]), or the data credited up to it ([`b_cmin_credit`]).
    pub b_cmin: f64,
    /// Our addition: `b_RES`, minus the UAV's shortfall below the energy it needs to end above
    /// B_U^min at its most economical speed, in units of B_U^max − B_U^min ([`b_res`]).
    pub b_res: f64,
    /// Our addition: `b_POT = γ_Φ·Φ(s[t+1]) − Φ(s[t])`, shaping towards the WNs still short of
    /// C_min ([`coverage_potential`]; γ_Φ as `Params::potential_gamma`); the same for every UAV.
    pub b_pot: f64,
}

/// Weights of our terms (`reward.battery_penalty`, `reward.cmin_penalty`,
/// `reward.reserve_penalty`, `reward.potential_weight`); all 0 is the paper's reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConstraintWeights {
    /// ξ_B, weight of b_BAT.
    pub battery: f64,
    /// ξ_C, weight of b_CMIN.
    pub cmin: f64,
    /// ξ_R, weight of b_RES.
    pub reserve: f64,
    /// κ, weight of b_POT.
    pub potential: f64,
}

impl RewardParts {
    /// `r = ξ1·b_WET + ξ2·b_WDC + ξ3·b_ES + ξ4·b_SD`.
    pub fn weighted(&self, xi: &[f64; 4]) -> f64 {
        xi[0] * self.b_wet + xi[1] * self.b_wdc + xi[2] * self.b_es + xi[3] * self.b_sd
    }

    /// The paper's weighted sum plus `ξ_B·b_BAT + ξ_C·b_CMIN + ξ_R·b_RES + κ·b_POT`, each added only
    /// when its weight is non-zero (all 0: the paper's reward, unchanged to the bit).
    pub fn total(&self, xi: &[f64; 4], w: &ConstraintWeights) -> f64 {
        let mut r = self.weighted(xi);
        for (weight, b) in self.constraint_terms(w) {
            if weight != 0.0 {
                r += weight * b;
            }
        }
        r
    }

    /// (weight, part) of our terms: b_BAT, b_CMIN, b_RES, b_POT.
    fn constraint_terms(&self, w: &ConstraintWeights) -> [(f64, f64); 4] {
        [
            (w.battery, self.b_bat),
            (w.cmin, self.b_cmin),
            (w.reserve, self.b_res),
            (w.potential, self.b_pot),
        ]
    }

    /// Each weighted term, in `train.csv`'s order: ξ1·b_WET, ξ2·b_WDC, ξ3·b_ES, ξ4·b_SD,
    /// ξ_B·b_BAT, ξ_C·b_CMIN, ξ_R·b_RES, κ·b_POT.
    pub fn weighted_terms(&self, xi: &[f64; 4], w: &ConstraintWeights) -> [f64; 8] {
        let [(wb, bat), (wc, cmin), (wr, res), (wp, pot)] = self.constraint_terms(w);
        [
            xi[0] * self.b_wet,
            xi[1] * self.b_wdc,
            xi[2] * self.b_es,
            xi[3] * self.b_sd,
            wb * bat,
            wc * cmin,
            wr * res,
            wp * pot,
        ]
    }
}

/// `(t/T)·C_min`, the data a WN is due by the end of slot t on the pro-rata schedule.
fn pro_rata_c_min(slot: usize, slots: usize, c_min: f64) -> f64 {
    slot as f64 / slots as f64 * c_min
}

/// `b_CMIN = −Σ_w max(0, (t/T)·C_min − Σ_{t'≤t} C_w[t']) / C_min` over every WN (E- and
/// I-nodes): unlike b_WDC, one WN's surplus does not offset another's shortfall. 0 when
/// C_min = 0.
pub fn b_cmin(data_acc: &[f64], slot: usize, slots: usize, c_min: f64) -> f64 {
    if c_min <= 0.0 {
        return 0.0;
    }
    let expected = pro_rata_c_min(slot, slots, c_min);
    -data_acc
        .iter()
        .map(|c| (expected - c).max(0.0))
        .sum::<f64>()
        / c_min
}

/// b_CMIN of [`CminForm::Credit`](crate::config::CminForm::Credit):
/// `Σ_w min(Σ_{t'≤t} C_w[t'], (t/T)·C_min)/C_min`, i.e. [`b_cmin`] + W·t/T. 0 when C_min = 0.
pub fn b_cmin_credit(data_acc: &[f64], slot: usize, slots: usize, c_min: f64) -> f64 {
    if c_min <= 0.0 {
        return 0.0;
    }
    let expected = pro_rata_c_min(slot, slots, c_min);
    data_acc.iter().map(|c| c.min(expected)).sum::<f64>() / c_min
}

/// `b_RES = min(0, B_u[t+1] − B_U^min − (T − t)·θ·P_min) / (B_U^max − B_U^min)` with
/// `P_min = min_V P_pro(V)`: negative once the UAV cannot end above B_U^min even flying at
/// its most economical speed for the remaining T − t slots, and growing with the shortfall.
pub fn b_res(
    battery_after_j: f64,
    battery_min_j: f64,
    battery_max_j: f64,
    slots_left: usize,
    reserve_per_slot_j: f64,
) -> f64 {
    let margin = battery_after_j - battery_min_j - slots_left as f64 * reserve_per_slot_j;
    margin.min(0.0) / (battery_max_j - battery_min_j)
}

/// `Φ(s) = −Σ_w max(0, 1 − C_w^cum/C_min) · min_u ‖q_u − w_w‖ / D`, with D the area's
/// diagonal: each WN still short of C_min, weighted by the share of C_min it still owes
/// ([`PotentialOwed::Full`]: by 1 until it has sent C_min), at its distance (horizontal)
/// from the nearest UAV. −W ≤ Φ ≤ 0; 0 when C_min = 0.
pub fn coverage_potential(
    uav_xy: &[[f64; 2]],
    wn_xy: &[[f64; 2]],
    data_acc: &[f64],
    c_min: f64,
    area_m: [f64; 2],
    owed_form: PotentialOwed,
) -> f64 {
    if c_min <= 0.0 {
        return 0.0;
    }
    let diagonal_m = area_m[0].hypot(area_m[1]);
    let mut phi = 0.0;
    for (w, p) in wn_xy.iter().enumerate() {
        let owed = match owed_form {
            PotentialOwed::Share => (1.0 - data_acc[w] / c_min).max(0.0),
            PotentialOwed::Full if data_acc[w] < c_min => 1.0,
            PotentialOwed::Full => 0.0,
        };
        if owed > 0.0 {
            let nearest_m = uav_xy
                .iter()
                .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
                .fold(f64::INFINITY, f64::min);
            phi -= owed * nearest_m / diagonal_m;
        }
    }
    phi
}

/// `b_POT = γ·Φ(s[t+1]) − Φ(s[t])`, potential-based shaping (Ng, Harada & Russell 1999):
/// with γ the tier-1 learner's discount it leaves the optimal policies unchanged, and with
/// one potential for all UAVs it leaves their equilibria unchanged (Devlin & Kudenko 2011).
/// Φ(s[T+1]) is the final state's potential, not 0, so the return gains γ^T·Φ(s[T+1]): a
/// bonus for ending near the WNs still short of C_min.
pub fn b_pot(phi_before: f64, phi_after: f64, gamma: f64) -> f64 {
    gamma * phi_after - phi_before
}

/// `b_BAT`: −1 when the UAV's battery after the slot is below `B_U^min`, else 0.
pub fn b_bat(battery_after_j: f64, battery_min_j: f64) -> f64 {
    if battery_after_j < battery_min_j {
        -1.0
    } else {
        0.0
    }
}

/// `b_WET = N_u · Σ_{w∈E[t]} H_w[t]·ΔB_w^u` with `N_u = Σ_{w∈E[t]} ratio_{u,w}`, where
/// `ratio = e_{u,w}/E_har_w[t]` (or `e_{u,w}/ΔB_w^u` for [`WetRatio::BatteryIncrease`]) when
/// `ΔB_w^u > 0` (and the denominator > 0), else 0. `weight[w]` is H_w[t] (1 without HoE).
pub fn b_wet(
    is_enode: impl Fn(usize) -> bool,
    weight: impl Fn(usize) -> f64,
    delta_seen_j: &[f64],
    own_share_j: &[f64],
    harvested_j: &[f64],
    ratio: WetRatio,
) -> f64 {
    let mut n_u = 0.0;
    let mut weighted_gain = 0.0;
    for w in 0..delta_seen_j.len() {
        if !is_enode(w) {
            continue;
        }
        let delta = delta_seen_j[w];
        let denom = match ratio {
            WetRatio::Harvested => harvested_j[w],
            WetRatio::BatteryIncrease => delta,
        };
        if delta > 0.0 && denom > 0.0 {
            n_u += own_share_j[w] / denom;
        }
        weighted_gain += weight(w) * delta;
    }
    n_u * weighted_gain
}

/// `b_WDC = Σ_{w∈I[t]} (Σ_{t'≤t} C_w[t'] − (t/T)·C_min)`.
pub fn b_wdc(is_inode: &[bool], data_acc: &[f64], slot: usize, slots: usize, c_min: f64) -> f64 {
    let expected = pro_rata_c_min(slot, slots, c_min);
    is_inode
        .iter()
        .zip(data_acc)
        .filter(|(i, _)| **i)
        .map(|(_, c)| c - expected)
        .sum()
}

/// `b_WDC` of [`WdcForm::Slot`](crate::config::WdcForm::Slot): `Σ_w C_w[t]`, the data all
/// WNs sent in slot t (only I-nodes send), so its sum over an episode is C_total.
pub fn b_wdc_slot(slot_data: &[f64]) -> f64 {
    slot_data.iter().sum()
}

/// `b_WDC` of [`WdcForm::Log`](crate::config::WdcForm::Log):
/// `Σ_w C_min·(ln(1 + C_w^cum[t]/C_min) − ln(1 + C_w^cum[t−1]/C_min))`, written
/// `C_min·ln(1 + C_w[t]/(C_min + C_w^cum[t−1]))` per WN; `data_acc` is C^cum[t] (this slot
/// included), `slot_data` C[t]. Needs C_min > 0.
pub fn b_wdc_log(data_acc: &[f64], slot_data: &[f64], c_min: f64) -> f64 {
    data_acc
        .iter()
        .zip(slot_data)
        .map(|(&cum, &d)| c_min * (d / (c_min + cum - d)).ln_1p())
        .sum()
}

/// Tier-2 reward: `Σ_{w∈I[t]} M_{u,w}[k] + Σ_{w∈I[t]} (C_w^u[t] − ((t−1)/T)·C_min)`.
pub fn tier2(
    own_data: f64,
    is_inode: &[bool],
    seen_data: &[f64],
    slot: usize,
    slots: usize,
    c_min: f64,
) -> f64 {
    let expected = pro_rata_c_min(slot - 1, slots, c_min);
    let backlog: f64 = is_inode
        .iter()
        .zip(seen_data)
        .filter(|(i, _)| **i)
        .map(|(_, c)| c - expected)
        .sum();
    own_data + backlog
}
