//! `mahdrl train`: Algorithm 1 for one scheme or all, with checkpoints and exact resume.

use super::interrupt::{self, Interrupted};
use super::progress::Progress;
use crate::config::{Config, TestCheckpoint};
use crate::output::{check_out_dir, create_out_dir, prepare_out_dir, write_atomic};
use crate::schemes::kind::{Mask, Scheme};
use crate::train::checkpoint::{holds_checkpoint, latest_checkpoint, resume_checkpoint};
use crate::train::row::TrainRow;
use crate::train::validation::{validates_after, VALIDATE_HEADER};
use crate::train::Trainer;
use anyhow::{bail, Context, Result};
use std::collections::VecDeque;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

pub const TRAIN_HEADER: &str = concat!(
    "scheme,episode,c_total,return_sac,return_dqn,alpha,loss_q,loss_v,loss_actor,loss_dqn,epsilon,elapsed_s",
    ",r_wet,r_wdc,r_es,r_sd,entropy,q_abs_mean,q_abs_max,dqn_q_abs_mean,dqn_q_abs_max",
    ",grad_norm_q,grad_norm_v,grad_norm_actor,grad_norm_dqn,r_bat,r_cmin,r_res",
    ",wn_min_data,uav_min_end_battery_j,xi_cmin,xi_res,r_pot,return_std,loss_bc"
);

/// What `--scheme` names: one scheme or `all` learning schemes.
pub fn schemes_to_train(name: &str) -> Result<Vec<Scheme>> {
    if name == "all" {
        return Ok(Scheme::LEARNING.to_vec());
    }
    let s: Scheme = name.parse()?;
    if !s.is_learning() {
        bail!("scheme `{s}` does not learn; use `mahdrl simulate --policy {s}` or `mahdrl eval`");
    }
    Ok(vec![s])
}

/// Trains the named scheme(s) into `out` (`all`: `out/<scheme>/`; a scheme with a sweep:
/// one run per value, phase-division's in `out[/phase-division]/T<T̄>/`).
pub fn run(
    cfg: &Config,
    scheme: &str,
    episodes: Option<usize>,
    seed: Option<u64>,
    out: &Path,
    resume: bool,
    force: bool,
) -> Result<()> {
    let schemes = schemes_to_train(scheme)?;
    let all = schemes.len() > 1;
    if episodes == Some(0) {
        bail!("--episodes must be at least 1");
    }
    if resume && force {
        bail!("--resume continues the run in --out and --force deletes it; pass one of them");
    }
    let mut runs = Vec::new();
    for s in schemes {
        if let Err(e) = s.check(cfg) {
            if all {
                eprintln!("note: skipping {s}: {e}");
                continue;
            }
            return Err(e);
        }
        let dir = if all {
            out.join(s.name())
        } else {
            out.to_path_buf()
        };
        match s.row().sweep {
            Some(sweep) => {
                for &value in sweep.values(cfg) {
                    runs.push((Mask::new(s, Some(value)), dir.join(sweep.folder(value))));
                }
            }
            None => runs.push((Mask::new(s, None), dir)),
        }
    }
    // Refuse an occupied folder before training anything.
    if !resume && !force {
        for (_, dir) in &runs {
            check_new_run_dir(dir)?;
        }
    }
    for (mask, dir) in runs {
        train_one(cfg, mask, episodes, seed, &dir, resume, force)?;
    }
    Ok(())
}

/// Refuses a folder that holds a training run or another run's files.
fn check_new_run_dir(dir: &Path) -> Result<()> {
    if latest_checkpoint(dir).map(|p| p.is_dir()).unwrap_or(false) {
        bail!("{}: already holds a training run; pass --resume to continue it, --force to delete it and start again, or choose another --out", dir.display());
    }
    check_out_dir(dir)
}

