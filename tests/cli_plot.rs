//! End-to-end tests of `mahdrl plot`: every figure drawn from tiny run files (made by the
//! binary or written here), checked as a valid PNG (chunk structure, CRCs, IHDR size) or a
//! well-formed SVG with the expected number of series; bad inputs; no font-kit.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{mahdrl, stderr};

fn ok(args: &[&str]) {
    let o = mahdrl(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn config(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name)
}

/// `simulate --policy greedy` on configs/example.toml (2 UAVs, 4 WNs), 2 episodes of 10 slots.
fn simulate(out: &Path) {
    let ex = config("example.toml");
    ok(&[
        "simulate",
        "--config",
        p(&ex),
        "--set",
        "scenario.slots=10",
        "--policy",
        "greedy",
        "--episodes",
        "2",
        "--out",
        p(out),
    ]);
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Checks the PNG structure (signature, chunks with valid CRCs, IHDR first, IDAT, IEND last)
/// and returns IHDR's width and height.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: not a PNG",
        path.display()
    );
    let mut at = 8;
    let mut kinds = Vec::new();
    let mut size = (0, 0);
    while at < b.len() {
        let len = u32::from_be_bytes(b[at..at + 4].try_into().unwrap()) as usize;
        let kind = &b[at + 4..at + 8];
        let data = &b[at + 8..at + 8 + len];
        let crc = u32::from_be_bytes(b[at + 8 + len..at + 12 + len].try_into().unwrap());
        assert_eq!(crc, crc32(&b[at + 4..at + 8 + len]), "bad CRC in {kind:?}");
        if kind == b"IHDR" {
            size = (
                u32::from_be_bytes(data[0..4].try_into().unwrap()),
                u32::from_be_bytes(data[4..8].try_into().unwrap()),
            );
        }
        kinds.push(String::from_utf8_lossy(kind).into_owned());
        at += 12 + len;
    }
    assert_eq!(at, b.len());
    assert_eq!(kinds.first().map(String::as_str), Some("IHDR"));
    assert_eq!(kinds.last().map(String::as_str), Some("IEND"));
    assert!(kinds.iter().any(|k| k == "IDAT"), "{kinds:?}");
    size
}

/// One element of an SVG file.
#[derive(Debug)]
struct Element {
    name: String,
    attrs: HashMap<String, String>,
}

/// Parses `text` as XML (well-formed: every tag closed in order, quoted attributes, one
/// `<svg>` root); returns its elements in order and the text of its `<text>` elements.
fn parse_svg(text: &str) -> (Vec<Element>, String) {
    let mut elements = Vec::new();
    let mut stack: Vec<String> = Vec::new();
    let mut words = String::new();
    let mut rest = text;
    let mut roots = 0;
    while let Some(open) = rest.find('<') {
        let content = &rest[..open];
        assert!(
            stack.is_empty() && content.trim().is_empty() || !stack.is_empty(),
            "text outside the root: {content:?}"
        );
        assert!(!content.contains('>'), "stray > in {content:?}");
        if stack.last().is_some_and(|t| t == "text") {
            words.push_str(content);
            words.push(' ');
        }
        let close = rest[open..].find('>').expect("unclosed tag") + open;
        let tag = &rest[open + 1..close];
        rest = &rest[close + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
            continue;
        }
        let self_closing = tag.ends_with('/');
        let tag = tag.trim_end_matches('/');
        let (name, mut attrs_text) = tag.split_once(' ').unwrap_or((tag, ""));
        assert!(
            !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric()),
            "{name:?}"
        );
        let mut attrs = HashMap::new();
        loop {
            attrs_text = attrs_text.trim_start();
            if attrs_text.is_empty() {
                break;
            }
            let (key, after) = attrs_text
                .split_once("=\"")
                .expect("attribute without a quoted value");
            let end = after.find('"').expect("unterminated attribute");
            assert!(attrs
                .insert(key.to_string(), after[..end].to_string())
                .is_none());
            attrs_text = &after[end + 1..];
        }
        if stack.is_empty() {
            roots += 1;
            assert_eq!(name, "svg");
        }
        elements.push(Element {
            name: name.to_string(),
            attrs,
        });
        if !self_closing {
            stack.push(name.to_string());
        }
    }
    assert!(stack.is_empty(), "unclosed {stack:?}");
    assert!(rest.trim().is_empty());
    assert_eq!(roots, 1);
    (
        elements,
        words.split_whitespace().collect::<Vec<_>>().join(" "),
    )
}

