//! End-to-end tests of `mahdrl train` and `mahdrl eval` (MODEL.md §9, §10, §13, §14): every
//! learning scheme's files, exact resume after SIGKILL, determinism across runs and thread
//! counts, the statistics of eval.csv, shape refusal, `team` with one UAV, non-finite
//! losses, bad arguments and clean (escape-free) stderr.

use mahdrl::config::Config;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{
    args, bytes, col, csv, mahdrl, num, p, read, stderr, EPISODES_HEADER, EVAL_HEADER,
    PHASE_SPLIT_HEADER, SCHEDULE_HEADER, SLOTS_HEADER, SLOW, TINY, TINY_K, TINY_T, TINY_U, TINY_W,
    TRAIN_HEADER, UAV_TRACE_HEADER, WN_TRACE_HEADER,
};

/// The folders `train --scheme all` fills, with the scheme each train.csv names.
const ALL_RUNS: [(&str, &str); 7] = [
    ("mahdrl", "mahdrl"),
    ("no-hoe", "no-hoe"),
    ("phase-division/T4", "phase-division"),
    ("phase-division/T8", "phase-division"),
    ("team", "team"),
    ("random-wdc", "random-wdc"),
    ("ddpg-dqn", "ddpg-dqn"),
];

/// The weighted tier-1 reward terms of `train.csv`: their per-slot means sum to return_sac / T.
const TERMS: [&str; 8] = [
    "r_wet", "r_wdc", "r_es", "r_sd", "r_bat", "r_cmin", "r_res", "r_pot",
];

// ---------------------------------------------------------------- helpers

/// A `train.csv` row's `return_sac` is T times the sum of its per-slot reward terms.
fn assert_return_is_the_sum_of_the_terms(header: &str, row: &[String]) {
    let terms: f64 = TERMS.iter().map(|n| num(&row[col(header, n)])).sum();
    assert_close(
        "return_sac",
        TINY_T as f64 * terms,
        num(&row[col(header, "return_sac")]),
        1e-9,
    );
}

/// Runs and asserts success and an escape-free stderr; returns stderr.
fn ok(args: &[String]) -> String {
    let e = common::ok(args);
    assert!(!e.contains("\x1b["), "escape sequence on stderr: {e:?}");
    e
}

/// Runs and asserts failure with exactly one `error:` line on an escape-free stderr;
/// returns that line.
fn fails(args: &[String]) -> String {
    let o = mahdrl(args);
    let e = stderr(&o);
    assert!(!e.contains("\x1b["), "escape sequence on stderr: {e:?}");
    common::one_error_line(args, &o)
}

/// `train` on TINY with extra sets and arguments; asserts success.
fn train_tiny(out: &Path, sets: &[&str], extra: &[&str]) -> String {
    let all: Vec<&str> = TINY.iter().chain(sets).copied().collect();
    let o = p(out);
    let mut x = vec!["--out", o.as_str()];
    x.extend(extra);
    ok(&args(None, "train", &all, &x))
}

/// `train` on TINY with extra sets into `out`; asserts it is refused and returns the error line.
fn train_tiny_refused(out: &Path, sets: &[&str]) -> String {
    let all: Vec<&str> = TINY.iter().chain(sets).copied().collect();
    fails(&args(None, "train", &all, &["--out", &p(out)]))
}

fn finite(what: &str, s: &str) -> f64 {
    let v = num(s);
    assert!(v.is_finite(), "{what}: {s} is not finite");
    v
}

fn assert_close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol * got.abs().max(want.abs()).max(1.0),
        "{what}: got {got:e}, want {want:e}"
    );
}

/// train.csv without its last column (elapsed_s, the only wall-clock quantity).
/// train.csv's lines without the `elapsed_s` column (the 12th), the only one that differs
/// between an interrupted and an uninterrupted run.
fn without_elapsed(path: &Path) -> Vec<String> {
    read(path)
        .lines()
        .map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            if fields.len() > 11 {
                fields.remove(11);
            }
            fields.join(",")
        })
        .collect()
}

fn data_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().skip(1).filter(|l| !l.is_empty()).count())
        .unwrap_or(0)
}

/// The folder `checkpoints/LATEST` names; asserts it exists.
fn latest(run: &Path) -> PathBuf {
    let name = read(&run.join("checkpoints/LATEST")).trim().to_string();
    let dir = run.join("checkpoints").join(&name);
    assert!(dir.is_dir(), "LATEST names {name}, not a folder");
    dir
}

fn state(ckpt: &Path) -> serde_json::Value {
    serde_json::from_str(&read(&ckpt.join("state.json"))).expect("state.json is JSON")
}

/// Contents of a safetensors file independent of the order of its JSON header:
/// `__metadata__` and every tensor's dtype, shape and raw bytes.
type Tensors = (
    serde_json::Value,
    BTreeMap<String, (String, String, Vec<u8>)>,
);
fn safetensors(path: &Path) -> Tensors {
    let b = bytes(path);
    let n = u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value =
        serde_json::from_slice(&b[8..8 + n]).expect("safetensors header is JSON");
    let data = &b[8 + n..];
    let mut meta = serde_json::Value::Null;
    let mut tensors = BTreeMap::new();
    for (k, v) in header.as_object().unwrap() {
        if k == "__metadata__" {
            meta = v.clone();
            continue;
        }
        let off = v["data_offsets"].as_array().unwrap();
        let (a, z) = (
            off[0].as_u64().unwrap() as usize,
            off[1].as_u64().unwrap() as usize,
        );
        tensors.insert(
            k.clone(),
            (
                v["dtype"].to_string(),
                v["shape"].to_string(),
                data[a..z].to_vec(),
            ),
        );
    }
    assert!(!tensors.is_empty(), "{}: no tensors", path.display());
    (meta, tensors)
}

/// Asserts two checkpoints hold the same learners, replay memories and training state
/// (state.json may differ only in elapsed_s).
fn assert_same_checkpoint(a: &Path, b: &Path) {
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        v.sort();
        v
    };
    let files = names(a);
    assert_eq!(files, names(b), "checkpoint files differ");
    for f in &files {
        let (fa, fb) = (a.join(f), b.join(f));
        if f.ends_with(".safetensors") {
            assert!(
                safetensors(&fa) == safetensors(&fb),
                "{f}: checkpoint contents differ between {} and {}",
                a.display(),
                b.display()
            );
        } else if f == "state.json" {
            let (mut sa, mut sb) = (state(a), state(b));
            for s in [&mut sa, &mut sb] {
                s.as_object_mut().unwrap().remove("elapsed_s");
            }
            assert_eq!(sa, sb, "state.json differs (besides elapsed_s)");
        } else {
            assert_eq!(bytes(&fa), bytes(&fb), "{f} differs");
        }
    }
}

