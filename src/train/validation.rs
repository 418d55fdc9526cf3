//! Validation during training (our addition, as SB3's `EvalCallback`;
//! `train.validate_every`): the test stage (MODEL.md §10) played on fixed validation
//! episodes, the rows of `validate.csv`, and the best policy so far kept in the run's
//! `best/` folder for `schemes.test_checkpoint = "best"`.
//!
//! A validation plays copies of the learners, so the training run is the same with
//! validation on or off.

use super::checkpoint::{check_sha256, sha256_of};
use super::learners::Learners;
use super::Trainer;
use crate::agents::ckpt::TensorFile;
use crate::config::{Config, ValidateScore};
use crate::env::{Env, EpisodeSummary};
use crate::output::write_atomic;
use crate::schemes::learned::LearnedController;
use crate::schemes::run_episode;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The header of `validate.csv`: one row per validation, means over its episodes.
pub const VALIDATE_HEADER: &str = "episode,c_total,wn_min_data,wn_cmin_met,uav_min_end_battery_j,uav_battery_ok,safety_violations,constraints_met,score,best";

/// The folder of the best validated policy under a run folder.
pub const BEST_DIR: &str = "best";

/// The record file of [`BEST_DIR`].
const BEST_FILE: &str = "best.json";

/// One validation: means over its episodes of the test stage's summaries.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// Training episodes played before it.
    pub episode: usize,
    pub c_total: f64,
    pub wn_min_data: f64,
    pub wn_cmin_met: f64,
    pub uav_min_end_battery_j: f64,
    /// Fraction of episodes with every B_u[T+1] ≥ B_U^min.
    pub uav_battery_ok: f64,
    pub safety_violations: f64,
    /// Fraction of episodes meeting every constraint (all W WNs at C_min, every battery
    /// kept, no safety violation).
    pub constraints_met: f64,
    /// The value `train.validate_score` ranks by.
    pub score: f64,
}

/// Whether an episode meets every constraint of the gate.
fn meets_constraints(s: &EpisodeSummary, wns: usize) -> bool {
    s.wn_cmin_met == wns && s.uav_battery_ok && s.safety_violations == 0
}

impl Validation {
    /// The means of `episodes` (non-empty) after `episode` training episodes.
    pub fn of(
        episode: usize,
        episodes: &[EpisodeSummary],
        wns: usize,
        score: ValidateScore,
    ) -> Self {
        let n = episodes.len() as f64;
        let mean = |f: &dyn Fn(&EpisodeSummary) -> f64| episodes.iter().map(f).sum::<f64>() / n;
        let met = |s: &EpisodeSummary| meets_constraints(s, wns);
        Self {
            episode,
            c_total: mean(&|s| s.c_total),
            wn_min_data: mean(&|s| s.wn_min_data),
            wn_cmin_met: mean(&|s| s.wn_cmin_met as f64),
            uav_min_end_battery_j: mean(&|s| s.uav_min_end_battery_j),
            uav_battery_ok: mean(&|s| f64::from(u8::from(s.uav_battery_ok))),
            safety_violations: mean(&|s| s.safety_violations as f64),
            constraints_met: mean(&|s| f64::from(u8::from(met(s)))),
            score: match score {
                ValidateScore::Constrained => mean(&|s| if met(s) { s.c_total } else { 0.0 }),
                ValidateScore::CTotal => mean(&|s| s.c_total),
            },
        }
    }

    /// Whether it beats `best` (none: it does): a higher score, or an equal score with a
    /// higher mean C_total.
    pub fn beats(&self, best: Option<&BestRecord>) -> bool {
        match best {
            None => true,
            Some(b) => (self.score, self.c_total) > (b.score, b.c_total),
        }
    }

    /// Its `validate.csv` row; `best`: whether it became the best so far.
    pub fn row(&self, best: bool) -> String {
        let f = crate::output::float_field;
        format!(
            "{},{},{},{},{},{},{},{},{},{}",
            self.episode,
            f(self.c_total),
            f(self.wn_min_data),
            f(self.wn_cmin_met),
            f(self.uav_min_end_battery_j),
            f(self.uav_battery_ok),
            f(self.safety_violations),
            f(self.constraints_met),
            f(self.score),
            u8::from(best)
        )
    }
}

/// The best validation so far (in `state.json` and `best/best.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BestRecord {
    /// Training episodes played before the validation.
    pub episode: usize,
    pub score: f64,
    pub c_total: f64,
}

