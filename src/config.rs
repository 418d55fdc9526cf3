//! Configuration (MODEL.md §13): every key has a default, unknown keys are an error.
//!
//! Field names are exactly the TOML keys. [`Config::load`] reads a file (or the embedded
//! `configs/paper.toml`), applies `--set section.key=value` overrides and validates;
//! [`Config::validate`] checks ranges and relations and names the offending key in its error.

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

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

/// `[observe]`: our additions to the tier-1 observation of MODEL.md §7 (both off: the
/// paper's `o_u^S`). They are appended after its 3W + 3 entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveConfig {
    /// The slot index t/T (b_WDC and the terminal at T depend on t).
    pub slot_index: bool,
    /// The vector from the UAV to every WN, ((x_w − x_u)/X, (y_w − y_u)/Y).
    pub wn_offsets: bool,
}

impl ObserveConfig {
    /// Entries added to `o_u^S` for `wns` WNs.
    pub fn extra_len(&self, wns: usize) -> usize {
        usize::from(self.slot_index) + if self.wn_offsets { 2 * wns } else { 0 }
    }
}

/// `[scenario]` (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    pub uavs: usize,
    pub wns: usize,
    pub area_m: [f64; 2],
    pub slots: usize,
    pub subslots: usize,
    pub slot_s: f64,
    pub seed: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wn_positions: Option<Vec<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uav_start: Option<Vec<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wn_battery0_j: Option<Vec<f64>>,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            uavs: 4,
            wns: 10,
            area_m: [400.0, 400.0],
            slots: 300,
            subslots: 4,
            slot_s: 1.0,
            seed: 1,
            wn_positions: None,
            uav_start: None,
            wn_battery0_j: None,
        }
    }
}

/// `[channel]` (MODEL.md §2, `equ: channel gain`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelConfig {
    pub altitude_m: f64,
    pub g0_db: f64,
    pub alpha_los: f64,
    pub alpha_nlos: f64,
    pub los_a: f64,
    pub los_b: f64,
    pub noise_dbm: f64,
}

impl Default for ChannelConfig {
    fn default() -> Self {
        Self {
            altitude_m: 5.0,
            g0_db: 0.0,
            alpha_los: 3.0,
            alpha_nlos: 5.0,
            los_a: 12.08,
            los_b: 0.11,
            noise_dbm: -90.0,
        }
    }
}

/// How much energy an I-node spends per sub-slot it transmits in (MODEL.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TxEnergy {
    /// `P_W·θ` per transmitted sub-slot (paper's literal eq. 8).
    Slot,
    /// `P_W·ρ` per transmitted sub-slot (physically consistent).
    Subslot,
}

/// `[power]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PowerConfig {
    pub uav_wet_w: f64,
    pub wn_tx_w: f64,
    pub uav_rx_w: f64,
    pub tx_energy: TxEnergy,
}

impl Default for PowerConfig {
    fn default() -> Self {
        Self {
            uav_wet_w: 1.0,
            wn_tx_w: 1e-4,
            uav_rx_w: 0.01,
            tx_energy: TxEnergy::Slot,
        }
    }
}

/// Non-linear harvester model (MODEL.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HarvesterModel {
    Piecewise,
    Logistic,
}

/// `[harvester]` (`equ: Energy Harvesting Conversion`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HarvesterConfig {
    pub model: HarvesterModel,
    pub sensitivity_dbm: f64,
    pub saturation_dbm: f64,
    pub efficiency_curve: Vec<[f64; 2]>,
    pub logistic_m_w: f64,
    pub logistic_a: f64,
    pub logistic_b_w: f64,
}

/// The default P2110-class efficiency table (input dBm, efficiency), MODEL.md §3.
pub const DEFAULT_EFFICIENCY_CURVE: [[f64; 2]; 11] = [
    [-10.0, 0.02],
    [-8.5, 0.10],
    [-7.0, 0.25],
    [-6.0, 0.43],
    [-5.0, 0.52],
    [-3.0, 0.485],
    [0.1, 0.51],
    [4.0, 0.55],
    [5.0, 0.56],
    [8.0, 0.52],
    [10.0, 0.51],
];

impl Default for HarvesterConfig {
    fn default() -> Self {
        Self {
            model: HarvesterModel::Piecewise,
            sensitivity_dbm: -10.0,
            saturation_dbm: 7.0,
            efficiency_curve: DEFAULT_EFFICIENCY_CURVE.to_vec(),
            logistic_m_w: 0.024,
            logistic_a: 150.0,
            logistic_b_w: 0.014,
        }
    }
}

