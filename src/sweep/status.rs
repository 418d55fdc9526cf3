//! `mahdrl sweep status DIR`: the tasks by state, from the task folders and, where Slurm is
//! there and a job was submitted from DIR, `squeue`.

use super::manifest::{self, TaskRow};
use super::task::{self, State};
use crate::sweep::say;
use anyhow::Result;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// At most 20 names, then how many more.
pub fn list(names: &[String]) -> String {
    const SHOWN: usize = 20;
    let mut s = names
        .iter()
        .take(SHOWN)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        s.push_str(&format!(" … and {} more", names.len() - SHOWN));
    }
    s
}

/// Counts and lists of the tasks in each state.
#[derive(Debug, Default)]
pub struct Overview {
    pub total: usize,
    /// state label → task ids, in manifest order.
    pub by_state: BTreeMap<&'static str, Vec<String>>,
    /// Failed tasks: (id, reason).
    pub failures: Vec<(String, String)>,
    /// Slurm job state → array indices, when `squeue` answered.
    pub slurm: Option<BTreeMap<String, Vec<usize>>>,
}

impl Overview {
    pub fn count(&self, label: &str) -> usize {
        self.by_state.get(label).map_or(0, Vec::len)
    }
}

/// Reads every task's state (one manifest row at a time).
pub fn overview(dir: &Path) -> Result<Overview> {
    let meta = manifest::read_meta(dir)?;
    let mut rows = manifest::Rows::open(dir, &meta)?;
    let mut o = Overview::default();
    while let Some(row) = rows.next_row()? {
        o.total += 1;
        let s = task::state(dir, &row);
        if let State::Failed(why) = &s {
            o.failures.push((row.id.clone(), why.clone()));
        }
        o.by_state.entry(s.label()).or_default().push(row.id);
    }
    o.slurm = squeue(dir);
    Ok(o)
}

/// The recorded array job ids of `dir` (newest last).
pub fn array_jobs(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(super::slurm::jobs_path(dir))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.strip_prefix("array ").map(|j| j.trim().to_string()))
        .collect()
}

/// `squeue`'s state of every array task of the jobs recorded in `dir`, if Slurm is there.
fn squeue(dir: &Path) -> Option<BTreeMap<String, Vec<usize>>> {
    let jobs = array_jobs(dir);
    if jobs.is_empty() {
        return None;
    }
    let out = Command::new("squeue")
        .args([
            "-h",
            "-r",
            "-t",
            "all",
            "-o",
            "%i %T",
            "-j",
            &jobs.join(","),
        ])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let mut states: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut parts = line.split_whitespace();
        let (Some(id), Some(state)) = (parts.next(), parts.next()) else {
            continue;
        };
        if let Some(index) = id.split_once('_').and_then(|(_, i)| i.parse().ok()) {
            states.entry(state.to_string()).or_default().push(index);
        }
    }
    for v in states.values_mut() {
        v.sort_unstable();
    }
    Some(states)
}

/// Prints the overview.
pub fn run(dir: &Path) -> Result<()> {
    let o = overview(dir)?;
    say!(
        "{} tasks: {} done, {} running, {} failed, {} interrupted, {} not started{}",
        o.total,
        o.count("done"),
        o.count("running"),
        o.count("failed"),
        o.count("interrupted"),
        o.count("not started"),
        match o.count("stale") {
            0 => String::new(),
            n => format!(
                ", {n} stale (run with another configuration; `sweep run --force` redoes them)"
            ),
        }
    );
    for label in ["running", "interrupted", "not started", "stale"] {
        if let Some(ids) = o.by_state.get(label) {
            say!("{label}: {}", list(ids));
        }
    }
    for (id, why) in o.failures.iter().take(20) {
        let log = manifest::task_dir(dir, id).join("log.txt");
        say!("failed: {id}: {why} (log {})", log.display());
    }
    if o.failures.len() > 20 {
        say!("failed: … and {} more", o.failures.len() - 20);
    }
    if let Some(states) = &o.slurm {
        let jobs = array_jobs(dir);
        if states.is_empty() {
            say!("slurm: no task of job(s) {} in squeue", jobs.join(","));
        }
        for (state, indices) in states {
            let ids: Vec<String> = indices.iter().map(|&i| manifest::task_id(i)).collect();
            say!("slurm {state}: {} ({})", indices.len(), list(&ids));
        }
    }
    Ok(())
}

/// The unfinished tasks (not done) of `dir`, in manifest order.
pub fn unfinished(dir: &Path) -> Result<Vec<TaskRow>> {
    let meta = manifest::read_meta(dir)?;
    let mut rows = manifest::Rows::open(dir, &meta)?;
    let mut out = Vec::new();
    while let Some(row) = rows.next_row()? {
        if !matches!(task::state(dir, &row), State::Done(_)) {
            out.push(row);
        }
    }
    Ok(out)
}
