//! One drawing function per figure, each taking the series of [`super::read`].

use super::read::{
    BandSeries, Bar, Bars, CurveSource, Curves, NodeTraces, SlotCurves, SweepLines, Trajectories,
};
use super::{write_figure, Figure, FAMILY};
use anyhow::{anyhow, bail, Result};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Line colours, one per series in turn.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

const TITLE_PX: u32 = 26;
const LABEL_PX: u32 = 18;
const TICK_PX: u32 = 14;
const CAPTION_PX: u32 = 15;

/// Turns a plotters error into ours.
fn drawn<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T> {
    r.map_err(|e| anyhow!("drawing failed: {e}"))
}

/// Draws `f` on a PNG or SVG canvas of the figure's size and writes it.
macro_rules! render {
    ($fig:expr, |$root:ident| $body:block) => {{
        let fig: &Figure = $fig;
        write_figure(
            fig,
            |svg| {
                let canvas = SVGBackend::with_string(svg, fig.size).into_drawing_area();
                let $root = &canvas;
                (|| -> Result<()> { $body })()?;
                drawn(canvas.present())
            },
            |png| {
                let canvas = BitMapBackend::new(png, fig.size).into_drawing_area();
                let $root = &canvas;
                (|| -> Result<()> { $body })()?;
                drawn(canvas.present())
            },
        )
    }};
}

/// The grid, tick labels and axis descriptions every figure uses.
fn draw_mesh<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    x_desc: impl Into<String>,
    y_desc: impl Into<String>,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    drawn(
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style((FAMILY, TICK_PX))
            .axis_desc_style((FAMILY, LABEL_PX))
            .draw(),
    )
}

/// The legend box every figure uses, at `position`, labels `font_px` high.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_px: u32,
) -> Result<()> {
    drawn(
        chart
            .configure_series_labels()
            .position(position)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, font_px))
            .draw(),
    )
}

/// Splits `text` into lines of at most `width` pixels (estimated from the font size).
fn wrap(text: &str, width: u32) -> Vec<String> {
    let max_chars = ((width as f64) / (CAPTION_PX as f64 * 0.55)).max(20.0) as usize;
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > max_chars {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// Fills the canvas, writes `caption` under it and returns the area above the caption.
fn with_caption<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    caption: &str,
) -> Result<DrawingArea<DB, Shift>> {
    drawn(root.fill(&WHITE))?;
    let (w, h) = root.dim_in_pixel();
    let lines = wrap(caption, w.saturating_sub(40));
    let caption_h = 16 + lines.len() as u32 * (CAPTION_PX + 6);
    let (upper, lower) = root.split_vertically(h.saturating_sub(caption_h));
    let style = (FAMILY, CAPTION_PX).into_font().color(&BLACK);
    for (i, line) in lines.iter().enumerate() {
        drawn(lower.draw_text(line, &style, (20, 6 + i as i32 * (CAPTION_PX as i32 + 6))))?;
    }
    Ok(upper)
}

/// The range of `values` padded by 5 % (±1 when they are all equal).
fn padded(values: impl Iterator<Item = f64>) -> Result<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        bail!("nothing to draw: no finite value");
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    Ok((lo - pad, hi + pad))
}

/// Lines with shaded 95 % bands, one per series, on `area`.
fn band_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[BandSeries],
    legend: impl Fn(&BandSeries) -> String,
) -> Result<()> {
    let points = || series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = padded(points().map(|p| p.x))?;
    let (y0, y1) = padded(points().flat_map(|p| {
        let h = p.half.unwrap_or(0.0);
        [p.mean - h, p.mean + h]
    }))?;
    let mut chart = drawn(
        ChartBuilder::on(area)
            .caption(title, (FAMILY, TITLE_PX))
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(85)
            .build_cartesian_2d(x0..x1, y0..y1),
    )?;
    draw_mesh(&mut chart, x_desc, y_desc)?;
    // Bands first, the lines over them: one polygon per stretch of points with a band.
    for (i, s) in series.iter().enumerate() {
        let fill = color(i).mix(0.2).filled();
        for stretch in s.points.split(|p| p.half.is_none()) {
            if stretch.is_empty() {
                continue;
            }
            let upper = stretch
                .iter()
                .map(|p| (p.x, p.mean + p.half.unwrap_or(0.0)));
            let lower = stretch
                .iter()
                .rev()
                .map(|p| (p.x, p.mean - p.half.unwrap_or(0.0)));
            let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
            drawn(chart.draw_series(std::iter::once(Polygon::new(outline, fill))))?;
        }
    }
    for (i, s) in series.iter().enumerate() {
        let c = color(i);
        drawn(chart.draw_series(LineSeries::new(
            s.points.iter().map(|p| (p.x, p.mean)),
            c.stroke_width(2),
        )))?
        .label(legend(s))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, LABEL_PX)
}

