//! The scheme table of MODEL.md §10: one row per scheme saying who decides each tier, how
//! the scheme adjusts the configuration, its masks, its sweep and what it needs; and the
//! one factory of the controllers that need no training.

use super::greedy::GreedyPolicy;
use super::heuristics::{HoverPolicy, RandomPolicy};
use super::trace::TracePolicy;
use super::EvalController;
use crate::config::Config;
use crate::env::{Env, PreferenceOrders, Tier1Action};
use anyhow::{bail, Result};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

/// Every scheme and reference policy of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scheme {
    Mahdrl,
    NoHoe,
    PhaseDivision,
    Team,
    RandomWdc,
    DdpgDqn,
    Random,
    Greedy,
    Hover,
    Trace,
}

/// Tier-1 learner of a learned scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tier1Kind {
    Sac,
    Ddpg,
}

/// Tier-2 decision of a learned scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tier2Kind {
    /// A DQN per UAV, trained with ε-greedy exploration, greedy at the test stage.
    Dqn,
    /// A rule that is not trained.
    Fixed(Tier2Rule),
}

/// A tier-2 rule that is not trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tier2Rule {
    /// A uniformly random preference order per UAV and sub-slot.
    Random,
}

impl Tier2Rule {
    /// UAV u's preference order for the current sub-slot (`rng`: the caller's stream).
    pub fn fill(self, _env: &Env, u: usize, rng: &mut ChaCha8Rng, prefs: &mut PreferenceOrders) {
        match self {
            Tier2Rule::Random => prefs.set_random(u, rng),
        }
    }
}

/// Who decides a scheme's two tiers.
#[derive(Clone, Copy)]
pub enum Decides {
    /// Trained learners (`mahdrl train`), run from a checkpoint by `eval`.
    Learned { tier1: Tier1Kind, tier2: Tier2Kind },
    /// A controller that needs no training.
    Heuristic(fn(&Inputs) -> Result<Box<dyn EvalController>>),
}

/// What a heuristic controller may need besides the configuration.
#[derive(Default)]
pub struct Inputs {
    /// The loaded `--trace DIR` of `simulate --policy trace`.
    pub trace: Option<TracePolicy>,
}

/// The fixed part of a scheme's actions (MODEL.md §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaskKind {
    None,
    /// Slots t < T̄ are WET-only (Z = 1, no WDC), t ≥ T̄ WDC-only (Z = 0).
    PhaseSplit,
    /// The first ⌈U/2⌉ UAVs only do WET, the others only WDC.
    Team,
}

/// A grid of scheme instances trained and evaluated separately, the best one reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    /// T̄ over `schemes.phase_split_grid`, one run per T̄ in `T<T̄>/`.
    PhaseSplit,
}

impl Sweep {
    /// The swept values.
    pub fn values(self, cfg: &Config) -> &[usize] {
        match self {
            Sweep::PhaseSplit => &cfg.schemes.phase_split_grid,
        }
    }

    /// The folder of one value's run.
    pub fn folder(self, value: usize) -> String {
        match self {
            Sweep::PhaseSplit => format!("T{value}"),
        }
    }

    /// Refuses a grid no run can be made of.
    pub fn check(self, cfg: &Config) -> Result<()> {
        match self {
            Sweep::PhaseSplit => Ok(cfg.check_phase_split_grid()?),
        }
    }
}

/// Where a row's name is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Usage {
    /// `train --scheme` and `eval --schemes`.
    Learned,
    /// `eval --schemes` (a reference beside the trained runs) and `simulate --policy`.
    Reference,
    /// `simulate --policy` only.
    SimulateOnly,
}

