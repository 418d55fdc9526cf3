//! The `plot sweep` figure's reader: one metric of a `sweep merge` stats.csv against a
//! swept key (Figs. 6, 9, 10).

use super::*;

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
