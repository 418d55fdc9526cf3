//! The `[observe]` extras of the tier-1 observation: values by hand, layout, and the
//! checkpoint shape naming them.

use mahdrl::config::{Config, ObserveConfig};
use mahdrl::env::observe::{fill_tier1_extras, tier1_len_of};
use mahdrl::env::Env;

fn cfg(extra: &[&str]) -> Config {
    let mut sets: Vec<String> = ["scenario.uavs=2", "scenario.wns=3", "scenario.slots=10"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Config::load(None, &sets).unwrap()
}

#[test]
fn extras_by_hand() {
    let both = ObserveConfig {
        slot_index: true,
        wn_offsets: true,
    };
    // slot 3 of T = 10 → 0.3; UAV (10, 20), WNs (40, 80) and (0, 0) in a 100 m × 200 m area:
    // ((40 − 10)/100, (80 − 20)/200) = (0.3, 0.3), ((0 − 10)/100, (0 − 20)/200) = (−0.1, −0.1)
    let mut out = [f32::NAN; 5];
    fill_tier1_extras(
        &mut out,
        &both,
        3,
        10,
        [10.0, 20.0],
        &[[40.0, 80.0], [0.0, 0.0]],
        [100.0, 200.0],
    );
    assert_eq!(out, [0.3, 0.3, 0.3, -0.1, -0.1]);
    let offsets_only = ObserveConfig {
        slot_index: false,
        wn_offsets: true,
    };
    let mut out = [f32::NAN; 4];
    fill_tier1_extras(
        &mut out,
        &offsets_only,
        3,
        10,
        [10.0, 20.0],
        &[[40.0, 80.0], [0.0, 0.0]],
        [100.0, 200.0],
    );
    assert_eq!(out, [0.3, 0.3, -0.1, -0.1]);
    // both on by default; none in the paper's o_u^S
    assert_eq!(ObserveConfig::default(), both);
    assert_eq!(ObserveConfig::PAPER.extra_len(7), 0);
    assert_eq!(both.extra_len(7), 15);
}

#[test]
fn the_paper_observation_comes_first_and_the_extras_follow() {
    let plain = cfg(&["observe.slot_index=false", "observe.wn_offsets=false"]);
    let extra = cfg(&[]);
    // 3W + 3 = 12, + 1 + 2W = 19 per UAV
    assert_eq!(tier1_len_of(&plain), 12);
    assert_eq!(tier1_len_of(&extra), 19);
    let (mut a, mut b) = (Env::new(&plain), Env::new(&extra));
    a.reset(5);
    b.reset(5);
    assert_eq!(b.tier1_obs_len(), 19);
    assert_eq!(b.state_len(), 38);
    let (mut sa, mut sb) = (vec![0.0; a.state_len()], vec![0.0; b.state_len()]);
    a.central_state(&mut sa);
    b.central_state(&mut sb);
    let wn = mahdrl::env::wn_positions(&extra);
    let area = extra.scenario.area_m;
    for u in 0..2 {
        let obs = &sb[u * 19..(u + 1) * 19];
        assert_eq!(
            sa[u * 12..u * 12 + 12],
            obs[..12],
            "UAV {u}: the paper's o_u^S first"
        );
        assert_eq!(obs[12], 0.1, "slot 1 of 10");
        // x_u/X and y_u/Y sit at 3W and 3W + 1 of o_u^S; adding the offsets gives x_w/X, y_w/Y
        let (x_u, y_u) = (obs[9] as f64, obs[10] as f64);
        for w in 0..3 {
            let x = x_u + obs[13 + 2 * w] as f64;
            let y = y_u + obs[14 + 2 * w] as f64;
            assert!(
                (x - wn[w][0] / area[0]).abs() < 1e-6,
                "UAV {u}, WN {w}: x {x}"
            );
            assert!(
                (y - wn[w][1] / area[1]).abs() < 1e-6,
                "UAV {u}, WN {w}: y {y}"
            );
        }
    }
}

#[test]
fn a_checkpoint_with_other_extras_is_refused_naming_the_key() {
    use mahdrl::train::checkpoint::Shape;
    let a = Shape::of(&cfg(&[]));
    let b = Shape::of(&cfg(&["observe.slot_index=false"]));
    assert_eq!(a.differences(&a), None);
    assert_eq!(
        a.differences(&b).unwrap(),
        "observe.slot_index true vs false"
    );
    // The speed map changes what the actor's output means: refused as well, unless the
    // checkpoint predates recording it (None: not checked).
    let rect = Shape::of(&cfg(&["sac.speed_map=\"rectified\""]));
    assert_eq!(
        a.differences(&rect).unwrap(),
        "sac.speed_map cartesian vs rectified"
    );
    let unrecorded = Shape {
        speed_map: None,
        ..a.clone()
    };
    assert_eq!(unrecorded.differences(&rect), None);
    assert_eq!(rect.differences(&unrecorded), None);
}

#[test]
fn a_state_json_without_observe_is_the_papers_observation() {
    use mahdrl::train::checkpoint::Shape;
    // Written with the extras off, `observe` is left out of state.json, as by a mahdrl that
    // predates the extras; reading it back gives no extras, whatever the defaults.
    let paper = Shape::of(&cfg(&[
        "observe.slot_index=false",
        "observe.wn_offsets=false",
    ]));
    let json = serde_json::to_value(&paper).unwrap();
    assert!(json.get("observe").is_none(), "{json}");
    let back: Shape = serde_json::from_value(json).unwrap();
    assert_eq!(back.observe, ObserveConfig::PAPER);
    // With the default extras it is written and read back.
    let default = Shape::of(&cfg(&[]));
    let json = serde_json::to_value(&default).unwrap();
    assert_eq!(json["observe"]["wn_offsets"], true);
    let back: Shape = serde_json::from_value(json).unwrap();
    assert_eq!(back, default);
}
