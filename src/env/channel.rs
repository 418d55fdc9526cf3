//! Air-to-ground channel (`equ: channel gain`, MODEL.md §2).

use crate::config::ChannelConfig;

/// dBm → W: `10^(dBm/10) · 1 mW`.
pub fn dbm_to_w(dbm: f64) -> f64 {
    10f64.powf(dbm / 10.0) * 1e-3
}

/// W → dBm: `10·log10(p / 1 mW)`.
pub fn w_to_dbm(w: f64) -> f64 {
    10.0 * (w / 1e-3).log10()
}

/// Probabilistic LoS channel between a UAV at altitude `h` and a ground node.
#[derive(Debug, Clone)]
pub struct Channel {
    pub altitude_m: f64,
    /// Reference gain G0 at 1 m, linear.
    pub g0: f64,
    pub alpha_los: f64,
    pub alpha_nlos: f64,
    pub los_a: f64,
    pub los_b: f64,
    /// Noise power σ², W.
    pub noise_w: f64,
}

impl Channel {
    pub fn from_config(c: &ChannelConfig) -> Self {
        Self {
            altitude_m: c.altitude_m,
            g0: 10f64.powf(c.g0_db / 10.0),
            alpha_los: c.alpha_los,
            alpha_nlos: c.alpha_nlos,
            los_a: c.los_a,
            los_b: c.los_b,
            noise_w: dbm_to_w(c.noise_dbm),
        }
    }

    /// Elevation angle in degrees, `β = (180/π)·asin(h/d)` with `d = sqrt(r² + h²)`.
    pub fn elevation_deg(&self, horizontal_m: f64) -> f64 {
        let d = (horizontal_m * horizontal_m + self.altitude_m * self.altitude_m).sqrt();
        (self.altitude_m / d).asin().to_degrees()
    }

    /// `P_LoS = 1 / (1 + a·exp(−b·(β − a)))`, β in degrees.
    pub fn los_probability(&self, elevation_deg: f64) -> f64 {
        1.0 / (1.0 + self.los_a * (-self.los_b * (elevation_deg - self.los_a)).exp())
    }

    /// `G = P_LoS·G0·d^(−αL) + (1 − P_LoS)·G0·d^(−αN)` at horizontal distance `r`.
    pub fn gain(&self, horizontal_m: f64) -> f64 {
        let d = (horizontal_m * horizontal_m + self.altitude_m * self.altitude_m).sqrt();
        let p_los = self.los_probability((self.altitude_m / d).asin().to_degrees());
        let ln_d = d.ln();
        self.g0
            * (p_los * (-self.alpha_los * ln_d).exp()
                + (1.0 - p_los) * (-self.alpha_nlos * ln_d).exp())
    }
}
