//! Output files of MODEL.md §14. Every file is written as `NAME.partial` and renamed to
//! `NAME` only when the run completes, so an interrupted run never leaves a truncated file
//! that looks complete. Floats use Rust's shortest round-trip `Display`; indices are 1-based.

use crate::env::{EpisodeSummary, SlotRecord};
use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub const EPISODES_HEADER: &[&str] = &[
    "scheme",
    "seed",
    "episode",
    "c_total",
    "wn_min_data",
    "wn_cmin_met",
    "uav_min_end_battery_j",
    "uav_battery_ok",
    "safety_violations",
];
pub const SLOTS_HEADER: &[&str] = &["scheme", "episode", "slot", "c_total_cum", "inodes"];
pub const WN_TRACE_HEADER: &[&str] = &[
    "scheme",
    "episode",
    "slot",
    "wn",
    "node_type",
    "battery_j",
    "harvested_j",
    "data",
    "hoe",
];
pub const UAV_TRACE_HEADER: &[&str] = &[
    "scheme",
    "episode",
    "slot",
    "uav",
    "x",
    "y",
    "speed",
    "wet",
    "battery_j",
    "energy_j",
    "b_wet",
    "b_wdc",
    "b_es",
    "b_sd",
    "reward",
];
pub const SCHEDULE_HEADER: &[&str] = &[
    "scheme",
    "episode",
    "slot",
    "subslot",
    "uav",
    "wn",
    "sinr",
    "data",
    "dqn_reward",
];

/// A CSV file written under a `.partial` name until [`AtomicCsv::finish`].
pub struct AtomicCsv {
    final_path: PathBuf,
    partial_path: PathBuf,
    file: BufWriter<File>,
}

impl AtomicCsv {
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let partial_path = partial_name(path);
        let file = File::create(&partial_path)
            .with_context(|| format!("{}: cannot create", partial_path.display()))?;
        let mut csv = AtomicCsv {
            final_path: path.to_path_buf(),
            partial_path,
            file: BufWriter::new(file),
        };
        let mut head = csv::Writer::from_writer(Vec::new());
        head.write_record(header)?;
        csv.append(
            &head
                .into_inner()
                .map_err(|e| anyhow::anyhow!("{}", e.error()))?,
        )?;
        Ok(csv)
    }

    /// Appends already formatted CSV rows.
    pub fn append(&mut self, rows: &[u8]) -> Result<()> {
        self.file
            .write_all(rows)
            .with_context(|| format!("{}: write failed", self.partial_path.display()))
    }

    /// Flushes, syncs and renames to the final name.
    pub fn finish(self) -> Result<()> {
        let file = self.file.into_inner().map_err(|e| {
            anyhow::anyhow!(
                "{}: flush failed: {}",
                self.partial_path.display(),
                e.error()
            )
        })?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&self.partial_path, &self.final_path)
            .with_context(|| format!("{}: cannot rename into place", self.final_path.display()))
    }
}

fn partial_name(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// Writes `contents` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = partial_name(path);
    {
        let mut f =
            File::create(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?;
        f.write_all(contents)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("{}: cannot rename into place", path.display()))
}

/// Creates the output folder (and parents).
pub fn create_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create output folder", dir.display()))
}

/// Shortest round-trip decimal of `v`, with `-0` written as `0`.
fn f(v: f64) -> String {
    (v + 0.0).to_string()
}

fn b(v: bool) -> &'static str {
    if v {
        "1"
    } else {
        "0"
    }
}

/// The rows one episode adds to the five files, formatted in memory, so that episodes can
/// be played on worker threads and written in episode order.
pub struct EpisodeRows {
    episodes: csv::Writer<Vec<u8>>,
    slots: csv::Writer<Vec<u8>>,
    wn_trace: csv::Writer<Vec<u8>>,
    uav_trace: csv::Writer<Vec<u8>>,
    schedule: csv::Writer<Vec<u8>>,
}

impl Default for EpisodeRows {
    fn default() -> Self {
        Self::new()
    }
}

fn bytes(w: csv::Writer<Vec<u8>>) -> Result<Vec<u8>> {
    w.into_inner().map_err(|e| anyhow::anyhow!("{}", e.error()))
}

/// The five per-run CSV files of `simulate` and `eval`.
pub struct RunWriter {
    episodes: AtomicCsv,
    slots: AtomicCsv,
    wn_trace: AtomicCsv,
    uav_trace: AtomicCsv,
    schedule: AtomicCsv,
}