/// `[wn]` (MODEL.md §4, §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WnConfig {
    pub battery_max_j: f64,
    pub b_e_j: f64,
    pub b_i_j: f64,
    pub battery0_range_j: [f64; 2],
    pub report_range_m: f64,
    pub harvest_within_report_range: bool,
    pub c_min: f64,
}

impl Default for WnConfig {
    fn default() -> Self {
        Self {
            battery_max_j: 4e-3,
            b_e_j: 2e-3,
            b_i_j: 4e-3,
            battery0_range_j: [2e-3, 4e-3],
            report_range_m: 20.0,
            harvest_within_report_range: true,
            c_min: 100.0,
        }
    }
}

/// Rotary-wing airframe preset (MODEL.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Airframe {
    /// The 100 N set (default): hover 1371 W, minimum ≈ 936 W at ≈ 21.5 m/s.
    Heavy100n,
    /// Zeng et al. 2019, 20 N.
    Zeng2019,
    /// The constants given by the `p0_w … rotor_area_m2` keys.
    Custom,
}

/// `[uav]` (MODEL.md §6). The propulsion constants are used only with `airframe = "custom"`;
/// their defaults are the 100 N set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavConfig {
    pub battery_max_j: f64,
    pub battery_min_j: f64,
    pub v_max: f64,
    pub safe_distance_m: f64,
    pub airframe: Airframe,
    pub p0_w: f64,
    pub pi_w: f64,
    pub u_tip: f64,
    pub v0: f64,
    pub d0: f64,
    pub rho_air: f64,
    pub solidity: f64,
    pub rotor_area_m2: f64,
}

impl Default for UavConfig {
    fn default() -> Self {
        Self {
            battery_max_j: 4e5,
            battery_min_j: 3e4,
            v_max: 30.0,
            safe_distance_m: 2.0,
            airframe: Airframe::Heavy100n,
            p0_w: 580.65,
            pi_w: 790.67,
            u_tip: 200.0,
            v0: 7.2,
            d0: 0.3,
            rho_air: 1.225,
            solidity: 0.05,
            rotor_area_m2: 0.79,
        }
    }
}

/// Denominator of u's share `ratio_{u,w}` in the WET weight N_u (MODEL.md §8, §12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WetRatio {
    /// `e_{u,w} / E_har_w[t]` (default, bounded by 1 per WN).
    Harvested,
    /// `e_{u,w} / ΔB_w^u` (the paper's literal formula).
    BatteryIncrease,
}

/// `[reward]` (MODEL.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    pub xi: [f64; 4],
    pub hoe: bool,
    /// Our addition (MODEL.md §12's last row): which denominator the WET share uses.
    pub wet_ratio: WetRatio,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            xi: [20.0, 0.01, 1e-6, 1.0],
            hoe: true,
            wet_ratio: WetRatio::Harvested,
        }
    }
}

/// `[sac]` (MODEL.md §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    pub hidden: Vec<usize>,
    pub lr: f64,
    pub alpha_lr: f64,
    pub alpha0: f64,
    pub target_entropy: f64,
    pub gamma: f64,
    pub tau: f64,
    pub buffer: usize,
    pub batch: usize,
    /// Floor of the auto-tuned temperature (0: none, the paper's).
    pub alpha_min: f64,
    /// σ of the `ddpg-dqn` benchmark's Gaussian exploration noise on its action (MODEL.md
    /// §9; DDPG takes its networks and optimiser from this section too).
    pub ddpg_noise_std: f64,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256, 256],
            lr: 3e-4,
            alpha_lr: 2e-4,
            alpha0: 1.0,
            target_entropy: -3.0,
            gamma: 0.99,
            tau: 0.999,
            buffer: 131072,
            batch: 128,
            alpha_min: 0.0,
            ddpg_noise_std: 0.1,
        }
    }
}

/// Which next observation a DQN transition stores (MODEL.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NextObs {
    /// `o_u^{D,t+1}[k]`: same sub-slot of the next slot (Algorithm 1).
    SameSubslot,
    /// `o_u^{D,t}[k+1]` (and the next slot's first sub-slot after the last).
    NextSubslot,
}

/// Which actions the DQN target's max runs over (`dqn.target_actions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetActions {
    /// Every WN (the paper's `max_a'`).
    All,
    /// The WNs the UAV knows to be I-nodes at the next observation (only they can be
    /// associated; the others' Q-values are never trained).
    KnownInodes,
}

