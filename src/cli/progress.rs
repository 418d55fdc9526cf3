//! A one-line progress bar on stderr, fitted to the terminal's width, that appears only
//! once a run has lasted a second, and never when stderr is not a terminal (CI logs stay
//! clean).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::cell::{Cell, RefCell};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

pub struct Progress {
    bar: ProgressBar,
    total: u64,
    /// What is counted: `ep 3/10`, `episode 3/10`.
    unit: &'static str,
    prefix: RefCell<String>,
    started: Instant,
    /// The first position updated to and when (the ETA counts from there).
    first: Cell<Option<(u64, Instant)>>,
    shown: Cell<bool>,
    enabled: bool,
}

impl Progress {
    pub fn new(total: u64, unit: &'static str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template("{msg}") {
            bar.set_style(style);
        }
        Self {
            bar,
            total,
            unit,
            prefix: RefCell::new(String::new()),
            started: Instant::now(),
            first: Cell::new(None),
            shown: Cell::new(false),
            enabled: std::io::stderr().is_terminal(),
        }
    }

    /// Text before the bar (e.g. the scheme).
    pub fn set_prefix(&self, prefix: String) {
        *self.prefix.borrow_mut() = prefix;
    }

    /// Shows `pos` of the total with `msg` (one line, fitted to the terminal).
    pub fn update(&self, pos: u64, msg: &str) {
        let now = Instant::now();
        let (pos0, t0) = match self.first.get() {
            Some(f) => f,
            None => {
                self.first.set(Some((pos, now)));
                (pos, now)
            }
        };
        if !self.enabled {
            return;
        }
        if !self.shown.get() && self.started.elapsed() > Duration::from_secs(1) {
            self.shown.set(true);
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        let eta = eta(
            pos - pos0.min(pos),
            now - t0,
            self.total.saturating_sub(pos),
        );
        let line = fit_line(
            terminal_width(),
            &self.prefix.borrow(),
            &self.bar_counter(pos),
            pos,
            self.total,
            msg,
            &eta,
        );
        self.bar.set_message(line);
    }

    fn bar_counter(&self, pos: u64) -> String {
        format!("{} {pos}/{}", self.unit, self.total)
    }

    /// Prints a line on stderr above the bar.
    pub fn println(&self, msg: String) {
        self.bar.suspend(|| eprintln!("{msg}"));
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// A run that ends with an error clears its bar too, before the `error:` line.
impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

/// `ETA 3m05s` from `done` steps in `elapsed` and `left` to go (`ETA ?` before a step).
pub fn eta(done: u64, elapsed: Duration, left: u64) -> String {
    if done == 0 {
        return "ETA ?".into();
    }
    let s = (elapsed.as_secs_f64() / done as f64 * left as f64).round() as u64;
    match s {
        0..60 => format!("ETA {s}s"),
        60..3600 => format!("ETA {}m{:02}s", s / 60, s % 60),
        _ => format!("ETA {}h{:02}m", s / 3600, s % 3600 / 60),
    }
}

/// `prefix [####----] counter msg eta` in at most `width` characters: the bar (at most 30
/// wide) only where everything else fits beside it, then the message shortened with `…`
/// (or left out), then the ETA and the prefix left out; the counter stays.
pub fn fit_line(
    width: usize,
    prefix: &str,
    counter: &str,
    pos: u64,
    total: u64,
    msg: &str,
    eta: &str,
) -> String {
    fn join(parts: &[&str]) -> String {
        parts
            .iter()
            .filter(|p| !p.is_empty())
            .copied()
            .collect::<Vec<_>>()
            .join(" ")
    }
    let len = |s: &str| s.chars().count();
    const BAR_MIN: usize = 7;
    const BAR_MAX: usize = 30;
    let full = join(&[prefix, counter, msg, eta]);
    if let Some(room) = width.checked_sub(len(&full) + 1) {
        if room >= BAR_MIN {
            let inner = room.min(BAR_MAX) - 2;
            let filled = (inner as u64 * pos.min(total) / total.max(1)) as usize;
            let bar = format!("[{}{}]", "#".repeat(filled), "-".repeat(inner - filled));
            return join(&[prefix, &bar, counter, msg, eta]);
        }
    }
    let mut msg = msg.to_string();
    let fixed = len(&join(&[prefix, counter, eta]));
    if fixed + 1 + len(&msg) > width {
        let room = width.saturating_sub(fixed + 1);
        msg = if room >= 6 {
            msg.chars()
                .take(room - 1)
                .collect::<String>()
                .trim_end()
                .to_string()
                + "…"
        } else {
            String::new()
        };
    }
    for line in [
        join(&[prefix, counter, &msg, eta]),
        join(&[prefix, counter, &msg]),
        join(&[counter, &msg]),
    ] {
        if len(&line) <= width {
            return line;
        }
    }
    counter.chars().take(width).collect()
}

/// Columns of the terminal on stderr (`COLUMNS`, else 80, where it cannot be asked).
fn terminal_width() -> usize {
    tty_columns()
        .or_else(|| std::env::var("COLUMNS").ok()?.parse().ok())
        .filter(|&w| w > 0)
        .unwrap_or(80)
}

#[cfg(all(
    target_os = "linux",
    any(
        target_arch = "x86_64",
        target_arch = "x86",
        target_arch = "aarch64",
        target_arch = "arm",
        target_arch = "riscv64"
    )
))]
fn tty_columns() -> Option<usize> {
    #[repr(C)]
    struct Winsize {
        rows: u16,
        cols: u16,
        x_pixels: u16,
        y_pixels: u16,
    }
    const TIOCGWINSZ: std::ffi::c_ulong = 0x5413;
    extern "C" {
        fn ioctl(fd: std::ffi::c_int, request: std::ffi::c_ulong, ...) -> std::ffi::c_int;
    }
    let mut ws = Winsize {
        rows: 0,
        cols: 0,
        x_pixels: 0,
        y_pixels: 0,
    };
    // SAFETY: TIOCGWINSZ writes one `struct winsize` (four u16) to the pointer given.
    let rc = unsafe { ioctl(2, TIOCGWINSZ, &mut ws as *mut Winsize) };
    (rc == 0 && ws.cols > 0).then_some(ws.cols as usize)
}

