//! UAV motion and energy (MODEL.md §6, `equ: UAV battery update`).

use crate::config::SpeedMap;

/// Tier-1 action of one UAV for one slot: heading φ (rad, counter-clockwise from +x),
/// speed V (m/s, in `[0, V_max]`) and the binary WET decision Z.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tier1Action {
    pub heading: f64,
    pub speed: f64,
    pub wet: bool,
}

impl Tier1Action {
    /// Maps a squashed policy output `a ∈ (−1, 1)³` (MODEL.md §9):
    /// `φ = π(a0 + 1)`, `V = V_max(a1 + 1)/2` (`SpeedMap::Rectified`: `V_max·max(a1, 0)`;
    /// `SpeedMap::Cartesian`: `φ = atan2(a1, a0)` in [0, 2π), `V = V_max·min(‖(a0, a1)‖, 1)`),
    /// `Z = [a2 > 0]`.
    pub fn from_squashed(a: [f32; 3], v_max: f64, speed_map: SpeedMap) -> Self {
        let (a0, a1) = (a[0] as f64, a[1] as f64);
        let (heading, speed) = match speed_map {
            SpeedMap::Affine => (std::f64::consts::PI * (a0 + 1.0), v_max * (a1 + 1.0) / 2.0),
            SpeedMap::Rectified => (std::f64::consts::PI * (a0 + 1.0), v_max * a1.max(0.0)),
            SpeedMap::Cartesian => (
                a1.atan2(a0).rem_euclid(2.0 * std::f64::consts::PI),
                v_max * a0.hypot(a1).min(1.0),
            ),
        };
        Self {
            heading,
            speed: speed.clamp(0.0, v_max),
            wet: a[2] > 0.0,
        }
    }

