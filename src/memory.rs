//! Estimate of the memory a command needs (README "Memory"), checked against the machine's
//! memory before anything large is allocated, so an impossible size is refused with the
//! key that causes it instead of aborting in the allocator.
//!
//! Sizes are computed in saturating `u128`, so no key value, however large, overflows.

use crate::config::Config;
use crate::schemes::kind::{Scheme, Tier1Kind};
use anyhow::{bail, Result};

/// What a command keeps in memory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Workload {
    /// `simulate`: `threads` environments, no networks.
    Simulate { episodes: usize, threads: usize },
    /// `eval`: per worker an environment and, if `learned`, one learned controller.
    Eval {
        episodes: usize,
        threads: usize,
        learned: bool,
    },
    /// `train`: the schemes are trained one after the other; the largest counts.
    Train { schemes: Vec<Scheme> },
}

/// One part of an [`Estimate`]: what it is, the keys that size it, and its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    pub what: &'static str,
    pub keys: Vec<&'static str>,
    pub bytes: u128,
}

/// The parts of a command's memory; [`Estimate::total`] is their sum.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Estimate {
    pub parts: Vec<Part>,
}

/// The program itself (code, allocator, thread pool).
pub const BASE_BYTES: u128 = 16 << 20;
/// One episode's summary as `play_episodes` holds it (bounded in the tests).
pub const EPISODE_SUMMARY_BYTES: u128 = 4096;
/// Bytes per parameter of a trained network: weights, gradient, the two Adam moments and
/// one working copy (transposed weights, autograd temporaries).
pub const TRAINED_PARAM_BYTES: u128 = 20;
/// Bytes per parameter of a target network (weights only).
pub const TARGET_PARAM_BYTES: u128 = 4;
/// Activation buffers of one update: this many `f32` rows of every layer width per batch row.
pub const ACTIVATION_COPIES: u128 = 8;
/// Bytes of one CSV row of each per-episode file, generously: `slots.csv`, `wn_trace.csv`,
/// `uav_trace.csv`, `schedule.csv`, `episodes.csv`.
pub const ROW_BYTES: [u128; 5] = [48, 96, 256, 96, 160];
/// Episodes whose records are held at once per worker thread.
pub const RECORD_WINDOW_PER_THREAD: u128 = 4;
/// Where the machine's memory cannot be read, only estimates beyond this (the usual 47-bit
/// user address space) are refused.
pub const FALLBACK_LIMIT_BYTES: u128 = 1 << 47;

fn mul(factors: &[u128]) -> u128 {
    factors.iter().fold(1u128, |a, &b| a.saturating_mul(b))
}

fn sum(terms: &[u128]) -> u128 {
    terms.iter().fold(0u128, |a, &b| a.saturating_add(b))
}

fn n(v: usize) -> u128 {
    v as u128
}

/// The rows a replay of `capacity` allocates: its columns grow by doubling.
fn replay_rows(capacity: usize) -> u128 {
    n(capacity).checked_next_power_of_two().unwrap_or(u128::MAX)
}

/// Parameters of `input → hidden… → output` (weights and biases).
pub fn mlp_params(input: u128, hidden: &[usize], output: u128) -> u128 {
    let mut sizes = vec![input];
    sizes.extend(hidden.iter().map(|&h| n(h)));
    sizes.push(output);
    sum(&sizes
        .windows(2)
        .map(|w| mul(&[w[0].saturating_add(1), w[1]]))
        .collect::<Vec<_>>())
}

/// The memory of one agent: in use, and its checkpoint file.
#[derive(Debug, Clone, Copy, Default)]
struct Learner {
    /// Trained and target parameters plus the activation buffers of an update.
    bytes: u128,
    /// Its safetensors file: weights and both Adam moments of the trained networks, the
    /// target weights.
    file: u128,
}

impl Learner {
    /// `trained` and `target` parameters; updates of `batch` rows through layers `hidden`
    /// from an input of `input` columns.
    fn new(trained: u128, target: u128, batch: usize, hidden: &[usize], input: u128) -> Self {
        let widths = sum(&hidden.iter().map(|&h| n(h)).collect::<Vec<_>>()).saturating_add(input);
        Self {
            bytes: sum(&[
                mul(&[trained, TRAINED_PARAM_BYTES]),
                mul(&[target, TARGET_PARAM_BYTES]),
                mul(&[ACTIVATION_COPIES, 4, n(batch), widths]),
            ]),
            file: mul(&[4, sum(&[mul(&[3, trained]), target])]),
        }
    }
}

