//! Configuration loading, overrides, validation and round trip (MODEL.md §13).

use std::path::{Path, PathBuf};

use mahdrl::config::{
    Airframe, Config, ConfigError, HarvesterModel, TxEnergy, DEFAULT_TOML, SET_ORIGIN,
};

fn config_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name)
}

fn set(overrides: &[&str]) -> Result<Config, ConfigError> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Config::load(None, &overrides)
}

/// The error message of `result`, asserting it is an error on one line.
fn err_msg(result: Result<Config, ConfigError>) -> String {
    let msg = result
        .expect_err("expected a configuration error")
        .to_string();
    assert!(!msg.contains('\n'), "message is not one line: {msg:?}");
    msg
}

fn assert_contains(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} does not contain {p:?}");
    }
}

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::from_toml_str(text, "test.toml")
}

#[test]
fn embedded_default_equals_default() {
    assert_eq!(Config::load(None, &[]).unwrap(), Config::default());
    assert_eq!(parse(DEFAULT_TOML).unwrap(), Config::default());
    Config::default().validate().unwrap();
}

#[test]
fn paper_toml_equals_default() {
    let c = Config::load(Some(&config_file("paper.toml")), &[]).unwrap();
    assert_eq!(c, Config::default());
}

#[test]
fn paper_toml_lists_every_key() {
    let full: toml::Table = toml::from_str(&Config::default().to_toml_string()).unwrap();
    let paper: toml::Table = toml::from_str(DEFAULT_TOML).unwrap();
    for (section, keys) in &full {
        let paper_section = paper[section].as_table().unwrap();
        for key in keys.as_table().unwrap().keys() {
            assert!(
                paper_section.contains_key(key),
                "paper.toml lacks {section}.{key}"
            );
        }
    }
}

#[test]
fn example_toml_is_the_network_example() {
    let c = Config::load(Some(&config_file("example.toml")), &[]).unwrap();
    assert_eq!(c.scenario.uavs, 2);
    assert_eq!(c.scenario.wns, 4);
    assert_eq!(c.scenario.area_m, [300.0, 300.0]);
    let mut expected = Config::default();
    expected.scenario.uavs = 2;
    expected.scenario.wns = 4;
    expected.scenario.area_m = [300.0, 300.0];
    assert_eq!(c, expected);
}

#[test]
fn empty_document_is_default() {
    assert_eq!(parse("").unwrap(), Config::default());
}

#[test]
fn round_trip_default() {
    let c = Config::default();
    assert_eq!(parse(&c.to_toml_string()).unwrap(), c);
}

#[test]
fn round_trip_with_optional_arrays_and_odd_values() {
    let mut c = Config::default();
    c.scenario.uavs = 2;
    c.scenario.wns = 3;
    c.scenario.wn_positions = Some(vec![[0.0, 0.0], [123.456789012345, 400.0], [1e-9, 0.1]]);
    c.scenario.uav_start = Some(vec![[10.0, 20.0], [399.999, 0.3]]);
    c.scenario.wn_battery0_j = Some(vec![0.0, 2.5e-3, 1.0 / 3.0 * 1e-2]);
    c.channel.g0_db = -10.000000000000002;
    c.power.tx_energy = TxEnergy::Subslot;
    c.harvester.model = HarvesterModel::Logistic;
    c.uav.airframe = Airframe::Custom;
    c.sac.hidden = vec![64, 64];
    c.reward.xi = [0.1 + 0.2, 0.0, 1e-300, 7.0];
    c.validate().unwrap();
    let text = c.to_toml_string();
    assert_eq!(parse(&text).unwrap(), c, "round trip failed for:\n{text}");
}

#[test]
fn tau_tx_follows_tx_energy() {
    let mut c = Config::default();
    assert_eq!(c.tau_tx_s(), 1.0);
    c.power.tx_energy = TxEnergy::Subslot;
    assert_eq!(c.tau_tx_s(), 0.25);
    assert_eq!(c.subslot_s(), 0.25);
}

#[test]
fn override_integer() {
    let c = set(&["scenario.uavs=2"]).unwrap();
    assert_eq!(c.scenario.uavs, 2);
}

