//! Statistics of results over seeds, as reviewers of deep-RL results expect them (Agarwal et
//! al. 2021, "Deep RL at the Edge of the Statistical Precipice", and its rliable library):
//! mean, sample standard deviation, Student-t 95 % interval, interquartile mean (IQM),
//! stratified-bootstrap 95 % percentile intervals and the probability of improvement.
//!
//! [`Aggregator`] gathers the values of each group (e.g. scheme × sweep point) row by row and
//! writes `summary.csv` and `improvement.csv`; the functions below it do the arithmetic.

use crate::output::AtomicCsv;
use crate::output::{csv_row, float_field};
use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::HashMap;
use std::path::Path;

/// Bootstrap resamples unless told otherwise.
pub const DEFAULT_RESAMPLES: usize = 2000;
/// Seed of the bootstrap unless told otherwise.
pub const DEFAULT_SEED: u64 = 1;

/// `summary.csv`'s columns after the group columns.
pub const SUMMARY_COLUMNS: &[&str] = &[
    "metric", "n", "mean", "std", "ci95_t", "iqm", "iqm_lo", "iqm_hi", "mean_lo", "mean_hi", "min",
    "max",
];
/// `improvement.csv`'s columns after the group columns other than the scheme column.
pub const IMPROVEMENT_COLUMNS: &[&str] =
    &["metric", "scheme_x", "scheme_y", "p_improve", "lo", "hi"];

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (the factor of a
/// two-sided 95 % interval); NaN for `df = 0`.
pub fn t_975(df: usize) -> f64 {
    match StudentsT::new(0.0, 1.0, df as f64) {
        Ok(t) if df > 0 => t.inverse_cdf(0.975),
        _ => f64::NAN,
    }
}

/// Plain statistics of one group's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (divisor n − 1); NaN for n < 2.
    pub std: f64,
    /// Half-width of the Student-t 95 % interval of the mean, t₀.₉₇₅(n − 1)·std/√n; NaN for
    /// n < 2.
    pub ci95_t: f64,
    pub min: f64,
    pub max: f64,
}

/// [`Summary`] of `values` (NaN everywhere but `n` when there are none).
pub fn summarize(values: &[f64]) -> Summary {
    let n = values.len();
    let mean = mean(values);
    let std = if n > 1 {
        let ss: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
        (ss / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let fold = |init: f64, pick: fn(f64, f64) -> f64| {
        if n == 0 {
            f64::NAN
        } else {
            values.iter().copied().fold(init, pick)
        }
    };
    Summary {
        n,
        mean,
        std,
        ci95_t: t_975(n.saturating_sub(1)) * std / (n as f64).sqrt(),
        min: fold(f64::INFINITY, f64::min),
        max: fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Arithmetic mean, summed in order; NaN for no values.
fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.iter().sum::<f64>() / values.len() as f64
}

fn sort(values: &mut [f64]) {
    values.sort_unstable_by(f64::total_cmp);
}

/// Interquartile mean exactly as rliable's `aggregate_iqm`, i.e. scipy's
/// `trim_mean(values, proportiontocut=0.25)`: ⌊n/4⌋ values are cut from each end of the
/// sorted values and the rest averaged, with no fractional weights at the cut points (n = 5
/// averages the middle 3, n = 10 the middle 6). NaN for no values.
pub fn iqm(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sort(&mut sorted);
    iqm_of_sorted(&sorted)
}

fn iqm_of_sorted(sorted: &[f64]) -> f64 {
    let cut = sorted.len() / 4;
    mean(&sorted[cut..sorted.len() - cut])
}

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted values by linear interpolation between order
/// statistics (numpy's default `percentile`, which rliable's percentile intervals use):
/// h = (n − 1)·q, x₍⌊h⌋₎ + (h − ⌊h⌋)·(x₍⌊h⌋+1₎ − x₍⌊h⌋₎). NaN for no values.
pub fn quantile_of_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let i = (h.floor() as usize).min(sorted.len() - 1);
    match sorted.get(i + 1) {
        Some(&next) => sorted[i] + (h - i as f64) * (next - sorted[i]),
        None => sorted[i],
    }
}

/// A 95 % confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    const NAN: Interval = Interval {
        lo: f64::NAN,
        hi: f64::NAN,
    };

    /// The percentile interval [q₀.₀₂₅, q₀.₉₇₅] of bootstrap replicates (sorted in place).
    fn percentile(replicates: &mut [f64]) -> Self {
        sort(replicates);
        Interval {
            lo: quantile_of_sorted(replicates, 0.025),
            hi: quantile_of_sorted(replicates, 0.975),
        }
    }
}