fn fmt_row(scheme: &str, r: &TrainRow, elapsed_s: f64) -> String {
    let f = crate::output::float_field;
    let diagnostics = [
        r.r_wet,
        r.r_wdc,
        r.r_es,
        r.r_sd,
        r.entropy,
        r.q_abs_mean,
        r.q_abs_max,
        r.dqn_q_abs_mean,
        r.dqn_q_abs_max,
        r.grad_norm_q,
        r.grad_norm_v,
        r.grad_norm_actor,
        r.grad_norm_dqn,
        r.r_bat,
        r.r_cmin,
        r.r_res,
        r.wn_min_data,
        r.uav_min_end_battery_j,
        r.xi_cmin,
        r.xi_res,
        r.r_pot,
        r.return_std,
        r.loss_bc,
    ];
    let mut row = format!(
        "{scheme},{},{},{},{},{},{},{},{},{},{},{}",
        r.episode,
        f(r.c_total),
        f(r.return_sac),
        f(r.return_dqn),
        f(r.alpha),
        f(r.loss_q),
        f(r.loss_v),
        f(r.loss_actor),
        f(r.loss_dqn),
        f(r.epsilon),
        f(elapsed_s)
    );
    for v in diagnostics {
        row.push(',');
        row.push_str(&f(v));
    }
    row
}

/// Checks that `train.csv` holds the rows of episodes 1..=`done`, in order (rows after
/// `done`, written after the checkpoint, may follow).
fn check_train_csv(path: &Path, done: usize, ckpt: &Path) -> Result<()> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the run's history", path.display()))?;
    let episodes: Vec<Option<usize>> = text
        .lines()
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').nth(1).and_then(|e| e.parse().ok()))
        .take(done)
        .collect();
    let matching = episodes
        .iter()
        .enumerate()
        .take_while(|&(i, e)| *e == Some(i + 1))
        .count();
    if matching < done {
        bail!(
            "{}: holds the rows of episodes 1..{matching} only, but checkpoint {} is after episode {done}; refusing to resume",
            path.display(),
            ckpt.display()
        );
    }
    Ok(())
}

/// Rewrites `path` (created when missing) as `header` and the rows whose episode, field
/// `episode_field`, is ≤ `done` (the ones the checkpoint covers); a row with fewer fields
/// than `header` is padded with NaN (never recorded).
fn keep_rows_through(path: &Path, header: &str, episode_field: usize, done: usize) -> Result<()> {
    let mut kept = String::from(header);
    kept.push('\n');
    if let Ok(text) = std::fs::read_to_string(path) {
        let width = header.split(',').count();
        for line in text.lines().skip(1) {
            let ep = (line.split(',').nth(episode_field)).and_then(|e| e.parse::<usize>().ok());
            if matches!(ep, Some(e) if e <= done) {
                kept.push_str(line);
                for _ in line.split(',').count()..width {
                    kept.push_str(",NaN");
                }
                kept.push('\n');
            }
        }
    }
    write_atomic(path, kept.as_bytes())
}

/// Keeps train.csv's header and rows of episodes ≤ `done`; rows of an older mahdrl, which
/// lack the diagnostic columns, get NaN there.
fn truncate_train_csv(path: &Path, done: usize) -> Result<()> {
    keep_rows_through(path, TRAIN_HEADER, 1, done)
}