#[test]
fn override_float_from_integer() {
    let c = set(&[
        "uav.v_max=25",
        "channel.g0_db=-10",
        "scenario.area_m=[300, 250]",
    ])
    .unwrap();
    assert_eq!(c.uav.v_max, 25.0);
    assert_eq!(c.channel.g0_db, -10.0);
    assert_eq!(c.scenario.area_m, [300.0, 250.0]);
}

#[test]
fn override_string_enum_bare_and_quoted() {
    let c = set(&["power.tx_energy=subslot", "harvester.model=\"logistic\""]).unwrap();
    assert_eq!(c.power.tx_energy, TxEnergy::Subslot);
    assert_eq!(c.harvester.model, HarvesterModel::Logistic);
}

#[test]
fn override_array_bool_and_optional() {
    let c = set(&[
        "sac.hidden=[64,64]",
        "reward.hoe=false",
        "scenario.wns=2",
        "scenario.wn_positions=[[1, 2], [3.5, 4]]",
    ])
    .unwrap();
    assert_eq!(c.sac.hidden, vec![64, 64]);
    assert!(!c.reward.hoe);
    assert_eq!(c.scenario.wn_positions, Some(vec![[1.0, 2.0], [3.5, 4.0]]));
}

#[test]
fn overrides_apply_in_order_on_top_of_a_file() {
    let c = Config::load(
        Some(&config_file("example.toml")),
        &["scenario.uavs=3".into(), "scenario.uavs = 1".into()],
    )
    .unwrap();
    assert_eq!(c.scenario.uavs, 1);
    assert_eq!(c.scenario.wns, 4);
}

#[test]
fn integer_for_float_key_in_file() {
    let c = parse("[uav]\nv_max = 25\n[scenario]\narea_m = [300, 300]\n").unwrap();
    assert_eq!(c.uav.v_max, 25.0);
    assert_eq!(c.scenario.area_m, [300.0, 300.0]);
}

#[test]
fn broken_toml_reports_line_and_column() {
    let msg = err_msg(parse("[scenario]\nuavs = 4\nwns = = 3\n"));
    assert_contains(&msg, &["test.toml", "line 3", "column"]);
    let e = parse("[scenario\n").unwrap_err();
    assert!(matches!(e, ConfigError::Syntax { line: 1, .. }), "{e:?}");
}

#[test]
fn unknown_key_in_file() {
    let msg = err_msg(parse("[scenario]\nfoo = 1\n"));
    assert_contains(
        &msg,
        &[
            "test.toml",
            "scenario.foo",
            "line 2",
            "unknown field",
            "uavs",
        ],
    );
}

#[test]
fn unknown_section_in_file() {
    let msg = err_msg(parse("[scenario]\nuavs = 2\n\n[bogus]\nx = 1\n"));
    assert_contains(&msg, &["test.toml", "bogus", "line 4"]);
}

#[test]
fn wrong_type_in_file() {
    let msg = err_msg(parse("[scenario]\nuavs = \"x\"\n"));
    assert_contains(
        &msg,
        &[
            "test.toml",
            "line 2",
            r#"scenario.uavs: invalid type: string "x", expected usize"#,
        ],
    );
    let msg = err_msg(parse("[harvester]\nmodel = \"cubic\"\n"));
    assert_contains(&msg, &["harvester.model", "cubic", "piecewise"]);
    let msg = err_msg(parse("[scenario]\narea_m = [1.0]\n"));
    assert_contains(&msg, &["scenario.area_m"]);
}

#[test]
fn wrong_type_in_override() {
    let msg = err_msg(set(&["scenario.uavs=x"]));
    assert_contains(
        &msg,
        &[
            SET_ORIGIN,
            r#"scenario.uavs: invalid type: string "x", expected usize"#,
        ],
    );
    let msg = err_msg(set(&["power.tx_energy=sometimes"]));
    assert_contains(&msg, &[SET_ORIGIN, "power.tx_energy", "sometimes"]);
}

#[test]
fn bad_override_syntax() {
    let msg = err_msg(set(&["foo"]));
    assert_contains(&msg, &["--set", "foo", "section.key=value"]);
    let msg = err_msg(set(&["uavs=2"]));
    assert_contains(&msg, &["--set", "uavs", "section"]);
}

