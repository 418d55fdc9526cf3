//! `mahdrl eval`: the test stage of every trained run plus `greedy` and `random`, on the
//! same evaluation seeds, with the files of `simulate` and `eval.csv`.

use super::progress::Progress;
use crate::config::Config;
use crate::env::EpisodeSummary;
use crate::output::{prepare_out_dir, RunWriter};
use crate::schemes::kind::{Inputs, Scheme};
use crate::schemes::{play_episodes, EvalController, PlayedEpisode};
use crate::stats::t_975;
use crate::train::checkpoint::{find_runs, load_controller, TrainedRun};
use anyhow::{bail, Result};
use std::path::Path;

/// `eval.csv`: the statistics of each evaluated scheme or run, then the trained run's folder
/// relative to `--checkpoint` and its training progress (empty for `greedy` and `random`).
pub const EVAL_HEADER: &str = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95,wn_cmin_met_mean,uav_battery_ok_rate,safety_violations_mean,phase_split,run,episodes_trained,episodes_planned,policy_episode";

/// `phase_split.csv`: one row per T̄ of a phase-division search, on the episodes T̄ is
/// chosen on (seeds `first_seed` onwards).
pub const PHASE_SPLIT_HEADER: &str =
    "phase_split,episodes,c_total_mean,c_total_std,c_total_ci95,run,episodes_trained,episodes_planned,policy_episode,first_seed";

/// Per-scheme statistics of `eval.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalStats {
    pub episodes: usize,
    pub c_total_mean: f64,
    /// Sample standard deviation (n − 1); NaN for one episode.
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
            f64::NAN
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

    fn row(
        &self,
        scheme: &str,
        phase_split: Option<usize>,
        run: Option<(&str, &TrainedRun)>,
    ) -> String {
        let f = crate::output::float_field;
        format!(
            "{scheme},{},{},{},{},{},{},{},{},{}",
            self.episodes,
            f(self.c_total_mean),
            f(self.c_total_std),
            f(self.c_total_ci95),
            f(self.wn_cmin_met_mean),
            f(self.uav_battery_ok_rate),
            f(self.safety_violations_mean),
            phase_split.map(|t| t.to_string()).unwrap_or_default(),
            run_columns(run)
        )
    }
}

/// `run,episodes_trained,episodes_planned,policy_episode` of a trained run (empty for a
/// reference policy); `policy_episode`: the training episodes behind the policy played
/// (`schemes.test_checkpoint`).
fn run_columns(run: Option<(&str, &TrainedRun)>) -> String {
    match run {
        Some((label, r)) => format!(
            "{},{},{},{}",
            csv_field(label),
            r.episodes_done,
            r.episodes_planned,
            r.policy_episode()
                .map(|e| e.to_string())
                .unwrap_or_default()
        ),
        None => ",,,".to_string(),
    }
}

/// `s` as one CSV field (quoted when it holds a comma, quote or line break).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A run's folder relative to `--checkpoint` (`.` for the folder itself).
fn run_label(checkpoint: &Path, run: &TrainedRun) -> String {
    match run.run_dir.strip_prefix(checkpoint) {
        Ok(rel) if rel.as_os_str().is_empty() => ".".to_string(),
        Ok(rel) => rel.to_string_lossy().into_owned(),
        Err(_) => run.run_dir.to_string_lossy().into_owned(),
    }
}

/// What one row of `eval.csv` evaluates.
enum Entry<'a> {
    /// A scheme that needs no training (`greedy`, `random`).
    Reference(Scheme),
    /// One trained run.
    Run(&'a TrainedRun),
    /// One search over a scheme's sweep (phase-division's T̄): the runs of every value in
    /// one folder.
    Search(Vec<&'a TrainedRun>),
}

impl Entry<'_> {
    fn scheme(&self) -> Scheme {
        match self {
            Entry::Reference(s) => *s,
            Entry::Run(r) => r.scheme,
            Entry::Search(rs) => rs[0].scheme,
        }
    }
}