/// Stratified-bootstrap intervals of one group's mean and IQM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BootstrapIntervals {
    pub mean: Interval,
    pub iqm: Interval,
}

/// Stratified bootstrap as rliable's `StratifiedBootstrap` (over runs, not tasks): each
/// resample draws, within every stratum (task), as many values as it has, uniformly with
/// replacement; the mean and the IQM of all drawn values together are its replicates, and
/// each interval is the percentile interval of `resamples` replicates. The mean is that of
/// all values, which is rliable's mean of task means when every task has as many values.
/// NaN intervals for no values or no resamples.
pub fn stratified_bootstrap(
    strata: &[&[f64]],
    resamples: usize,
    rng: &mut ChaCha8Rng,
) -> BootstrapIntervals {
    let total: usize = strata.iter().map(|s| s.len()).sum();
    if total == 0 || resamples == 0 {
        return BootstrapIntervals {
            mean: Interval::NAN,
            iqm: Interval::NAN,
        };
    }
    let mut drawn = Vec::with_capacity(total);
    let mut means = Vec::with_capacity(resamples);
    let mut iqms = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        drawn.clear();
        for stratum in strata {
            resample_into(stratum, rng, &mut drawn);
        }
        means.push(mean(&drawn));
        sort(&mut drawn);
        iqms.push(iqm_of_sorted(&drawn));
    }
    BootstrapIntervals {
        mean: Interval::percentile(&mut means),
        iqm: Interval::percentile(&mut iqms),
    }
}

/// Appends `values.len()` values drawn from `values` uniformly with replacement.
fn resample_into(values: &[f64], rng: &mut ChaCha8Rng, out: &mut Vec<f64>) {
    let n = values.len();
    out.extend((0..n).map(|_| values[rng.random_range(0..n)]));
}

/// P(X > Y) on one task, the Mann–Whitney U statistic of X over n_x·n_y:
/// (#{(i, j): x_i > y_j} + ½ #{(i, j): x_i = y_j}) / (n_x·n_y). NaN if either is empty.
pub fn improvement_on_task(x: &[f64], y: &[f64]) -> f64 {
    let mut y_sorted = y.to_vec();
    sort(&mut y_sorted);
    improvement_on_sorted(x, &y_sorted)
}

fn improvement_on_sorted(x: &[f64], y_sorted: &[f64]) -> f64 {
    if x.is_empty() || y_sorted.is_empty() {
        return f64::NAN;
    }
    // Twice the U statistic: 2 per pair with x > y, 1 per tie, counted exactly.
    let twice_u: u64 = x
        .iter()
        .map(|&xi| {
            let below = y_sorted.partition_point(|&yj| yj < xi);
            let up_to = y_sorted.partition_point(|&yj| yj <= xi);
            (2 * below + (up_to - below)) as u64
        })
        .sum();
    twice_u as f64 / (2 * x.len() * y_sorted.len()) as f64
}

/// rliable's `probability_of_improvement`: [`improvement_on_task`] averaged over tasks
/// (`x[t]` and `y[t]` are the values of X and Y on task t). NaN for no tasks.
pub fn probability_of_improvement(x: &[&[f64]], y: &[&[f64]]) -> f64 {
    assert_eq!(x.len(), y.len(), "tasks of X and Y must be aligned");
    let per_task: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(xt, yt)| improvement_on_task(xt, yt))
        .collect();
    mean(&per_task)
}

