//! The run folder (MODEL.md §14): checkpoints written atomically with SHA-256 checksums,
//! exact resume, and the trained runs `eval` finds.

use super::learners::{tier1_file, tier2_file, Learners};
use super::validation::{verified_best_dir, BestRecord};
use super::Trainer;
use crate::agents::ckpt::Checkpoint;
use crate::agents::reward_norm::{ReturnNormalizer, ReturnStats};
use crate::config::{Config, ObserveConfig, TestCheckpoint};
use crate::output::write_atomic;
use crate::schemes::kind::{Mask, Scheme};
use crate::schemes::learned::LearnedController;
use anyhow::{bail, Context, Result};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The scenario shape a checkpoint is tied to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shape {
    pub uavs: usize,
    pub wns: usize,
    pub subslots: usize,
    pub sac_hidden: Vec<usize>,
    pub dqn_hidden: Vec<usize>,
    /// The tier-1 observation extras (absent from `state.json` when off, the paper's).
    #[serde(
        default = "observe_paper",
        skip_serializing_if = "ObserveConfig::is_paper"
    )]
    pub observe: ObserveConfig,
    /// How the actor's speed output maps to V (`sac.speed_map`); `None` in the `state.json`
    /// of a mahdrl that did not record it, which is then not checked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_map: Option<crate::config::SpeedMap>,
}

/// What a `state.json` without `observe` recorded: no extras.
fn observe_paper() -> ObserveConfig {
    ObserveConfig::PAPER
}

impl Shape {
    pub fn of(cfg: &Config) -> Self {
        Self {
            uavs: cfg.scenario.uavs,
            wns: cfg.scenario.wns,
            subslots: cfg.scenario.subslots,
            sac_hidden: cfg.sac.hidden.clone(),
            dqn_hidden: cfg.dqn.hidden.clone(),
            observe: cfg.observe,
            speed_map: Some(cfg.sac.speed_map),
        }
    }

    /// A message naming every difference, or `None` when equal.
    pub fn differences(&self, other: &Shape) -> Option<String> {
        let mut d = Vec::new();
        if self.uavs != other.uavs {
            d.push(format!("scenario.uavs {} vs {}", self.uavs, other.uavs));
        }
        if self.wns != other.wns {
            d.push(format!("scenario.wns {} vs {}", self.wns, other.wns));
        }
        if self.subslots != other.subslots {
            d.push(format!(
                "scenario.subslots {} vs {}",
                self.subslots, other.subslots
            ));
        }
        if self.sac_hidden != other.sac_hidden {
            d.push(format!(
                "sac.hidden {:?} vs {:?}",
                self.sac_hidden, other.sac_hidden
            ));
        }
        for (key, a, b) in [
            (
                "observe.slot_index",
                self.observe.slot_index,
                other.observe.slot_index,
            ),
            (
                "observe.wn_offsets",
                self.observe.wn_offsets,
                other.observe.wn_offsets,
            ),
        ] {
            if a != b {
                d.push(format!("{key} {a} vs {b}"));
            }
        }
        if let (Some(a), Some(b)) = (self.speed_map, other.speed_map) {
            if a != b {
                d.push(format!("sac.speed_map {} vs {}", a.name(), b.name()));
            }
        }
        if self.dqn_hidden != other.dqn_hidden {
            d.push(format!(
                "dqn.hidden {:?} vs {:?}",
                self.dqn_hidden, other.dqn_hidden
            ));
        }
        (!d.is_empty()).then(|| d.join(", "))
    }
}

/// Resumable training state stored beside the weights (`state.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TrainState {
    scheme: String,
    phase_split: Option<usize>,
    episodes_done: usize,
    total_episodes: usize,
    seed: u64,
    elapsed_s: f64,
    shape: Shape,
    rng: ChaCha8Rng,
    /// ξ_C and ξ_R for the next episode (they move under `reward.*_dual_lr`); absent in
    /// checkpoints of earlier versions, whose weights were fixed.
    #[serde(default)]
    constraint_weights: Option<[f64; 2]>,
    /// Each UAV's statistics of its discounted tier-1 return (`agents::reward_norm`); absent
    /// in checkpoints of earlier versions, which then start them afresh.
    #[serde(default)]
    return_stats: Option<Vec<ReturnStats>>,
    /// The best validation so far (`train.validate_every`); absent when none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    best: Option<BestRecord>,
    /// SHA-256 (hex) of every other file of the checkpoint folder, by file name.
    #[serde(default)]
    sha256: BTreeMap<String, String>,
}