/// An SVG figure: its elements and the text it shows.
struct Svg {
    elements: Vec<Element>,
    text: String,
}

impl Svg {
    fn read(path: &Path, size: (u32, u32)) -> Self {
        let (elements, text) = parse_svg(&std::fs::read_to_string(path).unwrap());
        let root = &elements[0];
        assert_eq!(root.attrs["width"], size.0.to_string());
        assert_eq!(root.attrs["height"], size.1.to_string());
        Svg { elements, text }
    }

    fn count(&self, name: &str) -> usize {
        self.elements.iter().filter(|e| e.name == name).count()
    }

    /// Coloured 2-px polylines: each series line and its legend sample (axes and ticks are
    /// 1-px black lines, whiskers 2-px black).
    fn series_lines(&self) -> usize {
        self.elements
            .iter()
            .filter(|e| {
                e.name == "polyline"
                    && e.attrs["stroke-width"] == "2"
                    && e.attrs["stroke"] != "#000000"
            })
            .count()
    }

    fn whiskers(&self) -> usize {
        self.elements
            .iter()
            .filter(|e| {
                e.name == "polyline"
                    && e.attrs["stroke-width"] == "2"
                    && e.attrs["stroke"] == "#000000"
            })
            .count()
    }
}

/// How many polylines episode 1 of UAV `uav` in a `uav_trace.csv` is drawn as: its positions
/// without repeats, broken where the direction turns by more than 120° (cos < −0.5).
fn polyline_runs(trace: &str, uav: usize) -> usize {
    let mut points: Vec<(f64, f64)> = Vec::new();
    for f in trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
    {
        if f[1] == "1" && f[3] == uav.to_string() {
            let p = (f[4].parse().unwrap(), f[5].parse().unwrap());
            if points.last() != Some(&p) {
                points.push(p);
            }
        }
    }
    let sharp = points
        .windows(3)
        .filter(|w| {
            let (d1, d2) = (
                (w[1].0 - w[0].0, w[1].1 - w[0].1),
                (w[2].0 - w[1].0, w[2].1 - w[1].1),
            );
            d1.0 * d2.0 + d1.1 * d2.1 < -0.5 * d1.0.hypot(d1.1) * d2.0.hypot(d2.1)
        })
        .count();
    1 + sharp
}

/// Nothing named `*.partial*` is left in `dir`.
fn no_partial(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.contains(".partial"), "{name} left behind");
    }
}

