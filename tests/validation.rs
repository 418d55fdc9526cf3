//! Validation during training (`train.validate_every`) and the test stage of the best
//! validated policy (`schemes.test_checkpoint = "best"`), end to end on the tiny network.

mod common;

use common::{args, bytes, col, csv, fails, ok, p, read, without_elapsed, EVAL_HEADER, TINY};
use std::path::Path;

const VALIDATE_HEADER: &str = "episode,c_total,wn_min_data,wn_cmin_met,uav_min_end_battery_j,uav_battery_ok,safety_violations,constraints_met,score,best";

/// `TINY` plus `extra`, for `--threads 1 train` of `episodes` into `out`.
fn train(extra: &[&str], episodes: usize, out: &Path) -> Vec<String> {
    let sets: Vec<&str> = TINY.iter().copied().chain(extra.iter().copied()).collect();
    let n = episodes.to_string();
    args(
        Some(1),
        "train",
        &sets,
        &["--episodes", &n, "--out", &p(out)],
    )
}

/// `eval` of the run in `run` (its own config.toml plus `sets`) on `episodes` episodes
/// from `seed`, mahdrl only.
fn eval(run: &Path, sets: &[&str], seed: u64, episodes: usize, out: &Path) -> Vec<String> {
    let mut a = vec![
        "--threads".to_string(),
        "1".into(),
        "eval".into(),
        "--config".into(),
        p(&run.join("config.toml")),
    ];
    for s in sets {
        a.extend(["--set".to_string(), s.to_string()]);
    }
    a.extend(
        [
            "--checkpoint",
            &p(run),
            "--schemes",
            "mahdrl",
            "--seed",
            &seed.to_string(),
            "--episodes",
            &episodes.to_string(),
            "--out",
            &p(out),
        ]
        .map(String::from),
    );
    a
}

/// No validation and the last policy tested: the paper's (the defaults validate).
const PLAIN: [&str; 2] = ["train.validate_every=0", "schemes.test_checkpoint=\"last\""];

const VALIDATED: [&str; 3] = [
    "train.validate_every=2",
    "train.validate_episodes=3",
    "train.validate_score=\"c_total\"",
];

/// Validation plays copies of the learners: train.csv and the final weights and replay
/// memories are those of the same run without it. `validate.csv` has a row after every
/// second episode and after the last; its `best` flags mark each row that beats every
/// earlier one, and `best/` and the checkpoint record the last of them. Evaluated on the
/// validation episodes themselves, `best` reproduces the best row's C_total and `last` the
/// final row's, and `policy_episode` names the policy played.
#[test]
fn validation_leaves_training_unchanged_and_eval_plays_the_best_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let (plain, validated) = (tmp.path().join("plain"), tmp.path().join("validated"));
    ok(&train(&PLAIN, 7, &plain));
    ok(&train(&VALIDATED, 7, &validated));
    assert_eq!(
        without_elapsed(&plain.join("train.csv")),
        without_elapsed(&validated.join("train.csv"))
    );
    for f in [
        "uav1_tier1.safetensors",
        "uav2_dqn.safetensors",
        "uav1_tier1_replay.safetensors",
        "uav2_dqn_replay.safetensors",
    ] {
        let at = |run: &Path| bytes(&run.join("checkpoints/ep000007").join(f));
        assert!(at(&plain) == at(&validated), "{f} differs");
    }
    assert!(!plain.join("validate.csv").exists() && !plain.join("best").exists());

    let (h, rows) = csv(&validated.join("validate.csv"));
    assert_eq!(h, VALIDATE_HEADER);
    let episodes: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(episodes, ["2", "4", "6", "7"]);
    let at = |r: &Vec<String>, name: &str| r[col(VALIDATE_HEADER, name)].clone();
    let value = |r: &Vec<String>, name: &str| at(r, name).parse::<f64>().unwrap();
    // Best so far: (score, C_total) strictly above every earlier row's.
    let mut best: Option<&Vec<String>> = None;
    for r in &rows {
        // validate_score = "c_total": the score is the mean C_total.
        assert_eq!(at(r, "score"), at(r, "c_total"));
        let beats = best.is_none_or(|b| {
            (value(r, "score"), value(r, "c_total")) > (value(b, "score"), value(b, "c_total"))
        });
        assert_eq!(at(r, "best"), if beats { "1" } else { "0" }, "row {r:?}");
        if beats {
            best = Some(r);
        }
    }
    let best = best.unwrap();
    let best_episode: usize = best[0].parse().unwrap();
    let record: serde_json::Value =
        serde_json::from_str(&read(&validated.join("best/best.json"))).unwrap();
    assert_eq!(record["episode"], best_episode);
    assert_eq!(record["validate_seed"], 2_000_001);
    assert_eq!(record["validate_episodes"], 3);
    let state: serde_json::Value =
        serde_json::from_str(&read(&validated.join("checkpoints/ep000007/state.json"))).unwrap();
    assert_eq!(state["best"]["episode"], best_episode);

    for (which, row) in [("best", best), ("last", rows.last().unwrap())] {
        let out = tmp.path().join(format!("eval-{which}"));
        let set = format!("schemes.test_checkpoint=\"{which}\"");
        let e = ok(&eval(&validated, &[&set], 2_000_001, 3, &out));
        let (h, ev) = csv(&out.join("eval.csv"));
        assert_eq!(h, EVAL_HEADER);
        assert_eq!(ev.len(), 1);
        let c = |name: &str| ev[0][col(EVAL_HEADER, name)].clone();
        assert_eq!(c("c_total_mean"), at(row, "c_total"), "{which}");
        assert_eq!(c("policy_episode"), at(row, "episode"), "{which}");
        assert_eq!(c("episodes_trained"), "7");
        assert_eq!(
            e.contains("plays the policy its validations scored best"),
            which == "best",
            "{e}"
        );
    }
}