/// "no band for a, b: one seed" style note, empty when every series has a band.
fn no_band_note(series: &[BandSeries], what: &str) -> String {
    let single: Vec<&str> = series
        .iter()
        .filter(|s| s.samples < 2)
        .map(|s| s.name.as_str())
        .collect();
    if single.is_empty() {
        String::new()
    } else {
        format!(" No band for {}: one {what} only.", single.join(", "))
    }
}

fn plural(n: usize, one: &str) -> String {
    if n == 1 {
        format!("1 {one}")
    } else {
        format!("{n} {one}s")
    }
}

/// The axis label of a `train.csv` column, with its unit.
fn column_label(column: &str) -> String {
    match column {
        "c_total" => "C_total per episode (bits/Hz)".to_string(),
        "elapsed_s" => "elapsed wall time (s)".to_string(),
        "return_sac" | "return_dqn" => format!("{column} (reward units per episode)"),
        "return_std" => "σ of the discounted tier-1 return (reward units)".to_string(),
        "wn_min_data" => "least-served WN's data per episode (bits/Hz)".to_string(),
        "uav_min_end_battery_j" => "lowest UAV battery at the episode's end (J)".to_string(),
        "entropy" => "policy entropy (nats)".to_string(),
        "alpha" | "epsilon" => format!("{column} (dimensionless)"),
        c if c.starts_with("r_") => format!("{c} (reward units per slot)"),
        c if c.starts_with("q_abs") || c.starts_with("dqn_q_abs") => format!("{c} (reward units)"),
        // losses, gradient norms and the dual weights: the column's own scale
        other => other.to_string(),
    }
}

/// Learning curves (Fig. 4).
pub fn draw_curves(curves: &Curves, fig: &Figure) -> Result<()> {
    let caption = format!(
        "Line: mean across seeds (runs) of each run's rolling mean of {} over the last {} \
         {}. Band: 95 % Student-t interval of that mean across seeds, \
         t(0.975, n−1)·s/√n with n seeds and s their sample standard deviation.{}",
        curves.column,
        curves.window,
        match curves.source {
            CurveSource::Train => "episodes",
            CurveSource::Validate =>
                "validations (validate.csv: the test stage on the validation episodes)",
        },
        no_band_note(&curves.series, "seed")
    );
    let title = match curves.source {
        CurveSource::Train => format!("Training: {} per episode", curves.column),
        CurveSource::Validate => format!("Validation: {} of the test stage", curves.column),
    };
    render!(fig, |root| {
        let area = with_caption(root, &caption)?;
        band_chart(
            &area,
            &title,
            "training episode",
            &column_label(&curves.column),
            &curves.series,
            |s| format!("{} ({})", s.name, plural(s.samples, "seed")),
        )
    })
}

/// C_total accumulated over the slots of the test stage (Fig. 5).
pub fn draw_slots(slots: &SlotCurves, fig: &Figure) -> Result<()> {
    let pooled = if slots.inputs > 1 {
        format!(
            " (the episodes of {} slots.csv files pooled, e.g. one per training seed: n = files × episodes)",
            slots.inputs
        )
    } else {
        String::new()
    };
    let caption = format!(
        "Line: C_total accumulated up to each slot, mean over the evaluation episodes{pooled}. \
         Band: 95 % Student-t interval of that mean over episodes, t(0.975, n−1)·s/√n.{}",
        no_band_note(&slots.series, "episode")
    );
    render!(fig, |root| {
        let area = with_caption(root, &caption)?;
        band_chart(
            &area,
            "Test stage: C_total accumulated over slots",
            "time slot t (1 slot = scenario.slot_s seconds)",
            "accumulated C_total (bits/Hz)",
            &slots.series,
            |s| format!("{} ({})", s.name, plural(s.samples, "episode")),
        )
    })
}