#[cfg(not(all(
    target_os = "linux",
    any(
        target_arch = "x86_64",
        target_arch = "x86",
        target_arch = "aarch64",
        target_arch = "arm",
        target_arch = "riscv64"
    )
)))]
fn tty_columns() -> Option<usize> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRAIN_MSG: &str = "C_total 1234.5 avg20 1200.3 α 0.123 ε 0.456";

    #[test]
    fn every_line_fits_its_width() {
        for width in 0..=140 {
            for (prefix, counter, msg) in [
                ("phase-division T̄=8", "ep 1000/6000", TRAIN_MSG),
                ("", "episode 3/10", "C_total 12.34"),
                ("eval", "episode 250/1000", "phase-division"),
            ] {
                let line = fit_line(width, prefix, counter, 3, 10, msg, "ETA 1h02m");
                assert!(
                    line.chars().count() <= width,
                    "width {width}: {line:?} is {} long",
                    line.chars().count()
                );
                assert!(!line.contains('\n'));
            }
        }
    }

    #[test]
    fn the_bar_shrinks_and_goes_then_the_message_is_shortened() {
        // Everything else is 12 + 1 + 13 + 1 + 6 = 33 characters; at 80 columns the bar
        // gets its most, 30 (28 inside), 3/10 of it filled: 28·3/10 = 8.4 → 8.
        assert_eq!(
            fit_line(80, "", "episode 3/10", 3, 10, "C_total 12.34", "ETA 5s"),
            "[########--------------------] episode 3/10 C_total 12.34 ETA 5s"
        );
        // At 45: 45 − 33 − 1 = 11 for the bar, 9 inside, 9·3/10 = 2.7 → 2.
        assert_eq!(
            fit_line(45, "", "episode 3/10", 3, 10, "C_total 12.34", "ETA 5s"),
            "[##-------] episode 3/10 C_total 12.34 ETA 5s"
        );
        // The train line at 80 columns: prefix 19 (T̄ is two characters) + counter 12 +
        // ETA 9 + 2 spaces = 42, leaving 80 − 42 − 1 = 37 for the 43-character message:
        // 36 of it (the last a space, dropped) and `…`.
        let line = fit_line(
            80,
            "phase-division T̄=8",
            "ep 1000/6000",
            1000,
            6000,
            TRAIN_MSG,
            "ETA 1h02m",
        );
        assert_eq!(
            line,
            "phase-division T̄=8 ep 1000/6000 C_total 1234.5 avg20 1200.3 α 0.123… ETA 1h02m"
        );
        assert_eq!(line.chars().count(), 79);
        // Too narrow for anything but the counter.
        assert_eq!(
            fit_line(14, "mahdrl", "ep 1000/6000", 1, 2, TRAIN_MSG, "ETA 5s"),
            "ep 1000/6000"
        );
    }

    #[test]
    fn eta_formats() {
        assert_eq!(eta(0, Duration::from_secs(5), 10), "ETA ?");
        // 2 steps in 10 s, 8 to go: 40 s.
        assert_eq!(eta(2, Duration::from_secs(10), 8), "ETA 40s");
        // 1 step in 37 s, 5 to go: 185 s = 3 m 05 s.
        assert_eq!(eta(1, Duration::from_secs(37), 5), "ETA 3m05s");
        // 10 steps in 60 s, 620 to go: 3720 s = 1 h 02 m.
        assert_eq!(eta(10, Duration::from_secs(60), 620), "ETA 1h02m");
    }
}