    /// A squashed output that [`Tier1Action::from_squashed`] maps to this action (up to f32
    /// rounding): `a0 = φ/π − 1` with φ taken into [0, 2π), `a1 = 2V/V_max − 1`
    /// (`Rectified`: `V/V_max`; `Cartesian`: `(a0, a1) = (V/V_max)·(cos φ, sin φ)`),
    /// `a2 = ±1/2`; a0 and a1 kept inside (−1, 1).
    pub fn to_squashed(&self, v_max: f64, speed_map: SpeedMap) -> [f32; 3] {
        let inside = |x: f64| x.clamp(-1.0 + 1e-6, 1.0 - 1e-6) as f32;
        let tau = 2.0 * std::f64::consts::PI;
        let share = if v_max > 0.0 {
            (self.speed / v_max).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let heading_a0 = self.heading.rem_euclid(tau) / std::f64::consts::PI - 1.0;
        let (a0, a1) = match speed_map {
            SpeedMap::Affine => (heading_a0, 2.0 * share - 1.0),
            SpeedMap::Rectified => (heading_a0, share),
            SpeedMap::Cartesian => (share * self.heading.cos(), share * self.heading.sin()),
        };
        [inside(a0), inside(a1), if self.wet { 0.5 } else { -0.5 }]
    }
}

/// `q[t+1] = clip_area(q[t] + V·θ·(cos φ, sin φ))`.
pub fn next_position(q: [f64; 2], action: &Tier1Action, slot_s: f64, area_m: [f64; 2]) -> [f64; 2] {
    let step = action.speed * slot_s;
    [
        (q[0] + step * action.heading.cos()).clamp(0.0, area_m[0]),
        (q[1] + step * action.heading.sin()).clamp(0.0, area_m[1]),
    ]
}

/// Horizontal distance between two points.
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// Whether some pair of UAVs is closer than `d_min` (constraint e).
pub fn any_pair_closer(positions: &[[f64; 2]], d_min: f64) -> bool {
    (0..positions.len())
        .any(|i| (i + 1..positions.len()).any(|j| distance(positions[i], positions[j]) < d_min))
}

/// Whether UAV `u` has another UAV closer than `d_min`.
pub fn too_close(positions: &[[f64; 2]], u: usize, d_min: f64) -> bool {
    positions
        .iter()
        .enumerate()
        .any(|(j, &p)| j != u && distance(positions[u], p) < d_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_maps_by_hand() {
        let v = |a1: f32, map| Tier1Action::from_squashed([0.0, a1, 0.0], 30.0, map).speed;
        // Affine: 30·(a1 + 1)/2 → −0.5: 7.5, 0: 15, 0.5: 22.5; hovering only as a1 → −1.
        assert_eq!(v(-0.5, SpeedMap::Affine), 7.5);
        assert_eq!(v(0.0, SpeedMap::Affine), 15.0);
        assert_eq!(v(0.5, SpeedMap::Affine), 22.5);
        // Rectified: 30·max(a1, 0) → every a1 ≤ 0 hovers, 0.5: 15, 0.25: 7.5.
        assert_eq!(v(-0.9, SpeedMap::Rectified), 0.0);
        assert_eq!(v(-0.5, SpeedMap::Rectified), 0.0);
        assert_eq!(v(0.0, SpeedMap::Rectified), 0.0);
        assert_eq!(v(0.5, SpeedMap::Rectified), 15.0);
        assert_eq!(v(0.25, SpeedMap::Rectified), 7.5);
        // Heading and WET bit do not depend on the map: φ = π(0.5 + 1), Z = [0.1 > 0].
        let a = Tier1Action::from_squashed([0.5, -1.0, 0.1], 30.0, SpeedMap::Rectified);
        assert_eq!((a.heading, a.wet), (std::f64::consts::PI * 1.5, true));
    }

    /// Cartesian: (a0, a1) = (0.3, 0.4) has norm 0.5 → V = 15, φ = atan2(0.4, 0.3) ≈ 0.9273;
    /// (−0.9, −0.9) has norm 1.27 > 1 → V = V_max = 30, φ = 5π/4; (0, 0) hovers; (0.2, −0.2)
    /// points south-east, φ = 7π/4 (taken into [0, 2π)). A heading of π/2 at 15 m/s is
    /// (0, 0.5), and east at full speed sits on the edge, kept inside.
    #[test]
    fn the_cartesian_map_by_hand() {
        use std::f64::consts::PI;
        let c =
            |a0: f32, a1: f32| Tier1Action::from_squashed([a0, a1, 0.2], 30.0, SpeedMap::Cartesian);
        let a = c(0.3, 0.4);
        assert!((a.speed - 15.0).abs() < 1e-5 && (a.heading - 0.4f64.atan2(0.3)).abs() < 1e-6);
        assert!(a.wet);
        let b = c(-0.9, -0.9);
        assert_eq!(b.speed, 30.0);
        assert!((b.heading - 1.25 * PI).abs() < 1e-6);
        assert_eq!(c(0.0, 0.0).speed, 0.0);
        assert!((c(0.2, -0.2).heading - 1.75 * PI).abs() < 1e-6);
        let north = Tier1Action {
            heading: 0.5 * PI,
            speed: 15.0,
            wet: false,
        };
        let s = north.to_squashed(30.0, SpeedMap::Cartesian);
        assert!(s[0].abs() < 1e-7 && s[1] == 0.5 && s[2] == -0.5, "{s:?}");
        let east = Tier1Action {
            heading: 0.0,
            speed: 30.0,
            wet: true,
        };
        assert_eq!(
            east.to_squashed(30.0, SpeedMap::Cartesian),
            [(1.0f64 - 1e-6) as f32, 0.0, 0.5]
        );
    }

    #[test]
    fn squashed_pre_images_by_hand_and_round_trip() {
        use std::f64::consts::PI;
        // φ = 3π/2: a0 = 1.5 − 1 = 0.5; φ = −π/2 is the same heading. V = 15 of 30: affine
        // a1 = 2·0.5 − 1 = 0, rectified 0.5. Z on: a2 = 0.5.
        let a = Tier1Action {
            heading: 1.5 * PI,
            speed: 15.0,
            wet: true,
        };
        assert_eq!(a.to_squashed(30.0, SpeedMap::Affine), [0.5, 0.0, 0.5]);
        assert_eq!(a.to_squashed(30.0, SpeedMap::Rectified), [0.5, 0.5, 0.5]);
        let b = Tier1Action {
            heading: -0.5 * PI,
            ..a
        };
        assert_eq!(b.to_squashed(30.0, SpeedMap::Affine), [0.5, 0.0, 0.5]);
        // Hovering and φ = 0 sit at the edge −1, kept inside: −1 + 1e-6 (as f32).
        let hover = Tier1Action {
            heading: 0.0,
            speed: 0.0,
            wet: false,
        };
        let edge = (-1.0f64 + 1e-6) as f32;
        assert_eq!(
            hover.to_squashed(30.0, SpeedMap::Affine),
            [edge, edge, -0.5]
        );
        assert_eq!(
            hover.to_squashed(30.0, SpeedMap::Rectified),
            [edge, 0.0, -0.5]
        );
        for map in [SpeedMap::Affine, SpeedMap::Rectified, SpeedMap::Cartesian] {
            for (k, speed) in [0.0, 0.3, 7.5, 21.5, 29.99, 30.0].into_iter().enumerate() {
                let act = Tier1Action {
                    heading: 0.7 * k as f64 - 1.0,
                    speed,
                    wet: k % 2 == 0,
                };
                let back = Tier1Action::from_squashed(act.to_squashed(30.0, map), 30.0, map);
                let turn = (back.heading - act.heading).rem_euclid(2.0 * PI);
                // a Cartesian hover has no heading
                if !(map == SpeedMap::Cartesian && speed == 0.0) {
                    assert!(turn.min(2.0 * PI - turn) < 1e-5, "{act:?} -> {back:?}");
                }
                assert!((back.speed - act.speed).abs() < 1e-4, "{act:?} -> {back:?}");
                assert_eq!(back.wet, act.wet);
            }
        }
    }
}