fn rel_files(root: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                out.push(path.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut v = Vec::new();
    walk(root, root, &mut v);
    v.sort();
    v
}

/// The geometric schedule of MODEL.md §9: ε of (1-based) episode e of n.
fn eps(e: usize, n: usize) -> f64 {
    if n <= 1 {
        return 0.9;
    }
    0.9 * (0.02f64 / 0.9).powf((e - 1) as f64 / (n - 1) as f64)
}

// ---------------------------------------------------------------- 1. train --scheme all

#[test]
fn train_all_writes_every_learning_scheme_with_its_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("all");
    train_tiny(&out, &[], &["--scheme", "all", "--episodes", "2"]);
    let h = TRAIN_HEADER;
    let c = |n| col(h, n);
    let mut dqn_updates = 0;
    for (folder, scheme) in ALL_RUNS {
        let run = out.join(folder);
        let (header, rows) = csv(&run.join("train.csv"));
        assert_eq!(header, TRAIN_HEADER, "{folder}");
        assert_eq!(rows.len(), 2, "{folder}: rows");
        let mut last_elapsed = 0.0;
        for (i, r) in rows.iter().enumerate() {
            let what = format!("{folder} episode {}", i + 1);
            assert_eq!(r.len(), 35, "{what}: {r:?}");
            assert_eq!(r[c("scheme")], scheme, "{what}");
            assert_eq!(r[c("episode")], (i + 1).to_string(), "{what}");
            assert!(finite(&what, &r[c("c_total")]) >= 0.0, "{what}: c_total");
            finite(&what, &r[c("return_sac")]);
            finite(&what, &r[c("return_dqn")]);
            // batch 8 ≤ 12 transitions: tier 1 updates from slot 8 of episode 1 on.
            finite(&what, &r[c("loss_q")]);
            finite(&what, &r[c("loss_actor")]);
            if scheme == "ddpg-dqn" {
                assert_eq!(r[c("alpha")], "NaN", "{what}: DDPG has no α");
                assert_eq!(r[c("loss_v")], "NaN", "{what}: DDPG has no V");
                assert_eq!(r[c("loss_bc")], "NaN", "{what}: DDPG has no L_BC");
            } else {
                assert_eq!(r[c("loss_bc")], "0", "{what}: sac.bc_weight = 0");
                let a = finite(&what, &r[c("alpha")]);
                assert!(a > 0.0 && a <= 1.0 + 1e-9, "{what}: α = {a} (α0 = 1)");
                finite(&what, &r[c("loss_v")]);
            }
            if scheme == "random-wdc" {
                assert_eq!(r[c("epsilon")], "NaN", "{what}: no DQN, no ε");
                assert_eq!(r[c("loss_dqn")], "NaN", "{what}: no DQN loss");
            } else {
                assert_close(&what, num(&r[c("epsilon")]), eps(i + 1, 2), 1e-12);
                let l = num(&r[c("loss_dqn")]);
                assert!(l.is_nan() || (l.is_finite() && l >= 0.0), "{what}: {l}");
                if l.is_finite() {
                    dqn_updates += 1;
                }
            }
            let el = finite(&what, &r[c("elapsed_s")]);
            assert!(el >= last_elapsed, "{what}: elapsed_s decreases");
            last_elapsed = el;
            // The weighted reward terms are per-slot means over the T slots and U UAVs, and
            // return_sac is the UAVs' mean return: return_sac = T·(r_wet + … + r_pot).
            // The shaping's r_pot is on by default (κ = 300), the penalties are off.
            for t in ["r_bat", "r_cmin", "r_res", "xi_cmin", "xi_res"] {
                assert_eq!(r[c(t)], "0", "{what}: no {t} penalty by default");
            }
            finite(&what, &r[c("r_pot")]);
            let min_data = finite(&what, &r[c("wn_min_data")]);
            assert!(
                min_data >= 0.0 && min_data <= num(&r[c("c_total")]),
                "{what}"
            );
            let end = finite(&what, &r[c("uav_min_end_battery_j")]);
            assert!((0.0..=4e5).contains(&end), "{what}: B_u[T+1] = {end}");
            // σ of the discounted return is measured whether or not it scales the batches.
            assert!(
                finite(&what, &r[c("return_std")]) > 0.0,
                "{what}: return_std"
            );
            let terms: f64 = TERMS.iter().map(|t| finite(&what, &r[c(t)])).sum();
            assert_close(&what, TINY_T as f64 * terms, num(&r[c("return_sac")]), 1e-9);
            // ξ3·b_ES = 1e-6·(B_u[t+1] − B_U^min) > 0 while the UAVs fly above B_U^min.
            assert!(num(&r[c("r_es")]) > 0.0, "{what}: r_es");
            assert!(num(&r[c("r_sd")]) <= 0.0, "{what}: r_sd is a penalty");
            for g in ["grad_norm_q", "grad_norm_actor"] {
                assert!(finite(&what, &r[c(g)]) > 0.0, "{what}: {g}");
            }
            let (q_mean, q_max) = (
                finite(&what, &r[c("q_abs_mean")]),
                finite(&what, &r[c("q_abs_max")]),
            );
            if scheme == "ddpg-dqn" {
                assert_eq!(r[c("entropy")], "NaN", "{what}: DDPG has no entropy");
                assert_eq!(r[c("grad_norm_v")], "NaN", "{what}: DDPG has no V");
            } else {
                finite(&what, &r[c("entropy")]);
                assert!(finite(&what, &r[c("grad_norm_v")]) > 0.0, "{what}");
            }
            assert!(
                0.0 <= q_mean && q_mean <= q_max,
                "{what}: |Q| {q_mean} {q_max}"
            );
            if num(&r[c("loss_dqn")]).is_finite() {
                let (m, x) = (
                    finite(&what, &r[c("dqn_q_abs_mean")]),
                    finite(&what, &r[c("dqn_q_abs_max")]),
                );
                assert!(0.0 <= m && m <= x, "{what}: DQN |Q| {m} {x}");
                assert!(finite(&what, &r[c("grad_norm_dqn")]) > 0.0, "{what}");
            } else {
                for k in ["dqn_q_abs_mean", "dqn_q_abs_max", "grad_norm_dqn"] {
                    assert_eq!(r[c(k)], "NaN", "{what}: {k} without DQN updates");
                }
            }
        }
        if scheme != "random-wdc" {
            assert_eq!(
                rows[0][c("epsilon")],
                "0.9",
                "{folder}: ε starts at eps_start"
            );
        }
        // The resolved configuration and a complete, loadable last checkpoint.
        Config::from_toml_str(&read(&run.join("config.toml")), "config.toml")
            .unwrap_or_else(|e| panic!("{folder}/config.toml: {e}"));
        let ck = latest(&run);
        assert_eq!(ck.file_name().unwrap(), "ep000002", "{folder}");
        let st = state(&ck);
        assert_eq!(st["scheme"], scheme, "{folder}");
        assert_eq!(st["episodes_done"], 2, "{folder}");
        assert_eq!(st["total_episodes"], 2, "{folder}");
        let split = folder
            .strip_prefix("phase-division/T")
            .map(|t| num(t) as u64);
        assert_eq!(st["phase_split"].as_u64(), split, "{folder}: phase_split");
        for u in 1..=TINY_U {
            for f in [
                format!("uav{u}_tier1.safetensors"),
                format!("uav{u}_tier1_replay.safetensors"),
            ] {
                assert!(ck.join(&f).is_file(), "{folder}: {f} missing");
            }
            for f in [
                format!("uav{u}_dqn.safetensors"),
                format!("uav{u}_dqn_replay.safetensors"),
            ] {
                assert_eq!(
                    ck.join(&f).is_file(),
                    scheme != "random-wdc",
                    "{folder}: {f} (only schemes with a DQN have it)"
                );
            }
        }
        let ck_cfg = Config::from_toml_str(&read(&ck.join("config.toml")), "config.toml")
            .unwrap_or_else(|e| panic!("{folder}: checkpoint config.toml: {e}"));
        assert_eq!(
            ck_cfg.reward.hoe,
            scheme != "no-hoe",
            "{folder}: reward.hoe"
        );
        for e in std::fs::read_dir(run.join("checkpoints")).unwrap() {
            let n = e.unwrap().file_name().into_string().unwrap();
            assert!(!n.ends_with(".tmp"), "{folder}: left-over {n}");
        }
    }
    assert!(
        dqn_updates > 0,
        "no DQN gradient step in any row: the test config is too sparse"
    );
    for s in ["greedy", "random", "phase-division/train.csv"] {
        assert!(!out.join(s).exists(), "{s} should not exist");
    }
}

