//! `mahdrl eval`: the test stage of every trained scheme plus `greedy` and `random`, on the
//! same evaluation seeds, with the files of `simulate` and `eval.csv`.

use super::progress::Progress;
use crate::config::Config;
use crate::env::EpisodeSummary;
use crate::output::{write_atomic, RunWriter};
use crate::schemes::greedy::GreedyPolicy;
use crate::schemes::heuristics::RandomPolicy;
use crate::schemes::kind::Scheme;
use crate::schemes::learned::{find_runs, load_controller, TrainedRun};
use crate::schemes::{play_episodes, EvalController, PlayedEpisode};
use anyhow::{bail, Result};
use std::path::Path;

pub const EVAL_HEADER: &str = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95,wn_cmin_met_mean,uav_battery_ok_rate,safety_violations_mean,phase_split";

/// Two-sided 97.5 % Student-t quantile for `df` degrees of freedom (1.96 beyond 30).
pub fn t_975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => T[df - 1],
        _ => 1.96,
    }
}

/// Per-scheme statistics of `eval.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalStats {
    pub episodes: usize,
    pub c_total_mean: f64,
    /// Sample standard deviation (n − 1); 0 for one episode.
    pub c_total_std: f64,
    /// Half-width of the 95 % t confidence interval of the mean (NaN for one episode).
    pub c_total_ci95: f64,
    pub wn_cmin_met_mean: f64,
    pub uav_battery_ok_rate: f64,
    pub safety_violations_mean: f64,
}