/// One row of the scheme table.
#[derive(Clone, Copy)]
pub struct SchemeRow {
    pub scheme: Scheme,
    pub name: &'static str,
    pub decides: Decides,
    pub usage: Usage,
    /// The configuration change the scheme trains and runs under.
    pub adjust: Option<fn(&mut Config)>,
    pub mask: MaskKind,
    pub sweep: Option<Sweep>,
    /// The fewest UAVs the scheme can run with, and why.
    pub min_uavs: Option<(usize, &'static str)>,
}

const fn learned(
    scheme: Scheme,
    name: &'static str,
    tier1: Tier1Kind,
    tier2: Tier2Kind,
) -> SchemeRow {
    SchemeRow {
        scheme,
        name,
        decides: Decides::Learned { tier1, tier2 },
        usage: Usage::Learned,
        adjust: None,
        mask: MaskKind::None,
        sweep: None,
        min_uavs: None,
    }
}

const fn heuristic(
    scheme: Scheme,
    name: &'static str,
    usage: Usage,
    make: fn(&Inputs) -> Result<Box<dyn EvalController>>,
) -> SchemeRow {
    SchemeRow {
        scheme,
        name,
        decides: Decides::Heuristic(make),
        usage,
        adjust: None,
        mask: MaskKind::None,
        sweep: None,
        min_uavs: None,
    }
}

fn no_hoe(cfg: &mut Config) {
    cfg.reward.hoe = false;
}

/// The table, in [`Scheme`] order (`simulate --help` lists the policies in it).
pub const TABLE: [SchemeRow; 10] = [
    learned(Scheme::Mahdrl, "mahdrl", Tier1Kind::Sac, Tier2Kind::Dqn),
    SchemeRow {
        adjust: Some(no_hoe),
        ..learned(Scheme::NoHoe, "no-hoe", Tier1Kind::Sac, Tier2Kind::Dqn)
    },
    SchemeRow {
        mask: MaskKind::PhaseSplit,
        sweep: Some(Sweep::PhaseSplit),
        ..learned(
            Scheme::PhaseDivision,
            "phase-division",
            Tier1Kind::Sac,
            Tier2Kind::Dqn,
        )
    },
    SchemeRow {
        mask: MaskKind::Team,
        min_uavs: Some((2, "half do only WET, the rest only WDC")),
        ..learned(Scheme::Team, "team", Tier1Kind::Sac, Tier2Kind::Dqn)
    },
    learned(
        Scheme::RandomWdc,
        "random-wdc",
        Tier1Kind::Sac,
        Tier2Kind::Fixed(Tier2Rule::Random),
    ),
    learned(Scheme::DdpgDqn, "ddpg-dqn", Tier1Kind::Ddpg, Tier2Kind::Dqn),
    heuristic(Scheme::Random, "random", Usage::Reference, |_| {
        Ok(Box::new(RandomPolicy::new()))
    }),
    heuristic(Scheme::Greedy, "greedy", Usage::Reference, |_| {
        Ok(Box::new(GreedyPolicy::new()))
    }),
    heuristic(Scheme::Hover, "hover", Usage::SimulateOnly, |_| {
        Ok(Box::new(HoverPolicy))
    }),
    heuristic(
        Scheme::Trace,
        "trace",
        Usage::SimulateOnly,
        |inputs| match &inputs.trace {
            Some(t) => Ok(Box::new(t.clone())),
            None => bail!("--policy trace needs --trace DIR (with actions.csv)"),
        },
    ),
];

impl Scheme {
    /// The schemes usable wherever a scheme name is (`train --scheme`, `eval --schemes`), in
    /// the order messages list them and `eval` plays the references.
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

    /// The scheme's row of [`TABLE`].
    pub fn row(self) -> &'static SchemeRow {
        &TABLE[self as usize]
    }

    pub fn name(self) -> &'static str {
        self.row().name
    }

    /// The schemes `eval` plays beside the trained runs by default (`greedy`, `random`).
    pub fn references() -> impl Iterator<Item = Scheme> {
        (Scheme::ALL.into_iter()).filter(|s| s.row().usage == Usage::Reference)
    }

    /// The names `simulate --policy` accepts.
    pub fn policy_names() -> impl Iterator<Item = &'static str> {
        TABLE
            .iter()
            .filter(|r| r.usage != Usage::Learned)
            .map(|r| r.name)
    }

    /// A `simulate --policy` name.
    pub fn from_policy_name(name: &str) -> Option<Scheme> {
        TABLE
            .iter()
            .find(|r| r.usage != Usage::Learned && r.name == name)
            .map(|r| r.scheme)
    }

    pub fn is_learning(self) -> bool {
        self.row().usage == Usage::Learned
    }

    /// The tier-1 learner and tier-2 decision of a learned scheme.
    pub fn learners(self) -> Option<(Tier1Kind, Tier2Kind)> {
        match self.row().decides {
            Decides::Learned { tier1, tier2 } => Some((tier1, tier2)),
            Decides::Heuristic(_) => None,
        }
    }

    /// The tier-1 learner of a learned scheme (`Sac` for the others, which have none).
    pub fn tier1(self) -> Tier1Kind {
        self.learners().map_or(Tier1Kind::Sac, |(t1, _)| t1)
    }

    /// The tier-2 decision of a learned scheme (`None` for the others).
    pub fn tier2(self) -> Option<Tier2Kind> {
        self.learners().map(|(_, t2)| t2)
    }

    /// Whether tier 2 is a trained DQN.
    pub fn uses_dqn(self) -> bool {
        self.tier2() == Some(Tier2Kind::Dqn)
    }

    /// The configuration the scheme trains and runs under (`no-hoe`: `reward.hoe = false`).
    pub fn adjust_config(self, cfg: &Config) -> Config {
        let mut c = cfg.clone();
        if let Some(adjust) = self.row().adjust {
            adjust(&mut c);
        }
        c
    }

    /// Refuses a scheme that cannot run on this scenario (`team` needs U ≥ 2) or whose
    /// sweep is malformed.
    pub fn check(self, cfg: &Config) -> Result<()> {
        let row = self.row();
        if let Some((min, why)) = row.min_uavs {
            if cfg.scenario.uavs < min {
                bail!(
                    "scheme `{}` needs at least {min} UAVs (scenario.uavs = {}): {why}",
                    row.name,
                    cfg.scenario.uavs
                );
            }
        }
        if let Some(sweep) = row.sweep {
            sweep.check(cfg)?;
        }
        Ok(())
    }

    /// The controller of a scheme that needs no training (`None` for a learned one, which
    /// `train::checkpoint::load_controller` builds from its checkpoint).
    pub fn controller(self, inputs: &Inputs) -> Option<Result<Box<dyn EvalController>>> {
        match self.row().decides {
            Decides::Heuristic(make) => Some(make(inputs)),
            Decides::Learned { .. } => None,
        }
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

/// One instance of a scheme: the scheme and, where it sweeps, its value (T̄ of
/// `phase-division`); it fixes the masked parts of the actions (MODEL.md §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask {
    pub scheme: Scheme,
    /// T̄ of `phase-division`.
    pub phase_split: Option<usize>,
}