#[test]
fn unknown_override_key_lists_valid_keys() {
    let msg = err_msg(set(&["scenario.foo=1"]));
    assert_contains(
        &msg,
        &["--set", "scenario.foo", "uavs", "wns", "wn_positions"],
    );
    let msg = err_msg(set(&["nosuch.key=1"]));
    assert_contains(&msg, &["--set", "nosuch", "scenario", "schemes"]);
}

#[test]
fn be_not_below_bi() {
    let msg = err_msg(parse("[wn]\nb_e_j = 4e-3\n"));
    assert_contains(&msg, &["test.toml", "wn.b_e_j", "wn.b_i_j"]);
}

#[test]
fn bi_above_battery_max() {
    let msg = err_msg(parse("[wn]\nb_i_j = 5e-3\n"));
    assert_contains(&msg, &["wn.b_i_j", "wn.battery_max_j"]);
}

#[test]
fn tx_energy_not_below_be() {
    let msg = err_msg(set(&["power.wn_tx_w=0.01"]));
    assert_contains(&msg, &[SET_ORIGIN, "power.wn_tx_w", "wn.b_e_j", "τ_tx"]);
    // 0.01 W × ρ = 2.5 mJ still ≥ B_E; 0.005 W × ρ = 1.25 mJ is fine.
    assert!(set(&["power.wn_tx_w=0.01", "power.tx_energy=subslot"]).is_err());
    let c = set(&["power.wn_tx_w=0.005", "power.tx_energy=subslot"]).unwrap();
    assert_eq!(c.power.wn_tx_w, 0.005);
    assert!(set(&["power.wn_tx_w=0.005"]).is_err());
}

#[test]
fn sensitivity_not_below_saturation() {
    let msg = err_msg(set(&["harvester.sensitivity_dbm=7"]));
    assert_contains(
        &msg,
        &["harvester.sensitivity_dbm", "harvester.saturation_dbm"],
    );
}

#[test]
fn efficiency_curve_checks() {
    let msg = err_msg(set(&[
        "harvester.efficiency_curve=[[-10, 0.1], [-10, 0.2]]",
    ]));
    assert_contains(&msg, &["harvester.efficiency_curve[1]", "increasing"]);
    let msg = err_msg(set(&[
        "harvester.efficiency_curve=[[-10, 0.1], [-12, 0.2]]",
    ]));
    assert_contains(&msg, &["harvester.efficiency_curve[1]", "increasing"]);
    let msg = err_msg(set(&["harvester.efficiency_curve=[[-10, 1.5]]"]));
    assert_contains(&msg, &["harvester.efficiency_curve[0]", "[0, 1]"]);
    let msg = err_msg(set(&["harvester.efficiency_curve=[]"]));
    assert_contains(&msg, &["harvester.efficiency_curve", "empty"]);
}

#[test]
fn wn_positions_checks() {
    let msg = err_msg(parse(
        "[scenario]\nwns = 3\nwn_positions = [[1.0, 2.0], [3.0, 4.0]]\n",
    ));
    assert_contains(&msg, &["scenario.wn_positions", "2", "scenario.wns = 3"]);
    let msg = err_msg(parse(
        "[scenario]\nwns = 2\nwn_positions = [[1.0, 2.0], [401.0, 4.0]]\n",
    ));
    assert_contains(
        &msg,
        &["scenario.wn_positions[1]", "outside", "scenario.area_m"],
    );
    let msg = err_msg(parse("[scenario]\nuavs = 1\nuav_start = [[-1.0, 2.0]]\n"));
    assert_contains(&msg, &["scenario.uav_start[0]", "outside"]);
    let msg = err_msg(parse(
        "[scenario]\nuavs = 1\nuav_start = [[1.0, 2.0], [3.0, 4.0]]\n",
    ));
    assert_contains(&msg, &["scenario.uav_start", "scenario.uavs = 1"]);
    let msg = err_msg(set(&[
        "scenario.wns=2",
        "scenario.wn_battery0_j=[0.001, 0.005]",
    ]));
    assert_contains(&msg, &["scenario.wn_battery0_j[1]", "wn.battery_max_j"]);
}

