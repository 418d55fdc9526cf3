//! End-to-end tests of `mahdrl simulate` (MODEL.md §13, §14): every policy, the files it
//! writes, determinism and seeds, a trace checked against hand arithmetic, and bad inputs.

use mahdrl::config::Config;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

mod common;
use common::{
    col, csv, example, mahdrl, num, read, stderr, EPISODES_HEADER, SCHEDULE_HEADER, SLOTS_HEADER,
    UAV_TRACE_HEADER, WN_TRACE_HEADER,
};

const FILES: [&str; 6] = [
    "config.toml",
    "episodes.csv",
    "slots.csv",
    "wn_trace.csv",
    "uav_trace.csv",
    "schedule.csv",
];
/// The tiny configuration used throughout: configs/example.toml (2 UAVs, 4 WNs, K = 4)
/// with 10 slots (shorter than the default phase-split grid, which only phase-division
/// checks) and the paper's reward (ξ, the cumulative b_WDC, no shaping), which the
/// hand-computed rewards use.
const TINY: [&str; 5] = [
    "scenario.slots=10",
    "reward.xi=[20.0,0.01,1e-6,1.0]",
    "reward.wdc_form=\"cumulative\"",
    "reward.potential_weight=0",
    "reward.potential_lasting_weight=0",
];
const TINY_U: usize = 2;
const TINY_W: usize = 4;
const TINY_K: usize = 4;
const TINY_T: usize = 10;

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// `simulate --config example.toml --set <TINY> --policy POLICY --out OUT EXTRA…`; asserts success.
fn simulate_tiny(policy: &str, out: &Path, extra: &[&str]) {
    let ex = example();
    let mut args = vec!["simulate", "--config", p(&ex), "--policy", policy];
    for s in TINY {
        args.extend(["--set", s]);
    }
    args.extend(["--out", p(out)]);
    args.extend(extra);
    let o = mahdrl(&args);
    assert!(
        o.status.success(),
        "{policy}: exit {:?}: {}",
        o.status,
        stderr(&o)
    );
}

fn assert_close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 1e-9 * got.abs().max(want.abs()) + 1e-15,
        "{what}: got {got:e}, want {want:e}"
    );
}

/// Asserts the six files with their §14 headers and row counts; no `*.partial` left.
fn assert_run_files(out: &Path, episodes: usize, t: usize, u: usize, w: usize, k: usize) {
    for f in FILES {
        assert!(out.join(f).is_file(), "{f} missing in {}", out.display());
    }
    for entry in std::fs::read_dir(out).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        assert!(!name.ends_with(".partial"), "left over: {name}");
    }
    for (f, header, rows) in [
        ("episodes.csv", EPISODES_HEADER, episodes),
        ("slots.csv", SLOTS_HEADER, episodes * t),
        ("wn_trace.csv", WN_TRACE_HEADER, episodes * t * w),
        ("uav_trace.csv", UAV_TRACE_HEADER, episodes * t * u),
        ("schedule.csv", SCHEDULE_HEADER, episodes * t * k * u),
    ] {
        let (h, r) = csv(&out.join(f));
        assert_eq!(h, header, "{f} header");
        assert_eq!(r.len(), rows, "{f} rows");
        let ncol = header.split(',').count();
        let scheme = &r[0][0];
        assert!(!scheme.is_empty(), "{f}: empty scheme");
        for row in &r {
            assert_eq!(row.len(), ncol, "{f}: row {row:?}");
            assert_eq!(&row[0], scheme, "{f}: scheme changes");
        }
    }
}

/// A trace folder: every slot/UAV hovering with the given WET, no requests.csv.
fn write_hover_trace(dir: &Path, slots: usize, uavs: usize, wet: u8) {
    std::fs::create_dir_all(dir).unwrap();
    let mut a = String::from("slot,uav,heading,speed,wet\n");
    for t in 1..=slots {
        for u in 1..=uavs {
            writeln!(a, "{t},{u},0.5,{},{wet}", (t % 3) as f64 * 2.5).unwrap();
        }
    }
    std::fs::write(dir.join("actions.csv"), a).unwrap();
}

