//! The separation shield (`schemes.separation_shield`) end to end: a run trained with it,
//! tested with the training stage's sampled actions (near-random this early), keeps the
//! UAVs apart where the same run without it does not, and the mutual rule at least as well
//! as the ordered one; with `schemes.shield_stages = "test"` (the default) it leaves
//! training and validation as they are without it.

mod common;

use common::{args, col, csv, ok, p, without_elapsed, EVAL_HEADER};

/// 2 UAVs in a 30 m × 30 m area with d_min = 5 m: near-random flights come that close
/// every few slots.
const CLOSE: [&str; 7] = [
    "scenario.slots=40",
    "scenario.area_m=[30.0,30.0]",
    "sac.hidden=[16,16]",
    "dqn.hidden=[16,16]",
    "sac.batch=8",
    "dqn.batch=8",
    "uav.safe_distance_m=5",
];

#[test]
fn the_shield_removes_most_safety_violations_of_a_sampled_test_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut sets = CLOSE.to_vec();
    sets.extend([
        "schemes.separation_shield=true",
        "schemes.shield_stages=\"all\"",
    ]);
    ok(&args(
        Some(1),
        "train",
        &sets,
        &["--episodes", "3", "--out", &p(&run)],
    ));
    let violations = |shield: bool, rule: &str| {
        let out = tmp.path().join(format!("eval-{shield}-{rule}"));
        let cfg = p(&run.join("config.toml"));
        let set = format!("schemes.separation_shield={shield}");
        let rule = format!("schemes.shield_rule=\"{rule}\"");
        let a = [
            "--threads",
            "1",
            "eval",
            "--config",
            &cfg,
            "--set",
            &set,
            "--set",
            &rule,
            "--set",
            "schemes.test_tier1=\"sample\"",
            "--checkpoint",
            &p(&run),
            "--schemes",
            "mahdrl",
            "--episodes",
            "20",
            "--out",
            &p(&out),
        ];
        ok(&a);
        let (_, rows) = csv(&out.join("eval.csv"));
        rows[0][col(EVAL_HEADER, "safety_violations_mean")]
            .parse::<f64>()
            .unwrap()
    };
    let without = violations(false, "ordered");
    let (ordered, mutual) = (violations(true, "ordered"), violations(true, "mutual"));
    // Measured (AVX2): 2.2 without the shield, 0.1 ordered (a violation it leaves is UAV 2
    // boxed in, every turn and hovering as close, or grounded: UAV 1 never yields), 0
    // mutual. The flights differ between the rules, so the mutual one is allowed one
    // violation in the 20 episodes more than the ordered one.
    assert!(without >= 1.0, "without the shield: {without}");
    assert!(
        ordered <= 0.25 * without,
        "ordered {ordered}, without {without}"
    );
    assert!(
        mutual <= ordered + 0.05,
        "mutual {mutual}, ordered {ordered}"
    );
}

#[test]
fn a_shield_at_test_only_leaves_training_and_validation_unchanged() {
    let tmp = tempfile::tempdir().unwrap();
    // CLOSE, validated after every episode on 3 episodes.
    let validated = ["train.validate_every=1", "train.validate_episodes=3"];
    let train = |name: &str, extra: &[&str]| {
        let run = tmp.path().join(name);
        let sets: Vec<&str> = CLOSE
            .iter()
            .chain(&validated)
            .chain(extra)
            .copied()
            .collect();
        ok(&args(
            Some(1),
            "train",
            &sets,
            &["--episodes", "3", "--out", &p(&run)],
        ));
        run
    };
    let off = train("off", &["schemes.separation_shield=false"]);
    let test = train(
        "test",
        &[
            "schemes.separation_shield=true",
            "schemes.shield_stages=\"test\"",
        ],
    );
    let all = train(
        "all",
        &[
            "schemes.separation_shield=true",
            "schemes.shield_stages=\"all\"",
        ],
    );
    assert_eq!(
        without_elapsed(&off.join("train.csv")),
        without_elapsed(&test.join("train.csv"))
    );
    let validate = |run: &std::path::Path| common::read(&run.join("validate.csv"));
    assert_eq!(validate(&off), validate(&test));
    // In training the shield turns the near-random flights, so the run differs.
    assert_ne!(
        without_elapsed(&off.join("train.csv")),
        without_elapsed(&all.join("train.csv"))
    );
    // eval's test stage of the "test" run applies the shield: fewer violations than the
    // same policy unshielded (its own config.toml, the shield switched off by --set).
    // Measured (AVX2): 0 against 2.8 an episode.
    let violations = |extra: &[&str], out: &str| {
        let out = tmp.path().join(out);
        let cfg = p(&test.join("config.toml"));
        let mut a = vec!["--threads", "1", "eval", "--config", &cfg];
        for s in extra {
            a.extend(["--set", s]);
        }
        let (ck, o) = (p(&test), p(&out));
        a.extend([
            "--set",
            "schemes.test_tier1=\"sample\"",
            "--checkpoint",
            &ck,
            "--schemes",
            "mahdrl",
            "--episodes",
            "20",
            "--out",
            &o,
        ]);
        ok(&a);
        let (_, rows) = csv(&out.join("eval.csv"));
        rows[0][col(EVAL_HEADER, "safety_violations_mean")]
            .parse::<f64>()
            .unwrap()
    };
    let shielded = violations(&[], "e-shielded");
    let unshielded = violations(&["schemes.separation_shield=false"], "e-unshielded");
    assert!(
        unshielded >= 1.0 && shielded <= 0.25 * unshielded,
        "shielded {shielded}, unshielded {unshielded}"
    );
}