#[test]
fn epsilon_follows_the_geometric_schedule_to_eps_end() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("m");
    train_tiny(&out, &[], &["--episodes", "5"]);
    let (h, rows) = csv(&out.join("train.csv"));
    let ce = col(&h, "epsilon");
    assert_eq!(rows.len(), 5);
    for (i, r) in rows.iter().enumerate() {
        assert_close(
            &format!("ε of episode {}", i + 1),
            num(&r[ce]),
            eps(i + 1, 5),
            1e-12,
        );
    }
    assert_eq!(rows[0][ce], "0.9");
    assert_close("last ε", num(&rows[4][ce]), 0.02, 1e-12);
}

/// `reward.battery_penalty = 2` with B_U^max = 3.3e4 J, B_U^min = 3e4 J: a UAV spends at least
/// the 936 W of its most economical speed a slot, so it is below B_U^min from slot 4 at the
/// latest; `r_bat` is −2 × the share of UAV-slots below it, and return_sac still equals T·Σ r.
#[test]
fn battery_penalty_shows_in_r_bat_and_the_return() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bat");
    train_tiny(
        &out,
        &[
            "reward.battery_penalty=2",
            "uav.battery_max_j=3.3e4",
            "uav.battery_min_j=3e4",
        ],
        &["--episodes", "2"],
    );
    let (h, rows) = csv(&out.join("train.csv"));
    for r in &rows {
        let r_bat = num(&r[col(&h, "r_bat")]);
        // at least slots 4..=12 of 12 below: r_bat ≤ −2·9/12 = −1.5; at most all: −2.
        assert!((-2.0..=-1.5).contains(&r_bat), "r_bat {r_bat}");
        assert_return_is_the_sum_of_the_terms(&h, r);
    }
    let msg = train_tiny_refused(&tmp.path().join("neg"), &["reward.battery_penalty=-1"]);
    assert!(
        msg.contains("reward.battery_penalty = -1 must be finite and >= 0"),
        "{msg}"
    );
}

/// `reward.cmin_penalty = 1`, `reward.reserve_penalty = 3` with B_U^max = 3.3e4 J,
/// B_U^min = 3e4 J: r_cmin lies in [−W·(T+1)/(2T), 0] (each WN's shortfall is at most
/// (t/T)·C_min, in units of C_min, and the mean of t/T over T slots is (T+1)/(2T)); the
/// 3000 J above B_U^min are less than the 12·936 J the cheapest speed needs, so every slot's
/// b_RES < 0, and at most (3e4 + 11·936.07)/3000 ≈ 13.43 in size (an empty battery, 11 slots'
/// reserve still due): r_res in [−3·13.43, 0). return_sac still equals T·Σ r.
#[test]
fn cmin_and_reserve_penalties_show_in_train_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shortfalls");
    train_tiny(
        &out,
        &[
            "reward.cmin_penalty=1",
            "reward.reserve_penalty=3",
            "uav.battery_max_j=3.3e4",
            "uav.battery_min_j=3e4",
        ],
        &["--episodes", "2"],
    );
    let (h, rows) = csv(&out.join("train.csv"));
    let t = TINY_T as f64;
    for r in &rows {
        let r_cmin = num(&r[col(&h, "r_cmin")]);
        let floor = -(TINY_W as f64) * (t + 1.0) / (2.0 * t);
        assert!((floor..=0.0).contains(&r_cmin), "r_cmin {r_cmin}");
        assert!(
            r_cmin < 0.0,
            "no WN meets C_min in the first slot: {r_cmin}"
        );
        let r_res = num(&r[col(&h, "r_res")]);
        let most = 3.0 * (3e4 + 11.0 * 936.07) / 3000.0;
        assert!(r_res < 0.0 && r_res >= -most, "r_res {r_res}");
        assert_return_is_the_sum_of_the_terms(&h, r);
    }
    for key in ["reward.cmin_penalty", "reward.reserve_penalty"] {
        let msg = train_tiny_refused(&tmp.path().join("neg"), &[&format!("{key}=-2")]);
        assert!(
            msg.contains(&format!("{key} = -2 must be finite and >= 0")),
            "{msg}"
        );
    }
}

/// `reward.potential_weight = κ = 5`: each slot's b_POT = γ·Φ' − Φ with −W ≤ Φ ≤ 0 (every WN
/// owes at most all of C_min, at most the area's diagonal away), so r_pot lies in
/// [−5·γ·W, 5·W]; the UAVs move, so it is not 0. The shaping is part of the reward that
/// SAC learns from: return_sac = T·Σ r, r_pot included (κ_L = 0 here: κ's term alone). A
/// negative κ is refused.
#[test]
fn potential_shaping_shows_in_train_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shaped");
    train_tiny(
        &out,
        &[
            "reward.potential_weight=5",
            "reward.potential_lasting_weight=0",
        ],
        &["--episodes", "2"],
    );
    let (h, rows) = csv(&out.join("train.csv"));
    let w = TINY_W as f64;
    for r in &rows {
        let r_pot = num(&r[col(&h, "r_pot")]);
        assert!(
            r_pot != 0.0 && (-5.0 * 0.99 * w..=5.0 * w).contains(&r_pot),
            "r_pot {r_pot}"
        );
        assert_return_is_the_sum_of_the_terms(&h, r);
    }
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(cfg.contains("potential_weight = 5.0"), "{cfg}");
    let msg = train_tiny_refused(&tmp.path().join("neg"), &["reward.potential_weight=-1"]);
    assert!(
        msg.contains("reward.potential_weight = -1 must be finite and >= 0"),
        "{msg}"
    );
    let msg = train_tiny_refused(
        &tmp.path().join("form"),
        &["reward.potential_form=\"discounted\""],
    );
    assert!(
        msg.contains("potential_form") && msg.contains("invariant") && msg.contains("difference"),
        "{msg}"
    );
    let msg = train_tiny_refused(
        &tmp.path().join("owed"),
        &["reward.potential_owed=\"half\""],
    );
    assert!(
        msg.contains("potential_owed") && msg.contains("share") && msg.contains("full"),
        "{msg}"
    );
    let msg = train_tiny_refused(
        &tmp.path().join("lasting"),
        &["reward.potential_lasting_weight=-2"],
    );
    assert!(
        msg.contains("reward.potential_lasting_weight = -2 must be finite and >= 0"),
        "{msg}"
    );
}