#[test]
fn every_policy_writes_all_files_with_the_model_md_headers() {
    let tmp = tempfile::tempdir().unwrap();
    let trace = tmp.path().join("trace");
    write_hover_trace(&trace, TINY_T, TINY_U, 1);
    for policy in ["random", "greedy", "hover", "trace"] {
        let out = tmp.path().join(policy);
        let extra: Vec<&str> = if policy == "trace" {
            vec!["--trace", p(&trace), "--episodes", "2"]
        } else {
            vec!["--episodes", "2"]
        };
        simulate_tiny(policy, &out, &extra);
        assert_run_files(&out, 2, TINY_T, TINY_U, TINY_W, TINY_K);
        // Episode and slot indices are 1-based and complete.
        let (h, rows) = csv(&out.join("slots.csv"));
        let (ce, ct) = (col(&h, "episode"), col(&h, "slot"));
        let mut keys: Vec<(String, String)> = rows
            .iter()
            .map(|r| (r[ce].clone(), r[ct].clone()))
            .collect();
        keys.sort();
        let mut want: Vec<(String, String)> = (1..=2)
            .flat_map(|e| (1..=TINY_T).map(move |t| (e.to_string(), t.to_string())))
            .collect();
        want.sort();
        assert_eq!(keys, want, "{policy}: slots.csv indices");
    }
}

#[test]
fn written_config_parses_back_to_the_resolved_config() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let sets = [
        "power.tx_energy=subslot",
        "reward.hoe=false",
        "channel.g0_db=-3",
        "harvester.model=logistic",
        "uav.battery_max_j=2.5e5",
    ];
    let mut extra = vec![];
    for s in &sets {
        extra.extend(["--set", s]);
    }
    simulate_tiny("hover", &out, &extra);
    let written = Config::from_toml_str(&read(&out.join("config.toml")), "config.toml")
        .expect("config.toml parses");
    let all: Vec<String> = TINY
        .iter()
        .chain(sets.iter())
        .map(|s| s.to_string())
        .collect();
    let resolved = Config::load(Some(&example()), &all).unwrap();
    assert_eq!(written, resolved);
    // The overrides and the example's own keys really are in it.
    assert_eq!(written.scenario.slots, 10);
    assert_eq!(written.scenario.uavs, 2);
    assert_eq!(written.scenario.wns, 4);
    assert_eq!(written.scenario.area_m, [300.0, 300.0]);
    assert!(!written.reward.hoe);
    assert_eq!(written.channel.g0_db, -3.0);
    assert_eq!(written.uav.battery_max_j, 2.5e5);
}

fn files_of(out: &Path) -> Vec<(String, Vec<u8>)> {
    FILES
        .iter()
        .map(|f| (f.to_string(), std::fs::read(out.join(f)).unwrap()))
        .collect()
}

#[test]
fn same_seed_is_byte_identical_and_another_seed_differs() {
    let tmp = tempfile::tempdir().unwrap();
    for policy in ["random", "greedy"] {
        let run = |name: &str, seed: &str| {
            let out = tmp.path().join(format!("{policy}_{name}"));
            simulate_tiny(policy, &out, &["--seed", seed, "--episodes", "2"]);
            files_of(&out)
        };
        let a = run("a", "42");
        let b = run("b", "42");
        for ((f, x), (_, y)) in a.iter().zip(&b) {
            assert!(
                x == y,
                "{policy}: {f} differs between two runs with seed 42"
            );
        }
        // Other seeds: other UAV starts and WN batteries (slots.csv and schedule.csv may
        // coincide when nothing is collected in 10 slots).
        let c = run("c", "43");
        for ((f, x), (_, y)) in a.iter().zip(&c) {
            if ["episodes.csv", "wn_trace.csv", "uav_trace.csv"].contains(&f.as_str()) {
                assert!(x != y, "{policy}: {f} is the same for seeds 42 and 43");
            }
        }
    }
}

