//! The learning check of issue 3: on configs/learning_check.toml, MAHDRL trained for 800
//! short episodes (≈ 7 s with the fused backend) must collect clearly more data than `random` on the
//! same evaluation seeds. It fails if either tier stops learning.

use std::process::Command;

fn mahdrl(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args(args)
        .output()
        .expect("run mahdrl");
    assert!(
        out.status.success(),
        "mahdrl {args:?} failed: {}",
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

#[test]
fn trained_mahdrl_clearly_beats_random() {
    let dir = tempfile::tempdir().unwrap();
    let (train, eval) = (dir.path().join("train"), dir.path().join("eval"));
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/learning_check.toml");
    mahdrl(&[
        "train",
        "--config",
        cfg,
        "--scheme",
        "mahdrl",
        "--out",
        train.to_str().unwrap(),
    ]);
    mahdrl(&[
        "eval",
        "--config",
        cfg,
        "--checkpoint",
        train.to_str().unwrap(),
        "--schemes",
        "mahdrl,random",
        "--episodes",
        "20",
        "--out",
        eval.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(eval.join("eval.csv")).unwrap();
    let (learned, random) = (mean_c_total(&csv, "mahdrl"), mean_c_total(&csv, "random"));
    // Measured: ≈ 156 vs ≈ 58 bits/Hz per episode.
    assert!(
        learned > 1.5 * random && learned > random + 40.0,
        "trained MAHDRL C_total {learned:.1} does not clearly beat random {random:.1}"
    );
    // The training curve rises: the last 100 episodes beat the first 100.
    let train_csv = std::fs::read_to_string(train.join("train.csv")).unwrap();
    let c: Vec<f64> = train_csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    assert_eq!(c.len(), 800);
    let first: f64 = c[..100].iter().sum::<f64>() / 100.0;
    let last: f64 = c[700..].iter().sum::<f64>() / 100.0;
    assert!(
        last > 1.5 * first,
        "training curve flat: first 100 mean {first:.1}, last 100 mean {last:.1}"
    );
}
