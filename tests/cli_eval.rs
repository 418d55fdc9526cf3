//! End-to-end tests of `mahdrl eval`'s run discovery and statistics: several trained runs of
//! one scheme under `--checkpoint` (a seed study), unfinished runs, one-episode statistics
//! and a repeated T̄ in the grid.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{csv, fails, ok, p, read, EVAL_HEADER, PHASE_SPLIT_HEADER, TINY};

/// common::SLOW without the T̄ grid.
const SLOW: &[&str] = common::SLOW.split_at(9).0;

/// `CMD --config example.toml --set <sets>… <extra>…`
fn args(cmd: &str, sets: &[&str], extra: &[&str]) -> Vec<String> {
    common::args(None, cmd, sets, extra)
}

/// TINY followed by `extra` (a later `--set` wins).
fn tiny_and<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    TINY.iter().copied().chain(extra.iter().copied()).collect()
}

/// `eval --checkpoint DIR --episodes N --out OUT` on TINY; returns stderr.
fn eval(checkpoint: &Path, out: &Path, episodes: usize) -> String {
    let n = episodes.to_string();
    ok(&args(
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &p(checkpoint),
            "--episodes",
            &n,
            "--out",
            &p(out),
        ],
    ))
}

/// `train --scheme S --seed N --episodes 2 --out OUT` on TINY.
fn train(scheme: &str, seed: &str, out: &Path) {
    ok(&args(
        "train",
        &TINY,
        &[
            "--scheme",
            scheme,
            "--seed",
            seed,
            "--episodes",
            "2",
            "--out",
            &p(out),
        ],
    ));
}

#[test]
fn every_run_of_a_seed_study_gets_its_own_row_named_by_its_path() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("study");
    for (seed, dir) in [("1", "seed1"), ("2", "seed2")] {
        train("mahdrl", seed, &study.join(dir).join("mahdrl"));
        train(
            "phase-division",
            seed,
            &study.join(dir).join("phase-division"),
        );
    }
    // Each run alone, then the whole study.
    let mut alone = Vec::new();
    for dir in ["seed1", "seed2"] {
        let out = tmp.path().join(format!("alone-{dir}"));
        eval(&study.join(dir), &out, 2);
        alone.push(out);
    }
    let all = tmp.path().join("all");
    let err = eval(&study, &all, 2);
    assert!(
        err.contains("note: mahdrl: 2 runs (seed1/mahdrl, seed2/mahdrl), one eval.csv row each"),
        "{err}"
    );
    assert!(
        err.contains(
            "note: phase-division: 2 runs (seed1/phase-division, seed2/phase-division), one eval.csv row each"
        ),
        "{err}"
    );
    assert!(!err.contains("unfinished"), "{err}");

    let (h, rows) = csv(&all.join("eval.csv"));
    assert_eq!(h, EVAL_HEADER);
    let (_, a1) = csv(&alone[0].join("eval.csv"));
    let (_, a2) = csv(&alone[1].join("eval.csv"));
    // Alone: mahdrl, phase-division, greedy, random. The study: each learned row of seed1,
    // then of seed2, with the run's path prefixed by its seed folder.
    let with_prefix = |r: &Vec<String>, dir: &str| {
        let mut r = r.clone();
        r[9] = format!("{dir}/{}", r[9]);
        r
    };
    let want = vec![
        with_prefix(&a1[0], "seed1"),
        with_prefix(&a2[0], "seed2"),
        with_prefix(&a1[1], "seed1"),
        with_prefix(&a2[1], "seed2"),
        a1[2].clone(),
        a1[3].clone(),
    ];
    assert_eq!(rows, want);
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        names,
        [
            "mahdrl",
            "mahdrl",
            "phase-division",
            "phase-division",
            "greedy",
            "random"
        ]
    );
    assert_eq!(rows[0][9..], ["seed1/mahdrl", "2", "2", "2"]);
    assert_eq!(rows[1][9..], ["seed2/mahdrl", "2", "2", "2"]);
    for (r, dir) in [(&rows[2], "seed1"), (&rows[3], "seed2")] {
        assert_eq!(r[9], format!("{dir}/phase-division/T{}", r[8]), "{r:?}");
    }
    assert_eq!(rows[4][8..], ["", "", "", "", ""], "greedy: no run");

    // phase_split.csv: each search's T̄ runs, every one named.
    let (h, splits) = csv(&all.join("phase_split.csv"));
    assert_eq!(h, PHASE_SPLIT_HEADER);
    let runs: Vec<&str> = splits.iter().map(|r| r[5].as_str()).collect();
    assert_eq!(
        runs,
        [
            "seed1/phase-division/T4",
            "seed1/phase-division/T8",
            "seed2/phase-division/T4",
            "seed2/phase-division/T8"
        ]
    );

    // The trace files hold each scheme's first run: the same rows as seed1 alone.
    for f in ["episodes.csv", "slots.csv", "schedule.csv"] {
        assert_eq!(read(&all.join(f)), read(&alone[0].join(f)), "{f}");
    }
}