#[test]
fn non_finite_floats_rejected() {
    let msg = err_msg(set(&["channel.g0_db=nan"]));
    assert_contains(&msg, &["channel.g0_db", "finite"]);
    let msg = err_msg(set(&["reward.xi=[1.0, inf, 0.0, 0.0]"]));
    assert_contains(&msg, &["reward.xi[1]", "finite"]);
    let msg = err_msg(set(&["scenario.area_m=[inf, 10]"]));
    assert_contains(&msg, &["scenario.area_m", "finite"]);
}

#[test]
fn range_checks_name_the_key() {
    for (arg, key) in [
        ("scenario.uavs=0", "scenario.uavs"),
        ("scenario.wns=0", "scenario.wns"),
        ("scenario.slots=0", "scenario.slots"),
        ("scenario.subslots=0", "scenario.subslots"),
        ("scenario.area_m=[0, 10]", "scenario.area_m"),
        ("scenario.slot_s=0", "scenario.slot_s"),
        ("wn.battery0_range_j=[3e-3, 2e-3]", "wn.battery0_range_j"),
        ("wn.battery0_range_j=[-1e-3, 2e-3]", "wn.battery0_range_j"),
        ("wn.battery0_range_j=[2e-3, 5e-3]", "wn.battery0_range_j"),
        ("wn.report_range_m=-1", "wn.report_range_m"),
        ("wn.c_min=0", "wn.c_min"),
        ("harvester.logistic_a=0", "harvester.logistic_a"),
        ("harvester.logistic_m_w=-1", "harvester.logistic_m_w"),
        ("harvester.logistic_b_w=0", "harvester.logistic_b_w"),
        ("channel.altitude_m=0", "channel.altitude_m"),
        ("uav.battery_min_j=5e5", "uav.battery_min_j"),
        ("uav.battery_min_j=-1", "uav.battery_min_j"),
        ("uav.v_max=0", "uav.v_max"),
        ("uav.safe_distance_m=-0.5", "uav.safe_distance_m"),
        ("uav.u_tip=0", "uav.u_tip"),
        ("uav.v0=0", "uav.v0"),
        ("reward.xi=[1, -1, 0, 0]", "reward.xi[1]"),
        ("sac.hidden=[]", "sac.hidden"),
        ("sac.hidden=[64, 0]", "sac.hidden"),
        ("sac.lr=0", "sac.lr"),
        ("sac.gamma=1.5", "sac.gamma"),
        ("sac.tau=1", "sac.tau"),
        ("sac.batch=0", "sac.batch"),
        ("sac.buffer=10", "sac.buffer"),
        ("dqn.hidden=[]", "dqn.hidden"),
        ("dqn.lr_start=0", "dqn.lr_start"),
        ("dqn.lr_end=-1", "dqn.lr_end"),
        ("dqn.eps_start=1.1", "dqn.eps_start"),
        ("dqn.eps_end=-0.1", "dqn.eps_end"),
        ("dqn.gamma=-0.1", "dqn.gamma"),
        ("dqn.target_sync=0", "dqn.target_sync"),
        ("dqn.buffer=127", "dqn.buffer"),
        ("train.episodes=0", "train.episodes"),
        ("train.updates_per_slot=0", "train.updates_per_slot"),
        ("train.checkpoint_every=0", "train.checkpoint_every"),
        ("schemes.phase_split_grid=[]", "schemes.phase_split_grid"),
        (
            "schemes.phase_split_grid=[0]",
            "schemes.phase_split_grid[0]",
        ),
    ] {
        let msg = err_msg(set(&[arg]));
        assert_contains(&msg, &[SET_ORIGIN, key]);
    }
    // Boundary values that are allowed.
    for arg in [
        "sac.tau=0",
        "sac.gamma=1",
        "dqn.eps_end=0",
        "wn.report_range_m=0",
        "uav.safe_distance_m=0",
        "schemes.phase_split_grid=[1, 300]",
        "schemes.phase_split_grid=[50, 301]",
        "sac.buffer=128",
    ] {
        set(&[arg]).unwrap_or_else(|e| panic!("{arg}: {e}"));
    }
}

#[test]
fn validation_error_in_file_names_the_file() {
    let msg = err_msg(Config::load(
        Some(&config_file("example.toml")),
        &["scenario.wns=0".into()],
    ));
    assert_contains(&msg, &[SET_ORIGIN, "scenario.wns"]);
    let msg = err_msg(parse("[uav]\nv_max = -1.0\n"));
    assert_contains(&msg, &["test.toml", "uav.v_max"]);
}

