//! Readers of the run files into the series the figures draw. Every reader streams its CSV
//! rows: memory grows with the schemes × episodes (or slots) of a figure, not with its rows
//! or runs.

use super::Welford;
use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};

mod sweep;
#[cfg(test)]
mod tests;
mod traces;

pub use sweep::{read_sweep, SweepLines};
pub use traces::{read_nodes, read_trajectories};

/// One point of a line with its 95 % band.
#[derive(Debug, Clone, PartialEq)]
pub struct BandPoint {
    pub x: f64,
    pub mean: f64,
    /// Half-width of the 95 % Student-t interval of the mean; `None` below two samples.
    pub half: Option<f64>,
    /// Samples (seeds or episodes) behind the point.
    pub n: usize,
}

/// A line per scheme with its band.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSeries {
    pub name: String,
    /// Samples of the scheme (seeds for learning curves, episodes for slot curves).
    pub samples: usize,
    pub points: Vec<BandPoint>,
}

/// Learning curves (Fig. 4): per scheme, the mean across seeds of each run's rolling mean.
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    pub column: String,
    pub window: usize,
    /// What the curves are of: the training episodes or the validations.
    pub source: CurveSource,
    pub series: Vec<BandSeries>,
}

/// The file of a run that learning curves are read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CurveSource {
    /// `train.csv`: one point per training episode (episodes 1, 2, … in order).
    Train,
    /// `validate.csv` (`train.validate_every`): one point per validation, at the training
    /// episodes it followed; the scheme is the one of the run's `train.csv`.
    Validate,
}

impl CurveSource {
    /// The file's name in a run folder.
    pub fn file(self) -> &'static str {
        match self {
            CurveSource::Train => "train.csv",
            CurveSource::Validate => "validate.csv",
        }
    }
}

/// C_total accumulated over the slots of the test stage (Fig. 5), mean over episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct SlotCurves {
    pub series: Vec<BandSeries>,
    /// The slots.csv files pooled.
    pub inputs: usize,
}

/// One bar: a scheme's mean C_total with its 95 % interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Bar {
    pub name: String,
    pub mean: f64,
    /// Half-width of the whisker; `None` where there is no interval.
    pub half: Option<f64>,
    /// `eval.csv` rows behind the bar: one → its own `c_total_ci95` (over episodes); more →
    /// the t interval of their `c_total_mean` across rows.
    pub rows: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Bars {
    pub bars: Vec<Bar>,
}

/// One UAV's path over an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct UavPath {
    pub uav: usize,
    /// q_u[t] for t = 1..T (m).
    pub points: Vec<(f64, f64)>,
    /// q_u[t] of the slots with WET on.
    pub wet: Vec<(f64, f64)>,
}

/// UAV trajectories of one episode (Fig. 8).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories {
    pub scheme: String,
    pub episode: usize,
    pub area_m: [f64; 2],
    pub wn_positions: Vec<[f64; 2]>,
    pub uavs: Vec<UavPath>,
}

/// One WN over an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeTrace {
    pub wn: usize,
    pub slots: Vec<usize>,
    /// F_w[t]: true for an I-node.
    pub inode: Vec<bool>,
    /// B_w[t] at the start of the slot (J).
    pub battery_j: Vec<f64>,
}

/// WN types and batteries of one episode (Fig. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeTraces {
    pub scheme: String,
    pub episode: usize,
    pub wns: Vec<NodeTrace>,
}

/// A CSV file read row by row, its columns looked up by name.
struct Table {
    path: PathBuf,
    reader: csv::Reader<File>,
    header: csv::StringRecord,
}

/// One row of a [`Table`].
struct Row<'a> {
    table: &'a Table,
    record: &'a csv::StringRecord,
}

impl Table {
    fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
        let mut reader = csv::Reader::from_reader(file);
        let header = reader
            .headers()
            .with_context(|| format!("{}: cannot read the header", path.display()))?
            .clone();
        if header.is_empty() {
            bail!("{}: empty file (no header)", path.display());
        }
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            header,
        })
    }

    fn column(&self, name: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{}: no column `{name}` (columns: {})",
                self.path.display(),
                self.header.iter().collect::<Vec<_>>().join(",")
            )
        })
    }

    /// Calls `f` on every row, in file order.
    fn for_each(&mut self, mut f: impl FnMut(&Row) -> Result<()>) -> Result<()> {
        let mut record = csv::StringRecord::new();
        loop {
            let more = self
                .reader
                .read_record(&mut record)
                .with_context(|| format!("{}: malformed CSV", self.path.display()))?;
            if !more {
                return Ok(());
            }
            let table = &*self;
            f(&Row {
                table,
                record: &record,
            })?;
        }
    }
}