/// Spawns `cmd`, waits until `csv_path` has `rows` data rows, then SIGKILLs it.
fn kill_after_rows(cmd: &[String], csv_path: &Path, rows: usize) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args(cmd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn mahdrl");
    let start = Instant::now();
    let data_rows = || {
        std::fs::read_to_string(csv_path)
            .map(|t| t.lines().skip(1).filter(|l| !l.is_empty()).count())
            .unwrap_or(0)
    };
    while data_rows() < rows {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("run ended ({st}) before it had {rows} rows");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "run too slow");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("SIGKILL");
    child.wait().unwrap();
}

#[test]
fn an_unfinished_run_is_noted_on_stderr_and_in_eval_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let cmd = args("train", SLOW, &["--episodes", "1000", "--out", &p(&run)]);
    kill_after_rows(&cmd, &run.join("train.csv"), 3);
    let latest = read(&run.join("checkpoints/LATEST")).trim().to_string();
    let state: serde_json::Value = serde_json::from_str(&read(
        &run.join("checkpoints").join(&latest).join("state.json"),
    ))
    .unwrap();
    let done = state["episodes_done"].as_u64().unwrap();
    assert!((2..1000).contains(&done), "{done}");
    assert_eq!(state["total_episodes"], 1000);

    // Stopped before its first validation (every 10 episodes): the default, the best
    // validated policy, is refused, naming the key that plays the last one.
    let out = tmp.path().join("e");
    let eval_args = |sets: &[&str]| {
        args(
            "eval",
            sets,
            &[
                "--checkpoint",
                &p(&run),
                "--schemes",
                "mahdrl,greedy",
                "--episodes",
                "1",
                "--out",
                &p(&out),
            ],
        )
    };
    let err = fails(&eval_args(SLOW));
    assert!(
        err.contains("no validated policy")
            && err.contains("evaluate it with schemes.test_checkpoint = \"last\""),
        "{err}"
    );
    assert!(!out.exists());
    let mut last = SLOW.to_vec();
    last.push("schemes.test_checkpoint=\"last\"");
    let err = ok(&eval_args(&last));
    assert!(
        err.contains(&format!(
            "note: .: unfinished run, trained {done} of 1000 episodes; evaluated as it stands"
        )),
        "{err}"
    );
    let (_, rows) = csv(&out.join("eval.csv"));
    assert_eq!(rows[0][0], "mahdrl");
    // policy_episode: the checkpoint's episodes.
    let done = done.to_string();
    assert_eq!(rows[0][9..], [".", &done, "1000", &done]);
    assert_eq!(rows[1][0], "greedy");
    assert_eq!(rows[1][9..], ["", "", "", ""]);
}

#[test]
fn one_episode_has_no_standard_deviation_or_interval() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    train("mahdrl", "1", &run);
    let out = tmp.path().join("e");
    eval(&run, &out, 1);
    let (_, rows) = csv(&out.join("eval.csv"));
    assert_eq!(rows.len(), 3, "{rows:?}");
    for r in &rows {
        assert_eq!(r[1], "1", "{r:?}");
        let mean: f64 = r[2].parse().unwrap();
        assert!(mean.is_finite(), "{r:?}");
        assert_eq!(r[3..5], ["NaN", "NaN"], "{}: std and ci95", r[0]);
    }
}