/// `best/best.json`: the record, how it was validated, and the weights' checksums.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct BestFile {
    #[serde(flatten)]
    record: BestRecord,
    validate_score: ValidateScore,
    validate_seed: u64,
    validate_episodes: usize,
    sha256: BTreeMap<String, String>,
}

/// Whether the run's `episodes_done`-th training episode is followed by a validation.
pub fn validates_after(cfg: &Config, episodes_done: usize, total_episodes: usize) -> bool {
    let every = cfg.train.validate_every;
    every > 0 && (episodes_done % every == 0 || episodes_done == total_episodes)
}

impl Trainer {
    /// Plays the test stage of copies of the current learners on the validation episodes
    /// (seeds `train.validate_seed` onwards).
    pub fn validate(&self) -> Result<Validation> {
        let l = &self.learning;
        let cfg = &l.cfg;
        let mut copy = Learners::new(cfg, l.mask.scheme, 0)?;
        let agents = (l.learners.tier1.iter().map(|a| a.as_checkpoint()))
            .chain(l.learners.tier2.iter().map(|a| a.as_checkpoint()));
        let copies = (copy.tier1.iter_mut().map(|a| a.as_checkpoint_mut()))
            .chain(copy.tier2.iter_mut().map(|a| a.as_checkpoint_mut()));
        for (agent, into) in agents.zip(copies) {
            let mut file = TensorFile::new();
            agent.export(&mut file)?;
            into.import(&file)?;
        }
        let mut ctl = LearnedController::new(
            l.mask,
            copy.tier1,
            copy.tier2,
            cfg.schemes.test_tier1,
            cfg.schemes.test_tier2,
            cfg.schemes.shield_in_training(),
        )?;
        let mut env = Env::new(cfg);
        let n = cfg.train.validate_episodes;
        let mut played = Vec::with_capacity(n);
        for e in 0..n {
            let seed = cfg.train.validate_seed + e as u64;
            let summary = run_episode(&mut env, &mut ctl, seed, |_, _| {})
                .with_context(|| format!("validation episode {} (seed {seed})", e + 1))?;
            played.push(summary);
        }
        Ok(Validation::of(
            l.episodes_done,
            &played,
            cfg.scenario.wns,
            cfg.train.validate_score,
        ))
    }

    /// The best validation so far.
    pub fn best(&self) -> Option<BestRecord> {
        self.learning.best
    }

    /// Keeps the current learners as the best policy: `run_dir/best/` is replaced
    /// atomically (filled as `best.tmp/`, then renamed into place).
    pub fn save_best(&mut self, run_dir: &Path, v: &Validation) -> Result<PathBuf> {
        let dest = run_dir.join(BEST_DIR);
        let tmp = run_dir.join(format!("{BEST_DIR}.tmp"));
        let old = run_dir.join(format!("{BEST_DIR}.old"));
        for d in [&tmp, &old] {
            if d.exists() {
                std::fs::remove_dir_all(d)
                    .with_context(|| format!("{}: cannot remove", d.display()))?;
            }
        }
        std::fs::create_dir_all(&tmp)
            .with_context(|| format!("{}: cannot create", tmp.display()))?;
        self.learning.learners.save(&tmp)?;
        let mut sha256 = BTreeMap::new();
        for file in self.learning.learners.file_names() {
            sha256.insert(file.clone(), sha256_of(&tmp.join(&file))?);
        }
        let record = BestRecord {
            episode: v.episode,
            score: v.score,
            c_total: v.c_total,
        };
        let t = &self.learning.cfg.train;
        let file = BestFile {
            record,
            validate_score: t.validate_score,
            validate_seed: t.validate_seed,
            validate_episodes: t.validate_episodes,
            sha256,
        };
        write_atomic(
            &tmp.join(BEST_FILE),
            serde_json::to_string_pretty(&file)?.as_bytes(),
        )?;
        if dest.exists() {
            std::fs::rename(&dest, &old)?;
        }
        std::fs::rename(&tmp, &dest)?;
        if old.exists() {
            std::fs::remove_dir_all(&old)?;
        }
        self.learning.best = Some(record);
        Ok(dest)
    }
}