/// The axis label of a `sweep merge` metric, with its unit.
fn metric_label(metric: &str) -> String {
    match metric {
        "c_total_mean" => "mean C_total per episode (bits/Hz)".to_string(),
        "wn_cmin_met_mean" => "fraction of WNs meeting C_min".to_string(),
        "uav_battery_ok_rate" => {
            "fraction of episodes with the UAV battery constraint met".to_string()
        }
        "safety_violations_mean" => "safety violations per episode".to_string(),
        "train_s" => "training wall time (s)".to_string(),
        "eval_s" => "evaluation wall time (s)".to_string(),
        other => other.to_string(),
    }
}

/// A metric of `stats.csv` against a swept key, one line per series with 95 % interval
/// whiskers (Figs. 6, 9, 10).
pub fn draw_sweep(lines: &SweepLines, fig: &Figure) -> Result<()> {
    let points = || lines.series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = padded(points().map(|p| p.x))?;
    let (y0, y1) = padded(points().flat_map(|p| {
        let h = p.half.unwrap_or(0.0);
        [p.mean - h, p.mean + h]
    }))?;
    let (n_lo, n_hi) = points().fold((usize::MAX, 0), |(lo, hi), p| (lo.min(p.n), hi.max(p.n)));
    let seeds = if n_lo == n_hi {
        plural(n_hi, "seed")
    } else {
        format!("{n_lo}–{n_hi} seeds")
    };
    let no_whisker = if n_lo < 2 {
        " No whisker where a point has one seed only."
    } else {
        ""
    };
    let caption = format!(
        "Points: mean of {} over the seeds of each sweep point ({seeds}; stats.csv `mean`). \
         Whiskers (in the line's colour, side by side where lines share an x): 95 % \
         Student-t interval of that mean across seeds, t(0.975, n−1)·s/√n (stats.csv \
         `ci95_t`).{no_whisker}",
        lines.metric
    );
    let title = format!("{} vs {}", lines.metric, lines.x_key);
    let y_desc = metric_label(&lines.metric);
    render!(fig, |root| {
        let area = with_caption(root, &caption)?;
        let mut chart = drawn(
            ChartBuilder::on(&area)
                .caption(&title, (FAMILY, TITLE_PX))
                .margin(15)
                .x_label_area_size(55)
                .y_label_area_size(85)
                .build_cartesian_2d(x0..x1, y0..y1),
        )?;
        draw_mesh(&mut chart, lines.x_key.as_str(), y_desc.as_str())?;
        // Each line's whiskers in its colour, side by side where lines share an x.
        let cap = 0.006 * (x1 - x0);
        let count = lines.series.len() as f64;
        for (i, s) in lines.series.iter().enumerate() {
            let dx = (i as f64 - (count - 1.0) / 2.0) * 2.5 * cap;
            for p in &s.points {
                if let Some(h) = p.half {
                    let (x, lo, hi) = (p.x + dx, p.mean - h, p.mean + h);
                    let whisker = vec![
                        (x - cap, hi),
                        (x + cap, hi),
                        (x, hi),
                        (x, lo),
                        (x - cap, lo),
                        (x + cap, lo),
                    ];
                    drawn(chart.draw_series(std::iter::once(PathElement::new(
                        whisker,
                        color(i).stroke_width(1),
                    ))))?;
                }
            }
        }
        for (i, s) in lines.series.iter().enumerate() {
            let c = color(i);
            drawn(chart.draw_series(LineSeries::new(
                s.points.iter().map(|p| (p.x, p.mean)),
                c.stroke_width(2),
            )))?
            .label(&s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)));
            drawn(
                chart.draw_series(
                    s.points
                        .iter()
                        .map(|p| Circle::new((p.x, p.mean), 4, c.filled())),
                ),
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, LABEL_PX)
    })
}