#[test]
fn a_repeated_phase_split_is_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("pd");
    let sets = tiny_and(&["schemes.phase_split_grid=[3,4,3]"]);
    let err = fails(&args(
        "train",
        &sets,
        &[
            "--scheme",
            "phase-division",
            "--episodes",
            "1",
            "--out",
            &p(&out),
        ],
    ));
    assert!(
        err.contains("schemes.phase_split_grid[2] = 3 repeats schemes.phase_split_grid[0]"),
        "{err}"
    );
    assert!(!out.join("T3").exists(), "a T̄ run was started");
}

#[test]
fn ci95_of_32_episodes_uses_student_t_with_31_degrees_of_freedom() {
    let tmp = tempfile::tempdir().unwrap();
    let (empty, out) = (tmp.path().join("none"), tmp.path().join("e"));
    std::fs::create_dir_all(&empty).unwrap();
    ok(&args(
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &p(&empty),
            "--schemes",
            "random",
            "--episodes",
            "32",
            "--out",
            &p(&out),
        ],
    ));
    // From episodes.csv: mean, sample std (n − 1), then t(0.975, 31) = 2.039513446 (tables)
    // times std/√32; a normal quantile (1.96) would be 3.9 % narrower.
    let (_, eps) = csv(&out.join("episodes.csv"));
    let c: Vec<f64> = eps.iter().map(|r| r[3].parse().unwrap()).collect();
    assert_eq!(c.len(), 32);
    let mean = c.iter().sum::<f64>() / 32.0;
    let std = (c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 31.0).sqrt();
    assert!(std > 0.0, "the random policy's C_total varies: {c:?}");
    let (_, rows) = csv(&out.join("eval.csv"));
    let got: f64 = rows[0][4].parse().unwrap();
    let want = 2.039513446 * std / 32f64.sqrt();
    assert!(
        (got - want).abs() <= 1e-8 * want,
        "ci95 {got}, want {want} (1.96 gives {})",
        1.96 * std / 32f64.sqrt()
    );
}

/// `eval --checkpoint DIR --schemes phase-division <extra>… --out OUT` on TINY.
fn eval_phase_division(
    checkpoint: &Path,
    out: &Path,
    extra: &[&str],
) -> (Vec<String>, Vec<Vec<String>>) {
    let (c, o) = (p(checkpoint), p(out));
    let mut x = vec![
        "--checkpoint",
        &c,
        "--schemes",
        "phase-division",
        "--out",
        &o,
    ];
    x.extend(extra);
    ok(&args("eval", &TINY, &x));
    let (_, rows) = csv(&out.join("eval.csv"));
    assert_eq!(rows.len(), 1, "{rows:?}");
    let (h, splits) = csv(&out.join("phase_split.csv"));
    assert_eq!(h, PHASE_SPLIT_HEADER);
    (rows[0].clone(), splits)
}