/// The rows of `file` for episode `e`, without the episode column.
fn episode_rows(out: &Path, file: &str, e: usize) -> Vec<Vec<String>> {
    let (h, rows) = csv(&out.join(file));
    let ce = col(&h, "episode");
    rows.into_iter()
        .filter(|r| r[ce] == e.to_string())
        .map(|mut r| {
            r.remove(ce);
            r
        })
        .collect()
}

#[test]
fn episode_seeds_are_consecutive_and_reproducible_alone() {
    let tmp = tempfile::tempdir().unwrap();
    for policy in ["random", "greedy"] {
        let three = tmp.path().join(format!("{policy}_three"));
        simulate_tiny(policy, &three, &["--seed", "100", "--episodes", "3"]);
        let (h, rows) = csv(&three.join("episodes.csv"));
        let (cs, ce) = (col(&h, "seed"), col(&h, "episode"));
        for r in &rows {
            let e: u64 = r[ce].parse().unwrap();
            assert_eq!(
                r[cs],
                (100 + e - 1).to_string(),
                "{policy}: seed of episode {e}"
            );
        }
        let one = tmp.path().join(format!("{policy}_one"));
        simulate_tiny(policy, &one, &["--seed", "101", "--episodes", "1"]);
        for f in &FILES[1..] {
            let second = episode_rows(&three, f, 2);
            let alone = episode_rows(&one, f, 1);
            assert!(!alone.is_empty(), "{f}: no rows");
            assert_eq!(
                second, alone,
                "{policy}: {f}: episode 2 of --seed 100 differs from --seed 101 alone"
            );
        }
    }
}

fn mean_c_total(out: &Path) -> f64 {
    let (h, rows) = csv(&out.join("episodes.csv"));
    let c = col(&h, "c_total");
    rows.iter().map(|r| num(&r[c])).sum::<f64>() / rows.len() as f64
}

#[test]
fn greedy_collects_far_more_than_random_on_the_default_config() {
    let tmp = tempfile::tempdir().unwrap();
    let mut mean = vec![];
    for policy in ["greedy", "random"] {
        let out = tmp.path().join(policy);
        let o = mahdrl(&[
            "simulate",
            "--policy",
            policy,
            "--episodes",
            "2",
            "--out",
            p(&out),
        ]);
        assert!(o.status.success(), "{policy}: {}", stderr(&o));
        // The default configuration: 4 UAVs, 10 WNs, 300 slots, 4 sub-slots.
        assert_run_files(&out, 2, 300, 4, 10, 4);
        mean.push(mean_c_total(&out));
    }
    let (greedy, random) = (mean[0], mean[1]);
    assert!(greedy > 0.0, "greedy collects nothing");
    assert!(
        greedy > 10.0 * random,
        "greedy mean c_total {greedy} is not > 10 × random's {random}"
    );
}

