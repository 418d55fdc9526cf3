//! Figures drawn by the binary itself (`mahdrl plot`): readers that stream the run files into
//! small typed series ([`read`]) and one drawing function per kind of figure ([`draw`]), PNG
//! or SVG, with the DejaVu Sans font shipped in `assets/fonts/` (no system font needed).

pub mod draw;
pub mod read;

pub use draw::{draw_bars, draw_curves, draw_nodes, draw_slots, draw_sweep, draw_trajectories};
pub use read::{
    read_bars, read_curves, read_nodes, read_slots, read_sweep, read_trajectories, BandPoint,
    BandSeries, Bar, Bars, CurveSource, Curves, NodeTrace, NodeTraces, SlotCurves, SweepLines,
    Trajectories, UavPath,
};

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The font every figure is drawn with (DejaVu Sans, licence in `assets/fonts/`).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The family name the drawing code asks for.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers [`FONT`] with plotters' text renderer (once per process).
fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, FONT).is_ok()
    });
    if !ok {
        bail!("the embedded font assets/fonts/DejaVuSans.ttf cannot be read");
    }
    Ok(())
}

/// Image format of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Png,
    Svg,
}

/// Where and how a figure is written.
#[derive(Debug, Clone)]
pub struct Figure {
    pub out: PathBuf,
    pub format: Format,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

/// Smallest and largest accepted width or height.
pub const MIN_SIDE: u32 = 300;
pub const MAX_SIDE: u32 = 10_000;

/// Parses `WxH`, e.g. `1200x800`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || {
        format!("expected WIDTHxHEIGHT in pixels such as 1200x800, each in {MIN_SIDE}..={MAX_SIDE}, got `{s}`")
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(MIN_SIDE..=MAX_SIDE).contains(&w) || !(MIN_SIDE..=MAX_SIDE).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Running count, mean and sum of squared deviations (Welford's update).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Welford {
    pub n: usize,
    mean: f64,
    m2: f64,
}

impl Welford {
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.mean
        }
    }

    /// Sample standard deviation (`NaN` below two values).
    pub fn std(&self) -> f64 {
        if self.n < 2 {
            f64::NAN
        } else {
            (self.m2 / (self.n - 1) as f64).sqrt()
        }
    }

    /// Half-width of the 95 % Student-t interval of the mean, t₀.₉₇₅(n − 1)·s/√n; `None`
    /// below two values.
    pub fn ci95(&self) -> Option<f64> {
        (self.n >= 2).then(|| crate::stats::t_975(self.n - 1) * self.std() / (self.n as f64).sqrt())
    }
}

/// Writes the figure atomically: the image is written under a `.partial` name, synced and
/// renamed to `fig.out`. The PNG encoder picks its format from the file name, so a PNG is
/// staged as `NAME.partial.png`.
pub(crate) fn write_figure(
    fig: &Figure,
    draw_svg: impl FnOnce(&mut String) -> Result<()>,
    draw_png: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    register_font()?;
    if let Some(dir) = fig.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        crate::output::create_out_dir(dir)?;
    }
    match fig.format {
        Format::Svg => {
            let mut svg = String::new();
            draw_svg(&mut svg)?;
            crate::output::write_atomic(&fig.out, svg.as_bytes())
        }
        Format::Png => {
            let mut name = fig.out.file_name().unwrap_or_default().to_os_string();
            name.push(".partial.png");
            let partial = fig.out.with_file_name(name);
            let written = draw_png(&partial).and_then(|()| {
                std::fs::File::open(&partial)
                    .and_then(|f| f.sync_all())
                    .with_context(|| format!("{}: cannot sync", partial.display()))?;
                std::fs::rename(&partial, &fig.out)
                    .with_context(|| format!("{}: cannot rename into place", fig.out.display()))
            });
            if written.is_err() {
                let _ = std::fs::remove_file(&partial);
            }
            written
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welford_gives_the_sample_mean_std_and_t_interval() {
        let mut w = Welford::default();
        for x in [2.0, 4.0, 9.0] {
            w.push(x);
        }
        // mean 5; deviations −3, −1, 4 → Σd² = 26, s² = 13; half = t₀.₉₇₅(2)·√13/√3.
        assert!((w.mean() - 5.0).abs() < 1e-12);
        assert!((w.std() - 13f64.sqrt()).abs() < 1e-12);
        let half = 4.302652729911275 * (13.0f64 / 3.0).sqrt();
        assert!((w.ci95().unwrap() - half).abs() < 1e-9);
        let mut one = Welford::default();
        one.push(7.0);
        assert_eq!(one.ci95(), None);
        assert!(one.std().is_nan());
    }

    #[test]
    fn sizes_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_size("1200x800"), Ok((1200, 800)));
        assert_eq!(parse_size("640X480"), Ok((640, 480)));
        for bad in [
            "1200",
            "x800",
            "12x800",
            "1200x800x2",
            "abcxdef",
            "20000x800",
        ] {
            let e = parse_size(bad).unwrap_err();
            assert!(e.contains(&format!("got `{bad}`")), "{e}");
        }
    }
}
