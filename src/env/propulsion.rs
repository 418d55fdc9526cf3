//! Rotary-wing propulsion power (`equ: UAV Propulsion Power`, MODEL.md §6).

use crate::config::{Airframe, UavConfig};

/// Constants of `P_pro(V)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Propulsion {
    /// Blade profile power in hover, W.
    pub p0_w: f64,
    /// Induced power in hover, W.
    pub pi_w: f64,
    /// Rotor blade tip speed, m/s.
    pub u_tip: f64,
    /// Mean rotor induced velocity in hover, m/s.
    pub v0: f64,
    /// Fuselage drag ratio.
    pub d0: f64,
    /// Air density, kg/m³.
    pub rho_air: f64,
    /// Rotor solidity.
    pub solidity: f64,
    /// Rotor disc area, m².
    pub rotor_area_m2: f64,
}

impl Propulsion {
    /// The 100 N airframe (default): hover 1371.32 W, minimum ≈ 936 W at ≈ 21.5 m/s.
    pub const HEAVY_100N: Propulsion = Propulsion {
        p0_w: 580.65,
        pi_w: 790.67,
        u_tip: 200.0,
        v0: 7.2,
        d0: 0.3,
        rho_air: 1.225,
        solidity: 0.05,
        rotor_area_m2: 0.79,
    };

    /// Zeng, Xu, Zhang 2019 (20 N).
    pub const ZENG2019: Propulsion = Propulsion {
        p0_w: 79.86,
        pi_w: 88.63,
        u_tip: 120.0,
        v0: 4.03,
        d0: 0.6,
        rho_air: 1.225,
        solidity: 0.05,
        rotor_area_m2: 0.503,
    };

    pub fn from_config(c: &UavConfig) -> Self {
        match c.airframe {
            Airframe::Heavy100n => Self::HEAVY_100N,
            Airframe::Zeng2019 => Self::ZENG2019,
            Airframe::Custom => Self {
                p0_w: c.p0_w,
                pi_w: c.pi_w,
                u_tip: c.u_tip,
                v0: c.v0,
                d0: c.d0,
                rho_air: c.rho_air,
                solidity: c.solidity,
                rotor_area_m2: c.rotor_area_m2,
            },
        }
    }

    /// `P_pro(V) = P0(1 + 3V²/U_tip²) + Pi·(sqrt(1 + V⁴/(4v0⁴)) − V²/(2v0²))^(1/2) + ½·d0·ρ·s·A·V³`.
    pub fn power_w(&self, speed: f64) -> f64 {
        let v2 = speed * speed;
        let v02 = self.v0 * self.v0;
        let blade = self.p0_w * (1.0 + 3.0 * v2 / (self.u_tip * self.u_tip));
        let induced =
            self.pi_w * ((1.0 + v2 * v2 / (4.0 * v02 * v02)).sqrt() - v2 / (2.0 * v02)).sqrt();
        let parasite =
            0.5 * self.d0 * self.rho_air * self.solidity * self.rotor_area_m2 * v2 * speed;
        blade + induced + parasite
    }

    /// The speed in `[0, v_max]` that minimises `P_pro` (golden-section search; `P_pro` is
    /// unimodal in V).
    pub fn min_power_speed(&self, v_max: f64) -> f64 {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut lo, mut hi) = (0.0, v_max);
        for _ in 0..100 {
            let a = hi - g * (hi - lo);
            let b = lo + g * (hi - lo);
            if self.power_w(a) < self.power_w(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        0.5 * (lo + hi)
    }
}
