//! The learning check: on configs/learning_check.toml, MAHDRL trained for 800 short episodes
//! (≈ 8 s each with the fused backend) must collect clearly more data than `random` on the same
//! evaluation seeds, for each of three training seeds (trained side by side, one thread each).
//! It fails if either tier stops learning. Float results differ between CPUs (gemm picks other
//! kernels on AVX2 and AVX-512), so the margin must hold for any seed, not one trajectory.

use std::path::Path;
use std::process::{Command, Output};

fn mahdrl(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mahdrl"));
    c.args(args);
    c
}

fn check(out: Output, what: &str) {
    assert!(
        out.status.success(),
        "mahdrl {what} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn mean_c_total(eval_csv: &str, scheme: &str) -> f64 {
    let row = eval_csv
        .lines()
        .find(|l| l.starts_with(&format!("{scheme},")))
        .unwrap_or_else(|| panic!("no {scheme} row in eval.csv:\n{eval_csv}"));
    row.split(',').nth(2).unwrap().parse().unwrap()
}

const CFG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/learning_check.toml");
const SEEDS: [&str; 3] = ["1", "2", "3"];

/// Evaluates the run in `train` against random; returns (MAHDRL, random) mean C_total.
fn evaluate(train: &Path, eval: &Path) -> (f64, f64) {
    let out = mahdrl(&[
        "--threads",
        "1",
        "eval",
        "--config",
        CFG,
        "--checkpoint",
        train.to_str().unwrap(),
        "--schemes",
        "mahdrl,random",
        "--episodes",
        "20",
        "--out",
        eval.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    check(out, "eval");
    let csv = std::fs::read_to_string(eval.join("eval.csv")).unwrap();
    (mean_c_total(&csv, "mahdrl"), mean_c_total(&csv, "random"))
}

#[test]
fn trained_mahdrl_clearly_beats_random_for_every_seed() {
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<_> = SEEDS
        .iter()
        .map(|s| {
            let train = dir.path().join(format!("train{s}"));
            let child = mahdrl(&[
                "--threads",
                "1",
                "train",
                "--config",
                CFG,
                "--scheme",
                "mahdrl",
                "--seed",
                s,
                "--out",
                train.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
            (s, train, child)
        })
        .collect();
    for (seed, train, child) in runs {
        check(
            child.wait_with_output().unwrap(),
            &format!("train --seed {seed}"),
        );
        let (learned, random) = evaluate(&train, &dir.path().join(format!("eval{seed}")));
        // Measured on an AVX2 machine over training seeds 1–11: 320 ± 29 (95 % interval),
        // lowest 260, against random 58.1 bits/Hz per episode (docs/learning.md §27).
        assert!(
            learned > 1.5 * random && learned > random + 40.0,
            "seed {seed}: trained MAHDRL C_total {learned:.1} does not clearly beat random {random:.1}"
        );
        // The training curve rises: the last 100 episodes beat the first 25 (measured over
        // seeds 1–11: from 15–171 to 263–369, by 129–281 and 1.79–19 ×). The first 25, not
        // the first 100: with the WNs' offsets observed and the shaping's lasting pull some
        // seeds learn within 100 episodes (seed 11: 249 over the first 100, 294 at the end).
        let train_csv = std::fs::read_to_string(train.join("train.csv")).unwrap();
        let c: Vec<f64> = train_csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect();
        assert_eq!(c.len(), 800);
        let first: f64 = c[..25].iter().sum::<f64>() / 25.0;
        let last: f64 = c[700..].iter().sum::<f64>() / 100.0;
        assert!(
            last > 1.3 * first && last > first + 40.0,
            "seed {seed}: training curve flat: first 25 mean {first:.1}, last 100 mean {last:.1}"
        );
    }
}
