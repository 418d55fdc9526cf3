//! The separation shield of the learned schemes (`schemes.separation_shield`, our
//! addition: a safety layer on the tier-1 actions, not in the paper, which only penalises
//! ξ4·b_SD): constraint (e), no two UAVs closer than d_min at q[t+1], kept by turning or
//! stopping a UAV whose action would break it.
//!
//! UAVs are taken in index order. UAV u's planned position q_u[t+1] (MODEL.md §11 step 7,
//! clipped to the area; a grounded UAV stays) is checked against the positions already
//! planned for UAVs 1..u−1. If it comes closer than d_min to one of them, its heading is
//! turned by ±45°, ±90°, ±135° and 180° at the same speed, then it hovers, and the first
//! candidate that clears every planned position is flown; when none does, its own action
//! is kept (`schemes.shield_rule = "ordered"`). Under `"mutual"` a second pass follows: for
//! each UAV u left too close to a lower-index UAV v (u boxed in, or grounded), v's own
//! action is turned or stopped the same way, and the first candidate that clears every
//! other UAV's planned position is flown. The WET bit is never changed. Every candidate is
//! taken through the action map's round trip (squashed and back) before it is checked, so
//! what is checked is what a stored transition replays.

use crate::config::ShieldRule;
use crate::env::{uav, Env, Tier1Action};
use std::f64::consts::FRAC_PI_4;

/// The heading turns tried, in order, before hovering (multiples of 45°).
const TURNS: [f64; 7] = [1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 4.0];