#[test]
fn phase_division_chooses_t_on_validation_episodes_and_reports_it_on_the_evaluation_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("pd");
    train("phase-division", "1", &run);
    let e = |name: &str| tmp.path().join(name);
    // Default: 2 evaluation episodes (seeds 1000001, 1000002), T̄ chosen on 2 more
    // (seeds 1000003, 1000004).
    let (row, splits) = eval_phase_division(&run, &e("default"), &["--episodes", "2"]);
    let ts: Vec<&str> = splits.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(ts, ["4", "8"]);
    for r in &splits {
        assert_eq!((r[1].as_str(), r[9].as_str()), ("2", "1000003"), "{r:?}");
    }
    // The first T̄ with the highest validation mean is reported, under its own run.
    let mean = |r: &Vec<String>| r[2].parse::<f64>().unwrap();
    let best = splits
        .iter()
        .fold(&splits[0], |b, r| if mean(r) > mean(b) { r } else { b });
    assert_eq!(row[8], best[0]);
    assert_eq!(row[9], format!("T{}", best[0]));

    // The validation statistics are those of the evaluation seeds 1000003…: the same
    // search started there and chosen on its own episodes.
    let (_, shifted) = eval_phase_division(
        &run,
        &e("shifted"),
        &[
            "--episodes",
            "2",
            "--seed",
            "1000003",
            "--validation-episodes",
            "0",
        ],
    );
    assert_eq!(shifted, splits);
    // The reported statistics are the chosen T̄ on the evaluation episodes.
    let (alone, _) = eval_phase_division(
        &run.join(format!("T{}", best[0])),
        &e("alone"),
        &["--episodes", "2", "--validation-episodes", "0"],
    );
    assert_eq!(row[..9], alone[..9]);
    // --validation-episodes 0: chosen and reported on the evaluation episodes.
    let (old, old_splits) = eval_phase_division(
        &run,
        &e("old"),
        &["--episodes", "2", "--validation-episodes", "0"],
    );
    let old_best = old_splits
        .iter()
        .fold(&old_splits[0], |b, r| if mean(r) > mean(b) { r } else { b });
    assert_eq!(old[8], old_best[0]);
    assert_eq!(old[1..5], old_best[1..5]);
    assert!(old_splits.iter().all(|r| r[9] == "1000001"));
    // A different validation count.
    let (_, three) = eval_phase_division(
        &run,
        &e("three"),
        &["--episodes", "2", "--validation-episodes", "3"],
    );
    assert!(
        three.iter().all(|r| r[1] == "3" && r[9] == "1000003"),
        "{three:?}"
    );
    // No room for the validation seeds: refused, unless T̄ is chosen on the evaluation
    // episodes or phase-division is not evaluated.
    // the largest seed: evaluation episode 1 uses it, validation episode 1 would need one more
    let max = mahdrl::config::MAX_SEED.to_string();
    let (r, o) = (p(&run), p(&e("max")));
    let err = fails(&args(
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &r,
            "--seed",
            &max,
            "--episodes",
            "1",
            "--out",
            &o,
        ],
    ));
    assert!(
        err.contains(
            "--seed 9223372036854775807 with --episodes 1 leaves no room for 1 validation seeds up to the largest seed 9223372036854775807"
        ),
        "{err}"
    );
    assert!(!e("max").join("eval.csv").exists());
    let o = p(&e("max-greedy"));
    ok(&args(
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &r,
            "--schemes",
            "greedy",
            "--seed",
            &max,
            "--episodes",
            "1",
            "--out",
            &o,
        ],
    ));
}

#[test]
fn a_sampled_test_stage_is_reproducible_across_workers_and_differs_from_the_mean_action() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    for scheme in ["mahdrl", "ddpg-dqn"] {
        train(scheme, "1", &runs.join(scheme));
    }
    let eval = |threads: usize, test_tier1: &str, out: &Path| {
        let set = format!("schemes.test_tier1=\"{test_tier1}\"");
        let sets = tiny_and(&[set.as_str()]);
        ok(&common::args(
            Some(threads),
            "eval",
            &sets,
            &[
                "--checkpoint",
                &p(&runs),
                "--schemes",
                "mahdrl,ddpg-dqn",
                "--episodes",
                "4",
                "--seed",
                "5",
                "--out",
                &p(out),
            ],
        ));
        ["eval.csv", "episodes.csv", "uav_trace.csv"].map(|f| read(&out.join(f)))
    };
    let one = eval(1, "sample", &tmp.path().join("sample1"));
    let two = eval(2, "sample", &tmp.path().join("sample2"));
    assert_eq!(
        one, two,
        "sampled test stage differs between 1 and 2 workers"
    );
    let mean = eval(1, "mean", &tmp.path().join("mean"));
    // Both schemes' rows of the UAV trace move differently once tier 1 samples.
    for scheme in ["mahdrl", "ddpg-dqn"] {
        let rows = |files: &[String; 3]| -> Vec<String> {
            files[2]
                .lines()
                .filter(|l| l.starts_with(&format!("{scheme},")))
                .map(str::to_string)
                .collect()
        };
        let (s, m) = (rows(&one), rows(&mean));
        assert!(!s.is_empty() && s.len() == m.len(), "{scheme}: trace rows");
        assert_ne!(s, m, "{scheme}: sampled and mean test stages flew alike");
    }
    let err = fails(&args(
        "eval",
        &tiny_and(&["schemes.test_tier1=\"median\""]),
        &[
            "--checkpoint",
            &p(&runs),
            "--out",
            &p(&tmp.path().join("bad")),
        ],
    ));
    assert!(err.contains("schemes.test_tier1"), "{err}");
}