#[test]
fn simulated_run_draws_slots_trajectories_and_nodes() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate(&sim);
    let figs = d.path().join("figs");
    let out = |n: &str| figs.join(n);

    // PNG: the size asked for, and the default 1200x800.
    ok(&[
        "plot",
        "slots",
        "--input",
        p(&sim),
        "--out",
        p(&out("slots.png")),
        "--size",
        "640x480",
    ]);
    assert_eq!(png_size(&out("slots.png")), (640, 480));
    ok(&[
        "plot",
        "trajectories",
        "--input",
        p(&sim),
        "--out",
        p(&out("traj.png")),
    ]);
    assert_eq!(png_size(&out("traj.png")), (1200, 800));
    ok(&[
        "plot",
        "nodes",
        "--input",
        p(&sim),
        "--out",
        p(&out("nodes.png")),
        "--episode",
        "2",
    ]);
    assert_eq!(png_size(&out("nodes.png")), (1200, 800));

    // Slots: one scheme (greedy, 2 episodes) → one line, one legend sample, one band.
    let slots = out("slots.svg");
    ok(&[
        "plot",
        "slots",
        "--input",
        p(&sim),
        "--out",
        p(&slots),
        "--format",
        "svg",
        "--size",
        "900x600",
    ]);
    let svg = Svg::read(&slots, (900, 600));
    assert_eq!((svg.series_lines(), svg.count("polygon")), (2, 1));
    assert!(
        svg.text
            .contains("Test stage: C_total accumulated over slots"),
        "{}",
        svg.text
    );
    assert!(svg.text.contains("greedy (2 episodes)"));
    assert!(svg.text.contains("accumulated C_total (bits/Hz)"));
    assert!(svg
        .text
        .contains("Band: 95 % Student-t interval of that mean over episodes"));

    // Trajectories of episode 1: 2 UAV paths (+ legend samples), 4 WN triangles + the
    // legend's, one dot per WET slot + one legend dot per UAV that radiated, a start square
    // per UAV beside the background and the legend's two rectangles.
    let trace = std::fs::read_to_string(sim.join("uav_trace.csv")).unwrap();
    let wet: Vec<(usize, bool)> = trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[1] == "1")
        .map(|f| (f[3].parse().unwrap(), f[7] == "1"))
        .collect();
    assert_eq!(wet.len(), 2 * 10);
    let wet_slots = wet.iter().filter(|w| w.1).count();
    let wet_uavs = (1..=2)
        .filter(|u| wet.iter().any(|w| w.0 == *u && w.1))
        .count();
    let traj = out("traj.svg");
    ok(&[
        "plot",
        "trajectories",
        "--input",
        p(&sim),
        "--out",
        p(&traj),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&traj, (1200, 800));
    // Each UAV's path is one polyline, broken at every turn sharper than 120° (a mitred join
    // there would spike), plus its legend sample.
    let runs: usize = (1..=2).map(|u| polyline_runs(&trace, u)).sum();
    assert!(runs >= 2);
    assert_eq!(svg.series_lines(), runs + 2);
    assert_eq!(svg.count("polygon"), 4 + 1);
    assert_eq!(svg.count("circle"), wet_slots + wet_uavs);
    assert_eq!(svg.count("rect"), 1 + 2 + 2);
    for label in [
        "x (m)",
        "y (m)",
        "UAV 1",
        "UAV 2",
        "WN 1",
        "WN 4",
        "UAV trajectories (greedy, episode 1)",
    ] {
        assert!(svg.text.contains(label), "{label}: {}", svg.text);
    }

    // Nodes: two panels, 4 WNs each (+ legend samples).
    let nodes = out("nodes.svg");
    ok(&[
        "plot",
        "nodes",
        "--input",
        p(&sim),
        "--out",
        p(&nodes),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&nodes, (1200, 800));
    assert_eq!(svg.series_lines(), 2 * 4 * 2);
    for label in [
        "battery B_w (mJ)",
        "WN type (low: E-node, high: I-node)",
        "time slot t",
    ] {
        assert!(svg.text.contains(label), "{label}: {}", svg.text);
    }
    no_partial(&figs);
}

/// `train` on configs/learning_check.toml, 5 slots × 6 episodes.
fn train(scheme: &str, seed: &str, out: &Path) {
    let cfg = config("learning_check.toml");
    ok(&[
        "train",
        "--config",
        p(&cfg),
        "--set",
        "scenario.slots=5",
        "--set",
        "sac.batch=8",
        "--set",
        "dqn.batch=8",
        "--episodes",
        "6",
        "--scheme",
        scheme,
        "--seed",
        seed,
        "--out",
        p(out),
    ]);
}

#[test]
fn trained_runs_draw_one_line_and_band_per_scheme() {
    let d = tempfile::tempdir().unwrap();
    let runs = d.path().join("runs");
    for seed in ["1", "2"] {
        for scheme in ["mahdrl", "ddpg-dqn"] {
            train(scheme, seed, &runs.join(format!("seed{seed}")).join(scheme));
        }
    }
    let figs = d.path().join("figs");
    let svg_path = figs.join("curves.svg");
    ok(&[
        "plot",
        "curves",
        "--input",
        p(&runs),
        "--out",
        p(&svg_path),
        "--format",
        "svg",
        "--column",
        "return_sac",
        "--window",
        "3",
    ]);
    let svg = Svg::read(&svg_path, (1200, 800));
    // 2 schemes → 2 lines + 2 legend samples, 2 bands.
    assert_eq!((svg.series_lines(), svg.count("polygon")), (4, 2));
    for label in [
        "ddpg-dqn (2 seeds)",
        "mahdrl (2 seeds)",
        "training episode",
        "return_sac (reward units per episode)",
        "rolling mean of return_sac over the last 3 episodes",
        "Band: 95 % Student-t interval of that mean across seeds",
    ] {
        assert!(svg.text.contains(label), "{label}: {}", svg.text);
    }
    // One seed: lines, no band, and the caption says so.
    ok(&[
        "plot",
        "curves",
        "--input",
        p(&runs.join("seed1")),
        "--out",
        p(&svg_path),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&svg_path, (1200, 800));
    assert_eq!((svg.series_lines(), svg.count("polygon")), (4, 0));
    assert!(
        svg.text
            .contains("No band for ddpg-dqn, mahdrl: one seed only."),
        "{}",
        svg.text
    );
    let png = figs.join("curves.png");
    ok(&[
        "plot",
        "curves",
        "--input",
        p(&runs),
        p(&runs.join("seed1").join("mahdrl")),
        "--out",
        p(&png),
        "--size",
        "800x600",
    ]);
    assert_eq!(png_size(&png), (800, 600));
    no_partial(&figs);
}

#[test]
fn learning_curves_from_written_csvs_match_hand_computed_values() {
    // Two seeds of `a`; rolling means over 2 episodes: 1, 2, 4 and 3, 4, 6 → means 2, 3, 5;
    // per episode |x1 − x2| = 2, so s = √2 and the half-width t₀.₉₇₅(1)·√2/√2 = 12.706 —
    // the y range is [2 − 12.706, 5 + 12.706] padded by 5 % of its width.
    let d = tempfile::tempdir().unwrap();
    for (seed, values) in [("s1", [1.0, 3.0, 5.0]), ("s2", [3.0, 5.0, 7.0])] {
        let dir = d.path().join(seed);
        std::fs::create_dir_all(&dir).unwrap();
        let mut csv = String::from("scheme,episode,c_total\n");
        for (i, v) in values.iter().enumerate() {
            csv += &format!("a,{},{v}\n", i + 1);
        }
        std::fs::write(dir.join("train.csv"), csv).unwrap();
    }
    let out = d.path().join("c.svg");
    ok(&[
        "plot",
        "curves",
        "--input",
        p(d.path()),
        "--out",
        p(&out),
        "--format",
        "svg",
        "--window",
        "2",
    ]);
    let svg = Svg::read(&out, (1200, 800));
    assert_eq!((svg.series_lines(), svg.count("polygon")), (2, 1));
    assert!(svg.text.contains("a (2 seeds)") && svg.text.contains("C_total per episode (bits/Hz)"));
    // The band's outline: 3 upper points, then 3 lower points; its pixel heights are
    // proportional to 2·half = 25.41 at every episode, the line's rise 2 → 3 → 5.
    let band = svg.elements.iter().find(|e| e.name == "polygon").unwrap();
    let ys: Vec<f64> = band.attrs["points"]
        .split_whitespace()
        .map(|pt| pt.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(ys.len(), 6);
    let heights = [ys[5] - ys[0], ys[4] - ys[1], ys[3] - ys[2]];
    assert!(
        heights.iter().all(|h| (h - heights[0]).abs() <= 1.0),
        "{heights:?}"
    );
    let line = svg
        .elements
        .iter()
        .find(|e| e.name == "polyline" && e.attrs["stroke-width"] == "2")
        .unwrap();
    let ly: Vec<f64> = line.attrs["points"]
        .split_whitespace()
        .map(|pt| pt.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    // Pixels per unit from the band: 2·12.706 units over heights[0] pixels; the line's
    // rises 1 and 2 units.
    let px = heights[0] / (2.0 * 12.706204736174698);
    assert!(((ly[0] - ly[1]) - px).abs() <= 1.0, "{ly:?} {px}");
    assert!(((ly[1] - ly[2]) - 2.0 * px).abs() <= 1.0, "{ly:?} {px}");
}

#[test]
fn bars_from_several_eval_csvs_have_one_bar_per_scheme_and_whiskers() {
    let d = tempfile::tempdir().unwrap();
    let head = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95\n";
    let a = d.path().join("a.csv");
    let b = d.path().join("b.csv");
    std::fs::write(
        &a,
        format!("{head}mahdrl,5,10,1,2\ngreedy,5,4,1,1\nrandom,1,0.5,NaN,NaN\n"),
    )
    .unwrap();
    std::fs::write(&b, format!("{head}mahdrl,5,14,1,3\n")).unwrap();
    let out = d.path().join("bars.svg");
    ok(&[
        "plot",
        "bars",
        "--input",
        p(&a),
        p(&b),
        "--out",
        p(&out),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&out, (1200, 800));
    // Background + legend box (fill, border) + 3 bars + 3 legend samples.
    assert_eq!(svg.count("rect"), 1 + 2 + 3 + 3);
    // mahdrl: t interval over its 2 rows; greedy: its ci95; random: none. Each whisker is
    // three 2-px paths (cap, stem, cap).
    assert_eq!(svg.whiskers(), 2 * 3);
    for label in [
        "mahdrl (2 rows)",
        "greedy",
        "random",
        "scheme",
        "mean C_total per episode (bits/Hz)",
    ] {
        assert!(svg.text.contains(label), "{label}: {}", svg.text);
    }
    let png = d.path().join("bars.png");
    ok(&[
        "plot",
        "bars",
        "--input",
        p(&a),
        "--out",
        p(&png),
        "--size",
        "300x300",
    ]);
    assert_eq!(png_size(&png), (300, 300));
}

#[test]
fn slots_of_several_eval_folders_pool_their_episodes() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    simulate(&a);
    simulate(&b);
    let out = d.path().join("slots.svg");
    ok(&[
        "plot",
        "slots",
        "--input",
        p(&a),
        p(&b),
        "--out",
        p(&out),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&out, (1200, 800));
    // One scheme (greedy) over 2 + 2 episodes: one line, its legend sample, one band.
    assert_eq!((svg.series_lines(), svg.count("polygon")), (2, 1));
    assert!(svg.text.contains("greedy (4 episodes)"), "{}", svg.text);
    assert!(svg.text.contains("slots.csv files pooled"), "{}", svg.text);
}

/// A stats.csv as `sweep merge` writes it: 2 C_min values × 3 U, one scheme; the point at
/// U = 4, C_min = 150 has one seed (no interval).
fn sweep_stats(dir: &Path) -> PathBuf {
    let head = "scenario.uavs,scenario.wns,wn.c_min,scheme,metric,n,mean,std,ci95_t,iqm,iqm_lo,iqm_hi,mean_lo,mean_hi,min,max\n";
    let mut text = String::from(head);
    for (u, w) in [(1, 2), (2, 4), (4, 8)] {
        for c in ["50.0", "150.0"] {
            let (n, ci) = if u == 4 && c == "150.0" {
                (1, "NaN")
            } else {
                (2, "3")
            };
            let mean = 10 * u;
            text.push_str(&format!(
                "{u},{w},{c},mahdrl,c_total_mean,{n},{mean},1,{ci},0,0,0,0,0,0,0\n"
            ));
            text.push_str(&format!(
                "{u},{w},{c},mahdrl,train_s,{n},{u}.5,1,{ci},0,0,0,0,0,0,0\n"
            ));
        }
    }
    let path = dir.join("stats.csv");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn sweep_lines_from_stats_csv_have_one_line_per_series_and_whiskers() {
    let d = tempfile::tempdir().unwrap();
    let stats = sweep_stats(d.path());
    let out = d.path().join("sweep.svg");
    ok(&[
        "plot",
        "sweep",
        "--summary",
        p(&stats),
        "--x",
        "scenario.uavs",
        "--series",
        "wn.c_min",
        "--out",
        p(&out),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&out, (1200, 800));
    // 2 lines + 2 legend samples; 5 of the 6 points have an interval (a 1-px whisker in
    // the line's colour); a dot per point.
    assert_eq!(svg.series_lines(), 2 * 2);
    let whiskers = |svg: &Svg| {
        svg.elements
            .iter()
            .filter(|e| {
                e.name == "polyline"
                    && e.attrs["stroke-width"] == "1"
                    && ["#1F77B4", "#D62728"].contains(&e.attrs["stroke"].as_str())
            })
            .count()
    };
    assert_eq!(whiskers(&svg), 5);
    assert_eq!(svg.count("circle"), 6);
    for label in [
        "wn.c_min = 50.0",
        "wn.c_min = 150.0",
        "scenario.uavs",
        "mean C_total per episode (bits/Hz)",
        "c_total_mean vs scenario.uavs",
        "1–2 seeds",
    ] {
        assert!(svg.text.contains(label), "{label}: {}", svg.text);
    }
    // Fig. 6: the training time, one line per scheme.
    let time = d.path().join("time.svg");
    // Without --series the two C_min rows at each U collide.
    let e = error_line(&[
        "plot",
        "sweep",
        "--summary",
        p(&stats),
        "--x",
        "scenario.uavs",
        "--metric",
        "train_s",
        "--out",
        p(&time),
        "--format",
        "svg",
    ]);
    assert_eq!(
        e,
        format!("error: {}: lines 3 and 5: two rows of train_s for scheme mahdrl at scenario.uavs = 1; another swept key varies too: name it with --series", stats.display())
    );
    let e = error_line(&[
        "plot",
        "sweep",
        "--summary",
        p(&stats),
        "--x",
        "wn.cmin",
        "--out",
        p(&time),
    ]);
    assert!(e.contains("stats.csv: no column `wn.cmin`"), "{e}");
    ok(&[
        "plot",
        "sweep",
        "--summary",
        p(&stats),
        "--x",
        "scenario.uavs",
        "--series",
        "wn.c_min",
        "--metric",
        "train_s",
        "--out",
        p(&time),
        "--format",
        "svg",
    ]);
    let svg = Svg::read(&time, (1200, 800));
    assert_eq!(svg.series_lines(), 2 * 2);
    assert!(svg.text.contains("training wall time (s)"), "{}", svg.text);
    let png = d.path().join("sweep.png");
    ok(&[
        "plot",
        "sweep",
        "--summary",
        p(&stats),
        "--x",
        "scenario.uavs",
        "--series",
        "wn.c_min",
        "--out",
        p(&png),
        "--size",
        "800x500",
    ]);
    assert_eq!(png_size(&png), (800, 500));
    no_partial(d.path());
}

/// Runs a failing command; returns its one `error:` line.
fn error_line(args: &[&str]) -> String {
    let o = mahdrl(args);
    assert!(!o.status.success(), "{args:?} succeeded");
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(!err.contains("panicked"));
    lines[0].to_string()
}

#[test]
fn bad_inputs_give_one_error_line_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate(&sim);
    let out = d.path().join("f.png");
    let o = p(&out);

    let missing = d.path().join("nowhere");
    let e = error_line(&["plot", "slots", "--input", p(&missing), "--out", o]);
    assert_eq!(
        e,
        format!("error: {}: no such file or folder", missing.display())
    );

    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = error_line(&["plot", "slots", "--input", p(&empty), "--out", o]);
    assert!(
        e.starts_with(&format!(
            "error: {}: cannot open: ",
            empty.join("slots.csv").display()
        )),
        "{e}"
    );
    let e = error_line(&["plot", "curves", "--input", p(&empty), "--out", o]);
    assert_eq!(
        e,
        format!(
            "error: {}: no train.csv at or below this folder",
            empty.display()
        )
    );

    let run = d.path().join("run");
    std::fs::create_dir(&run).unwrap();
    std::fs::write(run.join("train.csv"), "scheme,episode,return_sac\na,1,2\n").unwrap();
    let e = error_line(&["plot", "curves", "--input", p(&run), "--out", o]);
    assert_eq!(
        e,
        format!(
            "error: {}: no column `c_total` (columns: scheme,episode,return_sac)",
            run.join("train.csv").display()
        )
    );
    let e = error_line(&[
        "plot",
        "curves",
        "--input",
        p(&run),
        "--window",
        "0",
        "--out",
        o,
    ]);
    assert_eq!(e, "error: --window must be at least 1");

    let bad = d.path().join("eval.csv");
    std::fs::write(&bad, "scheme,c_total_mean,c_total_ci95\nm,ten,1\n").unwrap();
    let e = error_line(&["plot", "bars", "--input", p(&bad), "--out", o]);
    assert_eq!(
        e,
        format!(
            "error: {}: line 2: column `c_total_mean`: `ten` is not a number",
            bad.display()
        )
    );

    let e = error_line(&[
        "plot",
        "trajectories",
        "--input",
        p(&sim),
        "--episode",
        "5",
        "--out",
        o,
    ]);
    assert_eq!(
        e,
        format!(
            "error: {}: no rows of scheme `greedy` in episode 5 (its episodes: 1..2)",
            sim.join("uav_trace.csv").display()
        )
    );
    let e = error_line(&[
        "plot",
        "nodes",
        "--input",
        p(&sim),
        "--scheme",
        "mahdrl",
        "--out",
        o,
    ]);
    assert_eq!(
        e,
        format!(
            "error: {}: no rows of scheme `mahdrl` in episode 1",
            sim.join("wn_trace.csv").display()
        )
    );
    std::fs::remove_file(sim.join("config.toml")).unwrap();
    let e = error_line(&["plot", "trajectories", "--input", p(&sim), "--out", o]);
    assert_eq!(
        e,
        format!("error: {}: no such file", sim.join("config.toml").display())
    );

    let o2 = mahdrl(&[
        "plot",
        "slots",
        "--input",
        p(&sim),
        "--out",
        o,
        "--size",
        "10x10",
    ]);
    assert!(!o2.status.success());
    assert!(
        stderr(&o2).contains("expected WIDTHxHEIGHT in pixels"),
        "{}",
        stderr(&o2)
    );
    assert!(!out.exists());
    no_partial(d.path());
}

#[test]
fn font_kit_is_not_in_the_dependency_tree() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let tree = |package: &str| {
        Command::new(&cargo)
            .args([
                "tree",
                "--offline",
                "--locked",
                "--edges",
                "normal",
                "-i",
                package,
            ])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
    };
    let Ok(font_kit) = tree("font-kit") else {
        eprintln!("skipped: cargo is not on PATH, cannot list the dependency tree");
        return;
    };
    // The command works: it finds ab_glyph, the text renderer plotters uses instead.
    let ab = tree("ab_glyph").unwrap();
    assert!(ab.status.success(), "{}", stderr(&ab));
    assert!(String::from_utf8_lossy(&ab.stdout).contains("plotters"));
    assert!(!font_kit.status.success());
    assert!(font_kit.stdout.is_empty());
    assert!(
        stderr(&font_kit).contains("`font-kit` did not match any packages"),
        "{}",
        stderr(&font_kit)
    );
}

#[test]
fn a_failed_write_leaves_the_previous_figure_in_place() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    simulate(&sim);
    let out = d.path().join("slots.svg");
    ok(&[
        "plot",
        "slots",
        "--input",
        p(&sim),
        "--out",
        p(&out),
        "--format",
        "svg",
    ]);
    let before = std::fs::read(&out).unwrap();
    // A full disk after 1000 bytes: the new figure stays under its .partial name.
    let o = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args([
            "plot",
            "slots",
            "--input",
            p(&sim),
            "--out",
            p(&out),
            "--format",
            "svg",
        ])
        .args(["--size", "900x600"])
        .env("MAHDRL_FAIL_WRITES_AFTER_BYTES", "1000")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.starts_with(&format!(
            "error: {}.partial: write failed: no space left on device",
            out.display()
        )),
        "{err}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before);
}