impl Row<'_> {
    fn line(&self) -> u64 {
        self.record.position().map_or(0, |p| p.line())
    }

    fn str(&self, col: usize) -> &str {
        self.record.get(col).unwrap_or("")
    }

    fn f64(&self, col: usize) -> Result<f64> {
        let v = self.str(col);
        v.trim()
            .parse::<f64>()
            .map_err(|_| self.bad(col, "a number"))
    }

    fn index(&self, col: usize) -> Result<usize> {
        let v = self.str(col);
        match v.trim().parse::<usize>() {
            Ok(i) if i >= 1 => Ok(i),
            _ => Err(self.bad(col, "an index ≥ 1")),
        }
    }

    fn bad(&self, col: usize, what: &str) -> anyhow::Error {
        anyhow::anyhow!(
            "{}: line {}: column `{}`: `{}` is not {what}",
            self.table.path.display(),
            self.line(),
            &self.table.header[col],
            self.str(col)
        )
    }
}

/// Per scheme (in order of first appearance), statistics per 1-based index.
#[derive(Default)]
struct ByScheme {
    order: Vec<String>,
    index: HashMap<String, usize>,
    samples: Vec<usize>,
    stats: Vec<Vec<Welford>>,
}

impl ByScheme {
    fn slot(&mut self, scheme: &str) -> usize {
        if let Some(&i) = self.index.get(scheme) {
            return i;
        }
        self.order.push(scheme.to_string());
        self.index.insert(scheme.to_string(), self.order.len() - 1);
        self.samples.push(0);
        self.stats.push(Vec::new());
        self.order.len() - 1
    }

    fn push(&mut self, s: usize, at: usize, x: f64) {
        let v = &mut self.stats[s];
        if v.len() < at {
            v.resize(at, Welford::default());
        }
        v[at - 1].push(x);
    }

    fn into_series(self) -> Vec<BandSeries> {
        self.order
            .into_iter()
            .zip(self.samples)
            .zip(self.stats)
            .map(|((name, samples), stats)| BandSeries {
                name,
                samples,
                points: stats
                    .iter()
                    .enumerate()
                    .filter(|(_, w)| w.n > 0)
                    .map(|(i, w)| BandPoint {
                        x: (i + 1) as f64,
                        mean: w.mean(),
                        half: w.ci95(),
                        n: w.n,
                    })
                    .collect(),
            })
            .collect()
    }
}

/// Every `train.csv` at or below each input (a run folder, a folder above runs, or the file
/// itself), in path order; `checkpoints/` folders are not searched.
pub fn find_train_csvs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    find_run_csvs(inputs, "train.csv")
}

/// Every file named `name` at or below each input, as [`find_train_csvs`].
fn find_run_csvs(inputs: &[PathBuf], name: &str) -> Result<Vec<PathBuf>> {
    fn walk(dir: &Path, name: &str, out: &mut Vec<PathBuf>) -> Result<()> {
        let csv = dir.join(name);
        if csv.is_file() {
            out.push(csv);
            return Ok(());
        }
        let mut subdirs: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot read", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n != "checkpoints"))
            .collect();
        subdirs.sort();
        for d in subdirs {
            walk(&d, name, out)?;
        }
        Ok(())
    }
    let mut out = Vec::new();
    for input in inputs {
        if input.is_file() {
            out.push(input.clone());
        } else if input.is_dir() {
            let before = out.len();
            walk(input, name, &mut out)?;
            if out.len() == before {
                bail!("{}: no {name} at or below this folder", input.display());
            }
        } else {
            bail!("{}: no such file or folder", input.display());
        }
    }
    Ok(out)
}

/// The scheme of the run whose `validate.csv` is `path`: its `train.csv`'s first row's.
fn scheme_beside(path: &Path) -> Result<String> {
    let train = path.with_file_name("train.csv");
    let mut t = Table::open(&train)
        .with_context(|| format!("{}: the scheme of its run", path.display()))?;
    let c = t.column("scheme")?;
    let mut scheme = None;
    t.for_each(|row| {
        if scheme.is_none() {
            scheme = Some(row.str(c).to_string());
        }
        Ok(())
    })?;
    scheme.with_context(|| format!("{}: no rows, so no scheme", train.display()))
}

