//! End-to-end refusals of what cannot work: a run that needs more memory than the machine
//! has, too many `--threads`, seeds beyond the seed range, and the configuration warnings;
//! and the last of repeated `--set`s winning.

use mahdrl::config::MAX_SEED;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::stderr;

/// configs/example.toml (2 UAVs, 4 WNs, K = 4) shrunk to 6 slots with small learners.
const TINY: [&str; 8] = [
    "scenario.slots=6",
    "sac.hidden=[16,16]",
    "dqn.hidden=[16,16]",
    "sac.batch=8",
    "dqn.batch=8",
    "sac.buffer=100",
    "dqn.buffer=100",
    "schemes.phase_split_grid=[3]",
];

/// Runs mahdrl with `--config example.toml`, the TINY overrides and `extra` after the
/// subcommand (`global` before it); kills it and fails after 120 s (a hang is a failure).
fn mahdrl(global: &[&str], command: &str, extra: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mahdrl"));
    cmd.args(global)
        .arg(command)
        .arg("--config")
        .arg(common::example());
    for s in TINY {
        cmd.args(["--set", s]);
    }
    cmd.args(extra);
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run mahdrl");
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("{global:?} {command} {extra:?}: still running after 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Asserts failure with exactly one `error:` line on stderr and no panic; returns the line.
fn error_line(o: &Output) -> String {
    let err = stderr(o);
    assert!(!o.status.success(), "exit 0; stderr {err:?}");
    assert_eq!(o.status.code(), Some(1), "not a clean exit: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "stderr is not one line: {err:?}");
    assert!(lines[0].starts_with("error: "), "{err:?}");
    lines[0].to_string()
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

const ESTIMATE: &str = "error: the run needs an estimated ";

#[test]
fn train_with_impossible_networks_is_refused_before_allocating() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = mahdrl(
        &[],
        "train",
        &["--set", "sac.hidden=[1000000,1000000]", "--out", p(&out)],
    );
    let line = error_line(&o);
    assert!(line.starts_with(ESTIMATE), "{line}");
    // Per UAV (O = 15, S = 30, S + A = 33, h = 10⁶): actor 16·10⁶ + (10⁶+1)·10⁶ + (10⁶+1)·6,
    // V 31·10⁶ + (10⁶+1)·10⁶ + 10⁶+1, Q1 = Q2 34·10⁶ + (10⁶+1)·10⁶ + 10⁶+1: trained
    // 4·10¹² + 128·10⁶ + 9, target (V̄) 10¹² + 33·10⁶ + 1; 20·trained + 4·target +
    // activations 256·(2·10⁶ + 33) ≈ 84.003·10¹² bytes; two UAVs ≈ 168.01 TB.
    assert!(
        line.contains(
            "the largest part is SAC/DDPG networks: 168.01 TB (from sac.hidden = \
             [1000000, 1000000], scenario.uavs = 2, scenario.wns = 4); see README \"Memory\""
        ),
        "{line}"
    );
    assert!(!out.exists(), "the output folder was created");
}

#[test]
fn eval_refuses_impossible_networks_unless_only_references_are_evaluated() {
    let tmp = tempfile::tempdir().unwrap();
    let (ckpt, out) = (tmp.path().join("ckpt"), tmp.path().join("eval"));
    std::fs::create_dir(&ckpt).unwrap();
    let huge = ["--set", "sac.hidden=[1000000,1000000]"];
    let mut args = huge.to_vec();
    args.extend([
        "--checkpoint",
        p(&ckpt),
        "--episodes",
        "2",
        "--out",
        p(&out),
    ]);
    let line = error_line(&mahdrl(&[], "eval", &args));
    assert!(line.starts_with(ESTIMATE), "{line}");
    assert!(
        line.contains("the largest part is networks (one copy per worker thread)"),
        "{line}"
    );
    assert!(line.contains("sac.hidden = [1000000, 1000000]"), "{line}");
    // greedy and random need no networks.
    args.extend(["--schemes", "greedy,random"]);
    assert_ok(&mahdrl(&[], "eval", &args));
    let eval = std::fs::read_to_string(out.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 3, "{eval}");
}

#[test]
fn simulate_ignores_network_sizes_and_refuses_impossible_scenarios() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let o = mahdrl(
        &[],
        "simulate",
        &[
            "--policy",
            "random",
            "--set",
            "sac.hidden=[1000000,1000000]",
            "--out",
            p(&out),
        ],
    );
    assert_ok(&o);
    let out2 = tmp.path().join("sim2");
    let o = mahdrl(
        &[],
        "simulate",
        &[
            "--policy",
            "random",
            "--set",
            "scenario.wns=1000000000000",
            "--out",
            p(&out2),
        ],
    );
    let line = error_line(&o);
    assert!(line.starts_with(ESTIMATE), "{line}");
    assert!(
        line.contains("the largest part is per-episode records"),
        "{line}"
    );
    assert!(line.contains("scenario.wns = 1000000000000"), "{line}");
    // U·W beyond any integer type: the message, not an overflow.
    let big = (1u64 << 62).to_string();
    let (u, w) = (
        format!("scenario.uavs={big}"),
        format!("scenario.wns={big}"),
    );
    let o = mahdrl(
        &[],
        "simulate",
        &[
            "--policy",
            "random",
            "--set",
            &u,
            "--set",
            &w,
            "--out",
            p(&out2),
        ],
    );
    let line = error_line(&o);
    assert!(
        line.starts_with(&format!("{ESTIMATE}over 3.40e38 bytes")),
        "{line}"
    );
    assert!(!out2.exists());
}

#[test]
fn threads_beyond_four_per_core_are_refused() {
    let cores = std::thread::available_parallelism().unwrap().get();
    let max = 4 * cores;
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let sim = ["--policy", "random", "--out", p(&out)];
    let line = error_line(&mahdrl(&["--threads", "100000"], "simulate", &sim));
    assert_eq!(
        line,
        format!("error: --threads 100000: at most {max} (4 × the {cores} available cores)")
    );
    let too_many = (max + 1).to_string();
    let line = error_line(&mahdrl(&["--threads", &too_many], "simulate", &sim));
    assert!(line.starts_with(&format!("error: --threads {too_many}: at most {max}")));
    assert!(!out.exists());
    assert_ok(&mahdrl(&["--threads", &max.to_string()], "simulate", &sim));
}

#[test]
fn seed_flags_and_keys_share_one_range() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let sim = |extra: &[&str]| {
        let mut a = vec!["--policy", "random", "--out", p(&out)];
        a.extend(extra);
        mahdrl(&[], "simulate", &a)
    };
    let line = error_line(&sim(&["--set", "scenario.seed=18446744073709551615"]));
    assert_eq!(
        line,
        "error: --set `scenario.seed=18446744073709551615`: scenario.seed = \
         18446744073709551615 is out of range: it must be an integer in 0..=9223372036854775807"
    );
    // --seed: clap's message with the same range.
    let o = sim(&["--seed", "18446744073709551615"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).starts_with(
            "error: invalid value '18446744073709551615' for '--seed <SEED>': a seed must be \
             an integer in 0..=9223372036854775807"
        ),
        "{}",
        stderr(&o)
    );
    // The last episode's seed must stay in the range: MAX + 2 − 1 is past it.
    let max = MAX_SEED.to_string();
    let line = error_line(&sim(&["--seed", &max, "--episodes", "2"]));
    assert_eq!(
        line,
        "error: --seed 9223372036854775807 with --episodes 2: the last episode's seed would be \
         9223372036854775807 + 2 − 1 = 9223372036854775808, beyond the largest seed \
         9223372036854775807; use a seed <= 9223372036854775806"
    );
    assert!(!out.exists());
    // MAX − 1 with 2 episodes ends exactly at MAX.
    let below = (MAX_SEED - 1).to_string();
    assert_ok(&sim(&["--seed", &below, "--episodes", "2"]));
    let episodes = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let seeds: Vec<&str> = episodes
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(seeds, ["9223372036854775806", "9223372036854775807"]);

    // train: the flags, then train.seed with train.episodes from the config.
    let run = tmp.path().join("train");
    let line = error_line(&mahdrl(
        &[],
        "train",
        &["--seed", &max, "--episodes", "2", "--out", p(&run)],
    ));
    assert!(
        line.starts_with("error: --seed 9223372036854775807 with --episodes 2: "),
        "{line}"
    );
    let line = error_line(&mahdrl(
        &[],
        "train",
        &["--set", "train.seed=9223372036854775000", "--out", p(&run)],
    ));
    assert!(
        line.starts_with(
            "error: --set: train.seed = 9223372036854775000 with train.episodes = 2000: the \
             last episode's seed would be 9223372036854775000 + 2000 − 1 = 9223372036854776999"
        ),
        "{line}"
    );
    // train.seed in range for the config's one episode, with --episodes beyond it.
    let seed = format!("train.seed={}", MAX_SEED - 5);
    let line = error_line(&mahdrl(
        &[],
        "train",
        &[
            "--set",
            &seed,
            "--set",
            "train.episodes=1",
            "--episodes",
            "10",
            "--out",
            p(&run),
        ],
    ));
    assert!(
        line.starts_with("error: train.seed = 9223372036854775802 with --episodes 10: "),
        "{line}"
    );
    assert!(!run.exists());

    // eval's --seed.
    let line = error_line(&mahdrl(
        &[],
        "eval",
        &[
            "--checkpoint",
            p(tmp.path()),
            "--seed",
            &max,
            "--episodes",
            "3",
            "--out",
            p(&tmp.path().join("eval")),
        ],
    ));
    assert!(
        line.starts_with("error: --seed 9223372036854775807 with --episodes 3: "),
        "{line}"
    );
}

#[test]
fn increasing_schedules_warn_on_train_and_not_on_simulate() {
    let tmp = tempfile::tempdir().unwrap();
    let odd = [
        "--set",
        "dqn.lr_end=0.1",
        "--set",
        "dqn.eps_start=0.1",
        "--set",
        "dqn.eps_end=0.5",
    ];
    let run = tmp.path().join("train");
    let mut args = odd.to_vec();
    args.extend(["--episodes", "1", "--out", p(&run)]);
    let o = mahdrl(&["--threads", "1"], "train", &args);
    assert_ok(&o);
    let warnings: Vec<String> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .map(String::from)
        .collect();
    assert_eq!(
        warnings,
        [
            "warning: dqn.lr_end = 0.1 > dqn.lr_start = 0.01: the DQN learning rate grows \
             during training instead of decaying (MODEL.md §9)",
            "warning: dqn.eps_end = 0.5 > dqn.eps_start = 0.1: exploration grows during \
             training instead of decaying (MODEL.md §9)",
        ]
    );
    let csv = std::fs::read_to_string(run.join("train.csv")).unwrap();
    // ε of the only episode is eps_start.
    assert!(csv.lines().nth(1).unwrap().contains(",0.1,"), "{csv}");

    let mut args = odd.to_vec();
    let sim = tmp.path().join("sim");
    args.extend(["--policy", "random", "--out", p(&sim)]);
    let o = mahdrl(&[], "simulate", &args);
    assert_ok(&o);
    assert_eq!(stderr(&o), "");
}

#[test]
fn efficiency_curves_short_of_the_harvester_range_warn_and_one_point_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let o = mahdrl(
        &[],
        "simulate",
        &[
            "--policy",
            "greedy",
            "--set",
            "harvester.efficiency_curve=[[-10, 0.1], [5, 0.5]]",
            "--out",
            p(&out),
        ],
    );
    assert_ok(&o);
    assert_eq!(
        stderr(&o),
        "warning: harvester.efficiency_curve spans [-10, 5] dBm, less than \
         [harvester.sensitivity_dbm, harvester.saturation_dbm] = [-10, 7] dBm: from 5 to 7 dBm \
         the efficiency is held at the last point's 0.5 (MODEL.md §3)\n"
    );
    let out = tmp.path().join("sim2");
    let line = error_line(&mahdrl(
        &[],
        "simulate",
        &[
            "--policy",
            "greedy",
            "--set",
            "harvester.efficiency_curve=[[-10, 0.3]]",
            "--out",
            p(&out),
        ],
    ));
    assert_eq!(
        line,
        "error: --set: harvester.efficiency_curve has 1 point; linear interpolation needs at \
         least 2 (for a constant efficiency give two points with the same efficiency, MODEL.md §3)"
    );
}

#[test]
fn the_last_of_repeated_sets_wins() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    let o = mahdrl(
        &[],
        "simulate",
        &[
            "--policy",
            "hover",
            "--set",
            "scenario.slots=abc",
            "--set",
            "scenario.slots=4",
            "--set",
            "scenario.uavs=1",
            "--out",
            p(&out),
        ],
    );
    assert_ok(&o);
    // TINY's slots=6 and the invalid `abc` are both replaced by the last value.
    let slots = std::fs::read_to_string(out.join("slots.csv")).unwrap();
    assert_eq!(slots.lines().count(), 1 + 4, "{slots}");
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(cfg.contains("\nslots = 4\n"), "{cfg}");
    assert!(cfg.contains("\nuavs = 1\n"), "{cfg}");
}