/// Bars of mean C_total per scheme with interval whiskers.
pub fn draw_bars(bars: &Bars, fig: &Figure) -> Result<()> {
    if bars.bars.is_empty() {
        bail!("nothing to draw: no scheme");
    }
    let caption = "Bar: mean C_total per episode. Whisker: 95 % interval — for a scheme from \
                   one eval.csv row its c_total_ci95 (Student-t over the evaluation episodes); \
                   for several rows (e.g. one per training seed) the Student-t interval of \
                   their c_total_mean across rows, t(0.975, n−1)·s/√n. No whisker where there \
                   is no interval.";
    let n = bars.bars.len();
    let (_, y1) = padded(bars.bars.iter().flat_map(|b| {
        let h = b.half.unwrap_or(0.0);
        [0.0, b.mean + h, b.mean - h]
    }))?;
    let y0 = bars
        .bars
        .iter()
        .map(|b| b.mean - b.half.unwrap_or(0.0))
        .fold(0.0f64, f64::min);
    let y0 = if y0 < 0.0 { y0 - 0.05 * (y1 - y0) } else { 0.0 };
    // Headroom for the legend (≈ 6 % of the height a row): it covers no whisker.
    let y1 = y1 + (0.06 * n as f64 + 0.05) * (y1 - y0);
    let names: Vec<String> = bars.bars.iter().map(|b| b.name.clone()).collect();
    render!(fig, |root| {
        let area = with_caption(root, caption)?;
        let mut chart = drawn(
            ChartBuilder::on(&area)
                .caption("Mean C_total per scheme", (FAMILY, TITLE_PX))
                .margin(15)
                .x_label_area_size(55)
                .y_label_area_size(85)
                .build_cartesian_2d(-0.6..n as f64 - 0.4, y0..y1),
        )?;
        drawn(
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_desc("scheme")
                .y_desc("mean C_total per episode (bits/Hz)")
                .x_label_formatter(&|_: &f64| String::new())
                .label_style((FAMILY, TICK_PX))
                .axis_desc_style((FAMILY, LABEL_PX))
                .draw(),
        )?;
        let name_style = (FAMILY, TICK_PX)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top));
        for (i, name) in names.iter().enumerate() {
            drawn(chart.draw_series(std::iter::once(
                EmptyElement::at((i as f64, y0))
                    + Text::new(name.clone(), (0, 8), name_style.clone()),
            )))?;
        }
        for (i, b) in bars.bars.iter().enumerate() {
            let c = color(i);
            let x = i as f64;
            let label = match (b.rows, b.half) {
                (1, _) => b.name.clone(),
                (r, _) => format!("{} ({r} rows)", b.name),
            };
            drawn(chart.draw_series(std::iter::once(Rectangle::new(
                [(x - 0.35, 0.0), (x + 0.35, b.mean)],
                c.mix(0.8).filled(),
            ))))?
            .label(label)
            .legend(move |(px, py)| Rectangle::new([(px, py - 6), (px + 18, py + 6)], c.filled()));
        }
        for (i, b) in bars.bars.iter().enumerate() {
            if let Some(h) = b.half {
                let x = i as f64;
                let (lo, hi) = (b.mean - h, b.mean + h);
                // Cap, stem, cap as three paths: one polyline turning by 180° at the caps is
                // stroked with miter spikes (see `path_runs`).
                let whisker = [
                    [(x - 0.1, hi), (x + 0.1, hi)],
                    [(x, hi), (x, lo)],
                    [(x - 0.1, lo), (x + 0.1, lo)],
                ];
                drawn(
                    chart.draw_series(
                        (whisker.into_iter())
                            .map(|s| PathElement::new(s.to_vec(), BLACK.stroke_width(2))),
                    ),
                )?;
            }
        }
        draw_legend(&mut chart, bars_legend_corner(bars), LABEL_PX)
    })
}

