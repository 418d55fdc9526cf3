//! The backends' run-level gate: a short training run with each backend writes the same
//! `train.csv` within tolerance, and a checkpoint written by one backend evaluates
//! identically in the other.

use std::path::Path;

mod common;
use common::{example, ok, p};

const SETS: [&str; 9] = [
    "scenario.slots=12",
    "scenario.area_m=[30.0,30.0]",
    "sac.hidden=[32,32]",
    "dqn.hidden=[32,32]",
    "sac.batch=8",
    "dqn.batch=8",
    "sac.buffer=500",
    "dqn.buffer=500",
    "train.checkpoint_every=1",
];

fn args(cmd: &str, backend: &str, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = vec![cmd.into(), "--config".into(), p(&example())];
    for s in SETS
        .iter()
        .copied()
        .chain([format!("train.backend={backend}").as_str()])
    {
        a.extend(["--set".to_string(), s.to_string()]);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Numeric columns 2..=10 of train.csv (c_total … epsilon), per episode.
fn numbers(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .skip(2)
                .take(9)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-6)
}

#[test]
fn both_backends_write_the_same_train_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (c, f) = (dir.path().join("candle"), dir.path().join("fused"));
    ok(&args(
        "train",
        "candle",
        &["--episodes", "3", "--out", c.to_str().unwrap()],
    ));
    ok(&args(
        "train",
        "fused",
        &["--episodes", "3", "--out", f.to_str().unwrap()],
    ));
    let (a, b) = (numbers(&c.join("train.csv")), numbers(&f.join("train.csv")));
    assert_eq!(a.len(), 3);
    let mut updated = false;
    for (ra, rb) in a.iter().zip(&b) {
        for (i, (x, y)) in ra.iter().zip(rb).enumerate() {
            assert!(
                close(*x, *y, 1e-4),
                "column {} differs: candle {x} vs fused {y}",
                i + 2
            );
        }
        updated |= ra[4].is_finite() && ra[7].is_finite(); // loss_q and loss_dqn present
    }
    assert!(updated, "no episode had both SAC and DQN updates: {a:?}");
}

#[test]
fn a_checkpoint_of_either_backend_evaluates_identically_in_the_other() {
    let dir = tempfile::tempdir().unwrap();
    for trained in ["candle", "fused"] {
        let run = dir.path().join(format!("{trained}-run"));
        ok(&args(
            "train",
            trained,
            &["--episodes", "2", "--out", run.to_str().unwrap()],
        ));
        let mut evals = Vec::new();
        for evaluated in ["candle", "fused"] {
            let out = dir.path().join(format!("{trained}-by-{evaluated}"));
            ok(&args(
                "eval",
                evaluated,
                &[
                    "--checkpoint",
                    run.to_str().unwrap(),
                    "--schemes",
                    "mahdrl",
                    "--episodes",
                    "2",
                    "--out",
                    out.to_str().unwrap(),
                ],
            ));
            evals.push(std::fs::read_to_string(out.join("uav_trace.csv")).unwrap());
        }
        // Test-stage actions agree to ~1e-6 relative; positions and rewards follow them.
        let rows = |t: &str| -> Vec<Vec<f64>> {
            t.lines()
                .skip(1)
                .map(|l| l.split(',').skip(4).map(|v| v.parse().unwrap()).collect())
                .collect()
        };
        let (a, b) = (rows(&evals[0]), rows(&evals[1]));
        assert_eq!(a.len(), b.len());
        for (ra, rb) in a.iter().zip(&b) {
            for (x, y) in ra.iter().zip(rb) {
                assert!(
                    close(*x, *y, 1e-4),
                    "{trained} checkpoint: candle {x} vs fused {y}"
                );
            }
        }
    }
}

/// Stricter than the tolerance above: on this machine the two backends compute the same
/// floating-point operations, so 30 episodes of the learning check (1 UAV, 64-wide nets,
/// batch 64: ≈ 1 000 updates of each learner, with the fused backend's row-subset and
/// split-first-layer paths taken and refused many times) give byte-identical numbers,
/// for the SAC (mahdrl) and the DDPG (ddpg-dqn) learners, and for the SAC with the
/// behaviour-cloning term on a greedy warm-up of 5 episodes (its weight falling over 40
/// episodes, so each backend's β is set per episode).
#[test]
fn learning_check_runs_are_bit_identical_across_backends() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/learning_check.toml");
    let bc: &[&str] = &[
        "sac.bc_weight=0.4",
        "sac.bc_decay_episodes=40",
        "train.warm_up_policy=\"greedy\"",
        "train.random_steps=200",
    ];
    for (label, scheme, sets) in [
        ("mahdrl", "mahdrl", &[][..]),
        ("ddpg-dqn", "ddpg-dqn", &[][..]),
        ("mahdrl-bc", "mahdrl", bc),
    ] {
        let run = |backend: &str| {
            let out = dir.path().join(format!("{label}-{backend}"));
            let mut args: Vec<String> = vec![
                "train".into(),
                "--config".into(),
                cfg.into(),
                "--scheme".into(),
                scheme.into(),
                "--episodes".into(),
                "30".into(),
                "--set".into(),
                format!("train.backend={backend}"),
                "--out".into(),
                out.to_str().unwrap().into(),
            ];
            for s in sets {
                args.extend(["--set".to_string(), s.to_string()]);
            }
            ok(&args);
            // every column but elapsed_s (the 12th)
            std::fs::read_to_string(out.join("train.csv"))
                .unwrap()
                .lines()
                .map(|l| {
                    let mut fields: Vec<&str> = l.split(',').collect();
                    assert_eq!(fields.len(), 35, "{l}");
                    fields.remove(11);
                    fields.join(",")
                })
                .collect::<Vec<_>>()
        };
        let (c, f) = (run("candle"), run("fused"));
        assert_eq!(c.len(), 31);
        if label == "mahdrl-bc" {
            // episode 10's loss_bc (the last column): the term is on
            let loss_bc: f64 = c[10].rsplit(',').next().unwrap().parse().unwrap();
            assert!(loss_bc > 0.0, "{}", c[10]);
        }
        for (i, (a, b)) in c.iter().zip(&f).enumerate() {
            assert_eq!(a, b, "{label}: train.csv line {} differs", i + 1);
        }
    }
}