#[test]
fn missing_file_is_an_error_naming_it() {
    let msg = err_msg(Config::load(
        Some(Path::new("/nonexistent/dir/x.toml")),
        &[],
    ));
    assert_contains(&msg, &["/nonexistent/dir/x.toml"]);
}

#[test]
fn seed_beyond_toml_range_rejected() {
    let mut c = Config::default();
    c.train.seed = u64::MAX;
    let msg = c.validate().unwrap_err().to_string();
    assert_contains(&msg, &["train.seed"]);
}

#[test]
fn phase_split_grid_beyond_the_episode_is_refused_for_phase_division_only() {
    let cfg = set(&["schemes.phase_split_grid=[50, 301]"]).unwrap();
    let msg = cfg.check_phase_split_grid().unwrap_err().to_string();
    assert_contains(
        &msg,
        &["schemes.phase_split_grid[1] = 301", "scenario.slots = 300"],
    );
    assert!(set(&["schemes.phase_split_grid=[1, 300]"])
        .unwrap()
        .check_phase_split_grid()
        .is_ok());
}

#[test]
fn repeated_phase_split_grid_entries_are_refused_naming_the_value() {
    let msg = err_msg(set(&["schemes.phase_split_grid=[50, 100, 50]"]));
    assert_contains(
        &msg,
        &[
            SET_ORIGIN,
            "schemes.phase_split_grid[2] = 50 repeats schemes.phase_split_grid[0]",
        ],
    );
    let msg = err_msg(parse("[schemes]\nphase_split_grid = [3, 4, 4]\n"));
    assert_contains(
        &msg,
        &[
            "test.toml",
            "schemes.phase_split_grid[2] = 4 repeats schemes.phase_split_grid[1]",
        ],
    );
}

#[test]
fn efficiency_curve_with_one_point_is_refused() {
    let msg = err_msg(set(&["harvester.efficiency_curve=[[-10, 0.3]]"]));
    assert_eq!(
        msg,
        "--set: harvester.efficiency_curve has 1 point; linear interpolation needs at least 2 \
         (for a constant efficiency give two points with the same efficiency, MODEL.md §3)"
    );
    // Two points with the same efficiency: a constant one, accepted.
    let c = set(&["harvester.efficiency_curve=[[-10, 0.3], [7, 0.3]]"]).unwrap();
    assert_eq!(c.harvester.efficiency_curve, vec![[-10.0, 0.3], [7.0, 0.3]]);
}

#[test]
fn default_configs_have_no_warnings() {
    for c in [
        Config::default(),
        Config::load(Some(&config_file("example.toml")), &[]).unwrap(),
        Config::load(Some(&config_file("learning_check.toml")), &[]).unwrap(),
    ] {
        assert_eq!(c.warnings(true), Vec::<String>::new());
    }
}

#[test]
fn increasing_schedules_warn_for_training_only() {
    let c = set(&["dqn.lr_end=0.1", "dqn.eps_start=0.1", "dqn.eps_end=0.5"]).unwrap();
    assert_eq!(
        c.warnings(true),
        vec![
            "dqn.lr_end = 0.1 > dqn.lr_start = 0.01: the DQN learning rate grows during \
             training instead of decaying (MODEL.md §9)",
            "dqn.eps_end = 0.5 > dqn.eps_start = 0.1: exploration grows during training \
             instead of decaying (MODEL.md §9)",
        ]
    );
    assert_eq!(c.warnings(false), Vec::<String>::new());
    // Equal ends: a constant schedule, no warning.
    let c = set(&["dqn.lr_end=0.01", "dqn.eps_end=0.9"]).unwrap();
    assert_eq!(c.warnings(true), Vec::<String>::new());
}