/// `reward.cmin_dual_lr = 2`, `reward.reserve_dual_lr = 0.5` from ξ_C = 1, ξ_R = 3: episode 1
/// is rewarded with the configured weights, and each later episode's with
/// `ξ ← min(max(0, ξ + lr·violation), reward.dual_max)` of the one before, computed from the
/// row's own `wn_min_data` (C_min = 100) and `uav_min_end_battery_j` (B_U^min = 3e4 J,
/// B_U^max = 3.3e4 J, so every UAV ends below B_U^min and ξ_R rises: with a ceiling of 3.2
/// it stops there). Without the steps the weights stay as configured; a start above the
/// ceiling is refused.
#[test]
fn dual_ascent_moves_the_constraint_weights_by_each_episodes_violation() {
    let tmp = tempfile::tempdir().unwrap();
    let base = [
        "reward.cmin_penalty=1",
        "reward.reserve_penalty=3",
        "uav.battery_max_j=3.3e4",
        "uav.battery_min_j=3e4",
    ];
    let (c_min, b_min, b_max) = (100.0, 3e4, 3.3e4);
    // Without a ceiling, then with `reward.dual_max = 3.2`.
    for (name, cap) in [("dual", f64::INFINITY), ("capped", 3.2)] {
        let out = tmp.path().join(name);
        let cap_set = format!(
            "reward.dual_max={}",
            if cap.is_finite() { cap } else { 0.0 }
        );
        let sets: Vec<&str> = base
            .iter()
            .copied()
            .chain([
                "reward.cmin_dual_lr=2",
                "reward.reserve_dual_lr=0.5",
                &cap_set,
            ])
            .collect();
        train_tiny(&out, &sets, &["--episodes", "4"]);
        let (h, rows) = csv(&out.join("train.csv"));
        let get = |r: &Vec<String>, name: &str| num(&r[col(&h, name)]);
        assert_eq!(
            (get(&rows[0], "xi_cmin"), get(&rows[0], "xi_res")),
            (1.0, 3.0)
        );
        for w in rows.windows(2) {
            let (before, after) = (&w[0], &w[1]);
            let what = format!("{name}, episode {}", after[1]);
            let min_data = get(before, "wn_min_data");
            let end = get(before, "uav_min_end_battery_j");
            assert!(min_data >= 0.0 && end < b_min, "{what}: {min_data} {end}");
            let xi_c = get(before, "xi_cmin") + 2.0 * ((c_min - min_data) / c_min);
            let xi_r = get(before, "xi_res") + 0.5 * ((b_min - end) / (b_max - b_min));
            assert_eq!(get(after, "xi_cmin"), xi_c.max(0.0).min(cap), "{what}");
            assert_eq!(get(after, "xi_res"), xi_r.max(0.0).min(cap), "{what}");
            assert!(
                xi_r > get(before, "xi_res"),
                "{what}: ξ_R rises while UAVs end low"
            );
        }
        if cap.is_finite() {
            let last = rows.last().unwrap();
            assert_eq!(get(last, "xi_res"), cap, "ξ_R stops at the ceiling");
        }
    }
    // Fixed weights: the columns repeat the configuration.
    let fixed = tmp.path().join("fixed");
    train_tiny(&fixed, &base, &["--episodes", "2"]);
    let (h, rows) = csv(&fixed.join("train.csv"));
    for r in &rows {
        assert_eq!(num(&r[col(&h, "xi_cmin")]), 1.0);
        assert_eq!(num(&r[col(&h, "xi_res")]), 3.0);
    }
    let msg = train_tiny_refused(&tmp.path().join("neg"), &["reward.cmin_dual_lr=-1"]);
    assert!(
        msg.contains("reward.cmin_dual_lr = -1 must be finite and >= 0"),
        "{msg}"
    );
    let msg = train_tiny_refused(
        &tmp.path().join("above"),
        &[
            "reward.reserve_penalty=5",
            "reward.reserve_dual_lr=1",
            "reward.dual_max=4",
        ],
    );
    assert!(
        msg.contains("reward.reserve_penalty = 5, where the dual ascent starts, is above reward.dual_max = 4"),
        "{msg}"
    );
}

/// The default temperature is fixed (`sac.alpha_lr = 0`): every episode reports α = 0.2 on
/// both backends, while `sac.alpha_lr = 2e-4` (the paper's) moves it.
#[test]
fn alpha_stays_at_alpha0_when_alpha_lr_is_zero_on_both_backends() {
    let tmp = tempfile::tempdir().unwrap();
    for backend in ["fused", "candle"] {
        let b = format!("train.backend=\"{backend}\"");
        let fixed = tmp.path().join(format!("fixed_{backend}"));
        train_tiny(&fixed, &[&b], &["--episodes", "3"]);
        let (h, rows) = csv(&fixed.join("train.csv"));
        let ca = col(&h, "alpha");
        for r in &rows {
            // log α = ln 0.2 is held in f32, so α = exp(f32(ln 0.2)) = 0.199999994 (not 0.2).
            assert_close(
                &format!("{backend}: α of episode {}", r[1]),
                num(&r[ca]),
                0.2,
                1e-6,
            );
            assert_eq!(r[ca], rows[0][ca], "{backend}: α changed");
        }
        let learned = tmp.path().join(format!("learned_{backend}"));
        train_tiny(&learned, &[&b, "sac.alpha_lr=2e-4"], &["--episodes", "3"]);
        let (h, rows) = csv(&learned.join("train.csv"));
        let ca = col(&h, "alpha");
        assert_ne!(
            rows[2][ca], rows[0][ca],
            "{backend}: α did not move at alpha_lr = 2e-4"
        );
    }
}

// ---------------------------------------------------------------- 2. resume