/// Percentile interval of [`probability_of_improvement`] under rliable's
/// `StratifiedIndependentBootstrap`: each resample redraws X's values and Y's values
/// independently within every task, with replacement. NaN for no tasks or no resamples.
pub fn improvement_bootstrap(
    x: &[&[f64]],
    y: &[&[f64]],
    resamples: usize,
    rng: &mut ChaCha8Rng,
) -> Interval {
    assert_eq!(x.len(), y.len(), "tasks of X and Y must be aligned");
    if x.is_empty() || resamples == 0 {
        return Interval::NAN;
    }
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let mut replicates = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        let mut sum = 0.0;
        for (xt, yt) in x.iter().zip(y) {
            xs.clear();
            ys.clear();
            resample_into(xt, rng, &mut xs);
            resample_into(yt, rng, &mut ys);
            sort(&mut ys);
            sum += improvement_on_sorted(&xs, &ys);
        }
        replicates.push(sum / x.len() as f64);
    }
    Interval::percentile(&mut replicates)
}

/// The bootstrap generator of one group and metric: ChaCha8 seeded with SHA-256 of `seed`
/// and the labels, so each group's intervals depend only on its own values and the seed
/// (not on the other groups or their order), and differ in their draws from other groups'.
pub fn bootstrap_rng(seed: u64, labels: &[&str]) -> ChaCha8Rng {
    let mut h = Sha256::new();
    h.update(seed.to_le_bytes());
    for l in labels {
        h.update((l.len() as u64).to_le_bytes());
        h.update(l.as_bytes());
    }
    ChaCha8Rng::from_seed(h.finalize().into())
}

/// Bootstrap settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bootstrap {
    pub resamples: usize,
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Bootstrap {
            resamples: DEFAULT_RESAMPLES,
            seed: DEFAULT_SEED,
        }
    }
}

/// One group's values: per task (in order of first appearance), per metric.
#[derive(Debug, Default)]
struct Group {
    task_index: HashMap<String, usize>,
    /// `values[task][metric]`.
    values: Vec<Vec<Vec<f64>>>,
}

/// One row of `summary.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub group: Vec<String>,
    pub metric: String,
    pub summary: Summary,
    pub iqm: f64,
    pub bootstrap: BootstrapIntervals,
}

/// One row of `improvement.csv`: P(X > Y) of scheme X over scheme Y on `metric`, within the
/// group `others` (the group columns other than the scheme column).
#[derive(Debug, Clone, PartialEq)]
pub struct ImprovementRow {
    pub others: Vec<String>,
    pub metric: String,
    pub scheme_x: String,
    pub scheme_y: String,
    pub p_improve: f64,
    pub interval: Interval,
    /// Tasks both schemes have (those averaged).
    pub tasks_compared: usize,
    /// Tasks only one of the two has (left out).
    pub tasks_unmatched: usize,
}

/// Gathers values row by row, keeping only each group's values (not the rows), and
/// computes the statistics of every group (in order of first appearance) and the
/// probability of improvement between the schemes of each group.
#[derive(Debug)]
pub struct Aggregator {
    group_columns: Vec<String>,
    metrics: Vec<String>,
    scheme_column: usize,
    groups: Vec<(Vec<String>, Group)>,
    group_index: HashMap<Vec<String>, usize>,
}

impl Aggregator {
    /// `scheme_column` indexes `group_columns`.
    pub fn new(group_columns: Vec<String>, metrics: Vec<String>, scheme_column: usize) -> Self {
        assert!(
            scheme_column < group_columns.len(),
            "scheme column out of range"
        );
        Aggregator {
            group_columns,
            metrics,
            scheme_column,
            groups: Vec::new(),
            group_index: HashMap::new(),
        }
    }

