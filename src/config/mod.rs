//! Configuration (MODEL.md §13): every key has a default, unknown keys are an error.
//!
//! Field names are exactly the TOML keys. [`Config::load`] reads a file (or the embedded
//! `configs/paper.toml`), applies `--set section.key=value` overrides and validates;
//! [`Config::validate`] checks ranges and relations and names the offending key in its error.

mod errors;
mod overrides;
mod sections;
mod validate;

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use errors::{integer_range_hint, line_col, locate, one_line, section_key};
use overrides::{apply_override, key_catalog};

pub use errors::ConfigError;
pub use sections::{
    Airframe, Backend, ChannelConfig, CminForm, DqnConfig, HarvesterConfig, HarvesterModel,
    NextObs, ObserveConfig, PotentialForm, PotentialOwed, PowerConfig, RewardConfig, RewardNorm,
    SacConfig, ScenarioConfig, SchemesConfig, ShieldRule, ShieldStages, SpeedMap, TargetActions,
    TestCheckpoint, TestTier1, TestTier2, TrainConfig, TxEnergy, UavConfig, ValidateScore,
    WarmUpPolicy, WdcForm, WetRatio, WnConfig, DEFAULT_EFFICIENCY_CURVE,
};
pub use validate::{check_run_seeds, MAX_SEED};

/// The whole resolved configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub scenario: ScenarioConfig,
    pub channel: ChannelConfig,
    pub power: PowerConfig,
    pub harvester: HarvesterConfig,
    pub wn: WnConfig,
    pub uav: UavConfig,
    pub reward: RewardConfig,
    pub sac: SacConfig,
    pub dqn: DqnConfig,
    pub train: TrainConfig,
    pub schemes: SchemesConfig,
    pub observe: ObserveConfig,
}

/// The embedded default configuration, `configs/paper.toml` (equal to `Config::default()`).
pub const DEFAULT_TOML: &str = include_str!("../../configs/paper.toml");

/// The origin named in errors about the embedded default.
pub const DEFAULT_ORIGIN: &str = "configs/paper.toml (embedded default)";

/// The origin named in errors caused by a `--set` override.
pub const SET_ORIGIN: &str = "--set";

impl Config {
    /// Parses and validates a whole TOML document; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Config, ConfigError> {
        Self::resolve(text, origin, &[])
    }

    /// Reads `path` (or the embedded [`DEFAULT_TOML`] when `None`), applies the
    /// `--set section.key=value` `overrides` in order, deserializes and validates (MODEL.md §13).
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
        match path {
            Some(p) => {
                let origin = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|e| ConfigError::Read {
                    origin: origin.clone(),
                    message: one_line(&e.to_string()),
                })?;
                Self::resolve(&text, &origin, overrides)
            }
            None => Self::resolve(DEFAULT_TOML, DEFAULT_ORIGIN, overrides),
        }
    }

    /// The resolved configuration as a TOML document that parses back to an equal `Config`.
    pub fn to_toml_string(&self) -> String {
        let body = toml::to_string(self).expect("a validated Config serializes to TOML");
        format!("# Resolved mahdrl configuration (MODEL.md §13).\n\n{body}")
    }

    /// Energy time of one transmitted sub-slot, τ_tx (MODEL.md §4): θ for `"slot"`, ρ for `"subslot"`.
    pub fn tau_tx_s(&self) -> f64 {
        match self.power.tx_energy {
            TxEnergy::Slot => self.scenario.slot_s,
            TxEnergy::Subslot => self.subslot_s(),
        }
    }

    /// Sub-slot length ρ = θ / K (MODEL.md §1).
    pub fn subslot_s(&self) -> f64 {
        self.scenario.slot_s / self.scenario.subslots as f64
    }

    fn resolve(text: &str, origin: &str, overrides: &[String]) -> Result<Config, ConfigError> {
        let mut table: Table = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            ConfigError::Syntax {
                origin: origin.to_string(),
                line,
                column,
                message: integer_range_hint(one_line(e.message())),
            }
        })?;
        let catalog = key_catalog();
        let mut overridden = Vec::with_capacity(overrides.len());
        for arg in overrides {
            overridden.push(apply_override(&mut table, &catalog, arg, origin)?);
        }
        let config: Config =
            serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
                let segments: Vec<serde_path_to_error::Segment> =
                    e.path().iter().cloned().collect();
                let key = match e.path().to_string() {
                    p if p == "." => "(top level)".to_string(),
                    p => p,
                };
                let mut message = one_line(e.inner().message());
                let head = section_key(&segments);
                let integer_key = head.as_ref().is_some_and(|h| {
                    h == &key
                        && h.split_once('.').is_some_and(|(s, k)| {
                            catalog
                                .get(s)
                                .and_then(|t| t.get(k))
                                .is_some_and(Value::is_integer)
                        })
                });
                if integer_key && message.starts_with("invalid value: integer") {
                    message.push_str(&format!("; {key} must be an integer in 0..={}", i64::MAX));
                }
                if overridden.iter().any(|o| Some(o) == head.as_ref()) {
                    ConfigError::Key {
                        origin: SET_ORIGIN.to_string(),
                        location: None,
                        key,
                        message,
                    }
                } else {
                    let at_key = message.starts_with("unknown field");
                    ConfigError::Key {
                        origin: origin.to_string(),
                        location: locate(text, &segments, at_key),
                        key,
                        message,
                    }
                }
            })?;
        config.validate().map_err(|e| match e {
            ConfigError::Invalid { keys, message, .. } => {
                let by_set = keys.iter().any(|k| overridden.contains(k));
                let origin = if by_set { SET_ORIGIN } else { origin };
                ConfigError::Invalid {
                    origin: origin.to_string(),
                    keys,
                    message,
                }
            }
            other => other,
        })?;
        Ok(config)
    }

    /// The `section.key`s that `text` (a TOML configuration that parses) leaves out and that
    /// this configuration nevertheless serializes: the keys it took from the defaults. A
    /// run's `config.toml` written by an older mahdrl lacks the keys added since, whose
    /// defaults need not be the values the run was trained with.
    pub fn keys_defaulted_in(&self, text: &str) -> Vec<String> {
        let given: toml::Table = text.parse().unwrap_or_default();
        let full = toml::Table::try_from(self).unwrap_or_default();
        let empty = toml::Table::new();
        let mut out = Vec::new();
        for (section, v) in &full {
            let keys = v.as_table().unwrap_or(&empty);
            let have = given
                .get(section)
                .and_then(|v| v.as_table())
                .unwrap_or(&empty);
            out.extend(
                keys.keys()
                    .filter(|k| !have.contains_key(*k))
                    .map(|k| format!("{section}.{k}")),
            );
        }
        out
    }

    /// The `section.key`s whose values differ between two configurations, in file order
    /// (`ignore` lists keys not to compare).
    pub fn differing_keys(&self, other: &Config, ignore: &[&str]) -> Vec<String> {
        let table = |c: &Config| toml::Table::try_from(c).unwrap_or_default();
        let (a, b) = (table(self), table(other));
        let mut out = Vec::new();
        for (section, av) in &a {
            let empty = toml::Table::new();
            let at = av.as_table().unwrap_or(&empty);
            let bt = b.get(section).and_then(|v| v.as_table()).unwrap_or(&empty);
            let keys: std::collections::BTreeSet<&String> = at.keys().chain(bt.keys()).collect();
            for k in keys {
                let name = format!("{section}.{k}");
                if !ignore.contains(&name.as_str()) && at.get(k) != bt.get(k) {
                    out.push(name);
                }
            }
        }
        out
    }
}