/// One UAV hovering 5 m right above one WN, WET always on, over 5 slots of K = 4
/// sub-slots (ρ = 0.25 s). Everything below is MODEL.md arithmetic done by hand.
#[test]
fn hand_computed_trace_one_uav_above_one_wn() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg_path = tmp.path().join("hand.toml");
    std::fs::write(
        &cfg_path,
        "[scenario]\nuavs = 1\nwns = 1\narea_m = [20.0, 20.0]\nslots = 5\nsubslots = 4\n\
         wn_positions = [[10.0, 10.0]]\nuav_start = [[10.0, 10.0]]\nwn_battery0_j = [2e-3]\n\
         [reward]\nxi = [20.0, 0.01, 1e-6, 1.0]\nwdc_form = \"cumulative\"\npotential_weight = 0.0\n\
         potential_lasting_weight = 0.0\n",
    )
    .unwrap();
    let trace = tmp.path().join("trace");
    std::fs::create_dir_all(&trace).unwrap();
    let mut a = String::from("slot,uav,heading,speed,wet\n");
    for t in 1..=5 {
        writeln!(a, "{t},1,0,0,1").unwrap();
    }
    std::fs::write(trace.join("actions.csv"), a).unwrap();
    // Slot 1: the WN is an E-node, a request is refused. Slot 2: sub-slots 1 and 2.
    // Slot 3: sub-slot 4.
    std::fs::write(
        trace.join("requests.csv"),
        "slot,subslot,uav,wn\n1,1,1,1\n2,1,1,1\n2,2,1,1\n3,4,1,1\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = mahdrl(&[
        "simulate",
        "--config",
        p(&cfg_path),
        "--policy",
        "trace",
        "--trace",
        p(&trace),
        "--out",
        p(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_run_files(&out, 1, 5, 1, 1, 4);

    // Channel right above (r = 0, d = h = 5 m, β = 90°):
    // P_LoS = 1/(1 + 12.08·exp(−0.11·(90 − 12.08))) = 0.997719…, G = P_LoS/125 + (1−P_LoS)/3125.
    let p_los = 1.0 / (1.0 + 12.08 * (-0.11f64 * (90.0 - 12.08)).exp());
    assert!((p_los - 0.99772).abs() < 1e-5);
    let g = p_los / 125.0 + (1.0 - p_los) / 3125.0; // ≈ 7.983e-3 → 1 W·G ≈ 9.02 dBm ≥ P_sat
    assert!((10.0 * (g * 1e3).log10() - 9.02).abs() < 0.01);
    // Saturated harvest: P_sat = 7 dBm = 10^0.7 mW; η(7 dBm) interpolated between (5, 0.56)
    // and (8, 0.52): 0.56 − 0.04·2/3 = 0.5333…; E = η·P_sat·θ ≈ 2.673 mJ.
    let p_sat = 10f64.powf(0.7) * 1e-3;
    let harvest = (0.56 - 0.04 * 2.0 / 3.0) * p_sat;
    assert!((harvest - 2.673e-3).abs() < 1e-6);
    // Data per served sub-slot: SINR = P_W·G/σ² = 1e-4·G/1e-12 ≈ 7.98e5 (no interference),
    // M = log2(1 + SINR)·ρ ≈ 19.6·0.25 ≈ 4.9 bits/Hz.
    let sinr = 1e-4 * g / 1e-12;
    let m = (1.0 + sinr).log2() * 0.25;
    assert!((m - 4.9).abs() < 0.05);
    // Slot 1: B = 2 mJ ≤ B_E → E-node (F[0] = 0), H = 1 (E_har[0] = 0 < E_exp = 0.4 mJ).
    // Slot 2: B = min(4 mJ, 2 + 2.673 mJ) = 4 mJ ≥ B_I → I-node, harvests nothing, H = 0;
    //         it sends in 2 sub-slots at P_W·θ = 0.1 mJ each ("slot" tx energy).
    // Slot 3: B = 3.8 mJ, between the thresholds → stays an I-node; sends once.
    // Slots 4, 5: B = 3.7 mJ, still an I-node, silent.
    let wn_type = [0, 1, 1, 1, 1];
    let battery = [2e-3, 4e-3, 4e-3 - 2e-4, 4e-3 - 2e-4 - 1e-4, 4e-3 - 3e-4];
    let harvested = [harvest, 0.0, 0.0, 0.0, 0.0];
    let data = [0.0, 2.0 * m, m, 0.0, 0.0];
    let hoe = [1, 0, 0, 0, 0];
    let (h, rows) = csv(&out.join("wn_trace.csv"));
    for r in &rows {
        let t: usize = r[col(&h, "slot")].parse().unwrap();
        let i = t - 1;
        assert_eq!(r[col(&h, "node_type")], wn_type[i].to_string(), "slot {t}");
        assert_eq!(r[col(&h, "hoe")], hoe[i].to_string(), "slot {t}");
        assert_close(
            &format!("battery slot {t}"),
            num(&r[col(&h, "battery_j")]),
            battery[i],
        );
        assert_close(
            &format!("harvested slot {t}"),
            num(&r[col(&h, "harvested_j")]),
            harvested[i],
        );
        assert_close(&format!("data slot {t}"), num(&r[col(&h, "data")]), data[i]);
    }

    // Schedule: the refused request in slot 1 is silent (wn = 0); the tier-2 reward is
    // M + Σ_{w∈I[t]} (C_w^u[t] − ((t−1)/T)·C_min): slot 2 → M + (0 − 20); slot 3, k = 4 →
    // M + (2M − 40).
    let (h, rows) = csv(&out.join("schedule.csv"));
    for r in &rows {
        let t: usize = r[col(&h, "slot")].parse().unwrap();
        let k: usize = r[col(&h, "subslot")].parse().unwrap();
        let served = matches!((t, k), (2, 1) | (2, 2) | (3, 4));
        assert_eq!(
            r[col(&h, "wn")],
            if served { "1" } else { "0" },
            "slot {t} sub {k}"
        );
        if served {
            assert_close("sinr", num(&r[col(&h, "sinr")]), sinr);
            assert_close("data", num(&r[col(&h, "data")]), m);
            let shared = if t == 2 { -20.0 } else { 2.0 * m - 40.0 };
            assert_close("dqn_reward", num(&r[col(&h, "dqn_reward")]), m + shared);
        } else {
            assert_close("data", num(&r[col(&h, "data")]), 0.0);
        }
    }

    // UAV: hover P_pro(0) = P0 + Pi = 580.65 + 790.67 = 1371.32 W; WET 1 W·1 s;
    // P_I·ρ = 0.01·0.25 = 2.5 mJ per served sub-slot.
    let energy = [
        1372.32,
        1372.32 + 2.0 * 0.0025,
        1372.32 + 0.0025,
        1372.32,
        1372.32,
    ];
    let mut b = 4e5;
    let (h, rows) = csv(&out.join("uav_trace.csv"));
    assert_eq!(rows.len(), 5);
    for (i, r) in rows.iter().enumerate() {
        let t = i + 1;
        assert_eq!(r[col(&h, "slot")], t.to_string());
        assert_close("x", num(&r[col(&h, "x")]), 10.0);
        assert_close("y", num(&r[col(&h, "y")]), 10.0);
        assert_close("speed", num(&r[col(&h, "speed")]), 0.0);
        assert_eq!(r[col(&h, "wet")], "1");
        assert_close(
            &format!("battery slot {t}"),
            num(&r[col(&h, "battery_j")]),
            b,
        );
        assert_close(
            &format!("energy slot {t}"),
            num(&r[col(&h, "energy_j")]),
            energy[i],
        );
        b -= energy[i];
        // b_ES = B_u[t+1] − B_U^min.
        assert_close(&format!("b_es slot {t}"), num(&r[col(&h, "b_es")]), b - 3e4);
        assert_close("b_sd", num(&r[col(&h, "b_sd")]), 0.0);
        // b_WET, slot 1: E[1] = {w}, ΔB^u = 4 − 2 mJ (the WN reports as an I-node at t = 2),
        // u's share e/E_har = 1, H = 1 → 2e-3. Later slots have no E-node → 0.
        let b_wet = if t == 1 { 2e-3 } else { 0.0 };
        assert_close(&format!("b_wet slot {t}"), num(&r[col(&h, "b_wet")]), b_wet);
        // b_WDC = Σ_{w∈I[t]} (Σ_{t'≤t} C_w − (t/T)·C_min): 0 in slot 1 (no I-node).
        let cum: f64 = data[..t].iter().sum();
        let b_wdc = if t == 1 {
            0.0
        } else {
            cum - t as f64 / 5.0 * 100.0
        };
        assert_close(&format!("b_wdc slot {t}"), num(&r[col(&h, "b_wdc")]), b_wdc);
        let reward = 20.0 * b_wet + 0.01 * b_wdc + 1e-6 * (b - 3e4);
        assert_close(
            &format!("reward slot {t}"),
            num(&r[col(&h, "reward")]),
            reward,
        );
    }

    // Episode summary: C_total = 3M; C_min = 100 not met; end battery 4e5 − Σ E_u ≥ 3e4.
    let (h, rows) = csv(&out.join("episodes.csv"));
    let r = &rows[0];
    assert_close("c_total", num(&r[col(&h, "c_total")]), 3.0 * m);
    assert_close("wn_min_data", num(&r[col(&h, "wn_min_data")]), 3.0 * m);
    assert_eq!(r[col(&h, "wn_cmin_met")], "0");
    assert_close("end battery", num(&r[col(&h, "uav_min_end_battery_j")]), b);
    assert_eq!(r[col(&h, "uav_battery_ok")], "1");
    assert_eq!(r[col(&h, "safety_violations")], "0");
    let (h, rows) = csv(&out.join("slots.csv"));
    let cums = [0.0, 2.0 * m, 3.0 * m, 3.0 * m, 3.0 * m];
    let inodes = ["0", "1", "1", "1", "1"];
    for (i, r) in rows.iter().enumerate() {
        assert_close("c_total_cum", num(&r[col(&h, "c_total_cum")]), cums[i]);
        assert_eq!(r[col(&h, "inodes")], inodes[i]);
    }
}

// ------------------------------------------------------------------------------------------
// Bad inputs: exit ≠ 0, exactly one `error:` line on stderr naming the culprit, no panic,
// no output files that look complete.
// ------------------------------------------------------------------------------------------

/// Runs `simulate` with `args` + `--out OUT`, asserts the error contract, returns the line.
fn expect_error(args: &[&str], must_contain: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut all = vec!["simulate"];
    all.extend(args);
    all.extend(["--out", p(&out)]);
    let o = mahdrl(&all);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?}: exit 0; stderr {err:?}");
    assert!(!err.contains("panicked"), "{args:?}: panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: stderr is not one line: {err:?}");
    let line = lines[0];
    assert!(line.starts_with("error:"), "{args:?}: {line:?}");
    for part in must_contain {
        assert!(
            line.contains(part),
            "{args:?}: error {line:?} does not name {part:?}"
        );
    }
    for f in FILES.iter().skip(1) {
        assert!(!out.join(f).exists(), "{args:?}: {f} was written");
    }
    line.to_string()
}

