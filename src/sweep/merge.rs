//! `mahdrl sweep merge DIR`: every finished task into `DIR/summary.csv` (one row per task
//! and metric), and the statistics of [`crate::stats`] per scheme and sweep point over seeds
//! into `DIR/stats.csv` and `DIR/improvement.csv`. Tasks are read one at a time; only each
//! group's values are kept.

use super::experiment::EVAL_SEED;
use super::manifest::{self, SweepMeta, TaskRow};
use super::task::{self, State};
use crate::output::{commit, AtomicCsv};
use crate::output::{csv_row, float_field};
use crate::stats::{self, Aggregator, Bootstrap};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The metrics of a task: from its `eval/eval.csv` row, then its `done.json` times.
pub const METRICS: [&str; 6] = [
    "c_total_mean",
    "wn_cmin_met_mean",
    "uav_battery_ok_rate",
    "safety_violations_mean",
    "train_s",
    "eval_s",
];
const EVAL_METRICS: usize = 4;

/// What merge wrote.
#[derive(Debug)]
pub struct Merged {
    pub tasks: usize,
    pub missing: Vec<String>,
    pub summary: PathBuf,
    pub stats: PathBuf,
    pub improvement: PathBuf,
    pub plot: Option<PathBuf>,
    /// One line per scheme whose seeds gave identical metrics (README, "Sweeps").
    pub notes: Vec<String>,
}

/// Per scheme: sweep points seen with two or more seeds, and how many of those had the
/// same `c_total_mean` for every seed.
#[derive(Default)]
struct SameSeeds {
    /// (point and scheme, first value, seeds, all equal so far).
    groups: Vec<(Vec<String>, f64, usize, bool)>,
    index: std::collections::HashMap<Vec<String>, usize>,
}

impl SameSeeds {
    fn add(&mut self, key: Vec<String>, value: f64) {
        match self.index.get(&key) {
            Some(&i) => {
                let g = &mut self.groups[i];
                g.2 += 1;
                g.3 &= value.to_bits() == g.1.to_bits();
            }
            None => {
                self.index.insert(key.clone(), self.groups.len());
                self.groups.push((key, value, 1, true));
            }
        }
    }

    /// The notes, schemes in order of first appearance (the scheme is the key's last part).
    fn notes(&self) -> Vec<String> {
        let mut schemes: Vec<(String, usize, usize, usize)> = Vec::new();
        for (key, _, seeds, same) in &self.groups {
            if *seeds < 2 {
                continue;
            }
            let scheme = key.last().cloned().unwrap_or_default();
            let i = match schemes.iter().position(|s| s.0 == scheme) {
                Some(i) => i,
                None => {
                    schemes.push((scheme, 0, 0, 0));
                    schemes.len() - 1
                }
            };
            schemes[i].1 += 1;
            schemes[i].2 += usize::from(*same);
            schemes[i].3 = schemes[i].3.max(*seeds);
        }
        schemes
            .into_iter()
            .filter(|s| s.2 > 0)
            .map(|(scheme, points, same, seeds)| {
                let why = if super::is_learning(&scheme) {
                    String::new()
                } else {
                    format!(
                        ": {scheme} does not train and every task is evaluated on the same episodes (eval seed {EVAL_SEED}), so its seed changes nothing"
                    )
                };
                format!(
                    "{scheme}: at {same} of {points} sweep point(s) its seeds (up to {seeds}) give identical c_total_mean{why}; stats.csv's std there is 0 and its intervals have zero width; the spread over episodes is eval.csv's c_total_ci95"
                )
            })
            .collect()
    }
}

/// The eval metrics of `scheme` in `path` (its one row naming the scheme).
fn eval_metrics(path: &Path, scheme: &str) -> Result<[f64; EVAL_METRICS]> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let header = reader
        .headers()
        .with_context(|| format!("{}: cannot read the header", path.display()))?
        .clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column {name}", path.display()))
    };
    let scheme_col = col("scheme")?;
    let cols: Vec<usize> = METRICS[..EVAL_METRICS]
        .iter()
        .map(|m| col(m))
        .collect::<Result<_>>()?;
    for r in reader.records() {
        let r = r.with_context(|| format!("{}: malformed row", path.display()))?;
        if &r[scheme_col] == scheme {
            let mut out = [0.0; EVAL_METRICS];
            for (o, (&c, name)) in out.iter_mut().zip(cols.iter().zip(METRICS)) {
                *o = r[c].parse().with_context(|| {
                    format!("{}: {name} `{}` is not a number", path.display(), &r[c])
                })?;
            }
            return Ok(out);
        }
    }
    bail!("{}: no row of scheme {scheme}", path.display())
}

