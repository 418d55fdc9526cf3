//! Experiment files (README, "Sweeps"): a base configuration, schemes, seeds, sweep axes
//! over any `--set` key, budgets, and the plot to draw; resolved into tasks.

use crate::config::Config;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The evaluation seed of every task (`eval`'s default, away from the training seeds).
pub const EVAL_SEED: u64 = 1_000_001;

/// Plots `sweep merge` can draw through `mahdrl plot`.
pub const PLOTS: [&str; 7] = [
    "none",
    "curves",
    "slots",
    "bars",
    "sweep",
    "nodes",
    "trajectories",
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentFile {
    /// What the experiment shows (printed by `plan`).
    #[serde(default)]
    description: String,
    /// Base configuration, relative to the experiment file (default: the embedded one).
    config: Option<String>,
    schemes: Vec<String>,
    /// Training seeds (a budget may give its own).
    #[serde(default)]
    seeds: Vec<u64>,
    /// `--set`s applied to every task before the budget's and the sweep point's.
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    plot: Option<String>,
    /// `plot = "sweep"`: the swept key on the x axis, one with a line per value, the metric.
    #[serde(default)]
    plot_x: Option<String>,
    #[serde(default)]
    plot_series: Option<String>,
    #[serde(default)]
    plot_metric: Option<String>,
    #[serde(default)]
    sweep: Vec<AxisFile>,
    budget: BTreeMap<String, BudgetFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    key: Option<String>,
    values: Option<Vec<toml::Value>>,
    zip: Option<Vec<ZipFile>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ZipFile {
    key: String,
    values: Vec<toml::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BudgetFile {
    train_episodes: usize,
    eval_episodes: usize,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    seeds: Option<Vec<u64>>,
    /// Axes of this budget instead of the experiment's.
    #[serde(default)]
    sweep: Option<Vec<AxisFile>>,
}

/// A budget: episodes, `--set`s, and optionally its own seeds and sweep axes.
#[derive(Debug, Clone)]
pub struct Budget {
    pub train_episodes: usize,
    pub eval_episodes: usize,
    /// `--set`s of this budget (after the experiment's).
    pub set: Vec<String>,
    /// Seeds of this budget instead of the experiment's.
    pub seeds: Option<Vec<u64>>,
    /// Sweep axes of this budget instead of the experiment's.
    axes: Option<Vec<Axis>>,
}

/// One sweep axis: a grid axis has one key, zipped keys move together.
#[derive(Debug, Clone)]
struct Axis {
    keys: Vec<String>,
    /// `points[i][k]`: the value of `keys[k]` at the axis's i-th point, as TOML text.
    points: Vec<Vec<toml::Value>>,
}

/// A parsed experiment file.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub path: PathBuf,
    pub description: String,
    pub base_config: Option<PathBuf>,
    pub schemes: Vec<String>,
    pub seeds: Vec<u64>,
    pub set: Vec<String>,
    pub plot: String,
    /// What `plot = "sweep"` draws (else `None`).
    pub plot_sweep: Option<SweepPlot>,
    axes: Vec<Axis>,
    pub budgets: BTreeMap<String, Budget>,
}

/// What `plot = "sweep"` draws: `mahdrl plot sweep --x X [--series S] --metric M`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlot {
    pub x: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series: Option<String>,
    pub metric: String,
}

/// One resolved task.
#[derive(Debug, Clone)]
pub struct PlannedTask {
    pub scheme: String,
    pub seed: u64,
    /// The swept keys' values at its point, as written in the manifest.
    pub point: Vec<String>,
    pub config: Config,
    pub config_toml: String,
    pub hash: String,
}

/// A sweep value as the manifest shows it (strings without quotes).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

impl Experiment {
    /// Reads and checks `path`; errors name the file and the key.
    pub fn load(path: &Path) -> Result<Experiment> {
        let origin = path.display().to_string();
        let text =
            std::fs::read_to_string(path).with_context(|| format!("{origin}: cannot read"))?;
        let doc: toml::Table = toml::from_str(&text).map_err(|e| {
            let at = e.span().map_or(0, |s| s.start).min(text.len());
            let line = text.as_bytes()[..at]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            anyhow::anyhow!(
                "{origin}: TOML syntax error at line {line}: {}",
                one_line(&e.message())
            )
        })?;
        let doc = toml::Value::Table(doc);
        let file: ExperimentFile = serde_path_to_error::deserialize(doc).map_err(|e| {
            let message = one_line(&e.inner().to_string());
            match e.path().to_string() {
                p if p == "." => anyhow::anyhow!("{origin}: {message}"),
                p => anyhow::anyhow!("{origin}: {p}: {message}"),
            }
        })?;
        let fail = |msg: String| -> anyhow::Error { anyhow::anyhow!("{origin}: {msg}") };
        if file.schemes.is_empty() {
            return Err(fail("schemes: at least one scheme is needed".into()));
        }
        for s in &file.schemes {
            if !super::is_learning(s) && !super::REFERENCE_SCHEMES.contains(&s.as_str()) {
                return Err(fail(format!(
                    "schemes: unknown scheme `{s}`; valid: {}, {}",
                    super::LEARNING_SCHEMES.join(", "),
                    super::REFERENCE_SCHEMES.join(", ")
                )));
            }
        }
        if let Some(d) = first_duplicate(&file.schemes) {
            return Err(fail(format!("schemes: `{d}` is listed twice")));
        }
        let plot = file.plot.unwrap_or_else(|| "none".to_string());
        if !PLOTS.contains(&plot.as_str()) {
            return Err(fail(format!(
                "plot: unknown plot `{plot}`; valid: {}",
                PLOTS.join(", ")
            )));
        }
        let plot_sweep = match (plot.as_str(), &file.plot_x) {
            ("sweep", None) => {
                return Err(fail(
                    "plot_x: plot = \"sweep\" needs the swept key of its x axis".into(),
                ))
            }
            ("sweep", Some(x)) => {
                let metric = file
                    .plot_metric
                    .clone()
                    .unwrap_or_else(|| "c_total_mean".to_string());
                if !super::merge::METRICS.contains(&metric.as_str()) {
                    return Err(fail(format!(
                        "plot_metric: unknown metric `{metric}`; valid: {}",
                        super::merge::METRICS.join(", ")
                    )));
                }
                if file.plot_series.as_deref() == Some(x.as_str()) {
                    return Err(fail(format!(
                        "plot_series: `{x}` is plot_x too; pick another swept key"
                    )));
                }
                Some(SweepPlot {
                    x: x.clone(),
                    series: file.plot_series.clone(),
                    metric,
                })
            }
            _ => {
                let given = [
                    ("plot_x", &file.plot_x),
                    ("plot_series", &file.plot_series),
                    ("plot_metric", &file.plot_metric),
                ];
                if let Some((key, _)) = given.iter().find(|(_, v)| v.is_some()) {
                    return Err(fail(format!(
                        "{key}: only for plot = \"sweep\" (plot is `{plot}`)"
                    )));
                }
                None
            }
        };
        if file.budget.is_empty() {
            return Err(fail(
                "budget: no budget; add [budget.quick] and [budget.full]".into(),
            ));
        }
        for (name, b) in &file.budget {
            if b.train_episodes == 0 || b.eval_episodes == 0 {
                return Err(fail(format!(
                    "budget.{name}: train_episodes and eval_episodes must be at least 1"
                )));
            }
            let (seeds, key) = match &b.seeds {
                Some(s) => (s, format!("budget.{name}.seeds")),
                None => (&file.seeds, "seeds".to_string()),
            };
            if seeds.is_empty() {
                return Err(fail(format!(
                    "{key}: at least one seed is needed (budget {name})"
                )));
            }
            if let Some(d) = first_duplicate(seeds) {
                return Err(fail(format!("{key}: {d} is listed twice")));
            }
        }
        let axes = parse_axes(&file.sweep, "sweep", &fail)?;
        let mut budgets = BTreeMap::new();
        for (name, b) in file.budget {
            let axes = match &b.sweep {
                Some(a) => Some(parse_axes(a, &format!("budget.{name}.sweep"), &fail)?),
                None => None,
            };
            budgets.insert(
                name,
                Budget {
                    train_episodes: b.train_episodes,
                    eval_episodes: b.eval_episodes,
                    set: b.set,
                    seeds: b.seeds,
                    axes,
                },
            );
        }
        let base_config = file.config.as_ref().map(|c| {
            path.parent()
                .unwrap_or_else(|| Path::new("."))
                .join(c)
                .to_path_buf()
        });
        let exp = Experiment {
            path: path.to_path_buf(),
            description: file.description,
            base_config,
            schemes: file.schemes,
            seeds: file.seeds,
            set: file.set,
            plot,
            plot_sweep,
            axes,
            budgets,
        };
        if let Some(sp) = &exp.plot_sweep {
            for (name, budget) in &exp.budgets {
                let keys = exp.keys(budget);
                for (what, key) in [("plot_x", Some(&sp.x)), ("plot_series", sp.series.as_ref())] {
                    if let Some(key) = key.filter(|k| !keys.contains(k)) {
                        return Err(fail(format!(
                            "{what}: `{key}` is not a swept key of budget {name} (swept: {})",
                            if keys.is_empty() {
                                "none".to_string()
                            } else {
                                keys.join(", ")
                            }
                        )));
                    }
                }
            }
        }
        Ok(exp)
    }

    /// The sweep axes of `budget` (its own, else the experiment's).
    fn axes<'a>(&'a self, budget: &'a Budget) -> &'a [Axis] {
        budget.axes.as_deref().unwrap_or(&self.axes)
    }

    /// The swept keys of `budget`, in axis order.
    pub fn keys(&self, budget: &Budget) -> Vec<String> {
        self.axes(budget)
            .iter()
            .flat_map(|a| a.keys.clone())
            .collect()
    }

    /// Every sweep point (the axes crossed, the first axis slowest), as (key, value) pairs.
    fn points(&self, budget: &Budget) -> Vec<Vec<(String, toml::Value)>> {
        let mut points: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
        for axis in self.axes(budget) {
            let mut next = Vec::with_capacity(points.len() * axis.points.len());
            for p in &points {
                for values in &axis.points {
                    let mut q = p.clone();
                    q.extend(axis.keys.iter().cloned().zip(values.iter().cloned()));
                    next.push(q);
                }
            }
            points = next;
        }
        points
    }

    /// The seeds of `budget` (its own, else the experiment's).
    pub fn seeds<'a>(&'a self, budget: &'a Budget) -> &'a [u64] {
        budget.seeds.as_deref().unwrap_or(&self.seeds)
    }

    /// The budget named `name`.
    pub fn budget(&self, name: &str) -> Result<&Budget> {
        self.budgets.get(name).with_context(|| {
            format!(
                "{}: no [budget.{name}]; it has {}",
                self.path.display(),
                self.budgets.keys().cloned().collect::<Vec<_>>().join(", ")
            )
        })
    }

    /// Every task (sweep points slowest, then schemes, then seeds), each configuration
    /// resolved and validated by [`Config::load`].
    pub fn plan(&self, budget_name: &str) -> Result<Vec<PlannedTask>> {
        let budget = self.budget(budget_name)?;
        let origin = self.path.display();
        let mut tasks = Vec::new();
        for point in self.points(budget) {
            let point_sets: Vec<String> = point.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let at = point
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ");
            for scheme in &self.schemes {
                for &seed in self.seeds(budget) {
                    let mut sets = self.set.clone();
                    sets.extend(budget.set.iter().cloned());
                    sets.extend(point_sets.iter().cloned());
                    sets.push(format!("train.seed={seed}"));
                    sets.push(format!("train.episodes={}", budget.train_episodes));
                    let where_ = if at.is_empty() {
                        format!("{scheme}, seed {seed}")
                    } else {
                        format!("{scheme}, seed {seed}, {at}")
                    };
                    let config = Config::load(self.base_config.as_deref(), &sets)
                        .map_err(|e| anyhow::anyhow!("{origin}: task ({where_}): {e}"))?;
                    crate::config::check_run_seeds(
                        "seeds",
                        seed,
                        "train_episodes",
                        budget.train_episodes,
                    )
                    .map_err(|e| anyhow::anyhow!("{origin}: task ({where_}): {e}"))?;
                    if scheme == "team" && config.scenario.uavs < 2 {
                        bail!(
                            "{origin}: task ({where_}): scheme `team` needs at least 2 UAVs (scenario.uavs = {})",
                            config.scenario.uavs
                        );
                    }
                    let config_toml = config.to_toml_string();
                    let hash = task_hash(&config_toml, scheme, seed, budget_name, budget);
                    tasks.push(PlannedTask {
                        scheme: scheme.clone(),
                        seed,
                        point: point.iter().map(|(_, v)| value_text(v)).collect(),
                        config,
                        config_toml,
                        hash,
                    });
                }
            }
        }
        Ok(tasks)
    }
}

/// SHA-256 (hex) of what a task's results depend on: its resolved configuration, scheme,
/// seed and budget (name, episodes, evaluation seed).
pub fn task_hash(
    config_toml: &str,
    scheme: &str,
    seed: u64,
    budget_name: &str,
    budget: &Budget,
) -> String {
    let mut h = Sha256::new();
    for part in [
        config_toml.to_string(),
        format!("scheme={scheme}"),
        format!("seed={seed}"),
        format!("budget={budget_name}"),
        format!("train_episodes={}", budget.train_episodes),
        format!("eval_episodes={}", budget.eval_episodes),
        format!("eval_seed={EVAL_SEED}"),
    ] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part.as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn first_duplicate<T: PartialEq + Clone>(items: &[T]) -> Option<T> {
    items
        .iter()
        .enumerate()
        .find(|(i, x)| items[..*i].contains(x))
        .map(|(_, x)| x.clone())
}

fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Parses sweep axes (`at` names them in errors).
fn parse_axes(
    files: &[AxisFile],
    at_base: &str,
    fail: &dyn Fn(String) -> anyhow::Error,
) -> Result<Vec<Axis>> {
    let mut axes = Vec::new();
    for (i, a) in files.iter().enumerate() {
        let at = format!("{at_base}[{}]", i + 1);
        let axis = match (&a.key, &a.values, &a.zip) {
            (Some(key), Some(values), None) => Axis {
                keys: vec![key.clone()],
                points: values.iter().map(|v| vec![v.clone()]).collect(),
            },
            (None, None, Some(zip)) => {
                let Some(first) = zip.first() else {
                    return Err(fail(format!("{at}.zip: no keys")));
                };
                for z in zip {
                    if z.values.len() != first.values.len() {
                        return Err(fail(format!(
                            "{at}.zip: zipped axes must have the same number of values: {} has {}, {} has {}",
                            first.key,
                            first.values.len(),
                            z.key,
                            z.values.len()
                        )));
                    }
                }
                Axis {
                    keys: zip.iter().map(|z| z.key.clone()).collect(),
                    points: (0..first.values.len())
                        .map(|p| zip.iter().map(|z| z.values[p].clone()).collect())
                        .collect(),
                }
            }
            _ => {
                return Err(fail(format!(
                    "{at}: give either `key` and `values` (a grid axis) or `zip` (zipped axes)"
                )))
            }
        };
        if axis.points.is_empty() {
            return Err(fail(format!("{at}: {} has no values", axis.keys[0])));
        }
        axes.push(axis);
    }
    let mut keys: Vec<&String> = axes.iter().flat_map(|a| &a.keys).collect();
    keys.sort();
    if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
        return Err(fail(format!("{at_base}: key {} is swept twice", w[0])));
    }
    for k in &keys {
        if !k.contains('.') || k.starts_with("train.seed") || k.as_str() == "train.episodes" {
            return Err(fail(format!(
                "{at_base}: key `{k}` is not a section.key (train.seed and train.episodes come from `seeds` and the budget)"
            )));
        }
    }
    Ok(axes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn experiment(text: &str) -> Experiment {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.toml");
        std::fs::write(&path, text).unwrap();
        Experiment::load(&path).unwrap()
    }

    #[test]
    fn grid_and_zipped_axes_are_crossed_first_axis_slowest() {
        let e = experiment(
            r#"schemes = ["greedy", "random"]
seeds = [1, 2]
[[sweep]]
zip = [{ key = "scenario.uavs", values = [1, 2] }, { key = "scenario.wns", values = [3, 4] }]
[[sweep]]
key = "wn.c_min"
values = [50.0, 100.0, 150.0]
[budget.quick]
train_episodes = 1
eval_episodes = 1
"#,
        );
        let tasks = e.plan("quick").unwrap();
        // 2 zipped points × 3 c_min × 2 schemes × 2 seeds.
        assert_eq!(tasks.len(), 24);
        assert_eq!(
            e.keys(e.budget("quick").unwrap()),
            ["scenario.uavs", "scenario.wns", "wn.c_min"]
        );
        let first: Vec<(String, u64, Vec<String>)> = tasks[..6]
            .iter()
            .map(|t| (t.scheme.clone(), t.seed, t.point.clone()))
            .collect();
        let p = |a: &str, b: &str, c: &str| vec![a.to_string(), b.to_string(), c.to_string()];
        assert_eq!(
            first,
            [
                ("greedy".into(), 1, p("1", "3", "50.0")),
                ("greedy".into(), 2, p("1", "3", "50.0")),
                ("random".into(), 1, p("1", "3", "50.0")),
                ("random".into(), 2, p("1", "3", "50.0")),
                ("greedy".into(), 1, p("1", "3", "100.0")),
                ("greedy".into(), 2, p("1", "3", "100.0")),
            ]
        );
        let last = &tasks[23];
        assert_eq!((last.point.clone(), last.seed), (p("2", "4", "150.0"), 2));
        assert_eq!(last.config.scenario.uavs, 2);
        assert_eq!(last.config.scenario.wns, 4);
        assert_eq!(last.config.wn.c_min, 150.0);
        assert_eq!(last.config.train.seed, 2);
        // Every task has its own hash.
        let mut hashes: Vec<&String> = tasks.iter().map(|t| &t.hash).collect();
        hashes.sort();
        hashes.dedup();
        assert_eq!(hashes.len(), 24);
    }

    #[test]
    fn hash_covers_config_scheme_seed_and_budget() {
        let b = Budget {
            train_episodes: 10,
            eval_episodes: 2,
            set: vec![],
            seeds: None,
            axes: None,
        };
        let h = task_hash("cfg", "mahdrl", 1, "quick", &b);
        assert_eq!(h.len(), 64);
        assert_eq!(h, task_hash("cfg", "mahdrl", 1, "quick", &b));
        assert_ne!(h, task_hash("cfg2", "mahdrl", 1, "quick", &b));
        assert_ne!(h, task_hash("cfg", "no-hoe", 1, "quick", &b));
        assert_ne!(h, task_hash("cfg", "mahdrl", 2, "quick", &b));
        assert_ne!(h, task_hash("cfg", "mahdrl", 1, "full", &b));
        let more = Budget {
            eval_episodes: 3,
            ..b.clone()
        };
        assert_ne!(h, task_hash("cfg", "mahdrl", 1, "quick", &more));
    }
}