/// Asserts the message names line `line` and column `column`, as "line L, column C" or
/// "L:C".
fn assert_line_col(msg: &str, line: usize, column: usize) {
    let a = msg.contains(&format!("line {line}")) && msg.contains(&format!("column {column}"));
    let b = msg.contains(&format!(":{line}:{column}"));
    assert!(a || b, "{msg:?} does not name line {line}, column {column}");
}

fn bad_config(text: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("bad_config.toml");
    std::fs::write(&path, text).unwrap();
    (tmp, path)
}

#[test]
fn broken_toml_names_file_line_and_column() {
    let (_t, cfg) = bad_config("[scenario]\nuavs = 2\nwns = = 3\n");
    let msg = expect_error(
        &["--config", p(&cfg), "--policy", "hover"],
        &["bad_config.toml"],
    );
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("column"), "{msg}");
}

#[test]
fn unknown_key_wrong_type_and_out_of_range_are_named() {
    let (_t, cfg) = bad_config("[scenario]\nuavs = 2\nbogus_key = 1\n");
    expect_error(
        &["--config", p(&cfg), "--policy", "hover"],
        &["bad_config.toml", "bogus_key"],
    );
    let (_t, cfg) = bad_config("[bogus_section]\nx = 1\n");
    expect_error(
        &["--config", p(&cfg), "--policy", "hover"],
        &["bad_config.toml", "bogus_section"],
    );
    let (_t, cfg) = bad_config("[scenario]\nuavs = \"two\"\n");
    expect_error(
        &["--config", p(&cfg), "--policy", "hover"],
        &["bad_config.toml", "scenario.uavs"],
    );
    let (_t, cfg) = bad_config("[scenario]\nuavs = 0\n");
    expect_error(
        &["--config", p(&cfg), "--policy", "hover"],
        &["bad_config.toml", "scenario.uavs"],
    );
    let (_t, cfg) = bad_config("[wn]\nb_e_j = 5e-3\n");
    expect_error(&["--config", p(&cfg), "--policy", "hover"], &["wn.b_e_j"]);
    expect_error(
        &["--config", "/nonexistent/nowhere.toml", "--policy", "hover"],
        &["/nonexistent/nowhere.toml"],
    );
}