/// A path as polylines that break at every turn sharper than 120°. plotters strokes a wide
/// polyline with mitred joins, and at a turn near 180° (a UAV shuttling between two WNs) the
/// miter runs far beyond the path, drawn as a spike across the chart; at 120° it reaches
/// twice the half-width. Repeated points (hovering slots) are dropped.
fn path_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for &p in points {
        if run.last() == Some(&p) {
            continue;
        }
        if let [.., a, b] = run[..] {
            let (d1, d2) = ((b.0 - a.0, b.1 - a.1), (p.0 - b.0, p.1 - b.1));
            let dot = d1.0 * d2.0 + d1.1 * d2.1;
            if dot < -0.5 * d1.0.hypot(d1.1) * d2.0.hypot(d2.1) {
                runs.push(std::mem::replace(&mut run, vec![b]));
            }
        }
        run.push(p);
    }
    if run.len() > 1 || runs.is_empty() {
        runs.push(run);
    }
    runs
}

/// UAV trajectories with their WET slots and the WN positions (Fig. 8).
pub fn draw_trajectories(t: &Trajectories, fig: &Figure) -> Result<()> {
    let caption = format!(
        "Lines: each UAV's position q_u[t] at the start of every slot (square: slot 1). \
         Dots: slots with WET on (Z_u[t] = 1). Triangles: WN positions. Scheme {}, episode {}.",
        t.scheme, t.episode
    );
    let title = format!("UAV trajectories ({}, episode {})", t.scheme, t.episode);
    render!(fig, |root| {
        let area = with_caption(root, &caption)?;
        let mut chart = drawn(
            ChartBuilder::on(&area)
                .caption(&title, (FAMILY, TITLE_PX))
                .margin(15)
                .x_label_area_size(55)
                .y_label_area_size(85)
                .build_cartesian_2d(0.0..t.area_m[0], 0.0..t.area_m[1]),
        )?;
        draw_mesh(&mut chart, "x (m)", "y (m)")?;
        for (i, u) in t.uavs.iter().enumerate() {
            let c = color(i);
            drawn(
                chart.draw_series(
                    path_runs(&u.points)
                        .into_iter()
                        .map(|run| PathElement::new(run, c.stroke_width(2))),
                ),
            )?
            .label(format!("UAV {}", u.uav))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)));
            if let Some(&start) = u.points.first() {
                drawn(chart.draw_series(std::iter::once(Cross::new(start, 0, c))))?;
                drawn(chart.draw_series(std::iter::once(
                    EmptyElement::at(start) + Rectangle::new([(-5, -5), (5, 5)], c.filled()),
                )))?;
            }
            if !u.wet.is_empty() {
                drawn(chart.draw_series(u.wet.iter().map(|&p| Circle::new(p, 5, c.filled()))))?
                    .label(format!("UAV {}: WET on", u.uav))
                    .legend(move |(x, y)| Circle::new((x + 12, y), 5, c.filled()));
            }
        }
        let wn_style = BLACK.filled();
        drawn(
            chart.draw_series(
                t.wn_positions
                    .iter()
                    .map(|&[x, y]| TriangleMarker::new((x, y), 8, wn_style)),
            ),
        )?
        .label("WN")
        .legend(move |(x, y)| TriangleMarker::new((x + 12, y), 8, wn_style));
        let text = (FAMILY, TICK_PX).into_font().color(&BLACK);
        for (w, &[x, y]) in t.wn_positions.iter().enumerate() {
            drawn(chart.draw_series(std::iter::once(
                EmptyElement::at((x, y))
                    + Text::new(format!("WN {}", w + 1), (8, -18), text.clone()),
            )))?;
        }
        draw_legend(&mut chart, emptiest_corner(t), LABEL_PX)
    })
}