#[test]
fn efficiency_curve_not_covering_sensitivity_to_saturation_warns() {
    // [-8, 5] inside [P_sen, P_sat] = [-10, 7]: both ends are held flat.
    let c = set(&["harvester.efficiency_curve=[[-8, 0.1], [5, 0.5]]"]).unwrap();
    let span = "harvester.efficiency_curve spans [-8, 5] dBm, less than \
                [harvester.sensitivity_dbm, harvester.saturation_dbm] = [-10, 7] dBm";
    assert_eq!(
        c.warnings(false),
        vec![
            format!(
                "{span}: from -10 to -8 dBm the efficiency is held at the first point's 0.1 \
                 (MODEL.md §3)"
            ),
            format!(
                "{span}: from 5 to 7 dBm the efficiency is held at the last point's 0.5 \
                 (MODEL.md §3)"
            ),
        ]
    );
    // The logistic model does not use the table.
    let c = set(&[
        "harvester.efficiency_curve=[[-8, 0.1], [5, 0.5]]",
        "harvester.model=logistic",
    ])
    .unwrap();
    assert_eq!(c.warnings(true), Vec::<String>::new());
}

#[test]
fn integer_overrides_outside_the_range_name_it() {
    let msg = err_msg(set(&["scenario.seed=18446744073709551615"]));
    assert_eq!(
        msg,
        "--set `scenario.seed=18446744073709551615`: scenario.seed = 18446744073709551615 is out \
         of range: it must be an integer in 0..=9223372036854775807"
    );
    let msg = err_msg(set(&["train.seed=-1"]));
    assert_eq!(
        msg,
        "--set `train.seed=-1`: train.seed = -1 is out of range: it must be an integer in \
         0..=9223372036854775807"
    );
    let msg = err_msg(set(&[
        "scenario.uavs=99999999999999999999999999999999999999999",
    ]));
    assert_contains(
        &msg,
        &["scenario.uavs = 99999999999999999999999999999999999999999 is out of range"],
    );
    // The largest seed is accepted (with a one-episode training run).
    let c = set(&[
        "scenario.seed=9223372036854775807",
        "train.seed=9223372036854775807",
        "train.episodes=1",
    ])
    .unwrap();
    assert_eq!(c.scenario.seed, mahdrl::config::MAX_SEED);
    assert_eq!(c.train.seed, 9223372036854775807);
}

#[test]
fn seeds_outside_the_range_in_a_file_say_the_range() {
    let msg = err_msg(parse("[scenario]\nseed = -1\n"));
    assert_eq!(
        msg,
        "test.toml, line 2, column 8: scenario.seed: invalid value: integer `-1`, expected u64; \
         scenario.seed must be an integer in 0..=9223372036854775807"
    );
    let msg = err_msg(parse("[train]\nseed = 18446744073709551615\n"));
    assert_contains(&msg, &["test.toml", "line 2", "0..=9223372036854775807"]);
}

#[test]
fn train_seed_whose_episodes_pass_the_largest_seed_is_refused() {
    // 9223372036854775000 + 2000 − 1 = 9223372036854776999 > 9223372036854775807;
    // the largest usable seed is 9223372036854775807 − 2000 + 1 = 9223372036854773808.
    let msg = err_msg(set(&["train.seed=9223372036854775000"]));
    assert_eq!(
        msg,
        "--set: train.seed = 9223372036854775000 with train.episodes = 2000: the last \
         episode's seed would be 9223372036854775000 + 2000 − 1 = 9223372036854776999, beyond \
         the largest seed 9223372036854775807; use a seed <= 9223372036854773808"
    );
    set(&["train.seed=9223372036854773808"]).unwrap();
}

#[test]
fn run_seeds_check_names_flags_and_numbers() {
    use mahdrl::config::{check_run_seeds, MAX_SEED};
    assert_eq!(check_run_seeds("--seed", MAX_SEED, "--episodes", 1), Ok(()));
    assert_eq!(
        check_run_seeds("--seed", MAX_SEED - 9, "--episodes", 10),
        Ok(())
    );
    assert_eq!(
        check_run_seeds("--seed", MAX_SEED - 8, "--episodes", 10),
        Err(
            "--seed 9223372036854775799 with --episodes 10: the last episode's seed would be \
             9223372036854775799 + 10 − 1 = 9223372036854775808, beyond the largest seed \
             9223372036854775807; use a seed <= 9223372036854775798"
                .to_string()
        )
    );
    let msg = check_run_seeds("--seed", 0, "--episodes", usize::MAX).unwrap_err();
    assert!(
        msg.ends_with("at most 9223372036854775808 episodes fit"),
        "{msg}"
    );
}

