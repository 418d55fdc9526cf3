//! `mahdrl stats`: the statistics of [`crate::stats`] for any tidy CSV, streamed row by row.

use crate::output::{commit, create_out_dir};
use crate::stats::{self, Aggregator, Bootstrap};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct StatsArgs {
    /// Tidy CSV with a header line; lines repeating the header (left by concatenating files)
    /// are skipped.
    #[arg(long, value_name = "FILE")]
    pub input: PathBuf,
    /// Column(s) to summarise, comma-separated; each gives rows with `metric` = its name.
    #[arg(
        long,
        value_name = "COL[,COL…]",
        value_delimiter = ',',
        required = true
    )]
    pub value: Vec<String>,
    /// Column(s) whose values form a group (e.g. scheme,uavs); one summary row per group.
    #[arg(
        long,
        value_name = "COL[,COL…]",
        value_delimiter = ',',
        required = true
    )]
    pub group: Vec<String>,
    /// Column of the task (stratum): the bootstrap resamples within each task, and the
    /// probability of improvement is averaged over tasks (default: one task).
    #[arg(long, value_name = "COL")]
    pub task: Option<String>,
    /// The --group column whose values are compared in improvement.csv (default: `scheme`
    /// if it is a --group column, else the first --group column).
    #[arg(long, value_name = "COL")]
    pub scheme: Option<String>,
    /// Bootstrap resamples.
    #[arg(long, value_name = "N", default_value_t = stats::DEFAULT_RESAMPLES, value_parser = parse_resamples)]
    pub bootstrap: usize,
    /// Seed of the bootstrap (same seed, same intervals).
    #[arg(long, value_name = "N", default_value_t = stats::DEFAULT_SEED)]
    pub seed: u64,
    /// Output folder (summary.csv, improvement.csv; replaced if present).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// A `--bootstrap` value: a positive integer.
fn parse_resamples(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err("the number of resamples must be a positive integer".to_string()),
    }
}

/// Where each named column sits in the input.
struct Columns {
    group: Vec<usize>,
    value: Vec<usize>,
    task: Option<usize>,
    scheme: usize,
}

/// Checks the column names of the command line against each other.
fn check_names(args: &StatsArgs) -> Result<usize> {
    let mut seen: Vec<(&str, &str)> = Vec::new();
    let named = args
        .group
        .iter()
        .map(|c| ("--group", c))
        .chain(args.value.iter().map(|c| ("--value", c)))
        .chain(args.task.iter().map(|c| ("--task", c)));
    for (opt, col) in named {
        if col.is_empty() {
            bail!("{opt}: empty column name");
        }
        if let Some((other, _)) = seen.iter().find(|(_, c)| c == col) {
            bail!("column '{col}' is named by both {other} and {opt}");
        }
        seen.push((opt, col));
    }
    match &args.scheme {
        Some(s) => args.group.iter().position(|g| g == s).with_context(|| {
            format!(
                "--scheme {s}: must be one of the --group columns ({})",
                args.group.join(", ")
            )
        }),
        None => Ok(args.group.iter().position(|g| g == "scheme").unwrap_or(0)),
    }
}

fn locate(path: &Path, header: &csv::StringRecord, args: &StatsArgs) -> Result<Vec<usize>> {
    let find = |col: &str, opt: &str| -> Result<usize> {
        let mut at = header.iter().enumerate().filter(|(_, h)| *h == col);
        match (at.next(), at.next()) {
            (Some((i, _)), None) => Ok(i),
            (Some(_), Some(_)) => bail!(
                "{}: column '{col}' ({opt}) appears more than once in the header",
                path.display()
            ),
            _ => bail!(
                "{}: no column '{col}' ({opt}); the header has {}",
                path.display(),
                header.iter().collect::<Vec<_>>().join(", ")
            ),
        }
    };
    let mut idx = Vec::new();
    for c in &args.group {
        idx.push(find(c, "--group")?);
    }
    for c in &args.value {
        idx.push(find(c, "--value")?);
    }
    if let Some(t) = &args.task {
        idx.push(find(t, "--task")?);
    }
    Ok(idx)
}