/// The dimensions of MODEL.md §9 for `cfg`.
struct Dims {
    u: u128,
    w: u128,
    k: u128,
    t: u128,
    /// Tier-1 observation 3W + 3.
    obs: u128,
    /// Tier-1 state U·(3W + 3).
    state: u128,
    /// Tier-2 observation W + 3.
    obs2: u128,
}

const ACT: u128 = 3;

impl Dims {
    fn of(cfg: &Config) -> Self {
        let s = &cfg.scenario;
        let (u, w) = (n(s.uavs), n(s.wns));
        let obs = mul(&[3, w])
            .saturating_add(3)
            .saturating_add(n(cfg.observe.extra_len(s.wns.min(usize::MAX / 4))));
        Self {
            u,
            w,
            k: n(s.subslots),
            t: n(s.slots),
            obs,
            state: mul(&[u, obs]),
            obs2: w.saturating_add(3),
        }
    }

    /// One UAV's tier-1 learner (SAC: actor, V, Q1, Q2 trained, V̄ target; DDPG: actor and
    /// critic trained, both targets).
    fn tier1(&self, cfg: &Config, kind: Tier1Kind) -> Learner {
        let h = &cfg.sac.hidden;
        let sa = self.state.saturating_add(ACT);
        let (trained, target) = match kind {
            Tier1Kind::Sac => {
                let v = mlp_params(self.state, h, 1);
                let q = mlp_params(sa, h, 1);
                (sum(&[mlp_params(self.obs, h, 2 * ACT), v, q, q]), v)
            }
            Tier1Kind::Ddpg => {
                let both = sum(&[mlp_params(self.obs, h, ACT), mlp_params(sa, h, 1)]);
                (both, both)
            }
        };
        Learner::new(trained, target, cfg.sac.batch, h, sa)
    }

    /// One UAV's DQN (evaluation net trained, target net).
    fn dqn(&self, cfg: &Config) -> Learner {
        let p = mlp_params(self.obs2, &cfg.dqn.hidden, self.w);
        Learner::new(p, p, cfg.dqn.batch, &cfg.dqn.hidden, self.obs2)
    }

    /// One UAV's tier-1 replay at capacity: s, o, a, r, s', o', done as `f32`, in columns
    /// that grow by doubling to `buffer.next_power_of_two()` rows.
    fn sac_replay_bytes(&self, cfg: &Config) -> u128 {
        let row = sum(&[mul(&[2, self.state]), mul(&[2, self.obs]), ACT, 2]);
        mul(&[replay_rows(cfg.sac.buffer), row, 4])
    }

    /// One UAV's DQN replay at capacity: o, a, r, o', done as 4-byte values.
    fn dqn_replay_bytes(&self, cfg: &Config) -> u128 {
        // obs, next_obs, action, reward, done, and W next_valid flags with known_inodes
        let mask = match cfg.dqn.target_actions {
            crate::config::TargetActions::All => 0,
            crate::config::TargetActions::KnownInodes => self.w,
        };
        let row = mul(&[2, self.obs2]).saturating_add(3).saturating_add(mask);
        mul(&[replay_rows(cfg.dqn.buffer), row, 4])
    }

    /// One environment: the U×W geometry, gains and views, per-WN and per-UAV state and
    /// the slot record.
    fn env_bytes(&self) -> u128 {
        sum(&[
            mul(&[64, self.u, self.w]),
            mul(&[128, self.w]),
            mul(&[256, self.u]),
            mul(&[32, self.u, self.k]),
        ])
    }

    /// The trainer's scratch: state, next state and the K·U tier-2 observations of a slot.
    fn trainer_scratch_bytes(&self) -> u128 {
        mul(&[
            4,
            sum(&[mul(&[2, self.state]), mul(&[self.k, self.u, self.obs2])]),
        ])
    }

    /// The CSV rows of one recorded episode.
    fn record_bytes(&self) -> u128 {
        let [slots, wn, uav, schedule, episode] = ROW_BYTES;
        let per_slot = sum(&[
            slots,
            mul(&[wn, self.w]),
            mul(&[uav, self.u]),
            mul(&[schedule, self.k, self.u]),
        ]);
        mul(&[self.t, per_slot]).saturating_add(episode)
    }
}