/// Spawns `cmd`, waits until train.csv has `rows` data rows, then SIGKILLs it.
fn kill_after_rows(cmd: &[String], csv_path: &Path, rows: usize) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args(cmd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn mahdrl");
    let start = Instant::now();
    loop {
        if data_rows(csv_path) >= rows {
            break;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("run ended ({st}) before it had {rows} rows; slow the config down");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "run too slow");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("SIGKILL");
    child.wait().unwrap();
}

#[test]
fn resume_after_sigkill_reproduces_the_uninterrupted_run_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    for scheme in ["mahdrl", "ddpg-dqn"] {
        let (a, b) = (
            tmp.path().join(format!("a-{scheme}")),
            tmp.path().join(format!("b-{scheme}")),
        );
        // MAHDRL with the tier-1 reward normalisation, whose statistics must resume too.
        let mut sets = SLOW.to_vec();
        if scheme == "mahdrl" {
            sets.extend(["sac.reward_norm=\"return_std\"", "sac.reward_scale=0.5"]);
        }
        let cmd = |out: &Path, extra: &[&str]| {
            let o = p(out);
            let mut x = vec!["--scheme", scheme, "--episodes", "6", "--out", o.as_str()];
            x.extend(extra);
            args(Some(1), "train", &sets, &x)
        };
        // Uninterrupted run (lasts over a second: the progress bar would have shown).
        ok(&cmd(&a, &[]));
        // Interrupted run: SIGKILL after ≥ 3 rows, then resume until done.
        kill_after_rows(&cmd(&b, &[]), &b.join("train.csv"), 3);
        let killed_at = read(&b.join("checkpoints/LATEST"));
        assert_ne!(
            killed_at.trim(),
            "ep000006",
            "{scheme}: the run was not interrupted"
        );
        let e = ok(&cmd(&b, &["--resume"]));
        assert!(e.contains("resuming after episode"), "{scheme}: {e}");

        let (ta, tb) = (a.join("train.csv"), b.join("train.csv"));
        let (_, rows) = csv(&tb);
        let episodes: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
        assert_eq!(
            episodes,
            ["1", "2", "3", "4", "5", "6"],
            "{scheme}: each episode once"
        );
        assert_eq!(
            without_elapsed(&ta),
            without_elapsed(&tb),
            "{scheme}: train.csv"
        );
        let el: Vec<f64> = rows.iter().map(|r| finite("elapsed_s", &r[11])).collect();
        assert!(
            el.windows(2).all(|w| w[0] <= w[1]),
            "{scheme}: elapsed_s is cumulative across resumes: {el:?}"
        );
        let (ca, cb) = (latest(&a), latest(&b));
        assert_eq!(ca.file_name().unwrap(), "ep000006");
        assert_eq!(cb.file_name().unwrap(), "ep000006");
        assert_same_checkpoint(&ca, &cb);
        // Each UAV's return statistics count its 6 episodes × 200 slots.
        let stats = state(&cb)["return_stats"].clone();
        assert_eq!(stats[0]["count"], 1200, "{scheme}: {stats}");
        assert_eq!(stats[1]["count"], 1200, "{scheme}: {stats}");
        assert!(
            safetensors(&ca.join("uav1_tier1.safetensors"))
                == safetensors(&cb.join("uav1_tier1.safetensors")),
            "{scheme}: final uav1_tier1 weights differ"
        );

        // Resuming a complete run is a successful no-op.
        let before = bytes(&tb);
        let e = ok(&cmd(&b, &["--resume"]));
        assert!(e.contains("already complete"), "{scheme}: {e}");
        assert_eq!(
            bytes(&tb),
            before,
            "{scheme}: no-op resume changed train.csv"
        );
        assert_eq!(latest(&b), cb);

        // A different --episodes on resume is refused, naming the run's own count.
        let bo = p(&b);
        let err = fails(&args(
            Some(1),
            "train",
            &sets,
            &[
                "--scheme",
                scheme,
                "--episodes",
                "7",
                "--out",
                &bo,
                "--resume",
            ],
        ));
        assert!(
            err.contains("6 episodes") && err.contains("--episodes 6"),
            "{err}"
        );
        assert!(err.contains(&bo), "names the folder: {err}");
        assert_eq!(bytes(&tb), before);

        // Training into a folder holding a run without --resume is refused.
        let err = fails(&cmd(&b, &[]));
        assert!(err.contains(&bo) && err.contains("--resume"), "{err}");
        assert_eq!(
            bytes(&tb),
            before,
            "{scheme}: refused run touched train.csv"
        );
    }
}

/// The resume error says "(or leave --episodes out)": leaving it out must then work,
/// taking the episode count from the checkpoint, not from `train.episodes` (2000).
#[test]
fn resume_without_episodes_uses_the_runs_own_episode_count() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("m");
    train_tiny(&out, &[], &["--episodes", "2"]);
    let e = train_tiny(&out, &[], &["--resume"]);
    assert!(e.contains("already complete"), "{e}");
    assert_eq!(data_rows(&out.join("train.csv")), 2);
}

/// A run whose process died before its first checkpoint restarts from scratch on --resume.
#[test]
fn resume_without_a_checkpoint_starts_from_scratch() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    train_tiny(&a, &[], &["--episodes", "2"]);
    let e = train_tiny(&b, &[], &["--episodes", "2", "--resume"]);
    assert!(e.contains("starting from scratch"), "{e}");
    assert_eq!(
        without_elapsed(&a.join("train.csv")),
        without_elapsed(&b.join("train.csv"))
    );
}

// ---------------------------------------------------------------- 3. determinism

#[test]
fn training_is_deterministic_and_independent_of_the_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, threads: usize| {
        let out = tmp.path().join(name);
        let o = p(&out);
        let all: Vec<&str> = TINY.to_vec();
        ok(&args(
            Some(threads),
            "train",
            &all,
            &["--scheme", "all", "--episodes", "3", "--out", &o],
        ));
        out
    };
    let (a, b, c) = (run("a", 1), run("b", 1), run("c", 2));
    for (folder, _) in ALL_RUNS {
        let ta = without_elapsed(&a.join(folder).join("train.csv"));
        assert_eq!(ta.len(), 4, "{folder}");
        assert_eq!(
            ta,
            without_elapsed(&b.join(folder).join("train.csv")),
            "{folder}: rerun"
        );
        assert_eq!(
            ta,
            without_elapsed(&c.join(folder).join("train.csv")),
            "{folder}: --threads 1 vs 2"
        );
        let ca = latest(&a.join(folder));
        assert_same_checkpoint(&ca, &latest(&b.join(folder)));
        assert_same_checkpoint(&ca, &latest(&c.join(folder)));
    }
}

/// Identical runs should give identical checkpoint files (e.g. for checksums or
/// deduplication); only state.json's elapsed_s is wall-clock.
#[test]
fn checkpoint_weight_files_are_byte_reproducible() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    train_tiny(&a, &[], &["--episodes", "2"]);
    train_tiny(&b, &[], &["--episodes", "2"]);
    let (ca, cb) = (latest(&a), latest(&b));
    let mut differ = Vec::new();
    for f in rel_files(&ca) {
        if f.to_str() == Some("state.json") {
            continue;
        }
        let (fa, fb) = (ca.join(&f), cb.join(&f));
        if bytes(&fa) != bytes(&fb) {
            let same_contents = f.extension().is_some_and(|e| e == "safetensors")
                && safetensors(&fa) == safetensors(&fb);
            differ.push(format!(
                "{}{}",
                f.display(),
                if same_contents {
                    " (same tensors and metadata, different header order)"
                } else {
                    ""
                }
            ));
        }
    }
    assert!(
        differ.is_empty(),
        "bytes differ between identical runs: {}",
        differ.join(", ")
    );
}

// ---------------------------------------------------------------- 4. eval

const EVAL_FILES: [(&str, &str); 6] = [
    ("episodes.csv", EPISODES_HEADER),
    ("slots.csv", SLOTS_HEADER),
    ("wn_trace.csv", WN_TRACE_HEADER),
    ("uav_trace.csv", UAV_TRACE_HEADER),
    ("schedule.csv", SCHEDULE_HEADER),
    ("eval.csv", EVAL_HEADER),
];

fn eval(checkpoint: &Path, out: &Path, extra: &[&str]) -> String {
    let (c, o) = (p(checkpoint), p(out));
    let mut x = vec!["--checkpoint", c.as_str(), "--out", o.as_str()];
    x.extend(extra);
    ok(&args(None, "eval", &TINY, &x))
}

