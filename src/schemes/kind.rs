//! The scheme table of MODEL.md §10: names, which learners each uses, and their masks.

use crate::config::Config;
use crate::env::{Env, PreferenceOrders, Tier1Action};
use anyhow::{bail, Result};
use std::fmt;
use std::str::FromStr;

/// Every scheme usable wherever a scheme name is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scheme {
    Mahdrl,
    NoHoe,
    PhaseDivision,
    Team,
    RandomWdc,
    DdpgDqn,
    Greedy,
    Random,
}

/// Tier-1 learner of a scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tier1Kind {
    Sac,
    Ddpg,
}

impl Scheme {
    pub const ALL: [Scheme; 8] = [
        Scheme::Mahdrl,
        Scheme::NoHoe,
        Scheme::PhaseDivision,
        Scheme::Team,
        Scheme::RandomWdc,
        Scheme::DdpgDqn,
        Scheme::Greedy,
        Scheme::Random,
    ];

    /// The schemes `train --scheme all` trains.
    pub const LEARNING: [Scheme; 6] = [
        Scheme::Mahdrl,
        Scheme::NoHoe,
        Scheme::PhaseDivision,
        Scheme::Team,
        Scheme::RandomWdc,
        Scheme::DdpgDqn,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Scheme::Mahdrl => "mahdrl",
            Scheme::NoHoe => "no-hoe",
            Scheme::PhaseDivision => "phase-division",
            Scheme::Team => "team",
            Scheme::RandomWdc => "random-wdc",
            Scheme::DdpgDqn => "ddpg-dqn",
            Scheme::Greedy => "greedy",
            Scheme::Random => "random",
        }
    }

    pub fn is_learning(self) -> bool {
        Self::LEARNING.contains(&self)
    }

    pub fn tier1(self) -> Tier1Kind {
        if self == Scheme::DdpgDqn {
            Tier1Kind::Ddpg
        } else {
            Tier1Kind::Sac
        }
    }

    /// Whether tier 2 is a trained DQN (`random-wdc` uses random permutations).
    pub fn uses_dqn(self) -> bool {
        self.is_learning() && self != Scheme::RandomWdc
    }

    /// The configuration the scheme trains and runs under (`no-hoe`: `reward.hoe = false`).
    pub fn adjust_config(self, cfg: &Config) -> Config {
        let mut c = cfg.clone();
        if self == Scheme::NoHoe {
            c.reward.hoe = false;
        }
        c
    }

    /// Refuses a scheme that cannot run on this scenario (`team` needs U ≥ 2).
    pub fn check(self, cfg: &Config) -> Result<()> {
        if self == Scheme::Team && cfg.scenario.uavs < 2 {
            bail!(
                "scheme `team` needs at least 2 UAVs (scenario.uavs = {}): half do only WET, the rest only WDC",
                cfg.scenario.uavs
            );
        }
        if self == Scheme::PhaseDivision {
            cfg.check_phase_split_grid()?;
        }
        Ok(())
    }

    /// Number of WET-only UAVs of `team`: ⌈U/2⌉.
    pub fn team_wet_uavs(uavs: usize) -> usize {
        uavs.div_ceil(2)
    }
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scheme {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        Scheme::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Scheme::ALL.iter().map(|k| k.name()).collect();
                anyhow::anyhow!("unknown scheme `{}` (known: {})", s, names.join(", "))
            })
    }
}

/// The action/preference masks of a scheme (MODEL.md §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask {
    pub scheme: Scheme,
    /// T̄ of `phase-division`: slots t < T̄ are WET-only (Z = 1, no WDC), t ≥ T̄ WDC-only (Z = 0).
    pub phase_split: Option<usize>,
}

impl Mask {
    pub fn new(scheme: Scheme, phase_split: Option<usize>) -> Self {
        Self {
            scheme,
            phase_split,
        }
    }

    /// Forces the WET bit where the scheme fixes it.
    pub fn tier1(&self, env: &Env, actions: &mut [Tier1Action]) {
        match self.scheme {
            Scheme::PhaseDivision => {
                let split = self.phase_split.expect("phase-division needs T̄");
                let wet_phase = env.slot() < split;
                for a in actions.iter_mut() {
                    a.wet = wet_phase;
                }
            }
            Scheme::Team => {
                let n_wet = Scheme::team_wet_uavs(actions.len());
                for (u, a) in actions.iter_mut().enumerate() {
                    a.wet = u < n_wet;
                }
            }
            _ => {}
        }
    }

    /// Whether UAV u may collect data in the current slot.
    pub fn may_collect(&self, env: &Env, u: usize) -> bool {
        match self.scheme {
            Scheme::PhaseDivision => {
                env.slot() >= self.phase_split.expect("phase-division needs T̄")
            }
            Scheme::Team => u >= Scheme::team_wet_uavs(env.p.uavs),
            _ => true,
        }
    }

    /// Silences the UAVs that may not collect.
    pub fn tier2(&self, env: &Env, prefs: &mut PreferenceOrders) {
        for u in 0..env.p.uavs {
            if !self.may_collect(env, u) {
                prefs.clear(u);
            }
        }
    }
}