/// `[dqn]` (MODEL.md §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    pub hidden: Vec<usize>,
    pub lr_start: f64,
    pub lr_end: f64,
    pub eps_start: f64,
    pub eps_end: f64,
    pub gamma: f64,
    pub target_sync: usize,
    pub buffer: usize,
    pub batch: usize,
    pub next_obs: NextObs,
    /// Huber threshold δ on the TD error; 0: the paper's ½·MSE.
    pub huber_delta: f64,
    /// Global gradient-norm limit of each update; 0: no clipping.
    pub grad_clip_norm: f64,
    /// Double-DQN target (the evaluate net picks a', the target net values it).
    pub double: bool,
    pub target_actions: TargetActions,
}

impl DqnConfig {
    /// The stabilisers of the DQN update these keys select.
    pub fn stability(&self) -> crate::agents::dqn::DqnStability {
        let on = |v: f64| (v > 0.0).then_some(v);
        crate::agents::dqn::DqnStability {
            huber_delta: on(self.huber_delta),
            grad_clip_norm: on(self.grad_clip_norm),
            double: self.double,
        }
    }
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256, 256],
            lr_start: 0.01,
            lr_end: 1e-6,
            eps_start: 0.9,
            eps_end: 0.02,
            gamma: 0.99,
            target_sync: 100,
            buffer: 131072,
            batch: 128,
            next_obs: NextObs::SameSubslot,
            huber_delta: 0.0,
            grad_clip_norm: 0.0,
            double: false,
            target_actions: TargetActions::All,
        }
    }
}

/// Which implementation trains the networks (issue 4). Both compute the same updates and
/// read each other's checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// candle autograd: the reference.
    Candle,
    /// Hand-written forward/backward on preallocated buffers with gemm (src/agents/fused).
    Fused,
}

/// `[train]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub episodes: usize,
    pub seed: u64,
    pub updates_per_slot: usize,
    pub checkpoint_every: usize,
    /// Our addition: the training backend.
    pub backend: Backend,
    /// Warm-up: for the run's first this many slots tier 1 takes uniform random actions and
    /// makes no gradient step (as SB3's `learning_starts`); 0: none, the paper's.
    pub random_steps: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            episodes: 2000,
            seed: 1,
            updates_per_slot: 1,
            checkpoint_every: 50,
            backend: Backend::Fused,
            random_steps: 0,
        }
    }
}

/// `[schemes]` (MODEL.md §10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SchemesConfig {
    pub phase_split_grid: Vec<usize>,
}

impl Default for SchemesConfig {
    fn default() -> Self {
        Self {
            phase_split_grid: vec![50, 100, 150, 200, 250],
        }
    }
}

/// The embedded default configuration, `configs/paper.toml` (equal to `Config::default()`).
pub const DEFAULT_TOML: &str = include_str!("../configs/paper.toml");

/// The origin named in errors about the embedded default.
pub const DEFAULT_ORIGIN: &str = "configs/paper.toml (embedded default)";

/// The origin named in errors caused by a `--set` override.
pub const SET_ORIGIN: &str = "--set";

/// The largest seed (`scenario.seed`, `train.seed`, `--seed`, and every episode seed of a
/// run): TOML integers are signed 64-bit, and an episode's seed must be one that can be
/// given back as `--seed` to replay it.
pub const MAX_SEED: u64 = i64::MAX as u64;

/// `key = value`, or `--flag value` for a command-line flag.
fn named(key: &str, value: impl std::fmt::Display) -> String {
    match key.starts_with("--") {
        true => format!("{key} {value}"),
        false => format!("{key} = {value}"),
    }
}

/// Checks that the episode seeds `seed ..= seed + episodes − 1` of a run stay within
/// `0..=MAX_SEED`; the message names `seed_key` and `episodes_key` with their values.
pub fn check_run_seeds(
    seed_key: &str,
    seed: u64,
    episodes_key: &str,
    episodes: usize,
) -> Result<(), String> {
    if episodes == 0 {
        return Ok(());
    }
    let last = seed as u128 + episodes as u128 - 1;
    if last <= MAX_SEED as u128 {
        return Ok(());
    }
    let advice = match (MAX_SEED as u128 + 1).checked_sub(episodes as u128) {
        Some(top) => format!("use a seed <= {top}"),
        None => format!("at most {} episodes fit", MAX_SEED as u128 + 1),
    };
    Err(format!(
        "{} with {}: the last episode's seed would be {seed} + {episodes} − 1 = {last}, \
         beyond the largest seed {MAX_SEED}; {advice}",
        named(seed_key, seed),
        named(episodes_key, episodes),
    ))
}

