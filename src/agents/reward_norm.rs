//! Tier-1 reward normalisation (`sac.reward_norm`, `sac.reward_scale`; SAC and DDPG).
//!
//! Each UAV keeps the running population variance σ² of its discounted return
//! `G_t = r_t + γ·G_{t−1}` (`G` restarts at 0 with every episode), the statistic of
//! gymnasium's `NormalizeReward` and SB3's `VecNormalize`. A batch's rewards are multiplied
//! by `c / sqrt(σ² + 1e−8)` (c = `sac.reward_scale`, the SAC paper's reward scale) when it is
//! drawn, with the statistics of that moment, as SB3 does for its replay buffers: the replay
//! keeps the raw rewards, and all rows of a batch share one factor. Without normalisation the
//! factor is c alone. The mean is not subtracted (neither library does).

use serde::{Deserialize, Serialize};

/// The ε under the square root (gymnasium's).
pub const VAR_EPSILON: f64 = 1e-8;

/// Welford's running count, mean and sum of squared deviations of the discounted returns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReturnStats {
    pub count: u64,
    pub mean: f64,
    pub m2: f64,
}

impl ReturnStats {
    /// Adds one value (Welford 1962).
    pub fn add(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
    }

    /// The population variance `m2 / count` (NaN before any value).
    pub fn variance(&self) -> f64 {
        match self.count {
            0 => f64::NAN,
            n => self.m2 / n as f64,
        }
    }
}

/// One UAV's discounted return and its statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct ReturnNormalizer {
    gamma: f64,
    discounted: f64,
    stats: ReturnStats,
}

impl ReturnNormalizer {
    pub fn new(gamma: f64) -> Self {
        Self::resumed(gamma, ReturnStats::default())
    }

    /// A normaliser resumed from saved statistics, between episodes.
    pub fn resumed(gamma: f64, stats: ReturnStats) -> Self {
        Self {
            gamma,
            discounted: 0.0,
            stats,
        }
    }

    /// One slot's reward: `G ← r + γ·G`, then G joins the statistics.
    pub fn push(&mut self, reward: f64) {
        self.discounted = reward + self.gamma * self.discounted;
        self.stats.add(self.discounted);
    }

    /// The episode is over: the next slot's return starts from 0.
    pub fn end_episode(&mut self) {
        self.discounted = 0.0;
    }

    pub fn stats(&self) -> ReturnStats {
        self.stats
    }

    /// σ, the standard deviation of the discounted return so far (NaN before any slot).
    pub fn std(&self) -> f64 {
        self.stats.variance().sqrt()
    }

    /// The factor of a batch's rewards: `scale / sqrt(σ² + 1e−8)`, or `scale` while fewer
    /// than two returns are known (σ² would be 0 or undefined).
    pub fn factor(&self, scale: f64) -> f32 {
        match self.stats.count {
            0 | 1 => scale as f32,
            _ => (scale / (self.stats.variance() + VAR_EPSILON).sqrt()) as f32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// γ = 0.5; episode 1 pays 1 then 2, episode 2 pays 3. The returns are G = 1,
    /// 2 + 0.5·1 = 2.5, then (restarted) 3. Mean 6.5/3 = 13/6; deviations −7/6, 1/3, 5/6;
    /// squares 49/36 + 4/36 + 25/36 = 78/36 = 13/6; population variance 13/18.
    #[test]
    fn discounted_returns_and_their_variance_by_hand() {
        let mut n = ReturnNormalizer::new(0.5);
        assert!(n.std().is_nan());
        assert_eq!(n.factor(2.0), 2.0, "no return yet: the scale alone");
        n.push(1.0);
        assert_eq!(n.std(), 0.0);
        assert_eq!(n.factor(2.0), 2.0, "one return: the scale alone");
        n.push(2.0);
        n.end_episode();
        n.push(3.0);
        let s = n.stats();
        assert_eq!(s.count, 3);
        assert!((s.mean - 13.0 / 6.0).abs() < 1e-15, "{s:?}");
        assert!((s.variance() - 13.0 / 18.0).abs() < 1e-15, "{s:?}");
        assert!((n.std() - (13.0f64 / 18.0).sqrt()).abs() < 1e-15);
        // 2 / sqrt(13/18 + 1e-8) = 2 / 0.849836...
        let want = (2.0 / (13.0f64 / 18.0 + 1e-8).sqrt()) as f32;
        assert_eq!(n.factor(2.0), want);
        assert!((want - 2.353394).abs() < 1e-5, "{want}");
    }

    /// A normaliser resumed from saved statistics between episodes continues exactly.
    #[test]
    fn resumed_statistics_continue_exactly() {
        let mut whole = ReturnNormalizer::new(0.9);
        for r in [0.3, -1.0, 2.5] {
            whole.push(r);
        }
        whole.end_episode();
        let json = serde_json::to_string(&whole.stats()).unwrap();
        let mut resumed = ReturnNormalizer::resumed(0.9, serde_json::from_str(&json).unwrap());
        for n in [&mut whole, &mut resumed] {
            n.push(4.0);
            n.push(0.125);
        }
        assert_eq!(whole, resumed);
    }
}