/// Checks every eval file and the statistics of eval.csv against episodes.csv; returns
/// eval.csv's rows.
fn check_eval(out: &Path, schemes: &[&str], episodes: usize) -> Vec<Vec<String>> {
    Config::from_toml_str(&read(&out.join("config.toml")), "config.toml").unwrap();
    for (f, header) in EVAL_FILES {
        let (h, rows) = csv(&out.join(f));
        assert_eq!(h, header, "{f} header");
        let ncol = header.split(',').count();
        for r in &rows {
            assert_eq!(r.len(), ncol, "{f}: {r:?}");
            assert!(schemes.contains(&r[0].as_str()), "{f}: scheme {:?}", r[0]);
        }
        let per = match f {
            "episodes.csv" => episodes,
            "slots.csv" => episodes * TINY_T,
            "wn_trace.csv" => episodes * TINY_T * TINY_W,
            "uav_trace.csv" => episodes * TINY_T * TINY_U,
            "schedule.csv" => episodes * TINY_T * TINY_K * TINY_U,
            _ => 1,
        };
        for s in schemes {
            let n = rows.iter().filter(|r| r[0] == *s).count();
            assert_eq!(n, per, "{f}: rows of {s}");
        }
    }
    for e in std::fs::read_dir(out).unwrap() {
        let n = e.unwrap().file_name().into_string().unwrap();
        assert!(!n.ends_with(".partial"), "left over: {n}");
    }
    let (eh, erows) = csv(&out.join("episodes.csv"));
    let (sh, srows) = csv(&out.join("slots.csv"));
    let (_, rows) = csv(&out.join("eval.csv"));
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(names, schemes, "eval.csv rows and their order");
    // Student-t 0.975 quantiles for df 1..5, tabulated to nine decimals.
    let t = |n: usize| {
        [
            12.706204736,
            4.302652730,
            3.182446305,
            2.776445105,
            2.570581836,
        ][n - 1]
    };
    for r in &rows {
        let s = r[0].as_str();
        let mine: Vec<&Vec<String>> = erows.iter().filter(|e| e[0] == s).collect();
        let seeds: Vec<String> = mine.iter().map(|e| e[col(&eh, "seed")].clone()).collect();
        let want_seeds: Vec<String> = (0..episodes).map(|i| (1_000_001 + i).to_string()).collect();
        assert_eq!(seeds, want_seeds, "{s}: evaluation seeds");
        let ep: Vec<String> = mine
            .iter()
            .map(|e| e[col(&eh, "episode")].clone())
            .collect();
        let want_ep: Vec<String> = (1..=episodes).map(|i| i.to_string()).collect();
        assert_eq!(ep, want_ep, "{s}: episode indices");
        let c: Vec<f64> = mine.iter().map(|e| num(&e[col(&eh, "c_total")])).collect();
        let n = c.len() as f64;
        let mean = c.iter().sum::<f64>() / n;
        let std = (c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let mean_of = |name: &str| mine.iter().map(|e| num(&e[col(&eh, name)])).sum::<f64>() / n;
        assert_eq!(r[col(EVAL_HEADER, "episodes")], episodes.to_string(), "{s}");
        assert_close(&format!("{s} mean"), num(&r[2]), mean, 1e-9);
        assert_close(&format!("{s} std"), num(&r[3]), std, 1e-9);
        let ci = t(episodes - 1) * std / n.sqrt();
        assert_close(&format!("{s} ci95"), num(&r[4]), ci, 1e-8);
        assert_close(
            &format!("{s} cmin"),
            num(&r[5]),
            mean_of("wn_cmin_met"),
            1e-12,
        );
        assert_close(
            &format!("{s} ok"),
            num(&r[6]),
            mean_of("uav_battery_ok"),
            1e-12,
        );
        assert_close(
            &format!("{s} safety"),
            num(&r[7]),
            mean_of("safety_violations"),
            1e-12,
        );
        // slots.csv's cumulative data at slot T equals the episode's C_total.
        for (i, ct) in c.iter().enumerate() {
            let last = srows
                .iter()
                .find(|x| {
                    x[0] == s
                        && x[col(&sh, "episode")] == (i + 1).to_string()
                        && x[col(&sh, "slot")] == TINY_T.to_string()
                })
                .unwrap_or_else(|| panic!("{s}: no slot {TINY_T} row"));
            assert_close(&format!("{s} c_total_cum"), num(&last[3]), *ct, 1e-9);
        }
    }
    rows
}

#[test]
fn eval_of_a_trained_run_writes_every_file_with_consistent_statistics() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    train_tiny(&run, &[], &["--episodes", "2"]);
    let (e1, e2) = (tmp.path().join("e1"), tmp.path().join("e2"));
    eval(&run, &e1, &["--episodes", "3"]);
    let rows = check_eval(&e1, &["mahdrl", "greedy", "random"], 3);
    assert!(
        rows.iter().all(|r| r[8].is_empty()),
        "phase_split empty: {rows:?}"
    );
    assert!(!e1.join("phase_split.csv").exists());
    // The schedule really was made by the learned scheme (its rows come first).
    let (_, sched) = csv(&e1.join("schedule.csv"));
    assert_eq!(sched[0][0], "mahdrl");

    // Deterministic: a second eval writes the same bytes.
    eval(&run, &e2, &["--episodes", "3"]);
    let files = rel_files(&e1);
    assert_eq!(files, rel_files(&e2));
    for f in files {
        assert!(
            bytes(&e1.join(&f)) == bytes(&e2.join(&f)),
            "{} differs",
            f.display()
        );
    }

    // Baselines alone need no learned scheme.
    let g = tmp.path().join("g");
    eval(&run, &g, &["--schemes", "greedy", "--episodes", "2"]);
    check_eval(&g, &["greedy"], 2);
    // The greedy rows are the same episodes as in the full eval (same seeds).
    let (_, full) = csv(&e1.join("episodes.csv"));
    let (_, alone) = csv(&g.join("episodes.csv"));
    let full_g: Vec<&Vec<String>> = full.iter().filter(|r| r[0] == "greedy").take(2).collect();
    assert_eq!(alone.iter().collect::<Vec<_>>(), full_g);

    // An untrained learned scheme is refused before anything is written.
    let t = tmp.path().join("t");
    let (rc, tc) = (p(&run), p(&t));
    let err = fails(&args(
        None,
        "eval",
        &TINY,
        &["--checkpoint", &rc, "--schemes", "team", "--out", &tc],
    ));
    assert!(err.contains("team") && err.contains(&rc), "{err}");
    assert!(!t.join("eval.csv").exists());
}

