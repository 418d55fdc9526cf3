//! Non-linear RF-to-DC harvester `P̄(p)` (`equ: Energy Harvesting Conversion`, MODEL.md §3).

use super::channel::dbm_to_w;
use crate::config::{HarvesterConfig, HarvesterModel};

/// The conversion curve `f` between sensitivity and saturation.
#[derive(Debug, Clone)]
enum Curve {
    /// Efficiency η(p_dBm) linearly interpolated in dBm; `f(p) = η(p)·p`.
    Piecewise { dbm: Vec<f64>, eta: Vec<f64> },
    /// Shifted logistic (Boshkovska 2015): `f(p) = Φ(p) − Φ(P_sen)`.
    Logistic {
        m_w: f64,
        a: f64,
        b_w: f64,
        omega: f64,
    },
}

/// `P̄(p) = 0` below `P_sen`, `f(p)` in `[P_sen, P_sat)`, `f(P_sat)` above.
#[derive(Debug, Clone)]
pub struct Harvester {
    curve: Curve,
    pub sensitivity_w: f64,
    pub saturation_w: f64,
    /// `f(P_sat)`, the saturated DC output, W.
    pub saturated_output_w: f64,
    /// `Φ(P_sen)` for the logistic model (0 for piecewise).
    logistic_offset_w: f64,
}

impl Harvester {
    pub fn from_config(c: &HarvesterConfig) -> Self {
        let curve = match c.model {
            HarvesterModel::Piecewise => Curve::Piecewise {
                dbm: c.efficiency_curve.iter().map(|p| p[0]).collect(),
                eta: c.efficiency_curve.iter().map(|p| p[1]).collect(),
            },
            HarvesterModel::Logistic => Curve::Logistic {
                m_w: c.logistic_m_w,
                a: c.logistic_a,
                b_w: c.logistic_b_w,
                omega: 1.0 / (1.0 + (c.logistic_a * c.logistic_b_w).exp()),
            },
        };
        let mut h = Self {
            curve,
            sensitivity_w: dbm_to_w(c.sensitivity_dbm),
            saturation_w: dbm_to_w(c.saturation_dbm),
            saturated_output_w: 0.0,
            logistic_offset_w: 0.0,
        };
        if let Curve::Logistic { .. } = h.curve {
            h.logistic_offset_w = h.logistic_phi(h.sensitivity_w);
        }
        h.saturated_output_w = h.conversion_w(h.saturation_w);
        h
    }

    /// Piecewise-linear efficiency η at `p_dbm`, clamped to the end points.
    pub fn efficiency(&self, p_dbm: f64) -> f64 {
        match &self.curve {
            Curve::Piecewise { dbm, eta } => {
                let n = dbm.len();
                if p_dbm <= dbm[0] {
                    return eta[0];
                }
                if p_dbm >= dbm[n - 1] {
                    return eta[n - 1];
                }
                // First index with dbm[i] > p_dbm; the segment is [i-1, i].
                let i = dbm.partition_point(|&x| x <= p_dbm);
                let (x0, x1, y0, y1) = (dbm[i - 1], dbm[i], eta[i - 1], eta[i]);
                y0 + (y1 - y0) * (p_dbm - x0) / (x1 - x0)
            }
            Curve::Logistic { .. } => f64::NAN,
        }
    }

    fn logistic_phi(&self, p_w: f64) -> f64 {
        match self.curve {
            Curve::Logistic { m_w, a, b_w, omega } => {
                let psi = m_w / (1.0 + (-a * (p_w - b_w)).exp());
                (psi - m_w * omega) / (1.0 - omega)
            }
            Curve::Piecewise { .. } => f64::NAN,
        }
    }

    /// The conversion curve `f(p)` itself (no sensitivity/saturation cut), W → W.
    pub fn conversion_w(&self, p_w: f64) -> f64 {
        match self.curve {
            Curve::Piecewise { .. } => self.efficiency(10.0 * (p_w / 1e-3).log10()) * p_w,
            Curve::Logistic { .. } => self.logistic_phi(p_w) - self.logistic_offset_w,
        }
    }

    /// Harvested DC power `P̄(p)` for received RF power `p` (W).
    pub fn dc_power_w(&self, rf_w: f64) -> f64 {
        if rf_w < self.sensitivity_w {
            0.0
        } else if rf_w < self.saturation_w {
            self.conversion_w(rf_w)
        } else {
            self.saturated_output_w
        }
    }
}