/// `best` without validations, a `best/` older or newer than the checkpoint's record, and
/// a damaged weight file are refused with errors that say what to do.
#[test]
fn the_best_policy_is_refused_where_it_is_missing_stale_or_damaged() {
    let tmp = tempfile::tempdir().unwrap();
    let best = "schemes.test_checkpoint=\"best\"";
    let e = fails(&train(
        &["train.validate_every=0", best],
        2,
        &tmp.path().join("refused"),
    ));
    assert!(
        e.contains("train.validate_every = 0") && e.contains("schemes.test_checkpoint"),
        "{e}"
    );

    let plain = tmp.path().join("plain");
    ok(&train(&PLAIN, 2, &plain));
    let e = fails(&eval(&plain, &[best], 77, 1, &tmp.path().join("e1")));
    assert!(
        e.contains("no validated policy") && e.contains("schemes.test_checkpoint = \"last\""),
        "{e}"
    );

    let run = tmp.path().join("validated");
    ok(&train(&VALIDATED, 3, &run));
    let record_path = run.join("best/best.json");
    let record = read(&record_path);
    let episode = serde_json::from_str::<serde_json::Value>(&record).unwrap()["episode"]
        .as_u64()
        .unwrap();
    let stale = record.replacen(&format!("\"episode\": {episode}"), "\"episode\": 99", 1);
    assert_ne!(stale, record);
    std::fs::write(&record_path, stale).unwrap();
    let e = fails(&eval(&run, &[best], 77, 1, &tmp.path().join("e2")));
    assert!(
        e.contains("validated after episode 99")
            && e.contains(&format!("records episode {episode} as the best"))
            && e.contains("--resume"),
        "{e}"
    );
    std::fs::write(&record_path, &record).unwrap();
    let weights = run.join("best/uav2_tier1.safetensors");
    let mut b = bytes(&weights);
    *b.last_mut().unwrap() ^= 1;
    std::fs::write(&weights, b).unwrap();
    let e = fails(&eval(&run, &[best], 77, 1, &tmp.path().join("e3")));
    assert!(e.contains("uav2_tier1.safetensors: damaged"), "{e}");
    // The last policy is unaffected.
    let last = "schemes.test_checkpoint=\"last\"";
    ok(&eval(&run, &[last], 77, 1, &tmp.path().join("e4")));
}

/// A bad validation key is refused naming it.
#[test]
fn validation_keys_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let e = fails(&train(
        &["train.validate_episodes=0"],
        1,
        &tmp.path().join("a"),
    ));
    assert!(
        e.contains("train.validate_episodes = 0 must be >= 1"),
        "{e}"
    );
    let e = fails(&train(
        &["train.validate_score=\"mean\""],
        1,
        &tmp.path().join("b"),
    ));
    assert!(e.contains("train.validate_score"), "{e}");
}