#[test]
fn eval_of_a_train_all_folder_covers_every_scheme_and_the_best_phase_split() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("all");
    train_tiny(&run, &[], &["--scheme", "all", "--episodes", "2"]);
    let out = tmp.path().join("e");
    // T̄ chosen on the evaluation episodes themselves (the validation default is in
    // tests/cli_eval.rs).
    eval(
        &run,
        &out,
        &["--episodes", "2", "--validation-episodes", "0"],
    );
    let schemes = [
        "mahdrl",
        "no-hoe",
        "phase-division",
        "team",
        "random-wdc",
        "ddpg-dqn",
        "greedy",
        "random",
    ];
    let rows = check_eval(&out, &schemes, 2);
    for r in &rows {
        if r[0] == "phase-division" {
            assert!(r[8] == "4" || r[8] == "8", "phase_split {:?}", r[8]);
        } else {
            assert_eq!(r[8], "", "{}: phase_split", r[0]);
        }
    }
    let pd = rows.iter().find(|r| r[0] == "phase-division").unwrap();
    let (h, splits) = csv(&out.join("phase_split.csv"));
    assert_eq!(h, PHASE_SPLIT_HEADER);
    let ts: Vec<&str> = splits.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(ts, ["4", "8"]);
    // The reported T̄ is the best of the search, with the same statistics.
    let best = splits
        .iter()
        .max_by(|a, b| num(&a[2]).total_cmp(&num(&b[2])))
        .unwrap();
    assert_eq!(best[0], pd[8], "reported T̄ is the best one: {splits:?}");
    for (i, name) in ["episodes", "c_total_mean", "c_total_std", "c_total_ci95"]
        .iter()
        .enumerate()
    {
        assert_close(
            name,
            num(&best[i + 1]),
            num(&pd[col(EVAL_HEADER, name)]),
            1e-12,
        );
    }
}

// ---------------------------------------------------------------- 5. shape refusal

#[test]
fn a_different_network_or_scenario_shape_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    train_tiny(&run, &[], &["--episodes", "1"]);
    let rc = p(&run);
    for (set, key) in [
        ("sac.hidden=[32,32]", "sac.hidden"),
        ("dqn.hidden=[16,16,16]", "dqn.hidden"),
        ("scenario.wns=5", "scenario.wns"),
        ("scenario.uavs=3", "scenario.uavs"),
    ] {
        let out = tmp.path().join(format!("e-{key}"));
        let oc = p(&out);
        let sets: Vec<&str> = TINY.iter().copied().chain([set]).collect();
        let err = fails(&args(
            None,
            "eval",
            &sets,
            &["--checkpoint", &rc, "--out", &oc],
        ));
        assert!(err.contains(key), "{set}: {err}");
        assert!(!out.join("eval.csv").exists(), "{set}: eval.csv written");
        assert!(
            !out.join("episodes.csv").exists(),
            "{set}: episodes.csv written"
        );
        // Resuming under the other shape is refused too, leaving the run intact.
        let before = bytes(&run.join("train.csv"));
        let err = fails(&args(
            None,
            "train",
            &sets,
            &["--episodes", "1", "--out", &rc, "--resume"],
        ));
        assert!(err.contains(key), "resume {set}: {err}");
        assert_eq!(bytes(&run.join("train.csv")), before);
    }
}

// ---------------------------------------------------------------- 6. team with one UAV

#[test]
fn team_needs_two_uavs_and_train_all_skips_it() {
    let tmp = tempfile::tempdir().unwrap();
    let one = tmp.path().join("team");
    let oc = p(&one);
    let sets: Vec<&str> = TINY.iter().copied().chain(["scenario.uavs=1"]).collect();
    let err = fails(&args(
        None,
        "train",
        &sets,
        &["--scheme", "team", "--episodes", "1", "--out", &oc],
    ));
    assert!(err.contains("team") && err.contains("2 UAVs"), "{err}");
    assert!(!one.join("train.csv").exists());

    let all = tmp.path().join("all");
    let e = train_tiny(
        &all,
        &["scenario.uavs=1"],
        &["--scheme", "all", "--episodes", "1"],
    );
    assert!(
        e.lines()
            .any(|l| l.starts_with("note:") && l.contains("team")),
        "a note says team is skipped: {e}"
    );
    assert!(!all.join("team").exists(), "team trained with one UAV");
    for (folder, scheme) in ALL_RUNS.iter().filter(|(_, s)| *s != "team") {
        let (h, rows) = csv(&all.join(folder).join("train.csv"));
        assert_eq!(h, TRAIN_HEADER);
        assert_eq!(rows.len(), 1, "{folder}");
        assert_eq!(rows[0][0], *scheme);
        let ck = latest(&all.join(folder));
        assert!(ck.join("uav1_tier1.safetensors").is_file());
        assert!(
            !ck.join("uav2_tier1.safetensors").exists(),
            "{folder}: one UAV only"
        );
    }
}

// ---------------------------------------------------------------- 7. non-finite losses

/// ξ = 1e38 overflows the f32 tier-1 rewards: caught when the first reward is stored.
const HUGE_XI: &str = "reward.xi=[1e38,1e38,1e38,1e38]";
/// ξ = 1e30 keeps the rewards finite in f32 (b_ES ≈ 3.7e5·1e30) but their squares are not:
/// the first SAC update's loss is ∞.
const OVERFLOWING_LOSS_XI: &str = "reward.xi=[1e30,1e30,1e30,1e30]";

#[test]
fn non_finite_loss_in_the_first_episode_stops_before_any_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("nf");
    let oc = p(&out);
    let sets: Vec<&str> = TINY.iter().copied().chain([HUGE_XI]).collect();
    let err = fails(&args(
        None,
        "train",
        &sets,
        &["--episodes", "3", "--out", &oc],
    ));
    // The first slot's reward already overflows f32.
    assert!(err.contains("non-finite tier-1 reward"), "{err}");
    assert!(err.contains("episode 1, slot 1"), "{err}");
    assert!(err.contains("training stopped"), "{err}");
    assert!(err.contains("no checkpoint had been written yet"), "{err}");
    let (h, rows) = csv(&out.join("train.csv"));
    assert_eq!(h, TRAIN_HEADER);
    assert!(rows.is_empty(), "no episode completed: {rows:?}");
    assert!(
        !out.join("checkpoints/LATEST").exists(),
        "no checkpoint yet"
    );
}

/// When no checkpoint was ever written, the error should not say one was kept.
#[test]
fn non_finite_error_does_not_claim_a_checkpoint_that_does_not_exist() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("nf");
    let oc = p(&out);
    let sets: Vec<&str> = TINY.iter().copied().chain([HUGE_XI]).collect();
    let err = fails(&args(
        None,
        "train",
        &sets,
        &["--episodes", "3", "--out", &oc],
    ));
    assert!(!out.join("checkpoints").exists());
    assert!(
        !err.contains("checkpoint kept"),
        "claims a checkpoint although none was written: {err}"
    );
}