/// Applies the shield under `rule` to the slot's `actions`: `replaced[u]` is set to the
/// squashed form of UAV u's replacement (its action is then that form mapped back), or
/// `None` where its action is kept.
pub fn separate(
    env: &Env,
    actions: &mut [Tier1Action],
    replaced: &mut [Option<[f32; 3]>],
    rule: ShieldRule,
) {
    let p = &env.p;
    let pos = env.uav_positions();
    let plan = |u: usize, a: &Tier1Action| {
        if env.is_grounded(u) {
            pos[u]
        } else {
            let a = Tier1Action {
                speed: a.speed.clamp(0.0, p.v_max),
                ..*a
            };
            uav::next_position(pos[u], &a, p.slot_s, p.area_m)
        }
    };
    let apart = |a: [f64; 2], b: [f64; 2]| uav::distance(a, b) >= p.safe_distance_m;
    // The first of u's turns (then hovering) whose planned position `clear` accepts, as
    // (action, squashed form, planned position).
    let first_clear = |u: usize, own: Tier1Action, clear: &dyn Fn([f64; 2]) -> bool| {
        let turned = TURNS.iter().map(move |k| Tier1Action {
            heading: own.heading + k * FRAC_PI_4,
            ..own
        });
        let hover = Tier1Action { speed: 0.0, ..own };
        turned.chain([hover]).find_map(|candidate| {
            let squashed = candidate.to_squashed(p.v_max, p.speed_map);
            let c = Tier1Action::from_squashed(squashed, p.v_max, p.speed_map);
            let xy = plan(u, &c);
            clear(xy).then_some((c, squashed, xy))
        })
    };
    let mut planned: Vec<[f64; 2]> = Vec::with_capacity(actions.len());
    for u in 0..actions.len() {
        replaced[u] = None;
        let mut next = plan(u, &actions[u]);
        let clear = |xy: [f64; 2]| planned.iter().all(|&o| apart(xy, o));
        if !clear(next) && !env.is_grounded(u) {
            if let Some((c, squashed, xy)) = first_clear(u, actions[u], &clear) {
                actions[u] = c;
                replaced[u] = Some(squashed);
                next = xy;
            }
        }
        planned.push(next);
    }
    if rule == ShieldRule::Mutual {
        for u in 0..actions.len() {
            for v in 0..u {
                if apart(planned[u], planned[v]) || env.is_grounded(v) {
                    continue;
                }
                let others =
                    |xy: [f64; 2]| (0..planned.len()).all(|w| w == v || apart(xy, planned[w]));
                if let Some((c, squashed, xy)) = first_clear(v, actions[v], &others) {
                    actions[v] = c;
                    replaced[v] = Some(squashed);
                    planned[v] = xy;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, SpeedMap};

    /// Two UAVs at `positions` in a 300 m × 300 m area, d_min = 10 m (MODEL.md §13's is
    /// 2 m), θ = 1 s, the Cartesian map.
    fn env_with(positions: [[f64; 2]; 2]) -> Env {
        let mut cfg = Config::default();
        cfg.scenario.uavs = 2;
        cfg.scenario.wns = 2;
        cfg.scenario.area_m = [300.0, 300.0];
        cfg.scenario.uav_start = Some(positions.to_vec());
        cfg.sac.speed_map = SpeedMap::Cartesian;
        cfg.uav.safe_distance_m = 10.0;
        let mut env = Env::new(&cfg);
        env.reset(1);
        env
    }

    fn go(heading: f64, speed: f64) -> Tier1Action {
        Tier1Action {
            heading,
            speed,
            wet: true,
        }
    }

    #[test]
    fn a_uav_heading_into_another_is_turned_and_keeps_its_wet_bit() {
        let env = env_with([[100.0, 100.0], [120.0, 100.0]]);
        assert_eq!(env.p.safe_distance_m, 10.0);
        assert_eq!(env.p.slot_s, 1.0);
        // UAV 1 stays (speed 0); UAV 2 flies west at 15 m/s: to (105, 100), 5 m from UAV 1.
        let mut actions = [go(0.0, 0.0), go(std::f64::consts::PI, 15.0)];
        let mut changed = [None; 2];
        separate(&env, &mut actions, &mut changed, ShieldRule::Ordered);
        assert!(changed[0].is_none() && changed[1].is_some());
        // The first turn, +45° (heading 225°), ends at (120 − 15/√2, 100 − 15/√2) =
        // (109.393, 89.393): √(9.393² + 10.607²) = √200.74 = 14.168 m from (100, 100), clear.
        let a = actions[1];
        assert!((a.heading.rem_euclid(std::f64::consts::TAU) - 5.0 * FRAC_PI_4).abs() < 1e-5);
        assert!((a.speed - 15.0).abs() < 1e-4);
        assert!(a.wet);
        let next = uav::next_position([120.0, 100.0], &a, 1.0, [300.0, 300.0]);
        let d = uav::distance(next, [100.0, 100.0]);
        assert!((d - 14.168).abs() < 1e-3, "{d}");
    }

    #[test]
    fn clear_actions_are_left_alone_and_a_boxed_in_uav_keeps_its_own() {
        let env = env_with([[100.0, 100.0], [120.0, 100.0]]);
        // Flying apart: untouched.
        let mut actions = [go(std::f64::consts::PI, 10.0), go(0.0, 10.0)];
        let before = actions;
        let mut changed = [Some([0.0; 3]); 2];
        separate(&env, &mut actions, &mut changed, ShieldRule::Ordered);
        assert_eq!(changed, [None, None]);
        assert_eq!(actions, before);
        // UAV 1 flies east at 15 m/s to (115, 100), 5 m short of UAV 2 at (120, 100).
        // UAV 2 at 3 m/s east would end at (123, 100), 8 m away. Its turns: ±45° to
        // (122.12, 100 ± 2.12), 7.43 m; ±90° to (120, 100 ± 3), 5.83 m; ±135° to
        // (117.88, 100 ± 2.12), 3.57 m; 180° to (117, 100), 2 m; hovering, 5 m: none
        // clears 10 m, so UAV 2 keeps its own action.
        let mut actions = [go(0.0, 15.0), go(0.0, 3.0)];
        separate(&env, &mut actions, &mut changed, ShieldRule::Ordered);
        assert_eq!(changed, [None, None]);
        assert_eq!(actions[1], go(0.0, 3.0));
        // UAV 2 at 8 m/s west would end at (112, 100), 3 m away. +45° (225°) ends at
        // (114.34, 94.34), 5.70 m; −45° (135°) at (114.34, 105.66), 5.70 m; +90° (270°) at
        // (120, 92), √(25 + 64) = 9.43 m; −90° (90°) at (120, 108), 9.43 m; +135° (315°) at
        // (125.66, 94.34): √(10.66² + 5.66²) = √145.6 = 12.07 m, the first clear one.
        let mut actions = [go(0.0, 15.0), go(std::f64::consts::PI, 8.0)];
        separate(&env, &mut actions, &mut changed, ShieldRule::Ordered);
        assert!(changed[0].is_none() && changed[1].is_some());
        let a = actions[1];
        assert!((a.heading.rem_euclid(std::f64::consts::TAU) - 7.0 * FRAC_PI_4).abs() < 1e-5);
        let next = uav::next_position([120.0, 100.0], &a, 1.0, [300.0, 300.0]);
        let d = uav::distance(next, [115.0, 100.0]);
        assert!((d - 12.07).abs() < 1e-2, "{d}");
    }

    #[test]
    fn under_the_mutual_rule_the_lower_index_uav_yields_to_a_boxed_in_one() {
        let env = env_with([[100.0, 100.0], [120.0, 100.0]]);
        // The boxed-in case above: UAV 1 east at 15 m/s to (115, 100), UAV 2 east at 3 m/s
        // to (123, 100), 8 m apart, and none of UAV 2's candidates clears 10 m.
        let mut actions = [go(0.0, 15.0), go(0.0, 3.0)];
        let mut changed = [None; 2];
        separate(&env, &mut actions, &mut changed, ShieldRule::Mutual);
        assert!(changed[0].is_some() && changed[1].is_none());
        assert_eq!(actions[1], go(0.0, 3.0));
        // UAV 1's first turn, +45°, ends at (100 + 15/√2, 100 + 15/√2) = (110.607, 110.607):
        // √(12.393² + 10.607²) = √266.11 = 16.313 m from (123, 100), clear.
        let a = actions[0];
        assert!((a.heading.rem_euclid(std::f64::consts::TAU) - FRAC_PI_4).abs() < 1e-5);
        assert!((a.speed - 15.0).abs() < 1e-4);
        assert!(a.wet);
        let next = uav::next_position([100.0, 100.0], &a, 1.0, [300.0, 300.0]);
        let d = uav::distance(next, [123.0, 100.0]);
        assert!((d - 16.313).abs() < 1e-3, "{d}");
        // Where the ordered rule already separates them, the mutual one changes nothing more.
        let mut ordered = [go(0.0, 0.0), go(std::f64::consts::PI, 15.0)];
        let mut mutual = ordered;
        let mut changed_mutual = [None; 2];
        separate(&env, &mut ordered, &mut changed, ShieldRule::Ordered);
        separate(&env, &mut mutual, &mut changed_mutual, ShieldRule::Mutual);
        assert_eq!(ordered, mutual);
        assert_eq!(changed, changed_mutual);
    }
}