/// The folder of a run's best validated policy, checked: `best/best.json` must record the
/// validation `expected` (the newest checkpoint's best) and every weight file its checksum.
pub fn verified_best_dir(run_dir: &Path, expected: Option<&BestRecord>) -> Result<PathBuf> {
    let dir = run_dir.join(BEST_DIR);
    let path = dir.join(BEST_FILE);
    let Some(expected) = expected else {
        bail!(
            "{}: no validated policy: the run's checkpoint records no validation (it was trained with train.validate_every = 0, or stopped before its first); evaluate it with schemes.test_checkpoint = \"last\"",
            run_dir.display()
        );
    };
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: cannot read the best policy's record (the checkpoint records the validation after episode {})",
            path.display(),
            expected.episode
        )
    })?;
    let file: BestFile =
        serde_json::from_str(&text).with_context(|| format!("{}: malformed", path.display()))?;
    if file.record.episode != expected.episode {
        bail!(
            "{}: holds the policy validated after episode {}, but the run's newest checkpoint records episode {} as the best; resume the run (--resume) to rewrite it",
            path.display(),
            file.record.episode,
            expected.episode
        );
    }
    if file.sha256.is_empty() {
        bail!("{}: records no weight files", path.display());
    }
    for (name, want) in &file.sha256 {
        check_sha256(&dir.join(name), want, &path.display().to_string())?;
    }
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(
        c_total: f64,
        cmin_met: usize,
        battery_ok: bool,
        unsafe_slots: usize,
    ) -> EpisodeSummary {
        EpisodeSummary {
            c_total,
            wn_min_data: c_total / 10.0,
            wn_cmin_met: cmin_met,
            uav_min_end_battery_j: 1000.0,
            uav_battery_ok: battery_ok,
            safety_violations: unsafe_slots,
        }
    }

    #[test]
    fn the_constrained_score_counts_only_episodes_meeting_every_constraint() {
        // W = 4. Episode 1 meets all (3000); 2 misses a WN (2000); 3 a battery (1000);
        // 4 has a safety violation (500).
        let eps = [
            episode(3000.0, 4, true, 0),
            episode(2000.0, 3, true, 0),
            episode(1000.0, 4, false, 0),
            episode(500.0, 4, true, 2),
        ];
        let v = Validation::of(40, &eps, 4, ValidateScore::Constrained);
        // mean C_total (3000 + 2000 + 1000 + 500) / 4 = 1625; score 3000 / 4 = 750.
        assert_eq!(v.c_total, 1625.0);
        assert_eq!(v.score, 750.0);
        assert_eq!(v.constraints_met, 0.25);
        // WNs at C_min (4 + 3 + 4 + 4) / 4 = 3.75; batteries 3 of 4; violations 2 / 4.
        assert_eq!(v.wn_cmin_met, 3.75);
        assert_eq!(v.uav_battery_ok, 0.75);
        assert_eq!(v.safety_violations, 0.5);
        assert_eq!(v.episode, 40);
        let c = Validation::of(40, &eps, 4, ValidateScore::CTotal);
        assert_eq!(c.score, 1625.0);
        assert_eq!(v.row(true), "40,1625,162.5,3.75,1000,0.75,0.5,0.25,750,1");
    }

    #[test]
    fn ties_in_score_go_to_the_higher_c_total_then_to_the_earlier() {
        let eps = [episode(1200.0, 3, true, 0)];
        let v = Validation::of(10, &eps, 4, ValidateScore::Constrained);
        assert_eq!(v.score, 0.0);
        assert!(v.beats(None));
        let lower = BestRecord {
            episode: 5,
            score: 0.0,
            c_total: 1100.0,
        };
        let same = BestRecord {
            episode: 5,
            score: 0.0,
            c_total: 1200.0,
        };
        let feasible = BestRecord {
            episode: 5,
            score: 10.0,
            c_total: 40.0,
        };
        assert!(v.beats(Some(&lower)));
        assert!(!v.beats(Some(&same)));
        assert!(!v.beats(Some(&feasible)));
    }

    #[test]
    fn validations_follow_the_period_and_the_last_episode() {
        let mut cfg = Config::default();
        assert!(validates_after(&cfg, 50, 100) && !validates_after(&cfg, 55, 100));
        cfg.train.validate_every = 0;
        assert!(!validates_after(&cfg, 50, 100) && !validates_after(&cfg, 100, 100));
        cfg.train.validate_every = 30;
        let at: Vec<usize> = (1..=100)
            .filter(|&e| validates_after(&cfg, e, 100))
            .collect();
        assert_eq!(at, [30, 60, 90, 100]);
    }
}
