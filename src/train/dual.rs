//! Dual ascent on the constraint weights (`reward.cmin_dual_lr`, `reward.reserve_dual_lr`):
//! ξ_C and ξ_R as Lagrange multipliers of the constraints min_w C_w ≥ C_min and
//! min_u B_u[T+1] ≥ B_U^min, raised after each training episode that violates them and
//! lowered, down to 0, after one that meets them with room to spare.

use crate::config::RewardConfig;
use crate::env::reward::ConstraintWeights;
use crate::env::{EpisodeSummary, Params};

/// The two steps of the ascent (both 0 keeps the weights fixed) and its ceiling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualAscent {
    pub cmin_lr: f64,
    pub reserve_lr: f64,
    /// Upper end of the projection, `f64::INFINITY` for none (`reward.dual_max = 0`).
    pub max: f64,
}

/// `(C_min − min_w C_w)/C_min`: > 0 while some WN is short of C_min, in units of C_min.
pub fn cmin_violation(s: &EpisodeSummary, c_min: f64) -> f64 {
    (c_min - s.wn_min_data) / c_min
}

/// `(B_U^min − min_u B_u[T+1])/(B_U^max − B_U^min)`: > 0 while some UAV ends below B_U^min.
pub fn reserve_violation(s: &EpisodeSummary, battery_min_j: f64, battery_max_j: f64) -> f64 {
    (battery_min_j - s.uav_min_end_battery_j) / (battery_max_j - battery_min_j)
}

impl DualAscent {
    pub fn of(r: &RewardConfig) -> Self {
        Self {
            cmin_lr: r.cmin_dual_lr,
            reserve_lr: r.reserve_dual_lr,
            max: if r.dual_max > 0.0 {
                r.dual_max
            } else {
                f64::INFINITY
            },
        }
    }

    /// One projected step after an episode: `ξ ← clamp(ξ + lr·violation, 0, max)` for each
    /// weight whose step is non-zero (the others are left to the bit).
    pub fn step(&self, w: &mut ConstraintWeights, s: &EpisodeSummary, p: &Params) {
        if self.cmin_lr != 0.0 {
            w.cmin = self.project(w.cmin + self.cmin_lr * cmin_violation(s, p.c_min));
        }
        if self.reserve_lr != 0.0 {
            let v = reserve_violation(s, p.uav_battery_min_j, p.uav_battery_max_j);
            w.reserve = self.project(w.reserve + self.reserve_lr * v);
        }
    }

    fn project(&self, xi: f64) -> f64 {
        xi.max(0.0).min(self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn summary(wn_min_data: f64, uav_min_end_battery_j: f64) -> EpisodeSummary {
        EpisodeSummary {
            wn_min_data,
            uav_min_end_battery_j,
            ..Default::default()
        }
    }

    /// C_min = 200, B_U^min = 3e4 J, B_U^max = 4e5 J.
    #[test]
    fn steps_by_hand() {
        let mut c = Config::default();
        c.wn.c_min = 200.0;
        c.uav.battery_min_j = 3e4;
        c.uav.battery_max_j = 4e5;
        let p = Params::from_config(&c);
        let ascent = DualAscent {
            cmin_lr: 2.0,
            reserve_lr: 0.5,
            max: f64::INFINITY,
        };
        let mut w = ConstraintWeights {
            battery: 7.0,
            cmin: 1.0,
            reserve: 0.25,
            potential: 0.0,
        };
        // The poorest WN sent 50 of 200: ξ_C = 1 + 2·(150/200) = 2.5. The emptiest UAV
        // ended 37 000 J below B_U^min: ξ_R = 0.25 + 0.5·(37 000/370 000) = 0.3.
        ascent.step(&mut w, &summary(50.0, 3e4 - 37_000.0), &p);
        assert!((w.cmin - 2.5).abs() < 1e-12, "{w:?}");
        assert!((w.reserve - 0.3).abs() < 1e-12, "{w:?}");
        assert_eq!(w.battery, 7.0, "ξ_B is not a multiplier");
        // Both met with room: 300 of 200 gives 2.5 + 2·(−0.5) = 1.5; 3e4 + 185 000 J gives
        // 0.3 + 0.5·(−0.5) = 0.05.
        ascent.step(&mut w, &summary(300.0, 3e4 + 185_000.0), &p);
        assert!((w.cmin - 1.5).abs() < 1e-12, "{w:?}");
        assert!((w.reserve - 0.05).abs() < 1e-12, "{w:?}");
        // Far above both: floored at 0, never negative.
        ascent.step(&mut w, &summary(2000.0, 4e5), &p);
        assert_eq!((w.cmin, w.reserve), (0.0, 0.0));
        // Steps of 0 leave the weights as they are, whatever the episode.
        let mut fixed = ConstraintWeights {
            battery: 0.0,
            cmin: 5.0,
            reserve: 50.0,
            potential: 0.0,
        };
        let before = fixed;
        DualAscent {
            cmin_lr: 0.0,
            reserve_lr: 0.0,
            max: 1.0,
        }
        .step(&mut fixed, &summary(0.0, 0.0), &p);
        assert_eq!(fixed, before, "not even clamped");
        // A ceiling of 3.
        let capped = DualAscent { max: 3.0, ..ascent };
        let mut w = ConstraintWeights {
            battery: 0.0,
            cmin: 2.5,
            reserve: 2.99,
            potential: 0.0,
        };
        // Nothing collected (violation 1) and a UAV at 0 J (violation 3e4/370 000 ≈ 0.081):
        // 2.5 + 2 = 4.5 → 3; 2.99 + 0.5·0.081 ≈ 3.03 → 3.
        capped.step(&mut w, &summary(0.0, 0.0), &p);
        assert_eq!((w.cmin, w.reserve), (3.0, 3.0));
        // `reward.dual_max = 0` is no ceiling.
        let mut r = c.reward.clone();
        r.dual_max = 0.0;
        assert_eq!(DualAscent::of(&r).max, f64::INFINITY);
        r.dual_max = 40.0;
        assert_eq!(DualAscent::of(&r).max, 40.0);
    }
}