impl EvalStats {
    pub fn of(s: &[EpisodeSummary]) -> Self {
        let n = s.len() as f64;
        let mean = s.iter().map(|e| e.c_total).sum::<f64>() / n;
        let var = if s.len() > 1 {
            s.iter().map(|e| (e.c_total - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        let std = var.sqrt();
        Self {
            episodes: s.len(),
            c_total_mean: mean,
            c_total_std: std,
            c_total_ci95: t_975(s.len() - 1) * std / n.sqrt(),
            wn_cmin_met_mean: s.iter().map(|e| e.wn_cmin_met as f64).sum::<f64>() / n,
            uav_battery_ok_rate: s.iter().filter(|e| e.uav_battery_ok).count() as f64 / n,
            safety_violations_mean: s.iter().map(|e| e.safety_violations as f64).sum::<f64>() / n,
        }
    }

    fn row(&self, scheme: &str, phase_split: Option<usize>) -> String {
        let f = |v: f64| (v + 0.0).to_string();
        format!(
            "{scheme},{},{},{},{},{},{},{},{}",
            self.episodes,
            f(self.c_total_mean),
            f(self.c_total_std),
            f(self.c_total_ci95),
            f(self.wn_cmin_met_mean),
            f(self.uav_battery_ok_rate),
            f(self.safety_violations_mean),
            phase_split.map(|t| t.to_string()).unwrap_or_default()
        )
    }
}

fn summaries(played: &[PlayedEpisode]) -> Vec<EpisodeSummary> {
    played.iter().map(|p| p.summary).collect()
}

pub fn run(
    cfg: &Config,
    checkpoint: &Path,
    schemes: Option<&str>,
    episodes: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if !checkpoint.is_dir() {
        bail!("{}: checkpoint folder not found", checkpoint.display());
    }
    let runs = find_runs(checkpoint)?;
    let wanted: Vec<Scheme> = match schemes {
        Some(list) => {
            let mut v: Vec<Scheme> = Vec::new();
            for name in list.split(',') {
                let s: Scheme = name.trim().parse()?;
                if !v.contains(&s) {
                    v.push(s);
                }
            }
            v
        }
        None => {
            if runs.is_empty() {
                bail!(
                    "{}: no trained run found (looked for checkpoints/LATEST up to 3 folders down); name --schemes greedy,random to evaluate only the references",
                    checkpoint.display()
                );
            }
            let mut v: Vec<Scheme> = Vec::new();
            for r in &runs {
                if !v.contains(&r.scheme) {
                    v.push(r.scheme);
                }
            }
            v.sort();
            v.extend([Scheme::Greedy, Scheme::Random]);
            v
        }
    };
    for s in &wanted {
        if s.is_learning() && !runs.iter().any(|r| r.scheme == *s) {
            bail!(
                "{}: no trained `{s}` run found (train it with `mahdrl train --scheme {s}`)",
                checkpoint.display()
            );
        }
    }
    // Load (and shape-check) every controller once before writing anything; the workers
    // load their own copies.
    let learned: Vec<&TrainedRun> = runs.iter().filter(|r| wanted.contains(&r.scheme)).collect();
    for r in &learned {
        load_controller(r, cfg)?;
    }
    let mut writer = RunWriter::create(out)?;
    write_atomic(&out.join("config.toml"), cfg.to_toml_string().as_bytes())?;
    let mut rows = vec![EVAL_HEADER.to_string()];
    let mut splits = vec!["phase_split,episodes,c_total_mean,c_total_std,c_total_ci95".to_string()];
    let total = wanted.len() as u64 * episodes as u64;
    let progress = Progress::new(total, "eval {bar:25} {pos}/{len} episodes {msg} ETA {eta}");
    let tick = |_: &PlayedEpisode| progress.inc(1);
    let play_run = |run: &TrainedRun, record: bool| {
        let make =
            || -> Result<Box<dyn EvalController>> { Ok(Box::new(load_controller(run, cfg)?)) };
        // The scheme's own environment (no-hoe: rewards without HoE in the trace files).
        let env_cfg = run.scheme.adjust_config(cfg);
        play_episodes(
            &env_cfg,
            make,
            run.scheme.name(),
            episodes,
            seed,
            record,
            tick,
        )
    };
    for s in &wanted {
        progress.set_message(s.to_string());
        let name = s.name();
        let (played, split) = match s {
            Scheme::Greedy | Scheme::Random => {
                let greedy = *s == Scheme::Greedy;
                let make = || -> Result<Box<dyn EvalController>> {
                    Ok(if greedy {
                        Box::new(GreedyPolicy::new())
                    } else {
                        Box::new(RandomPolicy::new())
                    })
                };
                (
                    play_episodes(cfg, make, name, episodes, seed, true, tick)?,
                    None,
                )
            }
            Scheme::PhaseDivision => {
                // Exhaustive search over T̄: evaluate each, then record the best.
                let mut best: Option<(&TrainedRun, f64)> = None;
                for r in learned.iter().filter(|r| r.scheme == *s) {
                    let st = EvalStats::of(&summaries(&play_run(r, false)?));
                    let f = |v: f64| (v + 0.0).to_string();
                    splits.push(format!(
                        "{},{},{},{},{}",
                        r.phase_split.unwrap_or(0),
                        st.episodes,
                        f(st.c_total_mean),
                        f(st.c_total_std),
                        f(st.c_total_ci95)
                    ));
                    if best.is_none_or(|(_, m)| st.c_total_mean > m) {
                        best = Some((r, st.c_total_mean));
                    }
                }
                let (r, _) = best.expect("phase-division run present");
                (play_run(r, true)?, r.phase_split)
            }
            _ => {
                let r = learned
                    .iter()
                    .find(|r| r.scheme == *s)
                    .expect("run present");
                (play_run(r, true)?, None)
            }
        };
        rows.push(EvalStats::of(&summaries(&played)).row(name, split));
        for p in played {
            writer.append(p.rows.expect("recorded"))?;
        }
    }
    progress.finish();
    let _renaming = super::interrupt::commit_guard();
    writer.finish()?;
    if splits.len() > 1 {
        write_atomic(
            &out.join("phase_split.csv"),
            (splits.join("\n") + "\n").as_bytes(),
        )?;
    }
    write_atomic(&out.join("eval.csv"), (rows.join("\n") + "\n").as_bytes())
}
