//! `greedy`: a non-learning reference (README "The greedy reference").
//!
//! Rules, applied to the UAVs in index order every slot:
//! 1. **Target.** Among the E-nodes not yet claimed by a lower-index UAV, pick the one with
//!    the highest score `(1 + H_w)·(1/2 + deficit_w) / (1 + r_w/d_cov)`, where
//!    `deficit_w = (B_I − B_w^u)/B_I` uses the UAV's own view of the battery and `r_w` is
//!    the horizontal distance. If every E-node is claimed, share the best one; with no
//!    E-node at all, head for the I-node with the least collected data (closer means a
//!    higher SINR).
//! 2. **Energy.** The UAV spends at most `(B_u − B_U^min − margin)/(slots left · θ)` watts
//!    on propulsion: `P_pro` falls from hover (1371 W for the 100 N airframe) to its
//!    minimum near 21.5 m/s, so a UAV that cannot afford to hover keeps moving at the
//!    slowest affordable speed `v_lo`, and it never travels faster than it can afford.
//! 3. **Motion.** Far from the target it flies straight at it (at most `v_fast`); near it,
//!    it lands on the target if it can do so at ≥ `v_lo`, otherwise it overshoots by the
//!    rest of `v_lo·θ` and comes back next slot (a ping-pong over the node).
//! 4. **Safety.** If the planned position comes within `d_min + 1 m` of another UAV's
//!    planned (lower index) or current (higher index) position, the heading is turned by
//!    90° until clear (at most 3 times).
//! 5. **WET** is on only when some E-node is within the reporting range `d_cov` of the
//!    UAV's current position (only then can it harvest, MODEL.md §3).
//! 6. **Tier 2**: preference by SINR (descending channel gain).

use super::{prefer_by_gain, Controller};
use crate::env::{uav, Env, PreferenceOrders, Tier1Action};

/// The greedy heuristic; stateless between slots except for scratch space.
#[derive(Debug, Clone, Default)]
pub struct GreedyPolicy {
    claimed: Vec<bool>,
    planned: Vec<[f64; 2]>,
}

impl GreedyPolicy {
    pub fn new() -> Self {
        Self::default()
    }
}

/// Smallest speed in `[0, v_star]` with `P_pro(v) ≤ budget` (P_pro decreasing there).
fn slowest_affordable(env: &Env, v_star: f64, budget_w: f64) -> f64 {
    let pro = &env.p.propulsion;
    if pro.power_w(0.0) <= budget_w {
        return 0.0;
    }
    if pro.power_w(v_star) > budget_w {
        return v_star;
    }
    let (mut lo, mut hi) = (0.0, v_star);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if pro.power_w(mid) <= budget_w {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Largest speed in `[v_star, v_max]` with `P_pro(v) ≤ budget` (P_pro increasing there).
fn fastest_affordable(env: &Env, v_star: f64, budget_w: f64) -> f64 {
    let pro = &env.p.propulsion;
    let v_max = env.p.v_max;
    if pro.power_w(v_max) <= budget_w {
        return v_max;
    }
    if pro.power_w(v_star) > budget_w {
        return v_star;
    }
    let (mut lo, mut hi) = (v_star, v_max);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if pro.power_w(mid) <= budget_w {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

impl GreedyPolicy {
    fn choose_target(&self, env: &Env, u: usize) -> Option<usize> {
        let p = &env.p;
        let inodes = env.inodes();
        let seen = env.seen_batteries_j(u);
        let dist = env.horizontal_distances(u);
        let hoe = env.hoe();
        let score = |w: usize| {
            let deficit = ((p.b_i_j - seen[w]) / p.b_i_j).max(0.0);
            (1.0 + hoe[w] as f64) * (0.5 + deficit) / (1.0 + dist[w] / p.report_range_m.max(1.0))
        };
        let best = |claimed_ok: bool| {
            (0..p.wns)
                .filter(|&w| !inodes[w] && (claimed_ok || !self.claimed[w]))
                .max_by(|&a, &b| score(a).total_cmp(&score(b)))
        };
        best(false).or_else(|| best(true)).or_else(|| {
            let data = env.seen_data(u);
            (0..p.wns).min_by(|&a, &b| data[a].total_cmp(&data[b]))
        })
    }
}

impl Controller for GreedyPolicy {
    fn begin_episode(&mut self, env: &Env, _episode_seed: u64) -> anyhow::Result<()> {
        self.claimed = vec![false; env.p.wns];
        self.planned = vec![[0.0; 2]; env.p.uavs];
        Ok(())
    }

    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> anyhow::Result<()> {
        let p = &env.p;
        let theta = p.slot_s;
        let slots_left = (p.slots + 1 - env.slot()) as f64;
        let v_star = p.propulsion.min_power_speed(p.v_max);
        let margin_j = 0.01 * p.uav_battery_max_j;
        let pos = env.uav_positions();
        self.claimed.fill(false);
        for u in 0..p.uavs {
            let q = pos[u];
            let budget_w =
                (env.uav_batteries_j()[u] - p.uav_battery_min_j - margin_j) / (slots_left * theta);
            let v_lo = slowest_affordable(env, v_star, budget_w);
            let v_fast = fastest_affordable(env, v_star, budget_w);
            let target = self.choose_target(env, u);
            let (mut heading, speed) = match target {
                Some(w) => {
                    if !env.inodes()[w] {
                        self.claimed[w] = true;
                    }
                    let tw = env.wn_positions()[w];
                    let (dx, dy) = (tw[0] - q[0], tw[1] - q[1]);
                    let r = dx.hypot(dy);
                    let heading = if r > 1e-9 {
                        dy.atan2(dx)
                    } else {
                        // On the node: bounce towards the area centre.
                        (0.5 * p.area_m[1] - q[1]).atan2(0.5 * p.area_m[0] - q[0])
                    };
                    (heading, (r / theta).clamp(v_lo, v_fast.max(v_lo)))
                }
                None => (0.0, v_lo),
            };
            let plan = |h: f64| {
                uav::next_position(
                    q,
                    &Tier1Action {
                        heading: h,
                        speed,
                        wet: false,
                    },
                    theta,
                    p.area_m,
                )
            };
            let clear = |xy: [f64; 2], planned: &[[f64; 2]]| {
                (0..p.uavs).filter(|&j| j != u).all(|j| {
                    let other = if j < u { planned[j] } else { pos[j] };
                    uav::distance(xy, other) >= p.safe_distance_m + 1.0
                })
            };
            let mut next = plan(heading);
            for _ in 0..3 {
                if clear(next, &self.planned) {
                    break;
                }
                heading += std::f64::consts::FRAC_PI_2;
                next = plan(heading);
            }
            self.planned[u] = next;
            let dist = env.horizontal_distances(u);
            let wet = (0..p.wns).any(|w| !env.inodes()[w] && dist[w] <= p.report_range_m);
            actions[u] = Tier1Action {
                heading,
                speed,
                wet,
            };
        }
        Ok(())
    }

    fn tier2(&mut self, env: &Env, _k: usize, prefs: &mut PreferenceOrders) -> anyhow::Result<()> {
        for u in 0..env.p.uavs {
            prefer_by_gain(env, u, prefs);
        }
        Ok(())
    }
}