/// Merges the sweep in `dir`.
pub fn run(dir: &Path, bootstrap: Bootstrap) -> Result<Merged> {
    let meta = manifest::read_meta(dir)?;
    let summary_path = dir.join("summary.csv");
    let mut header: Vec<String> = ["id", "scheme", "seed"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    header.extend(meta.keys.iter().cloned());
    header.extend(["metric".to_string(), "value".to_string()]);
    let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut summary = AtomicCsv::create(&summary_path, &header_refs)?;
    let mut group_columns = meta.keys.clone();
    group_columns.push("scheme".to_string());
    let scheme_column = group_columns.len() - 1;
    let metrics: Vec<String> = METRICS.iter().map(|s| s.to_string()).collect();
    let mut agg = Aggregator::new(group_columns, metrics, scheme_column);
    let mut rows = manifest::Rows::open(dir, &meta)?;
    let (mut tasks, mut missing) = (0usize, Vec::new());
    let mut same_seeds = SameSeeds::default();
    while let Some(row) = rows.next_row()? {
        let State::Done(done) = task::state(dir, &row) else {
            missing.push(row.id.clone());
            continue;
        };
        let values = task_values(dir, &row, &done)?;
        for (metric, v) in METRICS.iter().zip(values) {
            let mut fields = vec![row.id.clone(), row.scheme.clone(), row.seed.to_string()];
            fields.extend(row.point.iter().cloned());
            fields.extend([metric.to_string(), float_field(v)]);
            summary.append(&csv_row(&fields)?)?;
        }
        let mut key: Vec<&str> = row.point.iter().map(String::as_str).collect();
        key.push(&row.scheme);
        agg.add(&key, "", &values);
        same_seeds.add(key.iter().map(|k| k.to_string()).collect(), values[0]);
        tasks += 1;
    }
    if tasks == 0 {
        bail!("{}: no finished task to merge (run `mahdrl sweep run` or `sweep slurm --submit` first)", dir.display());
    }
    let stats_path = dir.join("stats.csv");
    let improvement_path = dir.join("improvement.csv");
    let staged = vec![
        summary.stage()?,
        stats::write_summary(
            &stats_path,
            &agg.summary_header(),
            &agg.summary_rows(bootstrap),
        )?,
        stats::write_improvement(
            &improvement_path,
            &agg.improvement_header(),
            &agg.improvement_rows(bootstrap),
        )?,
    ];
    commit(staged)?;
    let plot = draw(dir, &meta)?;
    Ok(Merged {
        tasks,
        missing,
        summary: summary_path,
        stats: stats_path,
        improvement: improvement_path,
        plot,
        notes: same_seeds.notes(),
    })
}

fn task_values(dir: &Path, row: &TaskRow, done: &task::Done) -> Result<[f64; 6]> {
    let eval = manifest::task_dir(dir, &row.id)
        .join("eval")
        .join("eval.csv");
    let e = eval_metrics(&eval, &row.scheme)?;
    Ok([e[0], e[1], e[2], e[3], done.train_s, done.eval_s])
}

/// Draws the experiment's plot with `mahdrl plot` into `DIR/plot.png`.
fn draw(dir: &Path, meta: &SweepMeta) -> Result<Option<PathBuf>> {
    if meta.plot == "none" {
        return Ok(None);
    }
    let out = dir.join("plot.png");
    let exe = std::env::current_exe().context("cannot find the mahdrl binary")?;
    let mut cmd = Command::new(exe);
    cmd.args(["plot", &meta.plot]);
    let first_eval = || -> Result<PathBuf> {
        let mut rows = manifest::Rows::open(dir, meta)?;
        while let Some(row) = rows.next_row()? {
            if matches!(task::state(dir, &row), State::Done(_)) {
                return Ok(manifest::task_dir(dir, &row.id).join("eval"));
            }
        }
        bail!("no finished task")
    };
    match meta.plot.as_str() {
        "curves" => {
            cmd.arg("--input").arg(dir.join("tasks"));
        }
        "bars" | "slots" => {
            // Every finished task's eval folder: each holds its own scheme only.
            cmd.arg("--input");
            let mut rows = manifest::Rows::open(dir, meta)?;
            while let Some(row) = rows.next_row()? {
                if matches!(task::state(dir, &row), State::Done(_)) {
                    cmd.arg(manifest::task_dir(dir, &row.id).join("eval"));
                }
            }
        }
        "sweep" => {
            let sp = meta
                .plot_sweep
                .as_ref()
                .context("sweep.json: plot = \"sweep\" without plot_x; plan the sweep again")?;
            cmd.arg("--summary").arg(dir.join("stats.csv"));
            cmd.args(["--x", &sp.x, "--metric", &sp.metric]);
            if let Some(series) = &sp.series {
                cmd.args(["--series", series]);
            }
        }
        _ => {
            cmd.arg("--input").arg(first_eval()?);
        }
    }
    cmd.arg("--out").arg(&out);
    let o = cmd.output().context("cannot run mahdrl plot")?;
    if !o.status.success() {
        bail!(
            "mahdrl plot {} failed: {}",
            meta.plot,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    Ok(Some(out))
}
