//! Output files of MODEL.md §14. Every file is written as `NAME.partial` and renamed to
//! `NAME` only once every file of the run is complete and synced, so a failed or
//! interrupted run never leaves a file that looks complete. Floats use Rust's shortest round-trip `Display`; indices are 1-based.

use crate::env::{EpisodeSummary, SlotRecord};
use anyhow::{bail, Context, Result};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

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

/// What the test hook `MAHDRL_FAIL_WRITES_AFTER_BYTES=N` leaves to write: every file of the
/// output layer then fails with "no space left on device" once N bytes in all are written.
fn write_budget() -> Option<&'static AtomicU64> {
    static BUDGET: OnceLock<Option<AtomicU64>> = OnceLock::new();
    BUDGET
        .get_or_init(|| {
            std::env::var("MAHDRL_FAIL_WRITES_AFTER_BYTES")
                .ok()
                .and_then(|v| v.parse().ok())
                .map(AtomicU64::new)
        })
        .as_ref()
}

/// How many of `len` bytes may be written now.
fn take_budget(len: usize) -> io::Result<usize> {
    let Some(budget) = write_budget() else {
        return Ok(len);
    };
    let mut left = budget.load(Ordering::Relaxed);
    loop {
        if left == 0 && len > 0 {
            return Err(io::Error::new(
                io::ErrorKind::StorageFull,
                "no space left on device (MAHDRL_FAIL_WRITES_AFTER_BYTES)",
            ));
        }
        let n = (len as u64).min(left);
        match budget.compare_exchange(left, left - n, Ordering::Relaxed, Ordering::Relaxed) {
            Ok(_) => return Ok(n as usize),
            Err(now) => left = now,
        }
    }
}

/// A file of the output layer.
struct OutFile(File);

impl Write for OutFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = take_budget(buf.len())?;
        self.0.write_all(&buf[..n])?;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}

/// A file complete and synced under its `.partial` name, waiting for [`commit`].
pub struct Staged {
    partial_path: PathBuf,
    final_path: PathBuf,
}

/// Renames staged files into place in the given order, then syncs their folders.
pub fn commit(files: Vec<Staged>) -> Result<()> {
    for f in &files {
        std::fs::rename(&f.partial_path, &f.final_path)
            .with_context(|| format!("{}: cannot rename into place", f.final_path.display()))?;
    }
    let mut dirs: Vec<&Path> = Vec::new();
    for f in &files {
        let dir = match f.final_path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dirs.contains(&dir) {
            dirs.push(dir);
        }
    }
    for dir in dirs {
        File::open(dir)
            .and_then(|d| d.sync_all())
            .with_context(|| format!("{}: cannot sync folder", dir.display()))?;
    }
    Ok(())
}

/// A CSV file written under a `.partial` name until [`commit`].
pub struct AtomicCsv {
    final_path: PathBuf,
    partial_path: PathBuf,
    file: BufWriter<OutFile>,
}

impl AtomicCsv {
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let partial_path = partial_name(path);
        let file = File::create(&partial_path)
            .with_context(|| format!("{}: cannot create", partial_path.display()))?;
        let mut csv = AtomicCsv {
            final_path: path.to_path_buf(),
            partial_path,
            file: BufWriter::new(OutFile(file)),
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

    /// Flushes and syncs the `.partial` file; [`commit`] renames it.
    pub fn stage(self) -> Result<Staged> {
        let file = self.file.into_inner().map_err(|e| {
            anyhow::anyhow!(
                "{}: flush failed: {}",
                self.partial_path.display(),
                e.error()
            )
        })?;
        file.0
            .sync_all()
            .with_context(|| format!("{}: sync failed", self.partial_path.display()))?;
        Ok(Staged {
            partial_path: self.partial_path,
            final_path: self.final_path,
        })
    }
}

fn partial_name(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// Writes and syncs `contents` as `path.partial`; [`commit`] renames it to `path`.
pub fn stage_file(path: &Path, contents: &[u8]) -> Result<Staged> {
    let tmp = partial_name(path);
    let mut f =
        OutFile(File::create(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?);
    f.write_all(contents)
        .and_then(|()| f.0.sync_all())
        .with_context(|| format!("{}: write failed", tmp.display()))?;
    Ok(Staged {
        partial_path: tmp,
        final_path: path.to_path_buf(),
    })
}

/// Writes `contents` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let staged = stage_file(path, contents)?;
    std::fs::rename(&staged.partial_path, path)
        .with_context(|| format!("{}: cannot rename into place", path.display()))
}

/// Creates the output folder (and parents).
pub fn create_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create output folder", dir.display()))
}

/// The files and folders a run writes into its output folder (each file also under a
/// `.partial` name while it is written).
pub const RUN_FILES: &[&str] = &[
    "config.toml",
    "episodes.csv",
    "slots.csv",
    "wn_trace.csv",
    "uav_trace.csv",
    "schedule.csv",
    "eval.csv",
    "phase_split.csv",
    "train.csv",
    "validate.csv",
    "checkpoints",
    "best",
];

/// The entries of `dir` that a run wrote: [`RUN_FILES`] and their `.partial` names, in
/// that order (`config.toml` first).
pub fn run_files_in(dir: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for name in RUN_FILES {
        for n in [name.to_string(), format!("{name}.partial")] {
            if std::fs::symlink_metadata(dir.join(&n)).is_ok() {
                found.push(n);
            }
        }
    }
    found
}

/// Refuses a folder that holds another run's files (see [`run_files_in`]).
pub fn check_out_dir(dir: &Path) -> Result<()> {
    let found = run_files_in(dir);
    if !found.is_empty() {
        bail!(
            "{}: already holds the files of another run ({}); pass --force to replace them or choose another --out",
            dir.display(),
            list_names(&found)
        );
    }
    Ok(())
}

/// Creates `dir` for a new run. A folder that holds another run's files is refused
/// ([`check_out_dir`]), unless `force`: then those files are deleted first (`config.toml`
/// first); other entries are left alone.
pub fn prepare_out_dir(dir: &Path, force: bool) -> Result<()> {
    if !force {
        check_out_dir(dir)?;
    }
    for name in run_files_in(dir) {
        let path = dir.join(name);
        let is_dir = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir());
        let removed = if is_dir {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.with_context(|| format!("{}: cannot delete (--force)", path.display()))?;
    }
    create_out_dir(dir)
}

/// `a, b, c, d and 3 more`.
pub fn list_names(names: &[String]) -> String {
    const SHOWN: usize = 4;
    let mut s = names
        .iter()
        .take(SHOWN)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        s += &format!(" and {} more", names.len() - SHOWN);
    }
    s
}