impl EpisodeRows {
    pub fn new() -> Self {
        let w = || csv::Writer::from_writer(Vec::new());
        Self {
            episodes: w(),
            slots: w(),
            wn_trace: w(),
            uav_trace: w(),
            schedule: w(),
        }
    }

    /// Rows of `slots.csv`, `wn_trace.csv`, `uav_trace.csv` and `schedule.csv` for one slot.
    pub fn write_slot(&mut self, scheme: &str, episode: usize, rec: &SlotRecord) -> Result<()> {
        let (ep, t) = (episode.to_string(), rec.slot.to_string());
        let inodes = rec.wn_is_inode.iter().filter(|&&i| i).count();
        self.slots
            .write_record([scheme, &ep, &t, &f(rec.c_total_cum), &inodes.to_string()])?;
        for w in 0..rec.wn_is_inode.len() {
            self.wn_trace.write_record([
                scheme,
                &ep,
                &t,
                &(w + 1).to_string(),
                b(rec.wn_is_inode[w]),
                &f(rec.wn_battery_j[w]),
                &f(rec.wn_harvested_j[w]),
                &f(rec.wn_data[w]),
                &rec.wn_hoe[w].to_string(),
            ])?;
        }
        let uavs = rec.uav_xy.len();
        for u in 0..uavs {
            let parts = &rec.parts[u];
            self.uav_trace.write_record([
                scheme,
                &ep,
                &t,
                &(u + 1).to_string(),
                &f(rec.uav_xy[u][0]),
                &f(rec.uav_xy[u][1]),
                &f(rec.uav_speed[u]),
                b(rec.uav_wet[u]),
                &f(rec.uav_battery_j[u]),
                &f(rec.uav_energy_j[u]),
                &f(parts.b_wet),
                &f(parts.b_wdc),
                &f(parts.b_es),
                &f(parts.b_sd),
                &f(rec.reward[u]),
            ])?;
        }
        for (i, e) in rec.schedule.iter().enumerate() {
            self.schedule.write_record([
                scheme,
                &ep,
                &t,
                &(i / uavs + 1).to_string(),
                &(i % uavs + 1).to_string(),
                &e.wn.map_or(0, |w| w + 1).to_string(),
                &f(e.sinr),
                &f(e.data),
                &f(e.dqn_reward),
            ])?;
        }
        Ok(())
    }

    /// One row of `episodes.csv`.
    pub fn write_episode(
        &mut self,
        scheme: &str,
        seed: u64,
        episode: usize,
        s: &EpisodeSummary,
    ) -> Result<()> {
        Ok(self.episodes.write_record([
            scheme,
            &seed.to_string(),
            &episode.to_string(),
            &f(s.c_total),
            &f(s.wn_min_data),
            &s.wn_cmin_met.to_string(),
            &f(s.uav_min_end_battery_j),
            b(s.uav_battery_ok),
            &s.safety_violations.to_string(),
        ])?)
    }
}

impl RunWriter {
    pub fn create(dir: &Path) -> Result<Self> {
        create_out_dir(dir)?;
        Ok(Self {
            episodes: AtomicCsv::create(&dir.join("episodes.csv"), EPISODES_HEADER)?,
            slots: AtomicCsv::create(&dir.join("slots.csv"), SLOTS_HEADER)?,
            wn_trace: AtomicCsv::create(&dir.join("wn_trace.csv"), WN_TRACE_HEADER)?,
            uav_trace: AtomicCsv::create(&dir.join("uav_trace.csv"), UAV_TRACE_HEADER)?,
            schedule: AtomicCsv::create(&dir.join("schedule.csv"), SCHEDULE_HEADER)?,
        })
    }

    /// Appends one episode's rows to every file.
    pub fn append(&mut self, rows: EpisodeRows) -> Result<()> {
        self.episodes.append(&bytes(rows.episodes)?)?;
        self.slots.append(&bytes(rows.slots)?)?;
        self.wn_trace.append(&bytes(rows.wn_trace)?)?;
        self.uav_trace.append(&bytes(rows.uav_trace)?)?;
        self.schedule.append(&bytes(rows.schedule)?)
    }

    /// Completes every file (renames them into place).
    pub fn finish(self) -> Result<()> {
        self.slots.finish()?;
        self.wn_trace.finish()?;
        self.uav_trace.finish()?;
        self.schedule.finish()?;
        self.episodes.finish()
    }
}