#[test]
fn non_finite_loss_later_keeps_the_last_good_checkpoint_loadable() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("nf");
    let oc = p(&out);
    // batch 16 > 12 slots: the first update, and the overflow, come in episode 2.
    let sets: Vec<&str> = TINY
        .iter()
        .copied()
        .chain([OVERFLOWING_LOSS_XI, "sac.batch=16", "dqn.batch=16"])
        .collect();
    let err = fails(&args(
        None,
        "train",
        &sets,
        &["--episodes", "3", "--out", &oc],
    ));
    assert!(err.contains("non-finite loss"), "{err}");
    assert!(err.contains("episode 2"), "{err}");
    assert!(
        err.contains(&p(&out.join("checkpoints"))),
        "names the checkpoints: {err}"
    );
    let (_, rows) = csv(&out.join("train.csv"));
    let episodes: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
    assert_eq!(episodes, ["1"], "only the completed episode");
    let ck = latest(&out);
    assert_eq!(ck.file_name().unwrap(), "ep000001");
    assert_eq!(state(&ck)["episodes_done"], 1);
    // The checkpoint loads: eval runs it (its last policy: no validation came before the
    // failure).
    let e = tmp.path().join("e");
    let (ec, nc) = (p(&e), p(&out));
    let mut last = sets.clone();
    last.push("schemes.test_checkpoint=\"last\"");
    ok(&args(
        None,
        "eval",
        &last,
        &[
            "--checkpoint",
            &nc,
            "--schemes",
            "mahdrl",
            "--episodes",
            "1",
            "--out",
            &ec,
        ],
    ));
    let (_, ev) = csv(&e.join("eval.csv"));
    assert_eq!(ev.len(), 1);
    assert_eq!(ev[0][0], "mahdrl");
    finite("c_total_mean", &ev[0][2]);
}

// ---------------------------------------------------------------- 8. bad arguments

#[test]
fn bad_arguments_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let oc = p(&out);
    let train = |extra: &[&str]| {
        let mut x = vec!["--out", oc.as_str()];
        x.extend(extra);
        fails(&args(None, "train", &TINY, &x))
    };
    let err = train(&["--scheme", "greedy"]);
    assert!(
        err.contains("greedy") && err.contains("simulate") && err.contains("eval"),
        "{err}"
    );
    let err = train(&["--scheme", "random"]);
    assert!(err.contains("simulate"), "{err}");
    let err = train(&["--scheme", "nope"]);
    assert!(err.contains("nope"), "{err}");
    for s in [
        "mahdrl",
        "no-hoe",
        "phase-division",
        "team",
        "random-wdc",
        "ddpg-dqn",
    ] {
        assert!(err.contains(s), "known schemes listed: {err}");
    }
    let err = train(&["--episodes", "0"]);
    assert!(err.contains("--episodes"), "{err}");
    let err = fails(&args(Some(0), "train", &TINY, &["--out", &oc]));
    assert!(err.contains("--threads"), "{err}");
    assert!(!out.exists(), "a refused train created its --out");

    // eval: a missing checkpoint folder, zero episodes, an unknown scheme.
    let missing = tmp.path().join("no-such-run");
    let mc = p(&missing);
    let err = fails(&args(
        None,
        "eval",
        &TINY,
        &["--checkpoint", &mc, "--out", &oc],
    ));
    assert!(err.contains(&mc), "{err}");
    let run = tmp.path().join("run");
    train_tiny(&run, &[], &["--episodes", "1"]);
    let rc = p(&run);
    let err = fails(&args(
        None,
        "eval",
        &TINY,
        &["--checkpoint", &rc, "--episodes", "0", "--out", &oc],
    ));
    assert!(err.contains("--episodes"), "{err}");
    let err = fails(&args(
        None,
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &rc,
            "--schemes",
            "greedy,nope",
            "--out",
            &oc,
        ],
    ));
    assert!(err.contains("nope") && err.contains("known"), "{err}");
    assert!(!out.exists(), "a refused eval created its --out");
}

// ---------------------------------------------------------------- 9. clean stderr

#[test]
fn stderr_of_a_non_tty_run_has_no_escape_sequences() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    // SLOW runs for over a second, after which the progress bar would appear on a terminal.
    let rc = p(&run);
    let o = mahdrl(&args(
        None,
        "train",
        &SLOW,
        &["--episodes", "8", "--out", &rc],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!o.stderr.contains(&0x1b), "train stderr: {:?}", stderr(&o));
    assert!(o.stdout.is_empty() || !o.stdout.contains(&0x1b));
    let e = tmp.path().join("e");
    let ec = p(&e);
    let o = mahdrl(&args(
        None,
        "eval",
        &SLOW,
        &["--checkpoint", &rc, "--episodes", "2", "--out", &ec],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!o.stderr.contains(&0x1b), "eval stderr: {:?}", stderr(&o));
}

// ------------------------------------------------------- 10. resume and eval guards

#[test]
fn resume_with_a_changed_configuration_is_refused_naming_the_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    train_tiny(&out, &[], &["--episodes", "2"]);
    let before = read(&out.join("train.csv"));
    let all: Vec<&str> = TINY
        .iter()
        .copied()
        .chain(["sac.lr=0.01", "reward.xi=[1.0,1.0,1.0,1.0]"])
        .collect();
    let err = fails(&args(
        None,
        "train",
        &all,
        &["--episodes", "3", "--out", &p(&out), "--resume"],
    ));
    assert!(err.contains("sac.lr") && err.contains("reward.xi"), "{err}");
    assert_eq!(read(&out.join("train.csv")), before, "train.csv untouched");
    // A different seed is refused too; more episodes and the run's own config are fine.
    let err = fails(&args(
        None,
        "train",
        &TINY,
        &["--seed", "9", "--out", &p(&out), "--resume"],
    ));
    assert!(err.contains("--seed"), "{err}");
}

#[test]
fn eval_of_a_folder_without_runs_is_an_error_and_duplicates_are_dropped() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = tmp.path().join("e");
    let err = fails(&args(
        None,
        "eval",
        &TINY,
        &["--checkpoint", &p(&empty), "--out", &p(&e)],
    ));
    assert!(err.contains("no trained run found"), "{err}");
    assert!(!e.join("eval.csv").exists());
    // Only the references, named explicitly, and a repeated name counts once.
    ok(&args(
        None,
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &p(&empty),
            "--schemes",
            "greedy,random,greedy",
            "--episodes",
            "2",
            "--out",
            &p(&e),
        ],
    ));
    let (_, rows) = csv(&e.join("eval.csv"));
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(names, ["greedy", "random"]);
}

#[test]
fn eval_finds_runs_one_folder_above_a_train_all_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let all = tmp.path().join("sweep").join("all");
    train_tiny(
        &all,
        &["schemes.phase_split_grid=[4,8]"],
        &["--scheme", "phase-division", "--episodes", "1"],
    );
    let e = tmp.path().join("e");
    ok(&args(
        None,
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &p(&tmp.path().join("sweep")),
            "--episodes",
            "1",
            "--out",
            &p(&e),
        ],
    ));
    let (_, rows) = csv(&e.join("eval.csv"));
    assert_eq!(rows[0][0], "phase-division", "{rows:?}");
}

#[test]
fn train_help_lists_the_learned_schemes_of_the_table_then_all() {
    let o = mahdrl(&["train".to_string(), "--help".to_string()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Help wraps at the terminal's width; compare without line breaks.
    let help = String::from_utf8(o.stdout)
        .unwrap()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let want = "--scheme <SCHEME> mahdrl, no-hoe, phase-division, team, random-wdc, ddpg-dqn, \
                or all [default: mahdrl]";
    assert!(help.contains(want), "{help}");
    // The same names, in the same order, as the schemes `train --scheme all` trains.
    let learning: Vec<&str> = mahdrl::schemes::kind::Scheme::LEARNING
        .iter()
        .map(|s| s.name())
        .collect();
    assert!(
        help.contains(&format!("{}, or all", learning.join(", "))),
        "{help}"
    );
}