    /// Adds one row: its group key (one value per group column), task, and one value per
    /// metric.
    pub fn add(&mut self, group: &[&str], task: &str, values: &[f64]) {
        assert_eq!(group.len(), self.group_columns.len(), "group key length");
        assert_eq!(values.len(), self.metrics.len(), "one value per metric");
        let key: Vec<String> = group.iter().map(|s| s.to_string()).collect();
        let gi = match self.group_index.get(&key) {
            Some(&i) => i,
            None => {
                self.groups.push((key.clone(), Group::default()));
                self.group_index.insert(key, self.groups.len() - 1);
                self.groups.len() - 1
            }
        };
        let g = &mut self.groups[gi].1;
        let ti = match g.task_index.get(task) {
            Some(&i) => i,
            None => {
                g.values.push(vec![Vec::new(); values.len()]);
                g.task_index.insert(task.to_string(), g.values.len() - 1);
                g.values.len() - 1
            }
        };
        for (m, &v) in values.iter().enumerate() {
            g.values[ti][m].push(v);
        }
    }

    /// Number of groups so far.
    pub fn groups(&self) -> usize {
        self.groups.len()
    }

    /// `summary.csv`'s header.
    pub fn summary_header(&self) -> Vec<String> {
        let mut h = self.group_columns.clone();
        h.extend(SUMMARY_COLUMNS.iter().map(|s| s.to_string()));
        h
    }

    /// `improvement.csv`'s header.
    pub fn improvement_header(&self) -> Vec<String> {
        let mut h = self.others(&self.group_columns);
        h.extend(IMPROVEMENT_COLUMNS.iter().map(|s| s.to_string()));
        h
    }

    /// `key` without the scheme column.
    fn others(&self, key: &[String]) -> Vec<String> {
        let mut o = key.to_vec();
        o.remove(self.scheme_column);
        o
    }

    /// Every group × metric, groups in order of first appearance, metrics in given order.
    pub fn summary_rows(&self, bootstrap: Bootstrap) -> Vec<SummaryRow> {
        let mut rows = Vec::new();
        for (key, g) in &self.groups {
            for (m, metric) in self.metrics.iter().enumerate() {
                let strata: Vec<&[f64]> = g.values.iter().map(|t| t[m].as_slice()).collect();
                let all: Vec<f64> = strata.concat();
                let mut labels: Vec<&str> = key.iter().map(String::as_str).collect();
                labels.push(metric);
                let mut rng = bootstrap_rng(bootstrap.seed, &labels);
                rows.push(SummaryRow {
                    group: key.clone(),
                    metric: metric.clone(),
                    summary: summarize(&all),
                    iqm: iqm(&all),
                    bootstrap: stratified_bootstrap(&strata, bootstrap.resamples, &mut rng),
                });
            }
        }
        rows
    }

    /// P(X > Y) for every ordered pair of distinct schemes within each group of the other
    /// group columns, per metric, averaged over the tasks both schemes have.
    pub fn improvement_rows(&self, bootstrap: Bootstrap) -> Vec<ImprovementRow> {
        // Groups of the other columns in order of first appearance, each with its schemes.
        let mut blocks: Vec<(Vec<String>, Vec<usize>)> = Vec::new();
        let mut block_index: HashMap<Vec<String>, usize> = HashMap::new();
        for (gi, (key, _)) in self.groups.iter().enumerate() {
            let others = self.others(key);
            let bi = *block_index.entry(others.clone()).or_insert_with(|| {
                blocks.push((others, Vec::new()));
                blocks.len() - 1
            });
            blocks[bi].1.push(gi);
        }
        let mut rows = Vec::new();
        for (others, members) in &blocks {
            for (m, metric) in self.metrics.iter().enumerate() {
                for &gx in members {
                    for &gy in members {
                        if gx != gy {
                            rows.push(self.improvement(others, metric, m, gx, gy, bootstrap));
                        }
                    }
                }
            }
        }
        rows
    }