#[test]
fn set_to_an_unknown_or_invalid_key_is_named() {
    let ex = example();
    expect_error(
        &[
            "--config",
            p(&ex),
            "--policy",
            "hover",
            "--set",
            "scenario.nope=1",
        ],
        &["--set", "scenario.nope"],
    );
    expect_error(
        &["--policy", "hover", "--set", "nosuch.key=1"],
        &["--set", "nosuch"],
    );
    expect_error(
        &["--policy", "hover", "--set", "scenario.uavs=abc"],
        &["scenario.uavs"],
    );
    expect_error(
        &["--policy", "hover", "--set", "uav.v_max=-1"],
        &["uav.v_max"],
    );
}

#[test]
fn policy_trace_without_trace_and_zero_episodes_fail() {
    let ex = example();
    let mut base = vec!["--config", p(&ex)];
    for s in &TINY {
        base.extend(["--set", s]);
    }
    let mut a = base.clone();
    a.extend(["--policy", "trace"]);
    expect_error(&a, &["--trace"]);
    let mut a = base.clone();
    a.extend(["--policy", "random", "--episodes", "0"]);
    expect_error(&a, &["--episodes"]);
}

/// A valid tiny trace (T = 10, U = 2) with line `line` (1-based, header = 1) of actions.csv
/// replaced by `replacement` (None: dropped), and optional requests.csv text.
fn trace_dir(
    actions_line: Option<(usize, Option<&str>)>,
    requests: Option<&str>,
) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let mut lines = vec!["slot,uav,heading,speed,wet".to_string()];
    for t in 1..=TINY_T {
        for u in 1..=TINY_U {
            lines.push(format!("{t},{u},1.0,3.5,1"));
        }
    }
    if let Some((n, rep)) = actions_line {
        match rep {
            Some(r) => lines[n - 1] = r.to_string(),
            None => {
                lines.remove(n - 1);
            }
        }
    }
    std::fs::write(tmp.path().join("actions.csv"), lines.join("\n") + "\n").unwrap();
    if let Some(r) = requests {
        std::fs::write(tmp.path().join("requests.csv"), r).unwrap();
    }
    tmp
}