/// UAV u's (0-based) tier-1 replay memory file.
fn tier1_replay_file(u: usize) -> String {
    format!("uav{}_tier1_replay.safetensors", u + 1)
}

/// UAV u's (0-based) DQN replay memory file.
fn tier2_replay_file(u: usize) -> String {
    format!("uav{}_dqn_replay.safetensors", u + 1)
}

impl Trainer {
    /// Writes a complete checkpoint under `run_dir/checkpoints/` atomically: a new folder
    /// is filled, renamed into place, then `LATEST` is switched to it and older ones removed.
    pub fn save_checkpoint(&self, run_dir: &Path, elapsed_s: f64) -> Result<PathBuf> {
        let root = run_dir.join("checkpoints");
        std::fs::create_dir_all(&root)
            .with_context(|| format!("{}: cannot create", root.display()))?;
        let name = checkpoint_name(self.episodes_done());
        let tmp = root.join(format!("{name}.tmp"));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir_all(&tmp)?;
        self.learning.learners.save(&tmp)?;
        for (u, r) in self.learning.sac_replay.iter().enumerate() {
            r.save(&tmp.join(tier1_replay_file(u)))?;
        }
        for (u, r) in self.learning.dqn_replay.iter().enumerate() {
            r.save(&tmp.join(tier2_replay_file(u)))?;
        }
        write_atomic(
            &tmp.join("config.toml"),
            self.cfg().to_toml_string().as_bytes(),
        )?;
        let mut sha256 = BTreeMap::new();
        for entry in std::fs::read_dir(&tmp)? {
            let path = entry?.path();
            if let Some(file) = path.file_name().and_then(|n| n.to_str()) {
                sha256.insert(file.to_string(), sha256_of(&path)?);
            }
        }
        let state = TrainState {
            scheme: self.mask().scheme.name().to_string(),
            phase_split: self.mask().phase_split,
            episodes_done: self.episodes_done(),
            total_episodes: self.total_episodes(),
            seed: self.seed(),
            elapsed_s,
            shape: Shape::of(self.cfg()),
            rng: self.learning.rng.clone(),
            constraint_weights: Some(self.constraint_weights()),
            return_stats: Some(
                self.learning
                    .reward_norm
                    .iter()
                    .map(|n| n.stats())
                    .collect(),
            ),
            best: self.best(),
            sha256,
        };
        write_atomic(
            &tmp.join("state.json"),
            serde_json::to_string_pretty(&state)?.as_bytes(),
        )?;
        let dest = root.join(&name);
        if dest.exists() {
            std::fs::remove_dir_all(&dest)?;
        }
        std::fs::rename(&tmp, &dest)?;
        write_atomic(&root.join("LATEST"), name.as_bytes())?;
        for entry in std::fs::read_dir(&root)? {
            let p = entry?.path();
            if p.is_dir() && p.file_name().is_some_and(|n| n != name.as_str()) {
                std::fs::remove_dir_all(&p)?;
            }
        }
        Ok(dest)
    }