    fn improvement(
        &self,
        others: &[String],
        metric: &str,
        m: usize,
        gx: usize,
        gy: usize,
        bootstrap: Bootstrap,
    ) -> ImprovementRow {
        let (kx, x) = &self.groups[gx];
        let (ky, y) = &self.groups[gy];
        let mut xs: Vec<&[f64]> = Vec::new();
        let mut ys: Vec<&[f64]> = Vec::new();
        // Tasks in X's order of first appearance.
        let mut x_tasks: Vec<(&String, &usize)> = x.task_index.iter().collect();
        x_tasks.sort_by_key(|&(_, &i)| i);
        for (task, &ti) in x_tasks {
            if let Some(&tj) = y.task_index.get(task) {
                xs.push(&x.values[ti][m]);
                ys.push(&y.values[tj][m]);
            }
        }
        let compared = xs.len();
        let unmatched = x.values.len() + y.values.len() - 2 * compared;
        let scheme_x = &kx[self.scheme_column];
        let scheme_y = &ky[self.scheme_column];
        let mut labels: Vec<&str> = others.iter().map(String::as_str).collect();
        labels.extend([metric, scheme_x, scheme_y]);
        let mut rng = bootstrap_rng(bootstrap.seed, &labels);
        ImprovementRow {
            others: others.to_vec(),
            metric: metric.to_string(),
            scheme_x: scheme_x.clone(),
            scheme_y: scheme_y.clone(),
            p_improve: probability_of_improvement(&xs, &ys),
            interval: improvement_bootstrap(&xs, &ys, bootstrap.resamples, &mut rng),
            tasks_compared: compared,
            tasks_unmatched: unmatched,
        }
    }
}

/// Writes `summary.csv` rows to `path` (as `path.partial` until committed).
pub fn write_summary(
    path: &Path,
    header: &[String],
    rows: &[SummaryRow],
) -> Result<crate::output::Staged> {
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut out = AtomicCsv::create(path, &header)?;
    for r in rows {
        let s = &r.summary;
        let b = &r.bootstrap;
        let mut fields = r.group.clone();
        fields.push(r.metric.clone());
        fields.push(s.n.to_string());
        fields.extend(
            [
                s.mean, s.std, s.ci95_t, r.iqm, b.iqm.lo, b.iqm.hi, b.mean.lo, b.mean.hi, s.min,
                s.max,
            ]
            .map(float_field),
        );
        out.append(&csv_row(&fields)?)?;
    }
    out.stage()
}