/// The chart corner whose box (a third of the width, a quarter of the height, about the
/// legend's size) holds the fewest UAV positions and WNs, so the legend hides least; ties go
/// to the upper right, then upper left, lower right, lower left.
fn emptiest_corner(t: &Trajectories) -> SeriesLabelPosition {
    let [x, y] = t.area_m;
    let points = t
        .uavs
        .iter()
        .flat_map(|u| u.points.iter().copied())
        .chain(t.wn_positions.iter().map(|&[px, py]| (px, py)));
    let mut counts = [0usize; 4];
    for (px, py) in points {
        let (left, right) = (px <= x / 3.0, px >= x * 2.0 / 3.0);
        let (low, high) = (py <= y / 4.0, py >= y * 3.0 / 4.0);
        for (i, inside) in [high && right, high && left, low && right, low && left]
            .into_iter()
            .enumerate()
        {
            counts[i] += inside as usize;
        }
    }
    match (0..4).min_by_key(|&i| counts[i]) {
        Some(1) => SeriesLabelPosition::UpperLeft,
        Some(2) => SeriesLabelPosition::LowerRight,
        Some(3) => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// The upper corner above the lower of the first and last bars' tops (whisker included),
/// so the legend covers no bar or whisker there; the upper right on a tie.
fn bars_legend_corner(bars: &Bars) -> SeriesLabelPosition {
    let top = |b: &Bar| b.mean + b.half.unwrap_or(0.0);
    match (bars.bars.first(), bars.bars.last()) {
        (Some(first), Some(last)) if top(first) < top(last) => SeriesLabelPosition::UpperLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// WN types (top) and batteries (bottom) over one episode (Fig. 7).
pub fn draw_nodes(n: &NodeTraces, fig: &Figure) -> Result<()> {
    if n.wns.iter().all(|w| w.slots.is_empty()) {
        bail!("nothing to draw: no slot");
    }
    let caption = format!(
        "Top: each WN's type F_w[t] at the start of slot t, drawn as a step between the WN's \
         E-node (low) and I-node (high) levels. Bottom: battery B_w[t] at the start of slot t. \
         Scheme {}, episode {}.",
        n.scheme, n.episode
    );
    let title = format!(
        "WN types and batteries ({}, episode {})",
        n.scheme, n.episode
    );
    let slots = || n.wns.iter().flat_map(|w| w.slots.iter().map(|&s| s as f64));
    let (x0, x1) = padded(slots())?;
    let (b0, b1) = padded(
        n.wns
            .iter()
            .flat_map(|w| w.battery_j.iter().map(|b| b * 1e3)),
    )?;
    let count = n.wns.len();
    let level = |w: usize| 4 * (count - w) as i32; // WN 1 on top: E at the level, I two above
    render!(fig, |root| {
        let area = with_caption(root, &caption)?;
        let area = drawn(area.titled(&title, (FAMILY, TITLE_PX)))?;
        let (_, h) = area.dim_in_pixel();
        let (top, bottom) = area.split_vertically(h / 2);
        let mut types = drawn(
            ChartBuilder::on(&top)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(110)
                .build_cartesian_2d(x0..x1, -1..level(1) + 3),
        )?;
        drawn(
            types
                .configure_mesh()
                .disable_y_mesh()
                .x_desc("time slot t")
                .y_desc("WN type (low: E-node, high: I-node)")
                .y_labels(4 * count + 4)
                .y_label_formatter(&|v: &i32| {
                    let w = count as i32 - v.div_euclid(4);
                    if v.rem_euclid(4) == 1 && w >= 1 {
                        format!("WN {w}")
                    } else {
                        String::new()
                    }
                })
                .label_style((FAMILY, TICK_PX))
                .axis_desc_style((FAMILY, LABEL_PX))
                .draw(),
        )?;
        for (i, w) in n.wns.iter().enumerate() {
            let c = color(i);
            let base = level(w.wn);
            let mut steps: Vec<(f64, i32)> = Vec::new();
            for (k, (&s, &inode)) in w.slots.iter().zip(&w.inode).enumerate() {
                let y = base + 2 * i32::from(inode);
                if k > 0 {
                    steps.push((s as f64, steps[steps.len() - 1].1));
                }
                steps.push((s as f64, y));
            }
            drawn(types.draw_series(LineSeries::new(steps, c.stroke_width(2))))?
                .label(format!("WN {}", w.wn))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))
                });
        }
        draw_legend(&mut types, SeriesLabelPosition::UpperRight, TICK_PX)?;
        let mut battery = drawn(
            ChartBuilder::on(&bottom)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(110)
                .build_cartesian_2d(x0..x1, b0..b1),
        )?;
        draw_mesh(&mut battery, "time slot t", "battery B_w (mJ)")?;
        for (i, w) in n.wns.iter().enumerate() {
            let c = color(i);
            let pts = w
                .slots
                .iter()
                .zip(&w.battery_j)
                .map(|(&s, &b)| (s as f64, b * 1e3));
            drawn(battery.draw_series(LineSeries::new(pts, c.stroke_width(2))))?
                .label(format!("WN {}", w.wn))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))
                });
        }
        draw_legend(&mut battery, SeriesLabelPosition::UpperRight, TICK_PX)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Axis labels name a column's unit only where it has one.
    #[test]
    fn column_labels_carry_the_units_of_train_csv() {
        assert_eq!(column_label("c_total"), "C_total per episode (bits/Hz)");
        assert!(column_label("wn_min_data").ends_with("(bits/Hz)"));
        assert!(column_label("uav_min_end_battery_j").ends_with("(J)"));
        assert_eq!(column_label("r_wet"), "r_wet (reward units per slot)");
        assert_eq!(column_label("q_abs_max"), "q_abs_max (reward units)");
        assert_eq!(column_label("epsilon"), "epsilon (dimensionless)");
        assert_eq!(column_label("loss_q"), "loss_q");
    }

    /// The legend goes above the lower end: the last bar (10 + 2) is below the first (50);
    /// a first bar of 5 ± 1 is below the last's 12; equal tops and one bar: upper right.
    #[test]
    fn the_bars_legend_goes_above_the_lower_end() {
        let bar = |mean: f64, half: Option<f64>| Bar {
            name: "s".into(),
            mean,
            half,
            rows: 1,
        };
        let bars = |v: Vec<Bar>| Bars { bars: v };
        let corner = |v| format!("{:?}", bars_legend_corner(&bars(v)));
        let right = format!("{:?}", SeriesLabelPosition::UpperRight);
        let left = format!("{:?}", SeriesLabelPosition::UpperLeft);
        assert_eq!(corner(vec![bar(50.0, None), bar(10.0, Some(2.0))]), right);
        assert_eq!(
            corner(vec![
                bar(5.0, Some(1.0)),
                bar(1.0, None),
                bar(10.0, Some(2.0))
            ]),
            left
        );
        assert_eq!(corner(vec![bar(4.0, Some(1.0)), bar(5.0, None)]), right);
        assert_eq!(corner(vec![bar(4.0, None)]), right);
    }

    /// Draws `runs` 2 px wide on a 300 m × 300 m chart of 600 × 600 px (as `plot
    /// trajectories` does) and returns how many drawn pixels lie more than 3 m outside the
    /// points' bounding box.
    fn pixels_off_the_path(runs: Vec<Vec<(f64, f64)>>) -> usize {
        let points: Vec<(f64, f64)> = runs.iter().flatten().copied().collect();
        let (w, h) = (600usize, 600usize);
        let mut buf = vec![255u8; w * h * 3];
        {
            let root =
                BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
            let mut chart = ChartBuilder::on(&root)
                .build_cartesian_2d(0.0..300.0, 0.0..300.0)
                .unwrap();
            let style = RED.stroke_width(2);
            chart
                .draw_series(runs.into_iter().map(|r| PathElement::new(r, style)))
                .unwrap();
            root.present().unwrap();
        }
        let lo = |f: fn(&(f64, f64)) -> f64| points.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = |f: fn(&(f64, f64)) -> f64| points.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1, y0, y1) = (lo(|p| p.0), hi(|p| p.0), lo(|p| p.1), hi(|p| p.1));
        let mut off = 0;
        for py in 0..h {
            for px in 0..w {
                if buf[(py * w + px) * 3..(py * w + px) * 3 + 3] != [255, 255, 255] {
                    let (x, y) = (px as f64 / 2.0, 300.0 - py as f64 / 2.0);
                    if x < x0 - 3.0 || x > x1 + 3.0 || y < y0 - 3.0 || y > y1 + 3.0 {
                        off += 1;
                    }
                }
            }
        }
        off
    }

    /// Three slots of `greedy` on the network example (`simulate --seed 77`, episode 1, UAV 1):
    /// 4.1 m out, then 30 m back at 179.6° to the way out. As one polyline (plotters 0.3.7)
    /// the turn drew 99 pixels beyond the path here, and a spike across the whole chart in the
    /// figure; broken at the turn, nothing lies beyond the stroke.
    #[test]
    fn a_sharp_turn_stays_within_its_stroke() {
        let (a, b, c) = (
            (176.86320965806425, 69.2813499757221),
            (180.34718548864632, 71.38619459811429),
            (154.7246276130999, 55.782203829266905),
        );
        assert_eq!(path_runs(&[a, b, c]), vec![vec![a, b], vec![b, c]]);
        assert_eq!(pixels_off_the_path(path_runs(&[a, b, c])), 0);
        // A hovering slot (b repeated) changes nothing.
        assert_eq!(path_runs(&[a, b, b, c]), path_runs(&[a, b, c]));
    }

    /// The legend goes to the corner box (x beyond a third of 300 m from the edge, y beyond a
    /// quarter) with the fewest points: a path along the top edge and the right edge leaves
    /// the lower left free; nothing anywhere keeps the upper right; a tie between the lower
    /// corners goes to the lower right.
    #[test]
    fn the_legend_goes_to_the_emptiest_corner() {
        let path = |points: Vec<(f64, f64)>| super::super::read::UavPath {
            uav: 1,
            points,
            wet: Vec::new(),
        };
        let t = |points: Vec<(f64, f64)>, wns: Vec<[f64; 2]>| Trajectories {
            scheme: "greedy".into(),
            episode: 1,
            area_m: [300.0, 300.0],
            wn_positions: wns,
            uavs: vec![path(points)],
        };
        let corner = |t: &Trajectories| format!("{:?}", emptiest_corner(t));
        // Upper left (20, 280), upper right (280, 280), lower right (280, 20): 1 point each.
        let edge = t(vec![(20.0, 280.0), (280.0, 280.0), (280.0, 20.0)], vec![]);
        assert_eq!(corner(&edge), "LowerLeft");
        assert_eq!(corner(&t(vec![], vec![])), "UpperRight");
        // Two points upper right, one upper left, a WN in each lower corner: upper left.
        let top = t(
            vec![(250.0, 250.0), (260.0, 290.0), (10.0, 290.0)],
            vec![[10.0, 10.0], [290.0, 10.0]],
        );
        assert_eq!(corner(&top), "UpperLeft");
        // Upper corners taken twice each, lower ones once: the lower right wins the tie.
        let both = t(
            vec![(250.0, 250.0), (260.0, 290.0), (10.0, 290.0), (20.0, 280.0)],
            vec![[10.0, 10.0], [290.0, 10.0]],
        );
        assert_eq!(corner(&both), "LowerRight");
    }

    /// Turns of 90° and of exactly 120° keep one polyline; 120.1° breaks it; a straight
    /// double-back breaks it; a hover-only path is one point.
    #[test]
    fn runs_break_only_at_turns_sharper_than_120_degrees() {
        let square = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
        assert_eq!(path_runs(&square), vec![square.to_vec()]);
        // 120°: from +x to the direction (cos 120°, sin 120°) = (−0.5, 0.866…): dot = −0.5·|d1||d2|.
        let at_120 = [(0.0, 0.0), (2.0, 0.0), (1.0, 3f64.sqrt())];
        assert_eq!(path_runs(&at_120).len(), 1);
        let t = 120.1f64.to_radians();
        let past = [(0.0, 0.0), (2.0, 0.0), (2.0 + 2.0 * t.cos(), 2.0 * t.sin())];
        assert_eq!(path_runs(&past).len(), 2);
        let back = [(0.0, 0.0), (5.0, 0.0), (1.0, 0.0), (4.0, 0.0)];
        assert_eq!(
            path_runs(&back),
            vec![
                vec![(0.0, 0.0), (5.0, 0.0)],
                vec![(5.0, 0.0), (1.0, 0.0)],
                vec![(1.0, 0.0), (4.0, 0.0)]
            ]
        );
        assert_eq!(path_runs(&[(3.0, 3.0), (3.0, 3.0)]), vec![vec![(3.0, 3.0)]]);
    }
}