/// Learning curves of `column` from the `source` files (`train.csv` or `validate.csv`) at
/// or below `inputs`: each run's rolling mean over its last `window` rows (fewer at the
/// start; non-finite values are left out of a window), then per scheme and episode the
/// mean and 95 % t interval across runs (the seeds).
pub fn read_curves(
    inputs: &[PathBuf],
    column: &str,
    window: usize,
    source: CurveSource,
) -> Result<Curves> {
    if window == 0 {
        bail!("--window must be at least 1");
    }
    let mut acc = ByScheme::default();
    let mut recent = std::collections::VecDeque::with_capacity(window);
    for path in find_run_csvs(inputs, source.file())? {
        let mut t = Table::open(&path)?;
        let beside = match source {
            CurveSource::Train => None,
            CurveSource::Validate => Some(scheme_beside(&path)?),
        };
        let c_scheme = match beside {
            None => Some(t.column("scheme")?),
            Some(_) => None,
        };
        let (c_episode, c_value) = (t.column("episode")?, t.column(column)?);
        let mut run_scheme: Option<(usize, String)> = None;
        let mut last_episode = 0;
        recent.clear();
        t.for_each(|row| {
            let scheme = match (c_scheme, &beside) {
                (Some(c), _) => row.str(c),
                (None, Some(s)) => s.as_str(),
                (None, None) => unreachable!("a column or the scheme beside"),
            };
            let s = match &run_scheme {
                Some((s, name)) if name == scheme => *s,
                Some((_, name)) => bail!(
                    "{}: line {}: scheme `{scheme}` in a run of `{name}`",
                    path.display(),
                    row.line()
                ),
                None => {
                    let s = acc.slot(scheme);
                    acc.samples[s] += 1;
                    run_scheme = Some((s, scheme.to_string()));
                    s
                }
            };
            let episode = row.index(c_episode)?;
            let in_order = match source {
                CurveSource::Train => episode == last_episode + 1,
                CurveSource::Validate => episode > last_episode,
            };
            if !in_order {
                let expected = match source {
                    CurveSource::Train => format!("expected {}", last_episode + 1),
                    CurveSource::Validate => format!("expected more than {last_episode}"),
                };
                bail!(
                    "{}: line {}: episode {episode} follows episode {last_episode} ({expected})",
                    path.display(),
                    row.line()
                );
            }
            last_episode = episode;
            if recent.len() == window {
                recent.pop_front();
            }
            recent.push_back(row.f64(c_value)?);
            let finite: Vec<f64> = recent.iter().copied().filter(|v| v.is_finite()).collect();
            if !finite.is_empty() {
                acc.push(s, episode, finite.iter().sum::<f64>() / finite.len() as f64);
            }
            Ok(())
        })?;
    }
    let series = acc.into_series();
    if series.iter().all(|s| s.points.is_empty()) {
        bail!(
            "no finite value of column `{column}` in the {} files found",
            source.file()
        );
    }
    Ok(Curves {
        column: column.to_string(),
        window,
        source,
        series,
    })
}

/// `slots.csv` of `input` (an evaluation or simulation folder, or the file itself).
fn file_in(input: &Path, name: &str) -> Result<PathBuf> {
    if input.is_dir() {
        Ok(input.join(name))
    } else if input.is_file() {
        Ok(input.to_path_buf())
    } else {
        bail!("{}: no such file or folder", input.display())
    }
}

/// C_total accumulated over slots from the `slots.csv` of every input: per scheme and slot,
/// the mean and 95 % t interval over its episodes, pooled across the inputs (e.g. one eval
/// folder per training seed).
pub fn read_slots(inputs: &[PathBuf]) -> Result<SlotCurves> {
    let mut acc = ByScheme::default();
    for input in inputs {
        let path = file_in(input, "slots.csv")?;
        let mut t = Table::open(&path)?;
        let (c_scheme, c_episode, c_slot, c_cum) = (
            t.column("scheme")?,
            t.column("episode")?,
            t.column("slot")?,
            t.column("c_total_cum")?,
        );
        let mut rows = 0usize;
        t.for_each(|row| {
            let s = acc.slot(row.str(c_scheme));
            row.index(c_episode)?;
            let slot = row.index(c_slot)?;
            let v = row.f64(c_cum)?;
            if !v.is_finite() {
                return Err(row.bad(c_cum, "a finite number"));
            }
            acc.push(s, slot, v);
            rows += 1;
            Ok(())
        })?;
        if rows == 0 {
            bail!("{}: no rows", path.display());
        }
    }
    for s in 0..acc.order.len() {
        acc.samples[s] = acc.stats[s].iter().map(|w| w.n).max().unwrap_or(0);
    }
    Ok(SlotCurves {
        series: acc.into_series(),
        inputs: inputs.len(),
    })
}

/// Bars of `c_total_mean` per scheme over the rows of the `eval.csv` files (or folders
/// holding one).
pub fn read_bars(inputs: &[PathBuf]) -> Result<Bars> {
    let mut order: Vec<String> = Vec::new();
    let mut stats: Vec<(Welford, f64)> = Vec::new();
    for input in inputs {
        let path = file_in(input, "eval.csv")?;
        let mut t = Table::open(&path)?;
        let (c_scheme, c_mean, c_ci) = (
            t.column("scheme")?,
            t.column("c_total_mean")?,
            t.column("c_total_ci95")?,
        );
        let mut rows = 0;
        t.for_each(|row| {
            let name = row.str(c_scheme);
            let i = match order.iter().position(|o| o == name) {
                Some(i) => i,
                None => {
                    order.push(name.to_string());
                    stats.push((Welford::default(), f64::NAN));
                    order.len() - 1
                }
            };
            let mean = row.f64(c_mean)?;
            if !mean.is_finite() {
                return Err(row.bad(c_mean, "a finite number"));
            }
            stats[i].0.push(mean);
            stats[i].1 = row.f64(c_ci)?;
            rows += 1;
            Ok(())
        })?;
        if rows == 0 {
            bail!("{}: no rows", path.display());
        }
    }
    let bars = order
        .into_iter()
        .zip(stats)
        .map(|(name, (w, ci))| Bar {
            name,
            mean: w.mean(),
            half: if w.n == 1 {
                Some(ci).filter(|c| c.is_finite())
            } else {
                w.ci95()
            },
            rows: w.n,
        })
        .collect();
    Ok(Bars { bars })
}