#[test]
fn a_rectified_speed_map_hovers_for_every_non_positive_speed_output() {
    // Sampled test stage of a run trained 2 episodes: its speed outputs a1 spread around
    // their mean, so with V = V_max·max(a1, 0) some slots hover (V exactly 0) and some fly,
    // while V = V_max(a1 + 1)/2 is 0 only where a1 rounds to −1.
    let tmp = tempfile::tempdir().unwrap();
    let speeds = |map: &str| -> Vec<f64> {
        let set = format!("sac.speed_map=\"{map}\"");
        let sets = tiny_and(&[set.as_str(), "schemes.test_tier1=\"sample\""]);
        let run = tmp.path().join(format!("train_{map}"));
        ok(&args(
            "train",
            &sets,
            &["--episodes", "2", "--out", &p(&run)],
        ));
        let out = tmp.path().join(format!("eval_{map}"));
        ok(&args(
            "eval",
            &sets,
            &[
                "--checkpoint",
                &p(&run),
                "--schemes",
                "mahdrl",
                "--episodes",
                "4",
                "--out",
                &p(&out),
            ],
        ));
        let (h, rows) = common::csv(&out.join("uav_trace.csv"));
        let c = common::col(&h, "speed");
        rows.iter().map(|r| common::num(&r[c])).collect()
    };
    let rectified = speeds("rectified");
    let hovering = rectified.iter().filter(|&&v| v == 0.0).count();
    assert!(
        hovering > 0 && hovering < rectified.len(),
        "rectified: {hovering} of {} slots hover",
        rectified.len()
    );
    let affine = speeds("affine");
    assert!(affine.iter().filter(|&&v| v == 0.0).count() < hovering);
    // A run trained with one map is refused under the other, naming the key.
    let err = fails(&args(
        "eval",
        &TINY,
        &[
            "--checkpoint",
            &p(&tmp.path().join("train_rectified")),
            "--schemes",
            "mahdrl",
            "--episodes",
            "1",
            "--out",
            &p(&tmp.path().join("eval_mismatch")),
        ],
    ));
    assert!(
        err.contains("sac.speed_map rectified vs cartesian"),
        "{err}"
    );
    // The Cartesian map: every speed within [0, V_max] (the recorded V_eff = ‖Δq‖/θ up to
    // rounding: 30.000000000000004 after a shielded turn), and its runs refused under another.
    let cartesian = speeds("cartesian");
    assert!(
        cartesian.iter().all(|v| (0.0..=30.0 + 1e-9).contains(v)),
        "{cartesian:?}"
    );
    let err = fails(&args(
        "eval",
        &tiny_and(&["sac.speed_map=\"rectified\""]),
        &[
            "--checkpoint",
            &p(&tmp.path().join("train_cartesian")),
            "--schemes",
            "mahdrl",
            "--episodes",
            "1",
            "--out",
            &p(&tmp.path().join("eval_mismatch_cartesian")),
        ],
    ));
    assert!(
        err.contains("sac.speed_map cartesian vs rectified"),
        "{err}"
    );
    let err = fails(&args(
        "train",
        &tiny_and(&["sac.speed_map=\"linear\""]),
        &["--out", &p(&tmp.path().join("bad"))],
    ));
    assert!(err.contains("sac.speed_map"), "{err}");
}

