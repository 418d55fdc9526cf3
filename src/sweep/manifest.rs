//! A planned sweep on disk: `DIR/sweep.json` (what was planned), `DIR/manifest.csv` (one row
//! per task: `index,id,scheme,seed,<swept keys…>,hash`), read row by row.

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `DIR/sweep.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepMeta {
    /// The experiment file, absolute.
    pub experiment: String,
    pub budget: String,
    pub train_episodes: usize,
    pub eval_episodes: usize,
    pub eval_seed: u64,
    /// The swept keys, the manifest's columns between `seed` and `hash`.
    pub keys: Vec<String>,
    pub plot: String,
    /// What `plot = "sweep"` draws.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plot_sweep: Option<super::experiment::SweepPlot>,
    pub tasks: usize,
}

/// One manifest row.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRow {
    /// 0-based: the Slurm array index.
    pub index: usize,
    pub id: String,
    pub scheme: String,
    pub seed: u64,
    /// The swept keys' values (as [`SweepMeta::keys`]).
    pub point: Vec<String>,
    pub hash: String,
}

/// The folder name of task `index`.
pub fn task_id(index: usize) -> String {
    format!("{index:05}")
}

pub fn manifest_path(dir: &Path) -> PathBuf {
    dir.join("manifest.csv")
}

pub fn meta_path(dir: &Path) -> PathBuf {
    dir.join("sweep.json")
}

/// `DIR/tasks/<id>`.
pub fn task_dir(dir: &Path, id: &str) -> PathBuf {
    dir.join("tasks").join(id)
}

/// The manifest's header for these swept keys.
pub fn header(keys: &[String]) -> Vec<String> {
    let mut h: Vec<String> = ["index", "id", "scheme", "seed"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(keys.iter().cloned());
    h.push("hash".to_string());
    h
}

impl TaskRow {
    pub fn fields(&self) -> Vec<String> {
        let mut f = vec![
            self.index.to_string(),
            self.id.clone(),
            self.scheme.clone(),
            self.seed.to_string(),
        ];
        f.extend(self.point.iter().cloned());
        f.push(self.hash.clone());
        f
    }
}

/// Reads `DIR/sweep.json`.
pub fn read_meta(dir: &Path) -> Result<SweepMeta> {
    let path = meta_path(dir);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: cannot read; is {} a folder written by `mahdrl sweep plan`?",
            path.display(),
            dir.display()
        )
    })?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a sweep description", path.display()))
}

/// Streams the rows of `DIR/manifest.csv`, checking them against `meta`.
pub struct Rows {
    path: PathBuf,
    reader: csv::Reader<std::io::BufReader<std::fs::File>>,
    record: csv::StringRecord,
    keys: usize,
    next_index: usize,
}

impl Rows {
    pub fn open(dir: &Path, meta: &SweepMeta) -> Result<Rows> {
        let path = manifest_path(dir);
        let file = std::fs::File::open(&path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        let mut reader = csv::Reader::from_reader(std::io::BufReader::new(file));
        let got: Vec<String> = reader
            .headers()
            .with_context(|| format!("{}: cannot read the header", path.display()))?
            .iter()
            .map(String::from)
            .collect();
        if got != header(&meta.keys) {
            bail!(
                "{}: header `{}` does not match sweep.json (expected `{}`)",
                path.display(),
                got.join(","),
                header(&meta.keys).join(",")
            );
        }
        Ok(Rows {
            path,
            reader,
            record: csv::StringRecord::new(),
            keys: meta.keys.len(),
            next_index: 0,
        })
    }

    /// The next row, or `None` at the end.
    pub fn next_row(&mut self) -> Result<Option<TaskRow>> {
        let path = &self.path;
        if !self
            .reader
            .read_record(&mut self.record)
            .with_context(|| format!("{}: malformed row", path.display()))?
        {
            return Ok(None);
        }
        let r = &self.record;
        let line = r.position().map_or(0, |p| p.line());
        let bad = |what: &str| anyhow::anyhow!("{}:{line}: {what}", path.display());
        let index: usize = r[0].parse().map_err(|_| bad("index is not an integer"))?;
        if index != self.next_index {
            return Err(bad(&format!(
                "index {index} where {} was expected",
                self.next_index
            )));
        }
        self.next_index += 1;
        Ok(Some(TaskRow {
            index,
            id: r[1].to_string(),
            scheme: r[2].to_string(),
            seed: r[3].parse().map_err(|_| bad("seed is not an integer"))?,
            point: (0..self.keys).map(|k| r[4 + k].to_string()).collect(),
            hash: r[4 + self.keys].to_string(),
        }))
    }
}

/// Row `index` of the manifest (read up to it).
pub fn row(dir: &Path, meta: &SweepMeta, index: usize) -> Result<TaskRow> {
    let mut rows = Rows::open(dir, meta)?;
    while let Some(r) = rows.next_row()? {
        if r.index == index {
            return Ok(r);
        }
    }
    bail!(
        "{}: no task {index} (the sweep has {} tasks, 0..{})",
        manifest_path(dir).display(),
        meta.tasks,
        meta.tasks.saturating_sub(1)
    )
}