    /// Restores a run from a verified checkpoint; `cfg` must have the same shape.
    pub fn resume(ckpt: &VerifiedCheckpoint, cfg: &Config, mask: Mask) -> Result<Self> {
        let dir = ckpt.dir.clone();
        let state = ckpt.state.clone();
        if state.scheme != mask.scheme.name() || state.phase_split != mask.phase_split {
            bail!(
                "{}: checkpoint is for scheme {}{}, not {}",
                dir.display(),
                state.scheme,
                state
                    .phase_split
                    .map(|t| format!(" (T̄ = {t})"))
                    .unwrap_or_default(),
                mask.scheme.name()
            );
        }
        if let Some(diff) = state.shape.differences(&Shape::of(cfg)) {
            bail!(
                "{}: checkpoint shape differs from the configuration: {diff}",
                dir.display()
            );
        }
        let stored_path = dir.join("config.toml");
        let stored_text = std::fs::read_to_string(&stored_path)
            .with_context(|| format!("{}: cannot read", stored_path.display()))?;
        let stored = Config::from_toml_str(&stored_text, &stored_path.display().to_string())?;
        let missing = stored.keys_defaulted_in(&stored_text);
        if !missing.is_empty() {
            bail!(
                "{}: lacks {} (written by an older mahdrl, whose defaults may differ from today's); add each with the value the run was started with (README, \"Departures from the paper\", gives every default that changed) and resume again",
                stored_path.display(),
                missing.join(", ")
            );
        }
        let changed = stored.differing_keys(
            &mask.scheme.adjust_config(cfg),
            &[
                "train.episodes",
                "train.checkpoint_every",
                "train.seed",
                "train.backend",
            ],
        );
        if !changed.is_empty() {
            bail!(
                "{}: the configuration differs from the one the run was started with ({}); resume with the run's own config.toml",
                dir.display(),
                changed.join(", ")
            );
        }
        let mut t = Trainer::new(cfg, mask, state.total_episodes, state.seed)?;
        let l = &mut t.learning;
        l.learners.load(&dir)?;
        for (u, r) in l.sac_replay.iter_mut().enumerate() {
            r.load(&dir.join(tier1_replay_file(u)))?;
        }
        for (u, r) in l.dqn_replay.iter_mut().enumerate() {
            r.load(&dir.join(tier2_replay_file(u)))?;
        }
        l.rng = state.rng;
        l.episodes_done = state.episodes_done;
        if let Some(stats) = state.return_stats {
            if stats.len() != l.reward_norm.len() {
                bail!(
                    "{}: state.json holds return statistics for {} UAVs, not {}",
                    dir.display(),
                    stats.len(),
                    l.reward_norm.len()
                );
            }
            l.reward_norm = (stats.into_iter())
                .map(|s| ReturnNormalizer::resumed(l.cfg.sac.gamma, s))
                .collect();
        }
        if let Some([cmin, reserve]) = state.constraint_weights {
            t.env.p.constraints.cmin = cmin;
            t.env.p.constraints.reserve = reserve;
        }
        l.elapsed_before_s = state.elapsed_s;
        l.best = state.best;
        Ok(t)
    }
}

/// The folder `LATEST` points to under `run_dir/checkpoints/`.
pub fn latest_checkpoint(run_dir: &Path) -> Result<PathBuf> {
    let latest = run_dir.join("checkpoints").join("LATEST");
    let name = std::fs::read_to_string(&latest)
        .with_context(|| format!("{}: no checkpoint (cannot read)", latest.display()))?;
    Ok(run_dir.join("checkpoints").join(name.trim()))
}

fn read_state(dir: &Path) -> Result<TrainState> {
    let p = dir.join("state.json");
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("{}: cannot read", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: malformed", p.display()))
}

/// Lower-case hex SHA-256 of a file's contents.
pub(crate) fn sha256_of(path: &Path) -> Result<String> {
    let mut file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut hash = Sha256::new();
    std::io::copy(&mut file, &mut hash)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(format!("{:x}", hash.finalize()))
}

/// The checkpoint folder name of `episodes_done` episodes.
fn checkpoint_name(episodes_done: usize) -> String {
    format!("ep{episodes_done:06}")
}

/// Which files of a checkpoint [`verify_checkpoint`] hashes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Coverage {
    /// The agents' weights (what `eval` loads).
    Agents,
    /// Everything `--resume` loads: agents, replay memories and config.toml.
    Resume,
}

/// A checkpoint whose state.json is consistent and whose files match their checksums.
#[derive(Debug, Clone)]
pub struct VerifiedCheckpoint {
    pub dir: PathBuf,
    state: TrainState,
}