const NET_KEYS: [&str; 3] = ["sac.hidden", "scenario.uavs", "scenario.wns"];
const DQN_KEYS: [&str; 2] = ["dqn.hidden", "scenario.wns"];
const ENV_KEYS: [&str; 3] = ["scenario.uavs", "scenario.wns", "scenario.subslots"];
const RECORD_KEYS: [&str; 5] = [
    "scenario.slots",
    "scenario.uavs",
    "scenario.wns",
    "scenario.subslots",
    "--threads",
];

impl Estimate {
    /// The estimate of `work` under `cfg` (formulas in README "Memory").
    pub fn of(cfg: &Config, work: &Workload) -> Self {
        let d = Dims::of(cfg);
        let mut parts = vec![Part {
            what: "the program",
            keys: vec![],
            bytes: BASE_BYTES,
        }];
        let mut part = |what, keys: &[&'static str], bytes| {
            parts.push(Part {
                what,
                keys: keys.to_vec(),
                bytes,
            })
        };
        match work {
            Workload::Simulate { episodes, threads }
            | Workload::Eval {
                episodes, threads, ..
            } => {
                let threads = n(*threads);
                if let Workload::Eval { learned: true, .. } = work {
                    // One controller per worker; the largest learned one is SAC + DQN.
                    let (tier1, dqn) = (d.tier1(cfg, Tier1Kind::Sac), d.dqn(cfg));
                    let per_uav = tier1.bytes.saturating_add(dqn.bytes);
                    part(
                        "networks (one copy per worker thread)",
                        &[
                            "sac.hidden",
                            "dqn.hidden",
                            "scenario.uavs",
                            "scenario.wns",
                            "--threads",
                        ],
                        mul(&[threads, d.u, per_uav]),
                    );
                    // Loading a file holds its bytes and their parsed copy.
                    part(
                        "checkpoint loading (per worker thread)",
                        &[
                            "sac.hidden",
                            "dqn.hidden",
                            "scenario.uavs",
                            "scenario.wns",
                            "--threads",
                        ],
                        mul(&[threads, 2, tier1.file.max(dqn.file)]),
                    );
                }
                part(
                    "environments (one per worker thread)",
                    &[
                        "scenario.uavs",
                        "scenario.wns",
                        "scenario.subslots",
                        "--threads",
                    ],
                    mul(&[threads, d.env_bytes()]),
                );
                // Records of a window of 4 × threads episodes, not of every episode: the
                // bound once the rows are streamed to the files in episode order as workers
                // finish (being done separately). Until then simulate and eval hold all the
                // run's rows, which this part undercounts for long runs.
                let window = n(*episodes).min(mul(&[RECORD_WINDOW_PER_THREAD, threads]));
                part(
                    "per-episode records",
                    &RECORD_KEYS,
                    mul(&[window, d.record_bytes()]),
                );
                part(
                    "episode summaries",
                    &["--episodes"],
                    mul(&[n(*episodes), EPISODE_SUMMARY_BYTES]),
                );
            }
            Workload::Train { schemes } => {
                // The schemes train one after the other: count the largest.
                let biggest =
                    |f: &dyn Fn(Scheme) -> u128| schemes.iter().map(|&s| f(s)).max().unwrap_or(0);
                let dqn = d.dqn(cfg);
                let tier1 = |s: Scheme| d.tier1(cfg, s.tier1());
                let uses_dqn = |s: Scheme, v: u128| if s.uses_dqn() { v } else { 0 };
                let sac_replay = d.sac_replay_bytes(cfg);
                let dqn_replay = biggest(&|s| uses_dqn(s, d.dqn_replay_bytes(cfg)));
                let largest_file = biggest(&|s| tier1(s).file)
                    .max(biggest(&|s| uses_dqn(s, dqn.file)))
                    .max(sac_replay)
                    .max(dqn_replay);
                part(
                    "SAC/DDPG networks",
                    &NET_KEYS,
                    mul(&[d.u, biggest(&|s| tier1(s).bytes)]),
                );
                part(
                    "DQN networks",
                    &DQN_KEYS,
                    mul(&[d.u, biggest(&|s| uses_dqn(s, dqn.bytes))]),
                );
                part(
                    "SAC/DDPG replays at capacity",
                    &["sac.buffer", "scenario.uavs", "scenario.wns"],
                    mul(&[d.u, sac_replay]),
                );
                part(
                    "DQN replays at capacity",
                    &["dqn.buffer", "scenario.wns"],
                    mul(&[d.u, dqn_replay]),
                );
                // Writing a checkpoint file holds three copies of it besides the live agent or
                // replay (the arrays to store, their bytes, the output buffer); reading one
                // on --resume holds two.
                part(
                    "checkpoint copies of the largest file",
                    &[
                        "sac.hidden",
                        "sac.buffer",
                        "dqn.buffer",
                        "scenario.uavs",
                        "scenario.wns",
                    ],
                    mul(&[3, largest_file]),
                );
                part(
                    "environment",
                    &ENV_KEYS,
                    d.env_bytes().saturating_add(d.trainer_scratch_bytes()),
                );
            }
        }
        Estimate { parts }
    }