/// A configuration error. Its `Display` is one line naming the file (or `--set`) and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{origin}: cannot read the file: {message}")]
    Read { origin: String, message: String },
    /// The text is not valid TOML.
    #[error("{origin}: TOML syntax error at line {line}, column {column}: {message}")]
    Syntax {
        origin: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A malformed `--set` argument, or one naming an unknown section or key.
    #[error("--set `{arg}`: {message}")]
    Override { arg: String, message: String },
    /// An unknown key or a value of the wrong type (`key` is the path, e.g. `scenario.uavs`).
    #[error("{origin}{}: {key}: {message}", fmt_location(.location))]
    Key {
        origin: String,
        /// 1-based (line, column) in the file, when known.
        location: Option<(usize, usize)>,
        key: String,
        message: String,
    },
    /// A value out of range or inconsistent with another; `keys` are the keys involved.
    #[error("{origin}: {message}")]
    Invalid {
        origin: String,
        keys: Vec<String>,
        message: String,
    },
}

fn fmt_location(location: &Option<(usize, usize)>) -> String {
    match location {
        Some((line, column)) => format!(", line {line}, column {column}"),
        None => String::new(),
    }
}

/// Collapses a possibly multi-line message into one line.
fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// 1-based (line, column) of a byte offset; the column counts characters.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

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
}

/// Adds the integer range to the TOML parser's message about a too large integer.
fn integer_range_hint(message: String) -> String {
    if message.contains("too large") {
        format!("{message} (integer keys take 0..={})", i64::MAX)
    } else {
        message
    }
}

/// `section.key` of a deserialization error path, if it has both.
fn section_key(segments: &[serde_path_to_error::Segment]) -> Option<String> {
    use serde_path_to_error::Segment;
    match segments {
        [Segment::Map { key: s }, Segment::Map { key: k }, ..] => Some(format!("{s}.{k}")),
        _ => None,
    }
}

/// Best-effort 1-based (line, column) of a key path in the source text.
fn locate(
    text: &str,
    segments: &[serde_path_to_error::Segment],
    at_key: bool,
) -> Option<(usize, usize)> {
    use serde_path_to_error::Segment;
    use toml::de::{DeTable, DeValue};
    let root = DeTable::parse(text).ok()?;
    let mut span = None;
    let root_value = DeValue::Table(root.into_inner());
    let mut node = &root_value;
    for (i, segment) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let next = match segment {
            Segment::Map { key } => {
                let Some((k, v)) = node
                    .as_table()
                    .and_then(|t| t.iter().find(|(k, _)| k.get_ref() == key))
                else {
                    break;
                };
                span = Some(if last && at_key { k.span() } else { v.span() });
                v
            }
            Segment::Seq { index } => {
                let Some(v) = node.get(*index) else { break };
                span = Some(v.span());
                v
            }
            _ => break,
        };
        node = next.get_ref();
    }
    span.map(|s| line_col(text, s.start))
}

/// Every section and key with its default value (optional arrays get a one-element
/// template), used to check and type `--set` overrides.
fn key_catalog() -> Table {
    let mut c = Config::default();
    c.scenario.wn_positions = Some(vec![[0.0, 0.0]]);
    c.scenario.uav_start = Some(vec![[0.0, 0.0]]);
    c.scenario.wn_battery0_j = Some(vec![0.0]);
    Table::try_from(&c).expect("the default Config serializes to a TOML table")
}

fn key_list(t: &Table) -> String {
    t.keys().map(String::as_str).collect::<Vec<_>>().join(", ")
}

