//! `mahdrl train`: Algorithm 1 for one scheme or all, with checkpoints and exact resume.

use super::progress::Progress;
use crate::config::Config;
use crate::output::{check_out_dir, create_out_dir, prepare_out_dir, write_atomic};
use crate::schemes::kind::{Mask, Scheme};
use crate::schemes::learned::{latest_checkpoint, TrainRow, Trainer};
use anyhow::{bail, Context, Result};
use std::collections::VecDeque;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

pub const TRAIN_HEADER: &str =
    "scheme,episode,c_total,return_sac,return_dqn,alpha,loss_q,loss_v,loss_actor,loss_dqn,epsilon,elapsed_s";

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

/// Trains the named scheme(s) into `out` (`all`: `out/<scheme>/`; phase-division: one
/// run per T̄ in `out[/phase-division]/T<T̄>/`).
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
        if s == Scheme::PhaseDivision {
            for &split in &cfg.schemes.phase_split_grid {
                runs.push((Mask::new(s, Some(split)), dir.join(format!("T{split}"))));
            }
        } else {
            runs.push((Mask::new(s, None), dir));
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
    let f = |v: f64| (v + 0.0).to_string();
    format!(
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
    )
}

/// Keeps the header and the rows of episodes ≤ `done` (the ones the checkpoint covers).
fn truncate_train_csv(path: &Path, done: usize) -> Result<()> {
    let mut kept = String::from(TRAIN_HEADER);
    kept.push('\n');
    if let Ok(text) = std::fs::read_to_string(path) {
        for line in text.lines().skip(1) {
            let ep = line.split(',').nth(1).and_then(|e| e.parse::<usize>().ok());
            if matches!(ep, Some(e) if e <= done) {
                kept.push_str(line);
                kept.push('\n');
            }
        }
    }
    write_atomic(path, kept.as_bytes())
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
    let has_checkpoint = latest_checkpoint(dir).map(|p| p.is_dir()).unwrap_or(false);
    let csv_path = dir.join("train.csv");
    let mut trainer = if resume && has_checkpoint {
        let t = Trainer::resume(dir, cfg, mask)?;
        if let Some(s) = seed.filter(|&s| s != t.seed) {
            bail!(
                "{}: the run was started with --seed {}, not {s}; leave --seed out to resume it",
                dir.display(),
                t.seed
            );
        }
        if episodes.is_some_and(|e| e != t.total_episodes) {
            bail!(
                "{}: the run was started for {} episodes; resume it with --episodes {} (or leave --episodes out)",
                dir.display(),
                t.total_episodes,
                t.total_episodes
            );
        }
        truncate_train_csv(&csv_path, t.episodes_done)?;
        eprintln!(
            "{label}: resuming after episode {} of {}",
            t.episodes_done, t.total_episodes
        );
        t
    } else {
        if has_checkpoint {
            bail!("{}: already holds a training run; pass --resume to continue it or choose another --out", dir.display());
        }
        if resume {
            eprintln!(
                "{label}: no checkpoint in {}, starting from scratch",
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
    if trainer.episodes_done >= trainer.total_episodes {
        eprintln!(
            "{label}: already complete ({} episodes)",
            trainer.total_episodes
        );
        return Ok(());
    }
    let mut csv = OpenOptions::new()
        .append(true)
        .open(&csv_path)
        .with_context(|| format!("{}: cannot open for appending", csv_path.display()))?;
    let started = Instant::now();
    let progress = Progress::new(trainer.total_episodes as u64, "ep");
    progress.set_prefix(label.clone());
    progress.update(trainer.episodes_done as u64, "");
    let mut recent: VecDeque<f64> = VecDeque::new();
    let every = cfg.train.checkpoint_every.max(1);
    while trainer.episodes_done < trainer.total_episodes {
        let row = trainer
            .train_episode()
            .with_context(|| match latest_checkpoint(dir) {
                Ok(p) if p.is_dir() => {
                    format!("{label}: last good checkpoint kept in {}", p.display())
                }
                _ => format!("{label}: no checkpoint had been written yet"),
            })?;
        let elapsed = trainer.elapsed_before_s + started.elapsed().as_secs_f64();
        writeln!(csv, "{}", fmt_row(mask.scheme.name(), &row, elapsed))?;
        csv.flush()?;
        recent.push_back(row.c_total);
        if recent.len() > 20 {
            recent.pop_front();
        }
        let avg = recent.iter().sum::<f64>() / recent.len() as f64;
        progress.update(
            trainer.episodes_done as u64,
            &format!(
                "C_total {:.1} avg20 {:.1} α {:.3} ε {:.3}",
                row.c_total, avg, row.alpha, row.epsilon
            ),
        );
        if trainer.episodes_done % every == 0 || trainer.episodes_done == trainer.total_episodes {
            trainer.save_checkpoint(dir, elapsed)?;
        }
    }
    progress.finish();
    Ok(())
}