fn trace_args(dir: &Path) -> Vec<String> {
    let mut a: Vec<String> = vec!["--config".into(), p(&example()).into()];
    for s in TINY {
        a.push("--set".into());
        a.push(s.into());
    }
    a.extend(["--policy".into(), "trace".into(), "--trace".into()]);
    a.push(p(dir).into());
    a
}

fn expect_trace_error(dir: &Path, must_contain: &[&str]) -> String {
    let a = trace_args(dir);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    expect_error(&a, must_contain)
}

#[test]
fn a_valid_trace_runs() {
    let tr = trace_dir(None, Some("slot,subslot,uav,wn\n2,1,1,3\n2,1,2,3\n"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut a = vec!["simulate".to_string()];
    a.extend(trace_args(tr.path()));
    a.extend(["--out".into(), p(&out).into()]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = mahdrl(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_run_files(&out, 1, TINY_T, TINY_U, TINY_W, TINY_K);
}

#[test]
fn missing_trace_folder_or_file() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("no_such_trace_dir");
    expect_trace_error(&missing, &["no_such_trace_dir"]);
    let empty = tmp.path().join("empty_trace");
    std::fs::create_dir_all(&empty).unwrap();
    expect_trace_error(&empty, &["actions.csv"]);
}

#[test]
fn malformed_trace_names_file_line_and_column() {
    // Line 4 is slot 2, UAV 1; its third field (heading) is not a number.
    let tr = trace_dir(Some((4, Some("2,1,north,3.5,1"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 4, 3);
    // A non-number in requests.csv, line 3 column 4.
    let tr = trace_dir(None, Some("slot,subslot,uav,wn\n1,1,1,2\n1,2,1,x\n"));
    let msg = expect_trace_error(tr.path(), &["requests.csv"]);
    assert_line_col(&msg, 3, 4);
}

#[test]
fn trace_missing_a_row_is_an_error() {
    // Drop line 9 (slot 4, UAV 2).
    let tr = trace_dir(Some((9, None)), None);
    expect_trace_error(tr.path(), &["actions.csv"]);
    // Drop the last line (slot 10, UAV 2).
    let tr = trace_dir(Some((21, None)), None);
    expect_trace_error(tr.path(), &["actions.csv"]);
}

#[test]
fn speed_above_v_max_names_column_4() {
    // V_max = 30 m/s; line 6 is slot 3, UAV 1.
    let tr = trace_dir(Some((6, Some("3,1,0.0,30.5,0"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 6, 4);
    let tr = trace_dir(Some((6, Some("3,1,0.0,-1,0"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 6, 4);
}

#[test]
fn wet_must_be_0_or_1() {
    let tr = trace_dir(Some((7, Some("3,2,0.0,1.0,2"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 7, 5);
}

#[test]
fn request_for_a_wn_out_of_range() {
    // W = 4: WN 5 does not exist (line 3, column 4); nor does WN 0.
    let tr = trace_dir(None, Some("slot,subslot,uav,wn\n1,1,1,2\n1,2,2,5\n"));
    let msg = expect_trace_error(tr.path(), &["requests.csv"]);
    assert_line_col(&msg, 3, 4);
    let tr = trace_dir(None, Some("slot,subslot,uav,wn\n1,2,2,0\n"));
    let msg = expect_trace_error(tr.path(), &["requests.csv"]);
    assert_line_col(&msg, 2, 4);
}

#[test]
fn other_malformed_traces() {
    // A duplicate row (line 22 repeats slot 3, UAV 1).
    let tr = trace_dir(None, None);
    let path = tr.path().join("actions.csv");
    let text = read(&path) + "3,1,1.0,3.5,1\n";
    std::fs::write(&path, text).unwrap();
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert!(msg.contains("22"), "{msg}");
    // A slot beyond T (column 1) and a UAV beyond U (column 2).
    let tr = trace_dir(Some((5, Some("11,2,1.0,3.5,1"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 5, 1);
    let tr = trace_dir(Some((5, Some("2,3,1.0,3.5,1"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 5, 2);
    // A wrong header, a short row, a non-finite heading.
    let tr = trace_dir(Some((1, Some("slot,uav,speed,heading,wet"))), None);
    expect_trace_error(tr.path(), &["actions.csv"]);
    let tr = trace_dir(Some((5, Some("2,2,1.0,3.5"))), None);
    expect_trace_error(tr.path(), &["actions.csv"]);
    let tr = trace_dir(Some((5, Some("2,2,NaN,3.5,1"))), None);
    let msg = expect_trace_error(tr.path(), &["actions.csv"]);
    assert_line_col(&msg, 5, 3);
    // A sub-slot beyond K in requests.csv (column 2).
    let tr = trace_dir(None, Some("slot,subslot,uav,wn\n1,5,1,1\n"));
    let msg = expect_trace_error(tr.path(), &["requests.csv"]);
    assert_line_col(&msg, 2, 2);
}

#[test]
fn trace_folder_with_another_policy_is_an_error() {
    let tr = trace_dir(None, None);
    let ex = example();
    expect_error(
        &[
            "--config",
            p(&ex),
            "--policy",
            "random",
            "--trace",
            p(tr.path()),
        ],
        &["--trace"],
    );
}