#[test]
fn repeated_set_last_wins_even_over_an_invalid_value() {
    let c = set(&[
        "scenario.uavs=abc",
        "scenario.uavs=3",
        "sac.hidden=[8]",
        "sac.hidden=[16,16]",
    ])
    .unwrap();
    assert_eq!(c.scenario.uavs, 3);
    assert_eq!(c.sac.hidden, vec![16, 16]);
}

#[test]
fn dqn_stabiliser_keys_are_on_by_default_literal_in_paper_literal_and_map_to_the_learner() {
    use mahdrl::agents::dqn::DqnStability;
    use mahdrl::config::TargetActions;
    let d = Config::default().dqn;
    assert_eq!(
        (d.huber_delta, d.grad_clip_norm, d.double),
        (1.0, 10.0, true)
    );
    assert_eq!(d.target_actions, TargetActions::KnownInodes);
    assert!(!d.stability().is_paper());
    let literal = Config::load(Some(&config_file("paper_literal.toml")), &[]).unwrap();
    assert!(literal.dqn.stability().is_paper());
    assert_eq!(literal.dqn.target_actions, TargetActions::All);
    let c = set(&[
        "dqn.huber_delta=1.5",
        "dqn.grad_clip_norm=10",
        "dqn.double=true",
        "dqn.target_actions=\"known_inodes\"",
    ])
    .unwrap();
    assert_eq!(
        c.dqn.stability(),
        DqnStability {
            huber_delta: Some(1.5),
            grad_clip_norm: Some(10.0),
            double: true,
        }
    );
    assert_eq!(c.dqn.target_actions, TargetActions::KnownInodes);
    // the resolved configuration keeps them
    assert_eq!(parse(&c.to_toml_string()).unwrap(), c);
    let msg = err_msg(set(&["dqn.huber_delta=-1"]));
    assert_contains(
        &msg,
        &["dqn.huber_delta = -1 must be finite and >= 0 (0: off)"],
    );
    for (key, bad) in [("grad_clip_norm", "inf"), ("huber_delta", "nan")] {
        let msg = err_msg(set(&[&format!("dqn.{key}={bad}")]));
        assert_contains(&msg, &[&format!("dqn.{key}"), "must be finite"]);
    }
    let msg = err_msg(set(&["dqn.target_actions=\"inodes\""]));
    assert_contains(&msg, &["dqn.target_actions", "known_inodes"]);
}

#[test]
fn sac_alpha_min_defaults_to_no_floor_and_is_validated() {
    assert_eq!(Config::default().sac.alpha_min, 0.0);
    assert_eq!(set(&["sac.alpha_min=0.05"]).unwrap().sac.alpha_min, 0.05);
    let msg = err_msg(set(&["sac.alpha_min=-0.1"]));
    assert_contains(
        &msg,
        &["sac.alpha_min = -0.1 must be finite and >= 0 (0: no floor)"],
    );
}

#[test]
fn train_random_steps_defaults_to_none() {
    assert_eq!(Config::default().train.random_steps, 0);
    assert_eq!(
        set(&["train.random_steps=3000"])
            .unwrap()
            .train
            .random_steps,
        3000
    );
    let msg = err_msg(set(&["train.random_steps=-1"]));
    assert_contains(&msg, &["train.random_steps"]);
}

/// The keys whose defaults depart from the paper's literal text (README "Departures from the
/// paper"), with the default and the literal value (MODEL.md §8–§9) of each.
fn departures(c: &Config) -> Vec<(&'static str, String)> {
    vec![
        ("reward.xi", format!("{:?}", c.reward.xi)),
        ("sac.hidden", format!("{:?}", c.sac.hidden)),
        ("sac.alpha_lr", format!("{:?}", c.sac.alpha_lr)),
        ("sac.alpha0", format!("{:?}", c.sac.alpha0)),
        ("sac.n_step", format!("{:?}", c.sac.n_step)),
        ("dqn.hidden", format!("{:?}", c.dqn.hidden)),
        ("dqn.huber_delta", format!("{:?}", c.dqn.huber_delta)),
        ("dqn.grad_clip_norm", format!("{:?}", c.dqn.grad_clip_norm)),
        ("dqn.double", format!("{:?}", c.dqn.double)),
        ("dqn.target_actions", format!("{:?}", c.dqn.target_actions)),
        ("reward.wdc_form", format!("{:?}", c.reward.wdc_form)),
        (
            "reward.potential_weight",
            format!("{:?}", c.reward.potential_weight),
        ),
        (
            "reward.potential_lasting_weight",
            format!("{:?}", c.reward.potential_lasting_weight),
        ),
        ("sac.speed_map", format!("{:?}", c.sac.speed_map)),
        ("observe.slot_index", format!("{:?}", c.observe.slot_index)),
        ("observe.wn_offsets", format!("{:?}", c.observe.wn_offsets)),
        (
            "train.validate_every",
            format!("{:?}", c.train.validate_every),
        ),
        (
            "schemes.test_checkpoint",
            format!("{:?}", c.schemes.test_checkpoint),
        ),
    ]
}