/// One training run in `dir`. `episodes`/`seed` default to `train.episodes`/`train.seed`
/// for a new run and to the run's own values on `--resume`.
pub fn train_one(
    cfg: &Config,
    mask: Mask,
    episodes: Option<usize>,
    seed: Option<u64>,
    dir: &Path,
    resume: bool,
    force: bool,
) -> Result<()> {
    if cfg.schemes.test_checkpoint == TestCheckpoint::Best && cfg.train.validate_every == 0 {
        bail!(
            "schemes.test_checkpoint = \"best\" tests the policy the run's validations score best, but train.validate_every = 0 (no validation): set train.validate_every > 0 or schemes.test_checkpoint = \"last\""
        );
    }
    if !resume {
        if !force {
            check_new_run_dir(dir)?;
        }
        prepare_out_dir(dir, force)?;
    }
    create_out_dir(dir)?;
    let label = match mask.phase_split {
        Some(t) => format!("{} T̄={t}", mask.scheme),
        None => mask.scheme.to_string(),
    };
    let csv_path = dir.join("train.csv");
    let found = if resume {
        resume_checkpoint(dir)?
    } else {
        None
    };
    let mut trainer = if let Some((ckpt, notes)) = found {
        for n in &notes {
            eprintln!("{label}: note: {n}");
        }
        let t = Trainer::resume(&ckpt, cfg, mask)?;
        if let Some(s) = seed.filter(|&s| s != t.seed()) {
            bail!(
                "{}: the run was started with --seed {}, not {s}; leave --seed out to resume it",
                dir.display(),
                t.seed()
            );
        }
        if episodes.is_some_and(|e| e != t.total_episodes()) {
            bail!(
                "{}: the run was started for {} episodes; resume it with --episodes {} (or leave --episodes out)",
                dir.display(),
                t.total_episodes(),
                t.total_episodes()
            );
        }
        check_train_csv(&csv_path, t.episodes_done(), &ckpt.dir)?;
        truncate_train_csv(&csv_path, t.episodes_done())?;
        if !notes.is_empty() {
            eprintln!(
                "{label}: using the newest intact checkpoint, {}; train.csv is cut back to its episodes 1..{}",
                ckpt.dir.display(),
                t.episodes_done()
            );
            if let Some(name) = ckpt.dir.file_name().and_then(|n| n.to_str()) {
                write_atomic(&dir.join("checkpoints").join("LATEST"), name.as_bytes())?;
            }
        }
        eprintln!(
            "{label}: resuming after episode {} of {}",
            t.episodes_done(),
            t.total_episodes()
        );
        t
    } else {
        if !resume && holds_checkpoint(dir) {
            bail!("{}: already holds a training run; pass --resume to continue it or choose another --out", dir.display());
        }
        if resume {
            let rows = data_rows(&csv_path);
            let replaced = match rows {
                0 => String::new(),
                n => {
                    format!(" (train.csv's {n} rows, written before any checkpoint, are replaced)")
                }
            };
            eprintln!(
                "{label}: no checkpoint in {}, starting from scratch{replaced}",
                dir.display()
            );
        }
        write_atomic(&csv_path, format!("{TRAIN_HEADER}\n").as_bytes())?;
        Trainer::new(
            cfg,
            mask,
            episodes.unwrap_or(cfg.train.episodes),
            seed.unwrap_or(cfg.train.seed),
        )?
    };
    write_atomic(&dir.join("config.toml"), cfg.to_toml_string().as_bytes())?;
    if trainer.episodes_done() >= trainer.total_episodes() {
        eprintln!(
            "{label}: already complete ({} episodes)",
            trainer.total_episodes()
        );
        return Ok(());
    }
    let mut csv = OpenOptions::new()
        .append(true)
        .open(&csv_path)
        .with_context(|| format!("{}: cannot open for appending", csv_path.display()))?;
    let validate_path = dir.join("validate.csv");
    let mut validate_csv = match trainer.cfg().train.validate_every {
        0 => None,
        _ => {
            keep_rows_through(&validate_path, VALIDATE_HEADER, 0, trainer.episodes_done())?;
            let f = OpenOptions::new()
                .append(true)
                .open(&validate_path)
                .with_context(|| {
                    format!("{}: cannot open for appending", validate_path.display())
                })?;
            Some(f)
        }
    };
    let mut validated = match trainer.best() {
        Some(b) => format!(" best val {:.1}@{}", b.score, b.episode),
        None => String::new(),
    };
    let started = Instant::now();
    let progress = Progress::new(trainer.total_episodes() as u64, "ep");
    progress.set_prefix(label.clone());
    progress.update(trainer.episodes_done() as u64, "");
    let mut recent: VecDeque<f64> = VecDeque::new();
    let every = cfg.train.checkpoint_every.max(1);
    // Episodes covered by the newest checkpoint this run has (the resumed one, if any).
    let mut saved_at = resume.then_some(trainer.episodes_done());
    while trainer.episodes_done() < trainer.total_episodes() {
        if let Some(signal) = interrupt::requested() {
            progress.finish();
            return Err(interrupted(&trainer, dir, &label, signal, saved_at, started)?.into());
        }
        let row =
            train_episode(&mut trainer, &progress, &label).with_context(
                || match latest_checkpoint(dir) {
                    Ok(p) if p.is_dir() => {
                        format!("{label}: last good checkpoint kept in {}", p.display())
                    }
                    _ => format!("{label}: no checkpoint had been written yet"),
                },
            )?;
        let elapsed = trainer.elapsed_before_s() + started.elapsed().as_secs_f64();
        writeln!(csv, "{}", fmt_row(mask.scheme.name(), &row, elapsed))?;
        csv.flush()?;
        recent.push_back(row.c_total);
        if recent.len() > 20 {
            recent.pop_front();
        }
        let avg = recent.iter().sum::<f64>() / recent.len() as f64;
        if let Some(vcsv) = validate_csv.as_mut().filter(|_| {
            validates_after(
                trainer.cfg(),
                trainer.episodes_done(),
                trainer.total_episodes(),
            )
        }) {
            let v = trainer
                .validate()
                .with_context(|| format!("{label}: validation after episode {}", row.episode))?;
            let best = v.beats(trainer.best().as_ref());
            if best {
                trainer.save_best(dir, &v)?;
            }
            writeln!(vcsv, "{}", v.row(best))?;
            vcsv.flush()?;
            if let Some(b) = trainer.best() {
                validated = format!(" val {:.1} best {:.1}@{}", v.score, b.score, b.episode);
            }
        }
        progress.update(
            trainer.episodes_done() as u64,
            &format!(
                "C_total {:.1} avg20 {:.1} α {:.3} ε {:.3}{validated}",
                row.c_total, avg, row.alpha, row.epsilon
            ),
        );
        if trainer.episodes_done() % every == 0
            || trainer.episodes_done() == trainer.total_episodes()
        {
            trainer.save_checkpoint(dir, elapsed)?;
            saved_at = Some(trainer.episodes_done());
        }
    }
    progress.finish();
    Ok(())
}