/// Reads `dir/state.json`, checks it against the folder name and the run's length, and
/// checks the SHA-256 of every file `coverage` needs.
fn verify_checkpoint(dir: &Path, coverage: Coverage) -> Result<TrainState> {
    let state = read_state(dir)?;
    let state_path = dir.join("state.json");
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if state.episodes_done > state.total_episodes {
        bail!(
            "{}: episodes_done {} exceeds the run's {} episodes",
            state_path.display(),
            state.episodes_done,
            state.total_episodes
        );
    }
    if name != checkpoint_name(state.episodes_done) {
        bail!(
            "{}: episodes_done {} does not match the folder name {name}",
            state_path.display(),
            state.episodes_done
        );
    }
    if state.sha256.is_empty() {
        // Written before checkpoints carried checksums: usable, but nothing to verify.
        eprintln!(
            "note: {}: no `sha256` checksums (written by an older mahdrl); the checkpoint files are not verified",
            state_path.display()
        );
        return Ok(state);
    }
    let scheme: Scheme = state
        .scheme
        .parse()
        .with_context(|| format!("{}: scheme", state_path.display()))?;
    let mut files = Vec::new();
    for u in 0..state.shape.uavs {
        files.push(tier1_file(u));
        if scheme.uses_dqn() {
            files.push(tier2_file(u));
        }
        if coverage == Coverage::Resume {
            files.push(tier1_replay_file(u));
            if scheme.uses_dqn() {
                files.push(tier2_replay_file(u));
            }
        }
    }
    if coverage == Coverage::Resume {
        files.push("config.toml".to_string());
    }
    for file in files {
        let path = dir.join(&file);
        let Some(want) = state.sha256.get(&file) else {
            bail!(
                "{}: not covered by a checksum in {}",
                path.display(),
                state_path.display()
            );
        };
        check_sha256(&path, want, "state.json")?;
    }
    Ok(state)
}

/// Refuses `path` when it is missing or its SHA-256 is not `want`, which `record` (the
/// file that holds it) records.
pub(crate) fn check_sha256(path: &Path, want: &str, record: &str) -> Result<()> {
    if !path.is_file() {
        bail!("{}: missing", path.display());
    }
    let got = sha256_of(path)?;
    if got != want {
        bail!(
            "{}: damaged: its SHA-256 is {got}, {record} records {want}",
            path.display()
        );
    }
    Ok(())
}

/// Whether `run_dir` holds a checkpoint of a run (`LATEST` or any `epNNNNNN/` folder).
pub fn holds_checkpoint(run_dir: &Path) -> bool {
    let root = run_dir.join("checkpoints");
    root.join("LATEST").exists() || !checkpoint_folders(&root).is_empty()
}

/// The `epNNNNNN/` folders under `root`, newest (most episodes) first.
fn checkpoint_folders(root: &Path) -> Vec<(usize, PathBuf)> {
    let mut found: Vec<(usize, PathBuf)> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let digits = name.strip_prefix("ep")?;
            if digits.len() < 6 || !digits.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            Some((digits.parse().ok()?, p))
        })
        .collect();
    found.sort_by(|a, b| b.cmp(a));
    found
}

/// Where `--resume` continues: the newest intact checkpoint under `run_dir/checkpoints/`
/// (normally the one `LATEST` names), with a note for each one passed over. `None` when no
/// checkpoint was ever written; an error when there are checkpoints but none is intact.
pub fn resume_checkpoint(run_dir: &Path) -> Result<Option<(VerifiedCheckpoint, Vec<String>)>> {
    let root = run_dir.join("checkpoints");
    let latest_path = root.join("LATEST");
    let latest = std::fs::read_to_string(&latest_path)
        .ok()
        .map(|s| s.trim().to_string());
    let folders = checkpoint_folders(&root);
    let mut notes = Vec::new();
    match &latest {
        None if !folders.is_empty() => {
            notes.push(format!("{}: missing", latest_path.display()));
        }
        Some(name) if !folders.iter().any(|(_, p)| p.ends_with(name)) => notes.push(format!(
            "{} names {name}, which is not there",
            latest_path.display()
        )),
        _ => {}
    }
    for (_, dir) in &folders {
        match verify_checkpoint(dir, Coverage::Resume) {
            Ok(state) => {
                let ckpt = VerifiedCheckpoint {
                    dir: dir.clone(),
                    state,
                };
                return Ok(Some((ckpt, notes)));
            }
            Err(e) => notes.push(format!("{e:#}")),
        }
    }
    if latest.is_none() && folders.is_empty() {
        return Ok(None);
    }
    bail!(
        "{}: no intact checkpoint to resume from ({}); train.csv and checkpoints/ were left as they are",
        root.display(),
        notes.join("; ")
    )
}

