//! The separation shield (`schemes.separation_shield`) end to end: a run trained with it,
//! tested with the training stage's sampled actions (near-random this early), keeps the
//! UAVs apart where the same run without it does not, and the mutual rule at least as well
//! as the ordered one.

mod common;

use common::{args, col, csv, ok, p, EVAL_HEADER};

#[test]
fn the_shield_removes_most_safety_violations_of_a_sampled_test_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    // 2 UAVs in a 30 m × 30 m area with d_min = 5 m: near-random flights come that close
    // every few slots.
    let sets = [
        "scenario.slots=40",
        "scenario.area_m=[30.0,30.0]",
        "sac.hidden=[16,16]",
        "dqn.hidden=[16,16]",
        "sac.batch=8",
        "dqn.batch=8",
        "uav.safe_distance_m=5",
        "schemes.separation_shield=true",
    ];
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