    pub fn total(&self) -> u128 {
        sum(&self.parts.iter().map(|p| p.bytes).collect::<Vec<_>>())
    }

    /// The part with the most bytes.
    pub fn largest(&self) -> &Part {
        self.parts
            .iter()
            .max_by_key(|p| p.bytes)
            .expect("an estimate has parts")
    }
}

/// The memory this process may use: `MemAvailable` (else `MemTotal`) from `/proc/meminfo`,
/// in bytes, with where it came from; `None` where the file cannot be read.
pub fn available() -> Option<(u128, &'static str)> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_meminfo(&text)
}

/// `MemAvailable` (else `MemTotal`) of a `/proc/meminfo` text, in bytes.
pub fn parse_meminfo(text: &str) -> Option<(u128, &'static str)> {
    let field = |name: &str| {
        text.lines().find_map(|l| {
            let rest = l.strip_prefix(name)?.strip_prefix(':')?;
            let kib: u128 = rest.trim().strip_suffix("kB")?.trim().parse().ok()?;
            Some(kib * 1024)
        })
    };
    field("MemAvailable")
        .map(|b| (b, "MemAvailable in /proc/meminfo"))
        .or_else(|| field("MemTotal").map(|b| (b, "MemTotal in /proc/meminfo")))
}

/// `bytes` in decimal units (`1.50 GB` = 1.5·10⁹ bytes).
pub fn human(bytes: u128) -> String {
    const UNITS: [&str; 6] = ["kB", "MB", "GB", "TB", "PB", "EB"];
    if bytes == u128::MAX {
        return format!("over {:.2e} bytes", bytes as f64);
    }
    if bytes < 1000 {
        return format!("{bytes} bytes");
    }
    let mut v = bytes as f64;
    for unit in UNITS {
        v /= 1000.0;
        if v < 1000.0 {
            return format!("{v:.2} {unit}");
        }
    }
    format!("{:.2e} bytes", bytes as f64)
}

/// `key = value` of `cfg`, for the message.
fn key_value(cfg: &Config, key: &str) -> String {
    let s = &cfg.scenario;
    let value = match key {
        "sac.hidden" => format!("{:?}", cfg.sac.hidden),
        "dqn.hidden" => format!("{:?}", cfg.dqn.hidden),
        "sac.buffer" => cfg.sac.buffer.to_string(),
        "dqn.buffer" => cfg.dqn.buffer.to_string(),
        "scenario.uavs" => s.uavs.to_string(),
        "scenario.wns" => s.wns.to_string(),
        "scenario.slots" => s.slots.to_string(),
        "scenario.subslots" => s.subslots.to_string(),
        _ => return key.to_string(),
    };
    format!("{key} = {value}")
}

/// Refuses `work` when its estimate exceeds `limit` bytes (`source` names where the limit
/// came from), naming the estimate, its largest part and that part's keys.
pub fn check_against(cfg: &Config, work: &Workload, limit: u128, source: &str) -> Result<Estimate> {
    let e = Estimate::of(cfg, work);
    let total = e.total();
    if total > limit {
        let big = e.largest();
        let keys: Vec<String> = big.keys.iter().map(|k| key_value(cfg, k)).collect();
        let from = match keys.is_empty() {
            true => String::new(),
            false => format!(" (from {})", keys.join(", ")),
        };
        bail!(
            "the run needs an estimated {} of memory, more than the {} available ({source}); \
             the largest part is {}: {}{from}; see README \"Memory\"",
            human(total),
            human(limit),
            big.what,
            human(big.bytes),
        );
    }
    Ok(e)
}

/// [`check_against`] the machine's memory ([`available`]; [`FALLBACK_LIMIT_BYTES`] where it
/// cannot be read).
pub fn check(cfg: &Config, work: &Workload) -> Result<Estimate> {
    match available() {
        Some((bytes, source)) => check_against(cfg, work, bytes, source),
        None => check_against(
            cfg,
            work,
            FALLBACK_LIMIT_BYTES,
            "the address space; /proc/meminfo is not readable",
        ),
    }
}
