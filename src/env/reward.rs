//! Tier-1 reward parts and tier-2 reward (MODEL.md §8, `equ: reward for charge`,
//! `equ: reward for information`, `equ: dqn reward`).

use crate::config::WetRatio;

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
}

impl RewardParts {
    /// `r = ξ1·b_WET + ξ2·b_WDC + ξ3·b_ES + ξ4·b_SD`.
    pub fn weighted(&self, xi: &[f64; 4]) -> f64 {
        xi[0] * self.b_wet + xi[1] * self.b_wdc + xi[2] * self.b_es + xi[3] * self.b_sd
    }

    /// The paper's weighted sum plus `ξ_B·b_BAT` (`reward.battery_penalty`; 0: the paper's
    /// reward, unchanged to the bit).
    pub fn total(&self, xi: &[f64; 4], battery_penalty: f64) -> f64 {
        let r = self.weighted(xi);
        if battery_penalty == 0.0 {
            r
        } else {
            r + battery_penalty * self.b_bat
        }
    }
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
    let expected = slot as f64 / slots as f64 * c_min;
    is_inode
        .iter()
        .zip(data_acc)
        .filter(|(i, _)| **i)
        .map(|(_, c)| c - expected)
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
    let expected = (slot - 1) as f64 / slots as f64 * c_min;
    let backlog: f64 = is_inode
        .iter()
        .zip(seen_data)
        .filter(|(i, _)| **i)
        .map(|(_, c)| c - expected)
        .sum();
    own_data + backlog
}