/// Writes `improvement.csv` rows to `path` (as `path.partial` until committed).
pub fn write_improvement(
    path: &Path,
    header: &[String],
    rows: &[ImprovementRow],
) -> Result<crate::output::Staged> {
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut out = AtomicCsv::create(path, &header)?;
    for r in rows {
        let mut fields = r.others.clone();
        fields.extend([r.metric.clone(), r.scheme_x.clone(), r.scheme_y.clone()]);
        fields.extend([r.p_improve, r.interval.lo, r.interval.hi].map(float_field));
        out.append(&csv_row(&fields)?)?;
    }
    out.stage()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(got: f64, want: f64) -> bool {
        (got - want).abs() <= 1e-12 * want.abs().max(1.0)
    }

    #[test]
    fn t_quantile_matches_the_tables_for_every_df() {
        // Student-t 0.975 quantiles, tabulated to six decimals.
        for (df, want) in [
            (1, 12.706205),
            (2, 4.302653),
            (3, 3.182446),
            (5, 2.570582),
            (10, 2.228139),
            (30, 2.042272),
            (31, 2.039513),
            (100, 1.983972),
            (1000, 1.962339),
        ] {
            let got = t_975(df);
            assert!((got - want).abs() < 1e-6, "df {df}: {got} vs {want}");
        }
        assert!(t_975(0).is_nan());
    }

    #[test]
    fn summary_of_five_values() {
        // 2, 4, 4, 5, 10: mean 25/5 = 5; squared deviations 9+1+1+0+25 = 36, variance
        // 36/4 = 9, std 3; half-width t(4)·3/√5 = 2.776445105·1.341640786 = 3.724992.
        let s = summarize(&[4.0, 2.0, 10.0, 5.0, 4.0]);
        assert_eq!(s.n, 5);
        assert!(close(s.mean, 5.0) && close(s.std, 3.0), "{s:?}");
        assert!((s.ci95_t - 3.724992).abs() < 1e-6, "{}", s.ci95_t);
        assert_eq!((s.min, s.max), (2.0, 10.0));
        // One value: no spread.
        let s = summarize(&[7.5]);
        assert_eq!((s.n, s.mean, s.min, s.max), (1, 7.5, 7.5, 7.5));
        assert!(s.std.is_nan() && s.ci95_t.is_nan());
    }

    #[test]
    fn iqm_trims_a_whole_quarter_from_each_end_as_scipy_trim_mean() {
        // n = 4: cut ⌊4/4⌋ = 1 from each end of 1, 2, 3, 4 → mean(2, 3) = 2.5.
        assert_eq!(iqm(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        // n = 5: cut ⌊5/4⌋ = 1 from each end of 1, 2, 3, 10, 100 → mean(2, 3, 10) = 5.
        // Fractional weights (cut 1.25 each end) would give (0.75·2 + 3 + 0.75·10)/2.5 = 4.8.
        assert_eq!(iqm(&[100.0, 10.0, 1.0, 3.0, 2.0]), 5.0);
        // n = 8: cut 2 from each end of 1…7, 1000 → mean(3, 4, 5, 6) = 4.5.
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 1000.0]), 4.5);
        // n = 10: cut ⌊10/4⌋ = 2 from each end of 1…7, 20, 30, 40 → mean(3, 4, 5, 6, 7, 20)
        // = 45/6 = 7.5. Fractional weights (cut 2.5) would give
        // (0.5·3 + 4 + 5 + 6 + 7 + 0.5·20)/5 = 33.5/5 = 6.7.
        let v = [40.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 20.0, 30.0];
        assert_eq!(iqm(&v), 7.5);
        // n < 4 cuts nothing: mean(1, 2, 6) = 3.
        assert_eq!(iqm(&[1.0, 2.0, 6.0]), 3.0);
        assert!(iqm(&[]).is_nan());
    }

    #[test]
    fn quantile_interpolates_linearly_like_numpy() {
        // 10, 20, 30, 40: q = 0.025 → h = 3·0.025 = 0.075 → 10 + 0.075·10 = 10.75;
        // q = 0.975 → h = 2.925 → 30 + 0.925·10 = 39.25.
        let s = [10.0, 20.0, 30.0, 40.0];
        assert!(close(quantile_of_sorted(&s, 0.025), 10.75));
        assert!(close(quantile_of_sorted(&s, 0.975), 39.25));
        assert_eq!(quantile_of_sorted(&s, 0.0), 10.0);
        assert_eq!(quantile_of_sorted(&s, 1.0), 40.0);
        assert_eq!(quantile_of_sorted(&[3.0], 0.5), 3.0);
    }

    #[test]
    fn bootstrap_of_two_values_lands_on_the_outer_atoms() {
        // n = 2, values 1 and 3: a resample is (1,1), (1,3), (3,1) or (3,3), so its mean is
        // 1, 2 or 3 with probabilities ¼, ½, ¼ (and its IQM too: n = 2 cuts nothing). With
        // 2000 resamples the lowest ~500 replicates are 1 and the highest ~500 are 3; the
        // 2.5 % and 97.5 % quantiles (positions 49.975 and 1949.025) fall inside those runs,
        // so the interval is exactly [1, 3].
        let mut rng = bootstrap_rng(7, &["two"]);
        let b = stratified_bootstrap(&[&[1.0, 3.0]], 2000, &mut rng);
        assert_eq!(b.mean, Interval { lo: 1.0, hi: 3.0 });
        assert_eq!(b.iqm, Interval { lo: 1.0, hi: 3.0 });
    }

    #[test]
    fn bootstrap_atoms_have_the_binomial_frequencies() {
        // Count the atoms directly: with 1 and 3 the replicate mean is 1, 2, 3 with
        // probabilities ¼, ½, ¼. Over 4000 draws the frequencies stay within 5 standard
        // errors (√(¼·¾/4000) = 0.0068 → ±0.034) of them.
        let mut rng = bootstrap_rng(3, &[]);
        let mut counts = [0usize; 3];
        let mut buf = Vec::new();
        for _ in 0..4000 {
            buf.clear();
            resample_into(&[1.0, 3.0], &mut rng, &mut buf);
            counts[(mean(&buf) - 1.0) as usize] += 1;
        }
        for (c, p) in counts.iter().zip([0.25, 0.5, 0.25]) {
            let f = *c as f64 / 4000.0;
            assert!((f - p).abs() < 0.034, "{counts:?}");
        }
    }

    #[test]
    fn bootstrap_is_deterministic_contains_the_estimate_and_narrows_with_more_seeds() {
        // 1, 2, …, 8 (mean 4.5, IQM mean(3..6) = 4.5) and the same pattern with 32 values.
        let few: Vec<f64> = (1..=8).map(f64::from).collect();
        let many: Vec<f64> = (0..32).map(|i| f64::from(i % 8 + 1)).collect();
        let run = |v: &[f64], seed| {
            let mut rng = bootstrap_rng(seed, &["g", "c_total"]);
            stratified_bootstrap(&[v], 2000, &mut rng)
        };
        let a = run(&few, 1);
        assert_eq!(a, run(&few, 1), "same seed, same interval");
        assert_ne!(a, run(&few, 2), "another seed draws other resamples");
        for (iv, est) in [(a.mean, 4.5), (a.iqm, 4.5)] {
            assert!(iv.lo < est && est < iv.hi, "{iv:?}");
        }
        let b = run(&many, 1);
        assert!(b.mean.lo < 4.5 && 4.5 < b.mean.hi);
        // Four times the seeds: the width shrinks by about √4 = 2 (allow 1.5).
        let width = |iv: Interval| iv.hi - iv.lo;
        assert!(width(b.mean) * 1.5 < width(a.mean), "{a:?} {b:?}");
        assert!(width(b.iqm) * 1.5 < width(a.iqm), "{a:?} {b:?}");
    }

    #[test]
    fn bootstrap_resamples_within_each_stratum() {
        // Tasks {0, 0} and {10, 10}: every stratified resample keeps two 0s and two 10s, so
        // the mean is always 5 and the IQM (cut 1 each end → mean(0, 10)) always 5; an
        // unstratified bootstrap would also draw four 0s (mean 0).
        let mut rng = bootstrap_rng(1, &[]);
        let b = stratified_bootstrap(&[&[0.0, 0.0], &[10.0, 10.0]], 500, &mut rng);
        assert_eq!(b.mean, Interval { lo: 5.0, hi: 5.0 });
        assert_eq!(b.iqm, Interval { lo: 5.0, hi: 5.0 });
    }

    #[test]
    fn improvement_counts_pairs_with_ties_as_half() {
        // X = 1, 2, 3; Y = 2, 2, 4. Pairs x > y: 3>2, 3>2 → 2; ties: 2=2, 2=2 → 2;
        // P = (2 + ½·2)/9 = 3/9 = 1/3. Reverse: y > x: 2>1, 2>1, 4>1, 4>2, 4>3 → 5, same
        // 2 ties → (5 + 1)/9 = 2/3 (the two add up to 1).
        let x = [1.0, 2.0, 3.0];
        let y = [2.0, 2.0, 4.0];
        assert!(close(improvement_on_task(&x, &y), 1.0 / 3.0));
        assert!(close(improvement_on_task(&y, &x), 2.0 / 3.0));
        // Identical samples: ½, as rliable's special case.
        assert_eq!(improvement_on_task(&x, &x), 0.5);
        // Averaged over tasks: task 1 as above (1/3), task 2 X = 5 vs Y = 1, 2 → 1;
        // mean (1/3 + 1)/2 = 2/3.
        let p = probability_of_improvement(&[&x, &[5.0]], &[&y, &[1.0, 2.0]]);
        assert!(close(p, 2.0 / 3.0), "{p}");
    }

    #[test]
    fn improvement_interval_is_deterministic_and_brackets_the_estimate() {
        // X always above Y: every resample gives 1, so the interval is [1, 1].
        let mut rng = bootstrap_rng(1, &[]);
        let iv = improvement_bootstrap(&[&[5.0, 6.0]], &[&[1.0, 2.0]], 300, &mut rng);
        assert_eq!(iv, Interval { lo: 1.0, hi: 1.0 });
        // X = 1, 2, 3 vs Y = 2, 2, 4 (P = 1/3) with a fixed seed: same twice, brackets 1/3.
        let run = || {
            let mut rng = bootstrap_rng(9, &["x", "y"]);
            improvement_bootstrap(&[&[1.0, 2.0, 3.0]], &[&[2.0, 2.0, 4.0]], 2000, &mut rng)
        };
        let a = run();
        assert_eq!(a, run());
        assert!(a.lo < 1.0 / 3.0 && 1.0 / 3.0 < a.hi, "{a:?}");
        assert!(a.lo >= 0.0 && a.hi <= 1.0);
    }

    #[test]
    fn aggregator_groups_rows_and_compares_schemes_within_each_point() {
        // Columns (scheme, u); schemes a and b at u = 1 and 2, one task.
        let mut agg = Aggregator::new(vec!["scheme".into(), "u".into()], vec!["c".into()], 0);
        for (s, u, v) in [
            ("a", "1", 3.0),
            ("b", "1", 1.0),
            ("a", "1", 5.0),
            ("b", "1", 3.0),
            ("a", "2", 0.0),
            ("b", "2", 9.0),
        ] {
            agg.add(&[s, u], "", &[v]);
        }
        assert_eq!(agg.groups(), 4);
        assert_eq!(
            agg.improvement_header(),
            [
                "u",
                "metric",
                "scheme_x",
                "scheme_y",
                "p_improve",
                "lo",
                "hi"
            ]
        );
        let rows = agg.summary_rows(Bootstrap::default());
        let keys: Vec<_> = rows.iter().map(|r| r.group.join("/")).collect();
        assert_eq!(keys, ["a/1", "b/1", "a/2", "b/2"]);
        // a at u = 1: 3, 5 → mean 4, std √2.
        assert_eq!(rows[0].summary.mean, 4.0);
        assert!(close(rows[0].summary.std, 2f64.sqrt()));
        let imp = agg.improvement_rows(Bootstrap::default());
        let got: Vec<_> = imp
            .iter()
            .map(|r| (r.others[0].as_str(), r.scheme_x.as_str(), r.p_improve))
            .collect();
        // u = 1: a (3, 5) vs b (1, 3): 3>1, 5>1, 5>3 and the tie 3=3 → (3 + ½)/4 = 0.875;
        // b over a: 0 + ½ → 0.125. u = 2: 0 vs 9 → 0 and 1.
        assert_eq!(
            got,
            [
                ("1", "a", 0.875),
                ("1", "b", 0.125),
                ("2", "a", 0.0),
                ("2", "b", 1.0)
            ]
        );
        assert!(imp
            .iter()
            .all(|r| r.tasks_compared == 1 && r.tasks_unmatched == 0));
    }
}