/// Applies one `section.key=value` override to `table`; returns `section.key`.
fn apply_override(
    table: &mut Table,
    catalog: &Table,
    arg: &str,
    origin: &str,
) -> Result<String, ConfigError> {
    let err = |message: String| ConfigError::Override {
        arg: arg.to_string(),
        message,
    };
    let (path, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected section.key=value (no `=`)".to_string()))?;
    let (path, raw) = (path.trim(), raw.trim());
    let (section, key) = path.split_once('.').ok_or_else(|| {
        err(format!(
            "expected section.key=value, `{path}` has no section"
        ))
    })?;
    let section_catalog = catalog
        .get(section)
        .and_then(Value::as_table)
        .ok_or_else(|| {
            err(format!(
                "unknown section [{section}]; valid sections: {}",
                key_list(catalog)
            ))
        })?;
    let default = section_catalog.get(key).ok_or_else(|| {
        err(format!(
            "unknown key {section}.{key}; valid keys of [{section}]: {}",
            key_list(section_catalog)
        ))
    })?;
    if default.is_integer() {
        if let Some(v) = integer_literal(raw) {
            if !(0..=i64::MAX as i128).contains(&v) {
                return Err(err(format!(
                    "{section}.{key} = {raw} is out of range: it must be an integer in 0..={}",
                    i64::MAX
                )));
            }
        }
    }
    let value = override_value(raw, default);
    match table
        .entry(section.to_string())
        .or_insert_with(|| Value::Table(Table::new()))
    {
        Value::Table(t) => {
            t.insert(key.to_string(), value);
        }
        other => {
            return Err(ConfigError::Key {
                origin: origin.to_string(),
                location: None,
                key: section.to_string(),
                message: format!("expected a table, found {}", other.type_str()),
            })
        }
    }
    Ok(format!("{section}.{key}"))
}

/// The value of a decimal integer literal (sign and `_` separators allowed) of any size.
fn integer_literal(raw: &str) -> Option<i128> {
    let digits: String = raw.chars().filter(|&c| c != '_').collect();
    let unsigned = digits.strip_prefix(['+', '-']).unwrap_or(&digits);
    if unsigned.is_empty() || !unsigned.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    // Longer than any i128: keep the sign, saturate the size.
    Some(
        digits
            .parse::<i128>()
            .unwrap_or(match digits.starts_with('-') {
                true => i128::MIN,
                false => i128::MAX,
            }),
    )
}

/// The override value typed by the target key: parsed as a TOML value, else taken as a
/// string (so enum keys take bare words and a wrong type is reported against the key);
/// integers become floats where the default is a float.
fn override_value(raw: &str, default: &Value) -> Value {
    match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut t) if t.len() == 1 => match t.remove("v") {
            Some(v) => coerce(v, default),
            None => Value::String(raw.to_string()),
        },
        _ => Value::String(raw.to_string()),
    }
}

fn coerce(value: Value, template: &Value) -> Value {
    match (value, template) {
        (Value::Integer(i), Value::Float(_)) => Value::Float(i as f64),
        (Value::Array(a), Value::Array(t)) if !t.is_empty() => {
            Value::Array(a.into_iter().map(|x| coerce(x, &t[0])).collect())
        }
        (v, _) => v,
    }
}

/// A validation error naming `keys` (the first is the main one).
fn invalid(keys: &[&str], message: String) -> ConfigError {
    ConfigError::Invalid {
        origin: "config".to_string(),
        keys: keys.iter().map(|k| k.to_string()).collect(),
        message,
    }
}

fn ensure(ok: bool, keys: &[&str], message: impl FnOnce() -> String) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(keys, message()))
    }
}

fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    ensure(v > 0.0, &[key], || format!("{key} = {v} must be > 0"))
}

fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    ensure(v >= 0.0, &[key], || format!("{key} = {v} must be >= 0"))
}

fn unit_interval(key: &str, v: f64) -> Result<(), ConfigError> {
    ensure((0.0..=1.0).contains(&v), &[key], || {
        format!("{key} = {v} must be in [0, 1]")
    })
}

fn at_least_one(key: &str, v: usize) -> Result<(), ConfigError> {
    ensure(v >= 1, &[key], || format!("{key} = {v} must be >= 1"))
}

/// Rejects NaN and ±inf anywhere in the configuration, naming the key path.
fn check_finite(value: &Value, path: &str) -> Result<(), ConfigError> {
    match value {
        Value::Float(f) if !f.is_finite() => {
            let key = path.split('[').next().unwrap_or(path);
            Err(invalid(&[key], format!("{path} = {f} must be finite")))
        }
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| check_finite(v, &format!("{path}[{i}]"))),
        Value::Table(t) => t.iter().try_for_each(|(k, v)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            check_finite(v, &p)
        }),
        _ => Ok(()),
    }
}

fn check_network(key: &str, hidden: &[usize]) -> Result<(), ConfigError> {
    ensure(!hidden.is_empty(), &[key], || {
        format!("{key} must not be empty")
    })?;
    ensure(hidden.iter().all(|&h| h >= 1), &[key], || {
        format!("{key} = {hidden:?}: every layer size must be >= 1")
    })
}

fn check_replay(section: &str, buffer: usize, batch: usize) -> Result<(), ConfigError> {
    let (kb, kt) = (format!("{section}.buffer"), format!("{section}.batch"));
    at_least_one(&kt, batch)?;
    ensure(buffer >= batch, &[&kb, &kt], || {
        format!("{kb} = {buffer} must be >= {kt} = {batch}")
    })
}