impl Mask {
    pub fn new(scheme: Scheme, phase_split: Option<usize>) -> Self {
        Self {
            scheme,
            phase_split,
        }
    }

    fn split(&self) -> usize {
        self.phase_split.expect("phase-division needs T̄")
    }

    /// Forces the WET bit where the scheme fixes it.
    pub fn tier1(&self, env: &Env, actions: &mut [Tier1Action]) {
        match self.scheme.row().mask {
            MaskKind::PhaseSplit => {
                let wet_phase = env.slot() < self.split();
                for a in actions.iter_mut() {
                    a.wet = wet_phase;
                }
            }
            MaskKind::Team => {
                let n_wet = Scheme::team_wet_uavs(actions.len());
                for (u, a) in actions.iter_mut().enumerate() {
                    a.wet = u < n_wet;
                }
            }
            MaskKind::None => {}
        }
    }

    /// Whether UAV u may collect data in the current slot.
    pub fn may_collect(&self, env: &Env, u: usize) -> bool {
        match self.scheme.row().mask {
            MaskKind::PhaseSplit => env.slot() >= self.split(),
            MaskKind::Team => u >= Scheme::team_wet_uavs(env.p.uavs),
            MaskKind::None => true,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_scheme_order_and_names_are_unique() {
        for (i, row) in TABLE.iter().enumerate() {
            assert_eq!(row.scheme as usize, i, "{}", row.name);
            assert_eq!(TABLE.iter().filter(|r| r.name == row.name).count(), 1);
        }
        let learning: Vec<Scheme> = (TABLE.iter())
            .filter(|r| r.usage == Usage::Learned)
            .map(|r| r.scheme)
            .collect();
        assert_eq!(learning, Scheme::LEARNING);
        let mut all: Vec<Scheme> = (TABLE.iter())
            .filter(|r| r.usage != Usage::SimulateOnly)
            .map(|r| r.scheme)
            .collect();
        let mut listed = Scheme::ALL.to_vec();
        all.sort();
        listed.sort();
        assert_eq!(all, listed);
        let policies: Vec<&str> = Scheme::policy_names().collect();
        assert_eq!(policies, ["random", "greedy", "hover", "trace"]);
        let references: Vec<Scheme> = Scheme::references().collect();
        assert_eq!(references, [Scheme::Greedy, Scheme::Random]);
    }

    #[test]
    fn tier_kinds_come_from_the_rows() {
        assert_eq!(
            Scheme::RandomWdc.tier2(),
            Some(Tier2Kind::Fixed(Tier2Rule::Random))
        );
        assert!(!Scheme::RandomWdc.uses_dqn());
        assert_eq!(
            Scheme::DdpgDqn.learners(),
            Some((Tier1Kind::Ddpg, Tier2Kind::Dqn))
        );
        assert_eq!(Scheme::Greedy.learners(), None);
        assert!(Scheme::Trace
            .controller(&Inputs::default())
            .unwrap()
            .is_err());
        assert!(Scheme::Mahdrl.controller(&Inputs::default()).is_none());
        assert!("hover".parse::<Scheme>().is_err());
        assert_eq!(Scheme::from_policy_name("hover"), Some(Scheme::Hover));
        assert_eq!(Scheme::from_policy_name("mahdrl"), None);
        let cfg = Config::default();
        assert!(!Scheme::NoHoe.adjust_config(&cfg).reward.hoe);
        assert_eq!(Scheme::Team.adjust_config(&cfg).reward.hoe, cfg.reward.hoe);
    }
}