/// One line naming the file and line of a malformed CSV record.
fn csv_error(path: &Path, e: csv::Error) -> anyhow::Error {
    let line = |pos: &Option<csv::Position>| pos.as_ref().map_or(0, |p| p.line());
    match e.kind() {
        csv::ErrorKind::UnequalLengths {
            pos,
            expected_len,
            len,
        } => anyhow::anyhow!(
            "{}:{}: {len} fields where the header has {expected_len}",
            path.display(),
            line(pos)
        ),
        csv::ErrorKind::Utf8 { pos, .. } => {
            anyhow::anyhow!("{}:{}: not valid UTF-8", path.display(), line(pos))
        }
        csv::ErrorKind::Io(err) => anyhow::anyhow!("{}: read failed: {err}", path.display()),
        _ => anyhow::anyhow!("{}: malformed CSV: {e}", path.display()),
    }
}

/// Reads `args.input` row by row into an [`Aggregator`].
fn read(args: &StatsArgs, scheme: usize) -> Result<Aggregator> {
    let path = &args.input;
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut reader = csv::ReaderBuilder::new().from_reader(std::io::BufReader::new(file));
    let header = reader.headers().map_err(|e| csv_error(path, e))?.clone();
    if header.is_empty() || (header.len() == 1 && header[0].is_empty()) {
        bail!("{}: empty file (no header line)", path.display());
    }
    let idx = locate(path, &header, args)?;
    let cols = Columns {
        group: idx[..args.group.len()].to_vec(),
        value: idx[args.group.len()..args.group.len() + args.value.len()].to_vec(),
        task: args.task.as_ref().map(|_| idx[idx.len() - 1]),
        scheme,
    };
    let mut agg = Aggregator::new(args.group.clone(), args.value.clone(), cols.scheme);
    let mut record = csv::StringRecord::new();
    let mut values = vec![0.0; cols.value.len()];
    let mut rows = 0usize;
    while reader
        .read_record(&mut record)
        .map_err(|e| csv_error(path, e))?
    {
        if record == header {
            continue;
        }
        let line = record.position().map_or(0, |p| p.line());
        for (v, (&i, name)) in values.iter_mut().zip(cols.value.iter().zip(&args.value)) {
            let text = &record[i];
            *v = match text.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                Ok(_) => bail!(
                    "{}:{line}: column '{name}': '{text}' is not a finite number",
                    path.display()
                ),
                Err(_) => bail!(
                    "{}:{line}: column '{name}': '{text}' is not a number",
                    path.display()
                ),
            };
        }
        let key: Vec<&str> = cols.group.iter().map(|&i| &record[i]).collect();
        let task = cols.task.map_or("", |i| &record[i]);
        agg.add(&key, task, &values);
        rows += 1;
    }
    if rows == 0 {
        bail!("{}: no data rows below the header", path.display());
    }
    Ok(agg)
}

/// Runs `mahdrl stats`.
pub fn run(args: &StatsArgs) -> Result<()> {
    let scheme = check_names(args)?;
    let agg = read(args, scheme)?;
    let bootstrap = Bootstrap {
        resamples: args.bootstrap,
        seed: args.seed,
    };
    let summary = agg.summary_rows(bootstrap);
    let improvement = agg.improvement_rows(bootstrap);
    for r in improvement.iter().filter(|r| r.tasks_unmatched > 0) {
        let at = if r.others.is_empty() {
            String::new()
        } else {
            format!(" at {}", r.others.join(","))
        };
        eprintln!(
            "warning: {} vs {}{at} ({}): {} task(s) only one of them has are left out ({} compared)",
            r.scheme_x, r.scheme_y, r.metric, r.tasks_unmatched, r.tasks_compared
        );
    }
    create_out_dir(&args.out)?;
    let summary_path = args.out.join("summary.csv");
    let improvement_path = args.out.join("improvement.csv");
    let staged = vec![
        stats::write_summary(&summary_path, &agg.summary_header(), &summary)?,
        stats::write_improvement(&improvement_path, &agg.improvement_header(), &improvement)?,
    ];
    commit(staged)?;
    eprintln!(
        "wrote {} ({} rows: {} groups × {} metrics) and {} ({} rows)",
        summary_path.display(),
        summary.len(),
        agg.groups(),
        args.value.len(),
        improvement_path.display(),
        improvement.len()
    );
    Ok(())
}