fn check_points(
    key: &str,
    points: &[[f64; 2]],
    count: usize,
    count_key: &str,
    area: [f64; 2],
) -> Result<(), ConfigError> {
    ensure(points.len() == count, &[key, count_key], || {
        format!(
            "{key} has {} points but {count_key} = {count}",
            points.len()
        )
    })?;
    for (i, p) in points.iter().enumerate() {
        let inside = (0.0..=area[0]).contains(&p[0]) && (0.0..=area[1]).contains(&p[1]);
        ensure(inside, &[key, "scenario.area_m"], || {
            format!(
                "{key}[{i}] = [{}, {}] is outside the area [0, {}] × [0, {}] (scenario.area_m)",
                p[0], p[1], area[0], area[1]
            )
        })?;
    }
    Ok(())
}

impl Config {
    /// Checks every range and relation of MODEL.md §1–§13; the error names the key(s).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (key, seed) in [
            ("scenario.seed", self.scenario.seed),
            ("train.seed", self.train.seed),
        ] {
            ensure(seed <= MAX_SEED, &[key], || {
                format!(
                    "{key} = {seed} must be in 0..={MAX_SEED} (TOML integers are signed 64-bit)"
                )
            })?;
        }
        check_run_seeds(
            "train.seed",
            self.train.seed,
            "train.episodes",
            self.train.episodes,
        )
        .map_err(|m| invalid(&["train.seed", "train.episodes"], m))?;
        let as_value = Value::try_from(self).map_err(|e| {
            invalid(
                &[],
                format!("cannot be written as TOML: {}", one_line(&e.to_string())),
            )
        })?;
        check_finite(&as_value, "")?;

        let s = &self.scenario;
        at_least_one("scenario.uavs", s.uavs)?;
        at_least_one("scenario.wns", s.wns)?;
        at_least_one("scenario.slots", s.slots)?;
        at_least_one("scenario.subslots", s.subslots)?;
        ensure(
            s.area_m.iter().all(|&a| a > 0.0),
            &["scenario.area_m"],
            || format!("scenario.area_m = {:?}: both sides must be > 0", s.area_m),
        )?;
        positive("scenario.slot_s", s.slot_s)?;
        if let Some(p) = &s.wn_positions {
            check_points("scenario.wn_positions", p, s.wns, "scenario.wns", s.area_m)?;
        }
        if let Some(p) = &s.uav_start {
            check_points("scenario.uav_start", p, s.uavs, "scenario.uavs", s.area_m)?;
        }

        let c = &self.channel;
        positive("channel.altitude_m", c.altitude_m)?;
        positive("channel.alpha_los", c.alpha_los)?;
        positive("channel.alpha_nlos", c.alpha_nlos)?;

        let p = &self.power;
        non_negative("power.uav_wet_w", p.uav_wet_w)?;
        positive("power.wn_tx_w", p.wn_tx_w)?;
        non_negative("power.uav_rx_w", p.uav_rx_w)?;

        let h = &self.harvester;
        ensure(
            h.sensitivity_dbm < h.saturation_dbm,
            &["harvester.sensitivity_dbm", "harvester.saturation_dbm"],
            || {
                format!(
                    "harvester.sensitivity_dbm = {} must be < harvester.saturation_dbm = {}",
                    h.sensitivity_dbm, h.saturation_dbm
                )
            },
        )?;
        let curve = "harvester.efficiency_curve";
        ensure(!h.efficiency_curve.is_empty(), &[curve], || {
            format!("{curve} must not be empty")
        })?;
        for (i, [dbm, eta]) in h.efficiency_curve.iter().copied().enumerate() {
            ensure((0.0..=1.0).contains(&eta), &[curve], || {
                format!("{curve}[{i}] = [{dbm}, {eta}]: the efficiency must be in [0, 1]")
            })?;
            if i > 0 {
                let prev = h.efficiency_curve[i - 1][0];
                ensure(dbm > prev, &[curve], || {
                    format!(
                        "{curve}[{i}] = [{dbm}, {eta}]: input dBm must be strictly increasing \
                         (previous point is at {prev} dBm)"
                    )
                })?;
            }
        }
        ensure(h.efficiency_curve.len() >= 2, &[curve], || {
            format!(
                "{curve} has 1 point; linear interpolation needs at least 2 \
                 (for a constant efficiency give two points with the same efficiency, MODEL.md §3)"
            )
        })?;
        positive("harvester.logistic_m_w", h.logistic_m_w)?;
        positive("harvester.logistic_a", h.logistic_a)?;
        positive("harvester.logistic_b_w", h.logistic_b_w)?;

        let w = &self.wn;
        positive("wn.battery_max_j", w.battery_max_j)?;
        ensure(w.b_e_j < w.b_i_j, &["wn.b_e_j", "wn.b_i_j"], || {
            format!(
                "wn.b_e_j = {} must be < wn.b_i_j = {} (MODEL.md §4)",
                w.b_e_j, w.b_i_j
            )
        })?;
        ensure(
            w.b_i_j <= w.battery_max_j,
            &["wn.b_i_j", "wn.battery_max_j"],
            || {
                format!(
                    "wn.b_i_j = {} must be <= wn.battery_max_j = {} (MODEL.md §4)",
                    w.b_i_j, w.battery_max_j
                )
            },
        )?;
        let tau = self.tau_tx_s();
        let tx = p.wn_tx_w * tau;
        ensure(
            tx < w.b_e_j,
            &[
                "power.wn_tx_w",
                "wn.b_e_j",
                "power.tx_energy",
                "scenario.slot_s",
                "scenario.subslots",
            ],
            || {
                format!(
                    "power.wn_tx_w · τ_tx = {} W × {tau} s = {tx} J must be < wn.b_e_j = {} J \
                     (τ_tx from power.tx_energy = \"{}\", MODEL.md §4)",
                    p.wn_tx_w,
                    w.b_e_j,
                    match p.tx_energy {
                        TxEnergy::Slot => "slot",
                        TxEnergy::Subslot => "subslot",
                    }
                )
            },
        )?;
        let [lo, hi] = w.battery0_range_j;
        ensure(
            0.0 <= lo && lo <= hi && hi <= w.battery_max_j,
            &["wn.battery0_range_j", "wn.battery_max_j"],
            || {
                format!(
                    "wn.battery0_range_j = [{lo}, {hi}] must satisfy 0 <= lo <= hi <= \
                     wn.battery_max_j = {}",
                    w.battery_max_j
                )
            },
        )?;
        if let Some(b) = &s.wn_battery0_j {
            let key = "scenario.wn_battery0_j";
            ensure(b.len() == s.wns, &[key, "scenario.wns"], || {
                format!("{key} has {} values but scenario.wns = {}", b.len(), s.wns)
            })?;
            for (i, &v) in b.iter().enumerate() {
                ensure(
                    (0.0..=w.battery_max_j).contains(&v),
                    &[key, "wn.battery_max_j"],
                    || {
                        format!(
                            "{key}[{i}] = {v} must be in [0, wn.battery_max_j = {}]",
                            w.battery_max_j
                        )
                    },
                )?;
            }
        }
        non_negative("wn.report_range_m", w.report_range_m)?;
        positive("wn.c_min", w.c_min)?;

        let u = &self.uav;
        non_negative("uav.battery_min_j", u.battery_min_j)?;
        ensure(
            u.battery_min_j < u.battery_max_j,
            &["uav.battery_min_j", "uav.battery_max_j"],
            || {
                format!(
                    "uav.battery_min_j = {} must be < uav.battery_max_j = {}",
                    u.battery_min_j, u.battery_max_j
                )
            },
        )?;
        positive("uav.v_max", u.v_max)?;
        non_negative("uav.safe_distance_m", u.safe_distance_m)?;
        for (key, v) in [
            ("uav.p0_w", u.p0_w),
            ("uav.pi_w", u.pi_w),
            ("uav.u_tip", u.u_tip),
            ("uav.v0", u.v0),
            ("uav.d0", u.d0),
            ("uav.rho_air", u.rho_air),
            ("uav.solidity", u.solidity),
            ("uav.rotor_area_m2", u.rotor_area_m2),
        ] {
            positive(key, v)?;
        }

        for (i, &x) in self.reward.xi.iter().enumerate() {
            ensure(x >= 0.0, &["reward.xi"], || {
                format!("reward.xi[{i}] = {x} must be >= 0")
            })?;
        }

        let q = &self.sac;
        check_network("sac.hidden", &q.hidden)?;
        positive("sac.lr", q.lr)?;
        positive("sac.alpha_lr", q.alpha_lr)?;
        positive("sac.alpha0", q.alpha0)?;
        ensure(
            q.alpha_min >= 0.0 && q.alpha_min.is_finite(),
            &["sac.alpha_min"],
            || {
                format!(
                    "sac.alpha_min = {} must be finite and >= 0 (0: no floor)",
                    q.alpha_min
                )
            },
        )?;
        ensure(
            q.ddpg_noise_std >= 0.0 && q.ddpg_noise_std.is_finite(),
            &["sac.ddpg_noise_std"],
            || {
                format!(
                    "sac.ddpg_noise_std = {} must be finite and >= 0 (0: no exploration noise)",
                    q.ddpg_noise_std
                )
            },
        )?;
        unit_interval("sac.gamma", q.gamma)?;
        ensure((0.0..1.0).contains(&q.tau), &["sac.tau"], || {
            format!("sac.tau = {} must be in [0, 1) (keep-fraction)", q.tau)
        })?;
        check_replay("sac", q.buffer, q.batch)?;

        let d = &self.dqn;
        check_network("dqn.hidden", &d.hidden)?;
        positive("dqn.lr_start", d.lr_start)?;
        positive("dqn.lr_end", d.lr_end)?;
        unit_interval("dqn.eps_start", d.eps_start)?;
        unit_interval("dqn.eps_end", d.eps_end)?;
        unit_interval("dqn.gamma", d.gamma)?;
        at_least_one("dqn.target_sync", d.target_sync)?;
        check_replay("dqn", d.buffer, d.batch)?;
        for (key, v) in [
            ("dqn.huber_delta", d.huber_delta),
            ("dqn.grad_clip_norm", d.grad_clip_norm),
        ] {
            ensure(v >= 0.0 && v.is_finite(), &[key], || {
                format!("{key} = {v} must be finite and >= 0 (0: off)")
            })?;
        }

        let t = &self.train;
        at_least_one("train.episodes", t.episodes)?;
        at_least_one("train.updates_per_slot", t.updates_per_slot)?;
        at_least_one("train.checkpoint_every", t.checkpoint_every)?;

        let grid = &self.schemes.phase_split_grid;
        let key = "schemes.phase_split_grid";
        ensure(!grid.is_empty(), &[key], || {
            format!("{key} must not be empty")
        })?;
        for (i, &g) in grid.iter().enumerate() {
            ensure(g >= 1, &[key], || {
                format!("{key}[{i}] = {g} must be at least 1")
            })?;
            if let Some(j) = grid[..i].iter().position(|&h| h == g) {
                return Err(invalid(
                    &[key],
                    format!("{key}[{i}] = {g} repeats {key}[{j}]; list each T̄ once"),
                ));
            }
        }
        Ok(())
    }

    /// The T̄ grid against the episode length, checked only where `phase-division` runs
    /// (so `--set scenario.slots=30` stays usable for every other scheme).
    pub fn check_phase_split_grid(&self) -> Result<(), ConfigError> {
        let key = "schemes.phase_split_grid";
        let slots = self.scenario.slots;
        for (i, &g) in self.schemes.phase_split_grid.iter().enumerate() {
            ensure((1..=slots).contains(&g), &[key, "scenario.slots"], || {
                format!(
                    "{key}[{i}] = {g} must be in 1..=scenario.slots = {slots} for phase-division"
                )
            })?;
        }
        Ok(())
    }

    /// Settings that are valid but probably not meant, one line each (the commands print
    /// them as `warning:` lines). `training` adds those that matter only to `train`.
    pub fn warnings(&self, training: bool) -> Vec<String> {
        let mut out = Vec::new();
        let h = &self.harvester;
        if h.model == HarvesterModel::Piecewise {
            let (lo, hi) = (h.sensitivity_dbm, h.saturation_dbm);
            let first = h.efficiency_curve.first().copied();
            let last = h.efficiency_curve.last().copied();
            if let (Some([first_dbm, first_eta]), Some([last_dbm, last_eta])) = (first, last) {
                let span = format!(
                    "harvester.efficiency_curve spans [{first_dbm}, {last_dbm}] dBm, less than \
                     [harvester.sensitivity_dbm, harvester.saturation_dbm] = [{lo}, {hi}] dBm"
                );
                if first_dbm > lo {
                    out.push(format!(
                        "{span}: from {lo} to {first_dbm} dBm the efficiency is held at the \
                         first point's {first_eta} (MODEL.md §3)"
                    ));
                }
                if last_dbm < hi {
                    out.push(format!(
                        "{span}: from {last_dbm} to {hi} dBm the efficiency is held at the \
                         last point's {last_eta} (MODEL.md §3)"
                    ));
                }
            }
        }
        let d = &self.dqn;
        if training && d.lr_end > d.lr_start {
            out.push(format!(
                "dqn.lr_end = {} > dqn.lr_start = {}: the DQN learning rate grows during \
                 training instead of decaying (MODEL.md §9)",
                d.lr_end, d.lr_start
            ));
        }
        if training && d.eps_end > d.eps_start {
            out.push(format!(
                "dqn.eps_end = {} > dqn.eps_start = {}: exploration grows during training \
                 instead of decaying (MODEL.md §9)",
                d.eps_end, d.eps_start
            ));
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