/// A trained scheme found on disk.
#[derive(Debug, Clone)]
pub struct TrainedRun {
    pub run_dir: PathBuf,
    pub scheme: Scheme,
    pub phase_split: Option<usize>,
    pub episodes_done: usize,
    /// The episodes the run was started for (more than `episodes_done`: unfinished).
    pub episodes_planned: usize,
    pub shape: Shape,
    /// The best validation its newest checkpoint records (`train.validate_every`).
    pub best: Option<BestRecord>,
    /// Which of its policies the test stage plays (`schemes.test_checkpoint`).
    pub plays: TestCheckpoint,
}

impl TrainedRun {
    pub fn is_finished(&self) -> bool {
        self.episodes_done >= self.episodes_planned
    }

    /// The training episodes behind the policy it plays (`None`: `best` without a
    /// validation, which [`load_controller`] refuses).
    pub fn policy_episode(&self) -> Option<usize> {
        match self.plays {
            TestCheckpoint::Last => Some(self.episodes_done),
            TestCheckpoint::Best => self.best.map(|b| b.episode),
        }
    }

    /// The folder of the weights it plays, verified.
    fn policy_dir(&self) -> Result<PathBuf> {
        match self.plays {
            TestCheckpoint::Last => {
                let dir = latest_checkpoint(&self.run_dir)?;
                verify_checkpoint(&dir, Coverage::Agents)?;
                Ok(dir)
            }
            TestCheckpoint::Best => verified_best_dir(&self.run_dir, self.best.as_ref()),
        }
    }
}

/// Reads the scheme, T̄, progress and shape of the run in `run_dir`, which is to play
/// `plays`.
pub fn inspect_run(run_dir: &Path, plays: TestCheckpoint) -> Result<TrainedRun> {
    let dir = latest_checkpoint(run_dir)?;
    let state = verify_checkpoint(&dir, Coverage::Agents)?;
    Ok(TrainedRun {
        run_dir: run_dir.to_path_buf(),
        scheme: state.scheme.parse()?,
        phase_split: state.phase_split,
        episodes_done: state.episodes_done,
        episodes_planned: state.total_episodes,
        shape: state.shape,
        best: state.best,
        plays,
    })
}

/// Every trained run at or below `dir`, up to three folders down (`DIR`, `DIR/<scheme>`,
/// `DIR/<scheme>/T<n>`, and one level above such a folder), each to play `plays`.
pub fn find_runs(dir: &Path, plays: TestCheckpoint) -> Result<Vec<TrainedRun>> {
    fn walk(
        dir: &Path,
        depth: usize,
        plays: TestCheckpoint,
        out: &mut Vec<TrainedRun>,
    ) -> Result<()> {
        if dir.join("checkpoints").join("LATEST").is_file() {
            out.push(inspect_run(dir, plays)?);
            return Ok(());
        }
        if depth == 0 {
            return Ok(());
        }
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot read", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        entries.sort();
        for p in entries {
            walk(&p, depth - 1, plays, out)?;
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, 3, plays, &mut out)?;
    Ok(out)
}

/// Loads the test-stage controller of a trained run, refusing a different shape.
pub fn load_controller(run: &TrainedRun, cfg: &Config) -> Result<LearnedController> {
    if let Some(diff) = run.shape.differences(&Shape::of(cfg)) {
        bail!(
            "{}: checkpoint was trained on a different scenario shape: {diff} (checkpoint vs --config)",
            run.run_dir.display()
        );
    }
    let cfg = run.scheme.adjust_config(cfg);
    let mut learners = Learners::new(&cfg, run.scheme, 0)?;
    learners.load(&run.policy_dir()?)?;
    let mask = Mask::new(run.scheme, run.phase_split);
    LearnedController::new(
        mask,
        learners.tier1,
        learners.tier2,
        cfg.schemes.test_tier1,
        cfg.schemes.test_tier2,
        cfg.schemes.shield_at_test(),
    )
}