#[test]
fn a_random_tier_2_at_test_is_random_wdc_flown_by_the_schemes_own_tier_1() {
    // MAHDRL with schemes.test_tier2 = "random" must play exactly as random-wdc does with
    // MAHDRL's tier-1 weights: the same checkpoint without its DQNs, its state.json naming
    // random-wdc (its sha256 list without the DQN files).
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("mahdrl");
    train("mahdrl", "3", &run);
    let latest = read(&run.join("checkpoints/LATEST"));
    let from = run.join("checkpoints").join(latest.trim());
    let as_rwdc = tmp.path().join("as_random_wdc");
    let to = as_rwdc.join("checkpoints").join(latest.trim());
    std::fs::create_dir_all(&to).unwrap();
    std::fs::write(as_rwdc.join("checkpoints/LATEST"), &latest).unwrap();
    let mut copied = 0;
    for e in std::fs::read_dir(&from).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        if !name.contains("dqn") && name != "state.json" {
            std::fs::copy(from.join(&name), to.join(&name)).unwrap();
            copied += 1;
        }
    }
    assert_eq!(copied, 5, "config.toml and two tier-1 files per UAV");
    let mut state: serde_json::Value =
        serde_json::from_str(&read(&from.join("state.json"))).unwrap();
    state["scheme"] = "random-wdc".into();
    state["sha256"]
        .as_object_mut()
        .unwrap()
        .retain(|k, _| !k.contains("dqn"));
    std::fs::write(to.join("state.json"), state.to_string()).unwrap();

    let eval_with = |checkpoint: &Path, scheme: &str, tier2: &str, out: &Path| -> String {
        // the hand-built random-wdc run has only the last policy
        let set = format!("schemes.test_tier2=\"{tier2}\"");
        let sets = tiny_and(&[set.as_str(), "schemes.test_checkpoint=\"last\""]);
        ok(&args(
            "eval",
            &sets,
            &[
                "--checkpoint",
                &p(checkpoint),
                "--schemes",
                scheme,
                "--episodes",
                "3",
                "--out",
                &p(out),
            ],
        ))
    };
    let random_t2 = tmp.path().join("mahdrl_random_t2");
    let stderr = eval_with(&run, "mahdrl", "random", &random_t2);
    assert!(
        stderr.contains("the DQNs of mahdrl are replaced by random orders"),
        "{stderr}"
    );
    let rwdc = tmp.path().join("rwdc");
    let stderr = eval_with(&as_rwdc, "random-wdc", "learned", &rwdc);
    assert!(!stderr.contains("replaced by random orders"), "{stderr}");
    // random-wdc's tier 2 is random already: the key changes nothing for it.
    let rwdc_again = tmp.path().join("rwdc_again");
    eval_with(&as_rwdc, "random-wdc", "random", &rwdc_again);
    let learned_t2 = tmp.path().join("mahdrl_learned_t2");
    eval_with(&run, "mahdrl", "learned", &learned_t2);
    let rows = |dir: &Path, file: &str| -> Vec<String> {
        read(&dir.join(file))
            .lines()
            .skip(1)
            .map(|l| l.split_once(',').unwrap().1.to_string())
            .collect()
    };
    for file in [
        "episodes.csv",
        "schedule.csv",
        "uav_trace.csv",
        "wn_trace.csv",
    ] {
        let a = rows(&random_t2, file);
        assert!(a.len() >= 3, "{file}: rows");
        assert_eq!(a, rows(&rwdc, file), "{file}: mahdrl with a random tier 2");
        assert_eq!(
            rows(&rwdc, file),
            rows(&rwdc_again, file),
            "{file}: random-wdc"
        );
    }
    // The schedules are the random rule's, not the DQN's: somewhere the order differs.
    assert_ne!(
        rows(&random_t2, "schedule.csv"),
        rows(&learned_t2, "schedule.csv"),
        "the random tier 2 scheduled as the DQN did"
    );
    let err = fails(&args(
        "eval",
        &tiny_and(&["schemes.test_tier2=\"greedy\""]),
        &[
            "--checkpoint",
            &p(&run),
            "--out",
            &p(&tmp.path().join("bad")),
        ],
    ));
    assert!(err.contains("schemes.test_tier2"), "{err}");
}