/// One training episode, slot by slot; once a signal has asked to stop, says (once) that
/// the episode is being finished first.
fn train_episode(trainer: &mut Trainer, progress: &Progress, label: &str) -> Result<TrainRow> {
    trainer.begin_episode();
    let mut told = false;
    while !trainer.episode_over() {
        trainer.train_slot()?;
        if told || trainer.episode_over() {
            continue;
        }
        if let Some(signal) = interrupt::requested() {
            progress.println(format!(
                "{label}: {signal} received: finishing episode {} (slot {} of {}), then saving a checkpoint; Ctrl-C again exits at once",
                trainer.episodes_done() + 1,
                trainer.slots_played(),
                trainer.cfg().scenario.slots
            ));
            told = true;
        }
    }
    Ok(trainer.finish_episode())
}

/// Saves a checkpoint at the last finished episode (unless the newest one already is) and
/// describes the stop.
fn interrupted(
    trainer: &Trainer,
    dir: &Path,
    label: &str,
    signal: &str,
    saved_at: Option<usize>,
    started: Instant,
) -> Result<Interrupted> {
    let done = trainer.episodes_done();
    let saved = if done == 0 {
        "no episode was finished, so there is no checkpoint".to_string()
    } else {
        let ckpt = if saved_at == Some(done) {
            latest_checkpoint(dir)?
        } else {
            let elapsed = trainer.elapsed_before_s() + started.elapsed().as_secs_f64();
            trainer.save_checkpoint(dir, elapsed)?
        };
        format!(
            "checkpoint after episode {done} of {} saved in {}",
            trainer.total_episodes(),
            ckpt.display()
        )
    };
    Ok(Interrupted(format!(
        "interrupted by {signal}: {label}: {saved}\nresume with: {}",
        interrupt::resume_command()
    )))
}

fn data_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().skip(1).filter(|l| !l.is_empty()).count())
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resume_pads_rows_of_an_older_train_csv_with_nan_diagnostics() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("train.csv");
        // An older mahdrl's header and rows: the 12 columns before the diagnostics.
        let old_header = TRAIN_HEADER
            .split(',')
            .take(12)
            .collect::<Vec<_>>()
            .join(",");
        let row = |e: usize| format!("mahdrl,{e},1,2,3,4,5,6,7,8,0.9,{e}.5");
        std::fs::write(
            &path,
            format!("{old_header}\n{}\n{}\n{}\n", row(1), row(2), row(3)),
        )
        .unwrap();
        truncate_train_csv(&path, 2).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        assert_eq!(lines[0], TRAIN_HEADER);
        // 35 columns: the 12 old ones, then 23 NaN diagnostics.
        let nan23 = [",NaN"; 23].concat();
        assert_eq!(lines[1], format!("{}{nan23}", row(1)));
        assert_eq!(lines[2], format!("{}{nan23}", row(2)));
        assert_eq!(TRAIN_HEADER.split(',').count(), 35);
    }
}