/// A float as the project's CSV files write it: Rust's shortest round-trip form, `-0` as
/// `0`, NaN as `NaN`.
pub fn float_field(v: f64) -> String {
    (v + 0.0).to_string()
}

/// One CSV record (quoted where needed, with its line end) as bytes.
pub fn csv_row(fields: &[String]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(fields)?;
    w.into_inner().map_err(|e| anyhow::anyhow!("{}", e.error()))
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

/// The files of a `simulate` or `eval` run: `config.toml` and the five CSV files, plus
/// any written at the end ([`RunWriter::finish`]). Nothing gets its final name before every
/// file is complete and synced.
pub struct RunWriter {
    dir: PathBuf,
    config: Staged,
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
        self.slots.write_record([
            scheme,
            &ep,
            &t,
            &float_field(rec.c_total_cum),
            &inodes.to_string(),
        ])?;
        for w in 0..rec.wn_is_inode.len() {
            self.wn_trace.write_record([
                scheme,
                &ep,
                &t,
                &(w + 1).to_string(),
                b(rec.wn_is_inode[w]),
                &float_field(rec.wn_battery_j[w]),
                &float_field(rec.wn_harvested_j[w]),
                &float_field(rec.wn_data[w]),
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
                &float_field(rec.uav_xy[u][0]),
                &float_field(rec.uav_xy[u][1]),
                &float_field(rec.uav_speed[u]),
                b(rec.uav_wet[u]),
                &float_field(rec.uav_battery_j[u]),
                &float_field(rec.uav_energy_j[u]),
                &float_field(parts.b_wet),
                &float_field(parts.b_wdc),
                &float_field(parts.b_es),
                &float_field(parts.b_sd),
                &float_field(rec.reward[u]),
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
                &float_field(e.sinr),
                &float_field(e.data),
                &float_field(e.dqn_reward),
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
            &float_field(s.c_total),
            &float_field(s.wn_min_data),
            &s.wn_cmin_met.to_string(),
            &float_field(s.uav_min_end_battery_j),
            b(s.uav_battery_ok),
            &s.safety_violations.to_string(),
        ])?)
    }
}

impl RunWriter {
    /// Starts the `.partial` files in `dir` (which must exist), `config.toml` with `config`.
    pub fn create(dir: &Path, config: &str) -> Result<Self> {
        Ok(Self {
            dir: dir.to_path_buf(),
            config: stage_file(&dir.join("config.toml"), config.as_bytes())?,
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

    /// Writes the `extra` files (name in the folder, contents), flushes and syncs every
    /// file, and only then renames them all into place, `config.toml` last. After an error
    /// only `.partial` files are left.
    pub fn finish(self, extra: &[(&str, &[u8])]) -> Result<()> {
        let mut staged = vec![
            self.slots.stage()?,
            self.wn_trace.stage()?,
            self.uav_trace.stage()?,
            self.schedule.stage()?,
            self.episodes.stage()?,
        ];
        for (name, contents) in extra {
            staged.push(stage_file(&self.dir.join(name), contents)?);
        }
        staged.push(self.config);
        commit(staged)
    }
}