/// One entry per eval.csv row, in the order of `wanted`: each trained run of a scheme on
/// its own, a swept scheme's runs grouped by the folder that holds them (phase-division's
/// `T<T̄>/` runs).
fn entries<'a>(wanted: &[Scheme], learned: &[&'a TrainedRun]) -> Vec<Entry<'a>> {
    let mut out = Vec::new();
    for &s in wanted {
        let runs = learned.iter().copied().filter(move |r| r.scheme == s);
        match s {
            _ if !s.is_learning() => out.push(Entry::Reference(s)),
            _ if s.row().sweep.is_some() => {
                let mut searches: Vec<Vec<&TrainedRun>> = Vec::new();
                for r in runs {
                    let parent = r.run_dir.parent();
                    match searches
                        .iter_mut()
                        .find(|g| g[0].run_dir.parent() == parent)
                    {
                        Some(g) => g.push(r),
                        None => searches.push(vec![r]),
                    }
                }
                out.extend(searches.into_iter().map(Entry::Search));
            }
            _ => out.extend(runs.map(Entry::Run)),
        }
    }
    out
}

/// Evaluates on `episodes` episodes from `seed`. Phase-division's T̄ is chosen on
/// `validation_episodes` further episodes (default `episodes`; seeds right after the
/// evaluation ones), or with `Some(0)` on the evaluation episodes themselves.
#[allow(clippy::too_many_arguments)]
pub fn run(
    cfg: &Config,
    checkpoint: &Path,
    schemes: Option<&str>,
    episodes: usize,
    seed: u64,
    validation_episodes: Option<usize>,
    out: &Path,
    force: bool,
) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if !checkpoint.is_dir() {
        bail!("{}: checkpoint folder not found", checkpoint.display());
    }
    let runs = find_runs(checkpoint, cfg.schemes.test_checkpoint)?;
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
            v.extend(Scheme::references());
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
    let entries = entries(&wanted, &learned);
    let choose_on_test = validation_episodes == Some(0);
    // The episodes phase-division's T̄ is chosen on: (count, first seed).
    let selection = match validation_episodes.unwrap_or(episodes) {
        0 => (episodes, seed),
        n => {
            let first = (seed.checked_add(episodes as u64)).filter(|f| {
                f.checked_add(n as u64 - 1)
                    .is_some_and(|last| last <= crate::config::MAX_SEED)
            });
            match first {
                Some(first) => (n, first),
                None if entries.iter().any(|e| matches!(e, Entry::Search(_))) => bail!(
                    "--seed {seed} with --episodes {episodes} leaves no room for {n} validation seeds up to the largest seed {}; lower --seed or give --validation-episodes 0",
                    crate::config::MAX_SEED
                ),
                None => (episodes, seed),
            }
        }
    };
    if force {
        let out_dir = out.canonicalize().ok();
        if let Some(r) = learned
            .iter()
            .find(|r| out_dir.is_some() && r.run_dir.canonicalize().ok() == out_dir)
        {
            bail!(
                "{}: --out is the training run being evaluated; --force would delete it, choose another --out",
                r.run_dir.display()
            );
        }
    }
    prepare_out_dir(out, force)?;
    // The notes come once --out is accepted, so that a refusal is the one line on stderr.
    if cfg.schemes.test_tier2 == crate::config::TestTier2::Random {
        let with_dqn: Vec<String> = wanted
            .iter()
            .filter(|s| s.uses_dqn())
            .map(|s| s.to_string())
            .collect();
        if !with_dqn.is_empty() {
            eprintln!(
                "note: schemes.test_tier2 = \"random\": the DQNs of {} are replaced by random orders in the test stage",
                with_dqn.join(", ")
            );
        }
    }
    // Each scheme's first entry is the one recorded in the trace files.
    let mut traced: Vec<Scheme> = Vec::new();
    let record: Vec<bool> = entries
        .iter()
        .map(|e| {
            let first = !traced.contains(&e.scheme());
            traced.push(e.scheme());
            first
        })
        .collect();
    for r in &learned {
        if let (crate::config::TestCheckpoint::Best, Some(b)) = (r.plays, r.best) {
            eprintln!(
                "note: {}: plays the policy its validations scored best, after episode {} of {} (score {:.1}, C_total {:.1}; eval.csv: policy_episode)",
                run_label(checkpoint, r),
                b.episode,
                r.episodes_done,
                b.score,
                b.c_total
            );
        }
        if !r.is_finished() {
            eprintln!(
                "note: {}: unfinished run, trained {} of {} episodes; evaluated as it stands (eval.csv: episodes_trained, episodes_planned)",
                run_label(checkpoint, r),
                r.episodes_done,
                r.episodes_planned
            );
        }
    }
    for s in &wanted {
        let rows: Vec<&Entry> = entries.iter().filter(|e| e.scheme() == *s).collect();
        if rows.len() > 1 {
            let names: Vec<String> = rows
                .iter()
                .map(|e| match e {
                    Entry::Run(r) => run_label(checkpoint, r),
                    Entry::Search(rs) => run_label(checkpoint, rs[0])
                        .rsplit_once('/')
                        .map_or(".".to_string(), |(dir, _)| dir.to_string()),
                    Entry::Reference(_) => String::new(),
                })
                .collect();
            eprintln!(
                "note: {s}: {} runs ({}), one eval.csv row each; the trace files hold the first",
                rows.len(),
                names.join(", ")
            );
        }
    }
    let mut writer = RunWriter::create(out, &cfg.to_toml_string())?;
    let mut rows = vec![EVAL_HEADER.to_string()];
    let mut splits = vec![PHASE_SPLIT_HEADER.to_string()];
    let total: usize = entries
        .iter()
        .zip(&record)
        .map(|(e, &rec)| match e {
            Entry::Search(rs) => {
                rs.len() * selection.0 + if rec || !choose_on_test { episodes } else { 0 }
            }
            _ => episodes,
        })
        .sum();
    let progress = Progress::new(total as u64, "episode");
    progress.set_prefix("eval".into());
    progress.update(0, "");
    let mut done = 0u64;
    let label = std::cell::RefCell::new(String::new());
    // Writes each played episode's rows (when recorded), in episode order, as they come.
    let mut sink = |p: PlayedEpisode| -> Result<()> {
        done += 1;
        progress.update(done, &label.borrow());
        match p.rows {
            Some(r) => writer.append(r),
            None => Ok(()),
        }
    };
    let play_run_on = |run: &TrainedRun,
                       (episodes, seed): (usize, u64),
                       record: bool,
                       sink: &mut dyn FnMut(PlayedEpisode) -> Result<()>| {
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
            sink,
        )
    };
    let play_run =
        |run: &TrainedRun, record: bool, sink: &mut dyn FnMut(PlayedEpisode) -> Result<()>| {
            play_run_on(run, (episodes, seed), record, sink)
        };
    for (entry, &record) in entries.iter().zip(&record) {
        let s = entry.scheme();
        *label.borrow_mut() = s.to_string();
        let name = s.name();
        let row = match entry {
            Entry::Reference(s) => {
                let inputs = Inputs::default();
                let make = || -> Result<Box<dyn EvalController>> {
                    match s.controller(&inputs) {
                        Some(made) => made,
                        None => bail!("scheme `{s}` needs a trained run"),
                    }
                };
                let played = play_episodes(cfg, make, name, episodes, seed, record, &mut sink)?;
                EvalStats::of(&played).row(name, None, None)
            }
            Entry::Search(search) => {
                // Exhaustive search over the sweep (T̄) on the selection episodes, then the
                // best one on the evaluation episodes.
                let mut best: Option<(&TrainedRun, EvalStats)> = None;
                for r in search {
                    let st = EvalStats::of(&play_run_on(r, selection, false, &mut sink)?);
                    let label = run_label(checkpoint, r);
                    let f = crate::output::float_field;
                    splits.push(format!(
                        "{},{},{},{},{},{},{}",
                        r.phase_split.unwrap_or(0),
                        st.episodes,
                        f(st.c_total_mean),
                        f(st.c_total_std),
                        f(st.c_total_ci95),
                        run_columns(Some((&label, r))),
                        selection.1
                    ));
                    if best
                        .as_ref()
                        .is_none_or(|(_, b)| st.c_total_mean > b.c_total_mean)
                    {
                        best = Some((r, st));
                    }
                }
                let (r, st) = best.expect("a search holds a run");
                let label = run_label(checkpoint, r);
                let played = if record || !choose_on_test {
                    play_run(r, record, &mut sink)?
                } else {
                    Vec::new()
                };
                let st = if choose_on_test {
                    st
                } else {
                    EvalStats::of(&played)
                };
                st.row(name, r.phase_split, Some((&label, r)))
            }
            Entry::Run(r) => {
                let played = play_run(r, record, &mut sink)?;
                let label = run_label(checkpoint, r);
                EvalStats::of(&played).row(name, None, Some((&label, r)))
            }
        };
        rows.push(row);
    }
    progress.finish();
    let splits = splits.join("\n") + "\n";
    let rows = rows.join("\n") + "\n";
    let mut extra: Vec<(&str, &[u8])> = Vec::new();
    if splits.lines().count() > 1 {
        extra.push(("phase_split.csv", splits.as_bytes()));
    }
    extra.push(("eval.csv", rows.as_bytes()));
    let _renaming = super::interrupt::commit_guard();
    writer.finish(&extra)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episodes(c_totals: &[f64]) -> Vec<EpisodeSummary> {
        c_totals
            .iter()
            .map(|&c| EpisodeSummary {
                c_total: c,
                wn_min_data: 0.0,
                wn_cmin_met: 1,
                uav_min_end_battery_j: 0.0,
                uav_battery_ok: true,
                safety_violations: 0,
            })
            .collect()
    }

    #[test]
    fn ci95_of_32_episodes_uses_t_with_31_degrees_of_freedom() {
        // C_total = 1, 2, …, 32: mean 16.5, sample variance n(n+1)/12 = 32·33/12 = 88,
        // half-width t(31)·√88/√32 = 2.039513446 · 1.658312395 = 3.3821497 (1.96 would
        // give 3.2502923).
        let c: Vec<f64> = (1..=32).map(f64::from).collect();
        let s = EvalStats::of(&episodes(&c));
        assert_eq!(s.episodes, 32);
        assert!((s.c_total_mean - 16.5).abs() < 1e-12);
        assert!((s.c_total_std - 88f64.sqrt()).abs() < 1e-12);
        assert!(
            (s.c_total_ci95 - 3.3821497).abs() < 1e-6,
            "{}",
            s.c_total_ci95
        );
        // Two episodes 1 and 3: std √2, half-width t(1)·√2/√2 = 12.706205.
        let s = EvalStats::of(&episodes(&[1.0, 3.0]));
        assert!((s.c_total_std - 2f64.sqrt()).abs() < 1e-12);
        assert!((s.c_total_ci95 - 12.706205).abs() < 1e-6);
    }

    #[test]
    fn run_paths_with_commas_or_quotes_stay_one_csv_field() {
        assert_eq!(csv_field("seed1/mahdrl"), "seed1/mahdrl");
        assert_eq!(csv_field("a,b/mahdrl"), "\"a,b/mahdrl\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }

    #[test]
    fn one_episode_has_no_standard_deviation_or_interval() {
        let s = EvalStats::of(&episodes(&[7.5]));
        assert_eq!(s.c_total_mean, 7.5);
        assert!(s.c_total_std.is_nan(), "{}", s.c_total_std);
        assert!(s.c_total_ci95.is_nan(), "{}", s.c_total_ci95);
        assert_eq!(s.wn_cmin_met_mean, 1.0);
    }
}
