//! Readers of the run files into the series the figures draw. Every reader streams its CSV
//! rows: memory grows with the schemes × episodes (or slots) of a figure, not with its rows
//! or runs.

use super::Welford;
use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};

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
    pub series: Vec<BandSeries>,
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
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        let csv = dir.join("train.csv");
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
            walk(&d, out)?;
        }
        Ok(())
    }
    let mut out = Vec::new();
    for input in inputs {
        if input.is_file() {
            out.push(input.clone());
        } else if input.is_dir() {
            let before = out.len();
            walk(input, &mut out)?;
            if out.len() == before {
                bail!("{}: no train.csv at or below this folder", input.display());
            }
        } else {
            bail!("{}: no such file or folder", input.display());
        }
    }
    Ok(out)
}

/// Learning curves of `column` from the `train.csv` files at or below `inputs`: each run's
/// rolling mean over the last `window` episodes (fewer at the start; non-finite values are
/// left out of a window), then per scheme and episode the mean and 95 % t interval across
/// runs (the seeds).
pub fn read_curves(inputs: &[PathBuf], column: &str, window: usize) -> Result<Curves> {
    if window == 0 {
        bail!("--window must be at least 1");
    }
    let mut acc = ByScheme::default();
    let mut recent = std::collections::VecDeque::with_capacity(window);
    for path in find_train_csvs(inputs)? {
        let mut t = Table::open(&path)?;
        let (c_scheme, c_episode, c_value) =
            (t.column("scheme")?, t.column("episode")?, t.column(column)?);
        let mut run_scheme: Option<(usize, String)> = None;
        let mut last_episode = 0;
        recent.clear();
        t.for_each(|row| {
            let scheme = row.str(c_scheme);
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
            if episode != last_episode + 1 {
                bail!(
                    "{}: line {}: episode {episode} follows episode {last_episode} (expected {})",
                    path.display(),
                    row.line(),
                    last_episode + 1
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
        bail!("no finite value of column `{column}` in the train.csv files found");
    }
    Ok(Curves {
        column: column.to_string(),
        window,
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

/// A metric of `sweep merge`'s `stats.csv` against one swept key (Figs. 6, 9, 10).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepLines {
    pub x_key: String,
    pub metric: String,
    /// Lines per scheme and per value of this key (else per scheme).
    pub series_key: Option<String>,
    /// One per line: points in increasing x with their mean over seeds and the half-width
    /// of its 95 % Student-t interval (`ci95_t`); `samples` is the most seeds of a point.
    pub series: Vec<BandSeries>,
}

/// Reads `stats.csv` (columns: the swept keys, `scheme`, `metric`, `n`, `mean`, `ci95_t`, …):
/// the rows of `metric`, one line per scheme (and value of `series_key`) over `x_key`.
pub fn read_sweep(
    stats: &Path,
    x_key: &str,
    series_key: Option<&str>,
    metric: &str,
) -> Result<SweepLines> {
    if series_key == Some(x_key) {
        bail!("--series {x_key} is the x axis too; pick another swept key");
    }
    let mut t = Table::open(stats)?;
    let c_x = t.column(x_key)?;
    let c_series = series_key.map(|k| t.column(k)).transpose()?;
    let (c_scheme, c_metric, c_n, c_mean, c_ci) = (
        t.column("scheme")?,
        t.column("metric")?,
        t.column("n")?,
        t.column("mean")?,
        t.column("ci95_t")?,
    );
    // (scheme, series value) in order of first appearance, each with its points and the
    // file line of each.
    type Line = ((String, String), Vec<(BandPoint, u64)>);
    let mut lines: Vec<Line> = Vec::new();
    let mut metrics: Vec<String> = Vec::new();
    t.for_each(|row| {
        let m = row.str(c_metric);
        if m != metric {
            if !metrics.iter().any(|x| x == m) {
                metrics.push(m.to_string());
            }
            return Ok(());
        }
        let x = row.f64(c_x)?;
        if !x.is_finite() {
            return Err(row.bad(c_x, "a finite number"));
        }
        let n: usize = row
            .str(c_n)
            .trim()
            .parse()
            .map_err(|_| row.bad(c_n, "a count"))?;
        let mean = row.f64(c_mean)?;
        let ci = row.f64(c_ci)?;
        let key = (
            row.str(c_scheme).to_string(),
            c_series.map_or(String::new(), |c| row.str(c).to_string()),
        );
        let i = match lines.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                lines.push((key, Vec::new()));
                lines.len() - 1
            }
        };
        if let Some((_, line)) = lines[i].1.iter().find(|(p, _)| p.x == x) {
            let series = series_key.map_or(String::new(), |k| format!(", {k} = {}", lines[i].0 .1));
            bail!(
                "{}: lines {line} and {}: two rows of {metric} for scheme {}{series} at {x_key} = {}; another swept key varies too: name it with --series",
                stats.display(),
                row.line(),
                lines[i].0 .0,
                row.str(c_x)
            );
        }
        lines[i].1.push((
            BandPoint {
                x,
                mean,
                half: Some(ci).filter(|c| c.is_finite()),
                n,
            },
            row.line(),
        ));
        Ok(())
    })?;
    if lines.is_empty() {
        bail!(
            "{}: no rows of metric `{metric}` (metrics: {})",
            stats.display(),
            metrics.join(", ")
        );
    }
    let several_schemes = lines.iter().any(|((s, _), _)| *s != lines[0].0 .0);
    let series = lines
        .into_iter()
        .map(|((scheme, value), points)| {
            let mut points: Vec<BandPoint> = points.into_iter().map(|(p, _)| p).collect();
            points.sort_by(|a, b| a.x.total_cmp(&b.x));
            let name = match series_key {
                None => scheme,
                Some(k) if several_schemes => format!("{scheme}, {k} = {value}"),
                Some(k) => format!("{k} = {value}"),
            };
            BandSeries {
                name,
                samples: points.iter().map(|p| p.n).max().unwrap_or(0),
                points,
            }
        })
        .collect();
    Ok(SweepLines {
        x_key: x_key.to_string(),
        metric: metric.to_string(),
        series_key: series_key.map(String::from),
        series,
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

/// The scheme a trace figure shows: `wanted`, or the first row's.
fn first_scheme(path: &Path, wanted: Option<&str>) -> Result<String> {
    if let Some(w) = wanted {
        return Ok(w.to_string());
    }
    let mut t = Table::open(path)?;
    let c = t.column("scheme")?;
    let mut first = None;
    let mut record = csv::StringRecord::new();
    if t.reader
        .read_record(&mut record)
        .with_context(|| format!("{}: malformed CSV", path.display()))?
    {
        first = record.get(c).map(str::to_string);
    }
    first.with_context(|| format!("{}: no rows", path.display()))
}

/// UAV trajectories of one episode and scheme from `DIR/uav_trace.csv`, with the area and WN
/// positions of `DIR/config.toml` (the WN count checked against `DIR/wn_trace.csv`).
pub fn read_trajectories(dir: &Path, scheme: Option<&str>, episode: usize) -> Result<Trajectories> {
    if !dir.is_dir() {
        bail!("{}: no such folder", dir.display());
    }
    let cfg_path = dir.join("config.toml");
    if !cfg_path.is_file() {
        bail!("{}: no such file", cfg_path.display());
    }
    let cfg = crate::config::Config::load(Some(&cfg_path), &[])?;
    let wn_positions = crate::env::wn_positions(&cfg);
    let uav_path = dir.join("uav_trace.csv");
    let scheme = first_scheme(&uav_path, scheme)?;
    let mut t = Table::open(&uav_path)?;
    let (c_scheme, c_episode, c_slot, c_uav, c_x, c_y, c_wet) = (
        t.column("scheme")?,
        t.column("episode")?,
        t.column("slot")?,
        t.column("uav")?,
        t.column("x")?,
        t.column("y")?,
        t.column("wet")?,
    );
    let mut uavs: Vec<UavPath> = Vec::new();
    let mut episodes_seen = 0;
    t.for_each(|row| {
        if row.str(c_scheme) != scheme {
            return Ok(());
        }
        let e = row.index(c_episode)?;
        episodes_seen = episodes_seen.max(e);
        if e != episode {
            return Ok(());
        }
        row.index(c_slot)?;
        let u = row.index(c_uav)?;
        let p = (row.f64(c_x)?, row.f64(c_y)?);
        let wet = match row.str(c_wet).trim() {
            "0" => false,
            "1" => true,
            _ => return Err(row.bad(c_wet, "0 or 1")),
        };
        while uavs.len() < u {
            uavs.push(UavPath {
                uav: uavs.len() + 1,
                points: Vec::new(),
                wet: Vec::new(),
            });
        }
        uavs[u - 1].points.push(p);
        if wet {
            uavs[u - 1].wet.push(p);
        }
        Ok(())
    })?;
    if uavs.is_empty() {
        bail!(
            "{}: no rows of scheme `{scheme}` in episode {episode}{}",
            uav_path.display(),
            if episodes_seen > 0 {
                format!(" (its episodes: 1..{episodes_seen})")
            } else {
                String::new()
            }
        );
    }
    let nodes = read_nodes(dir, Some(&scheme), episode)?;
    if nodes.wns.len() != wn_positions.len() {
        bail!(
            "{}: {} WNs, but {} has {}",
            dir.join("wn_trace.csv").display(),
            nodes.wns.len(),
            cfg_path.display(),
            wn_positions.len()
        );
    }
    Ok(Trajectories {
        scheme,
        episode,
        area_m: cfg.scenario.area_m,
        wn_positions,
        uavs,
    })
}

/// WN types and batteries of one episode and scheme from `DIR/wn_trace.csv`.
pub fn read_nodes(dir: &Path, scheme: Option<&str>, episode: usize) -> Result<NodeTraces> {
    let path = file_in(dir, "wn_trace.csv")?;
    let scheme = first_scheme(&path, scheme)?;
    let mut t = Table::open(&path)?;
    let (c_scheme, c_episode, c_slot, c_wn, c_type, c_battery) = (
        t.column("scheme")?,
        t.column("episode")?,
        t.column("slot")?,
        t.column("wn")?,
        t.column("node_type")?,
        t.column("battery_j")?,
    );
    let mut wns: Vec<NodeTrace> = Vec::new();
    let mut episodes_seen = 0;
    t.for_each(|row| {
        if row.str(c_scheme) != scheme {
            return Ok(());
        }
        let e = row.index(c_episode)?;
        episodes_seen = episodes_seen.max(e);
        if e != episode {
            return Ok(());
        }
        let slot = row.index(c_slot)?;
        let w = row.index(c_wn)?;
        let inode = match row.str(c_type).trim() {
            "0" => false,
            "1" => true,
            _ => return Err(row.bad(c_type, "0 (E-node) or 1 (I-node)")),
        };
        let battery = row.f64(c_battery)?;
        while wns.len() < w {
            wns.push(NodeTrace {
                wn: wns.len() + 1,
                slots: Vec::new(),
                inode: Vec::new(),
                battery_j: Vec::new(),
            });
        }
        let n = &mut wns[w - 1];
        n.slots.push(slot);
        n.inode.push(inode);
        n.battery_j.push(battery);
        Ok(())
    })?;
    if wns.is_empty() {
        bail!(
            "{}: no rows of scheme `{scheme}` in episode {episode}{}",
            path.display(),
            if episodes_seen > 0 {
                format!(" (its episodes: 1..{episodes_seen})")
            } else {
                String::new()
            }
        );
    }
    Ok(NodeTraces {
        scheme,
        episode,
        wns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, rel: &str, text: &str) -> PathBuf {
        let p = dir.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, text).unwrap();
        p
    }

    fn train_csv(scheme: &str, values: &[f64]) -> String {
        let mut s = String::from("scheme,episode,c_total,alpha\n");
        for (i, v) in values.iter().enumerate() {
            s += &format!("{scheme},{},{v},NaN\n", i + 1);
        }
        s
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + b.abs())
    }

    #[test]
    fn rolling_mean_and_band_across_seeds_by_hand() {
        let d = tempfile::tempdir().unwrap();
        write(
            d.path(),
            "s1/a/train.csv",
            &train_csv("a", &[1.0, 3.0, 5.0, 7.0]),
        );
        write(
            d.path(),
            "s2/a/train.csv",
            &train_csv("a", &[3.0, 5.0, 7.0, 9.0]),
        );
        write(d.path(), "s1/b/train.csv", &train_csv("b", &[10.0, 20.0]));
        // A checkpoint folder is not a run.
        write(
            d.path(),
            "s1/b/checkpoints/train.csv",
            &train_csv("b", &[99.0]),
        );
        let c = read_curves(&[d.path().to_path_buf()], "c_total", 2).unwrap();
        assert_eq!(c.series.len(), 2);
        // Order of first appearance in path order: s1/a, s1/b, s2/a.
        let (a, b) = (&c.series[0], &c.series[1]);
        assert_eq!((a.name.as_str(), a.samples), ("a", 2));
        assert_eq!((b.name.as_str(), b.samples), ("b", 1));
        // Rolling means over 2 episodes: run 1 → 1, 2, 4, 6; run 2 → 3, 4, 6, 8.
        // Across seeds: means 2, 3, 5, 7; each pair differs by ±1 or ±2 from its mean:
        // s = |x1 − x2|/√2 → 2/√2, 2/√2, 2/√2, 2/√2; half = t₀.₉₇₅(1)·s/√2 = 12.7062·1.
        let means: Vec<f64> = a.points.iter().map(|p| p.mean).collect();
        assert_eq!(means.len(), 4);
        for (m, want) in means.iter().zip([2.0, 3.0, 5.0, 7.0]) {
            assert!(close(*m, want), "{means:?}");
        }
        let t1 = 12.706204736174698;
        for p in &a.points {
            assert_eq!(p.n, 2);
            assert!(close(p.half.unwrap(), t1 * 1.0), "{p:?}");
        }
        // One seed: the rolling mean 10, 15 and no band.
        assert!(close(b.points[0].mean, 10.0) && close(b.points[1].mean, 15.0));
        assert!(b.points.iter().all(|p| p.half.is_none() && p.n == 1));
    }

    #[test]
    fn nan_values_are_left_out_of_the_window_and_all_nan_is_refused() {
        let d = tempfile::tempdir().unwrap();
        write(
            d.path(),
            "r/train.csv",
            "scheme,episode,c_total\na,1,NaN\na,2,4\na,3,6\n",
        );
        let c = read_curves(&[d.path().join("r")], "c_total", 2).unwrap();
        // Episode 1: nothing finite → no point; 2: mean(4) = 4; 3: mean(4, 6) = 5.
        let pts: Vec<(f64, f64)> = c.series[0].points.iter().map(|p| (p.x, p.mean)).collect();
        assert_eq!(pts, vec![(2.0, 4.0), (3.0, 5.0)]);
        let e = read_curves(&[d.path().join("r")], "missing", 2).unwrap_err();
        assert!(
            format!("{e:#}").contains("train.csv: no column `missing`"),
            "{e:#}"
        );
        write(d.path(), "n/train.csv", &train_csv("a", &[1.0, 2.0]));
        let e = read_curves(&[d.path().join("n")], "alpha", 3).unwrap_err();
        assert!(
            format!("{e:#}").contains("no finite value of column `alpha`"),
            "{e:#}"
        );
    }

    #[test]
    fn out_of_order_episodes_and_bad_numbers_name_the_line() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "train.csv",
            "scheme,episode,c_total\na,1,1\na,3,2\n",
        );
        let e = read_curves(std::slice::from_ref(&p), "c_total", 2).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.ends_with("train.csv: line 3: episode 3 follows episode 1 (expected 2)"),
            "{msg}"
        );
        write(d.path(), "train.csv", "scheme,episode,c_total\na,1,x\n");
        let e = read_curves(&[p], "c_total", 2).unwrap_err();
        assert!(
            format!("{e:#}").ends_with("train.csv: line 2: column `c_total`: `x` is not a number")
        );
    }

    #[test]
    fn slot_curves_average_over_episodes() {
        let d = tempfile::tempdir().unwrap();
        write(
            d.path(),
            "slots.csv",
            "scheme,episode,slot,c_total_cum,inodes\n\
             g,1,1,0,0\ng,1,2,2,1\ng,2,1,1,0\ng,2,2,6,2\nr,1,1,0,0\nr,1,2,1,0\n",
        );
        let s = read_slots(&[d.path().to_path_buf()]).unwrap();
        let g = &s.series[0];
        assert_eq!((g.name.as_str(), g.samples), ("g", 2));
        // Slot 1: (0 + 1)/2 = 0.5, s = 1/√2, half = t₀.₉₇₅(1)·(1/√2)/√2 = 12.7062/2;
        // slot 2: (2 + 6)/2 = 4, s = 4/√2, half = 12.7062·2.
        assert!(close(g.points[0].mean, 0.5) && close(g.points[1].mean, 4.0));
        assert!(close(g.points[0].half.unwrap(), 12.706204736174698 / 2.0));
        assert!(close(g.points[1].half.unwrap(), 12.706204736174698 * 2.0));
        assert_eq!(s.series[1].samples, 1);
        assert!(s.series[1].points.iter().all(|p| p.half.is_none()));
    }

    #[test]
    fn slot_curves_pool_the_episodes_of_several_files() {
        let d = tempfile::tempdir().unwrap();
        let head = "scheme,episode,slot,c_total_cum,inodes\n";
        let a = write(d.path(), "a/slots.csv", &format!("{head}m,1,1,2,0\n"));
        let b = write(
            d.path(),
            "b/slots.csv",
            &format!("{head}m,1,1,4,0\ng,1,1,1,0\n"),
        );
        let s = read_slots(&[a, b]).unwrap();
        assert_eq!(s.inputs, 2);
        // m: episodes 2 and 4 → mean 3, s = √2, half = t₀.₉₇₅(1)·√2/√2 = 12.7062.
        let m = &s.series[0];
        assert_eq!((m.name.as_str(), m.samples), ("m", 2));
        assert!(
            close(m.points[0].mean, 3.0) && close(m.points[0].half.unwrap(), 12.706204736174698)
        );
        assert_eq!((s.series[1].name.as_str(), s.series[1].samples), ("g", 1));
    }

    const STATS_HEAD: &str =
        "scenario.uavs,scenario.wns,wn.c_min,scheme,metric,n,mean,std,ci95_t,iqm,iqm_lo,iqm_hi,mean_lo,mean_hi,min,max\n";

    #[test]
    fn sweep_lines_have_one_line_per_series_value_sorted_by_x() {
        let d = tempfile::tempdir().unwrap();
        let rows = "4,8,50.0,m,c_total_mean,2,30,1,9,0,0,0,0,0,0,0\n\
                    4,8,50.0,m,train_s,2,5,1,2,0,0,0,0,0,0,0\n\
                    2,4,50.0,m,c_total_mean,2,20,1,8,0,0,0,0,0,0,0\n\
                    2,4,150.0,m,c_total_mean,1,10,NaN,NaN,0,0,0,0,0,0,0\n";
        let f = write(d.path(), "stats.csv", &format!("{STATS_HEAD}{rows}"));
        let l = read_sweep(&f, "scenario.uavs", Some("wn.c_min"), "c_total_mean").unwrap();
        assert_eq!(l.series.len(), 2);
        let a = &l.series[0];
        assert_eq!((a.name.as_str(), a.samples), ("wn.c_min = 50.0", 2));
        let xs: Vec<(f64, f64, Option<f64>)> =
            a.points.iter().map(|p| (p.x, p.mean, p.half)).collect();
        assert_eq!(xs, vec![(2.0, 20.0, Some(8.0)), (4.0, 30.0, Some(9.0))]);
        let b = &l.series[1];
        assert_eq!((b.name.as_str(), b.samples), ("wn.c_min = 150.0", 1));
        assert_eq!(b.points[0].half, None);
        let t = read_sweep(&f, "scenario.uavs", None, "train_s").unwrap();
        assert_eq!(t.series[0].name, "m");
        assert_eq!(t.series[0].points.len(), 1);
    }

    #[test]
    fn sweep_lines_refuse_a_key_that_varies_unnamed_and_a_missing_metric() {
        let d = tempfile::tempdir().unwrap();
        let rows = "2,4,50.0,m,c_total_mean,2,20,1,8,0,0,0,0,0,0,0\n\
                    2,4,150.0,m,c_total_mean,2,10,1,8,0,0,0,0,0,0,0\n";
        let f = write(d.path(), "stats.csv", &format!("{STATS_HEAD}{rows}"));
        let e = read_sweep(&f, "scenario.uavs", None, "c_total_mean").unwrap_err();
        assert!(
            format!("{e:#}").ends_with(
                "stats.csv: lines 2 and 3: two rows of c_total_mean for scheme m at scenario.uavs = 2; another swept key varies too: name it with --series"
            ),
            "{e:#}"
        );
        let e = read_sweep(&f, "scenario.uavs", None, "eval_s").unwrap_err();
        assert!(
            format!("{e:#}")
                .ends_with("stats.csv: no rows of metric `eval_s` (metrics: c_total_mean)"),
            "{e:#}"
        );
        let e = read_sweep(&f, "wn.cmin", None, "c_total_mean").unwrap_err();
        assert!(format!("{e:#}").contains("no column `wn.cmin`"), "{e:#}");
    }

    #[test]
    fn bars_use_the_row_interval_for_one_row_and_t_across_rows_for_several() {
        let d = tempfile::tempdir().unwrap();
        let head = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95\n";
        let a = write(
            d.path(),
            "a/eval.csv",
            &format!("{head}m,5,10,1,2.5\ng,5,4,1,NaN\n"),
        );
        let b = write(d.path(), "b/eval.csv", &format!("{head}m,5,14,1,3\n"));
        let one = read_bars(std::slice::from_ref(&a)).unwrap();
        assert_eq!(one.bars[0].half, Some(2.5));
        assert_eq!(one.bars[1].half, None);
        let two = read_bars(&[a, d.path().join("b")]).unwrap();
        let m = &two.bars[0];
        // Rows 10 and 14: mean 12, s = 4/√2, half = t₀.₉₇₅(1)·(4/√2)/√2 = 12.7062·2.
        assert_eq!((m.name.as_str(), m.rows), ("m", 2));
        assert!(close(m.mean, 12.0) && close(m.half.unwrap(), 2.0 * 12.706204736174698));
        assert_eq!((two.bars[1].name.as_str(), two.bars[1].rows), ("g", 1));
        drop(b);
    }
}