#[test]
fn paper_literal_restores_every_departure_and_nothing_else() {
    let literal = Config::load(Some(&config_file("paper_literal.toml")), &[]).unwrap();
    // MODEL.md §8: ξ = (20, 0.01, 1e-6, 1); §9: 3 × 256 hidden units, α auto-tuned from 1 at
    // lr 2e-4, the one-step target, ½·MSE, no clipping, no double DQN, the target's max over
    // all W actions; §8's cumulative b_WDC with no shaping, §9's affine speed, §7's o_u^S
    // with no extras, no validation, §10's test of the last policy and no shield.
    let want = [
        "[20.0, 0.01, 1e-6, 1.0]",
        "[256, 256, 256]",
        "0.0002",
        "1.0",
        "1",
        "[256, 256, 256]",
        "0.0",
        "0.0",
        "false",
        "All",
        "Cumulative",
        "0.0",
        "0.0",
        "Affine",
        "false",
        "false",
        "0",
        "Last",
        "false",
    ];
    let got = departures(&literal);
    for ((key, value), want) in got.iter().zip(want) {
        assert_eq!(value, want, "paper_literal.toml: {key}");
    }
    // every departure differs from the default ...
    for ((key, d), (_, l)) in departures(&Config::default()).iter().zip(&got) {
        assert_ne!(
            d, l,
            "{key} is listed as a departure but its default is literal"
        );
    }
    // ... and restoring them gives the default back: nothing else differs.
    let mut back = literal.clone();
    let d = Config::default();
    back.reward.xi = d.reward.xi;
    back.sac.hidden = d.sac.hidden.clone();
    back.sac.alpha_lr = d.sac.alpha_lr;
    back.sac.alpha0 = d.sac.alpha0;
    back.sac.n_step = d.sac.n_step;
    back.dqn.hidden = d.dqn.hidden.clone();
    back.dqn.huber_delta = d.dqn.huber_delta;
    back.dqn.grad_clip_norm = d.dqn.grad_clip_norm;
    back.dqn.double = d.dqn.double;
    back.dqn.target_actions = d.dqn.target_actions;
    back.reward.wdc_form = d.reward.wdc_form;
    back.reward.potential_weight = d.reward.potential_weight;
    back.reward.potential_lasting_weight = d.reward.potential_lasting_weight;
    back.sac.speed_map = d.sac.speed_map;
    back.observe = d.observe;
    back.train.validate_every = d.train.validate_every;
    back.schemes.test_checkpoint = d.schemes.test_checkpoint;
    back.schemes.separation_shield = d.schemes.separation_shield;
    assert_eq!(back, d);
    // example_literal.toml: the network example with the same literal learners.
    let ex = Config::load(Some(&config_file("example_literal.toml")), &[]).unwrap();
    let mut want_ex = literal;
    want_ex.scenario.uavs = 2;
    want_ex.scenario.wns = 4;
    want_ex.scenario.area_m = [300.0, 300.0];
    assert_eq!(ex, want_ex);
}

#[test]
fn sac_alpha_lr_zero_keeps_alpha_fixed_and_negative_is_refused() {
    assert_eq!(Config::default().sac.alpha_lr, 0.0);
    assert_eq!(Config::default().sac.alpha0, 0.2);
    let msg = err_msg(set(&["sac.alpha_lr=-1e-4"]));
    assert_contains(
        &msg,
        &["sac.alpha_lr = -0.0001 must be finite and >= 0 (0: α fixed at sac.alpha0)"],
    );
}
