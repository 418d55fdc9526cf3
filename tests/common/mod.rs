//! Helpers shared by the tests (`mod common;` in each): the binary and its output, the
//! files it writes, the MODEL.md §14 CSV headers, the tiny configurations, and the
//! parameters of candle networks.
//! Float tolerances stay with the tests that state them: each file's comparisons differ
//! (relative, absolute, with or without a floor) and say what they check.

// every test binary uses its own subset
#![allow(dead_code)]

use mahdrl::config::{Config, ObserveConfig, WdcForm};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// `train.csv` (MODEL.md §14).
pub const TRAIN_HEADER: &str = "scheme,episode,c_total,return_sac,return_dqn,alpha,loss_q,loss_v,loss_actor,loss_dqn,epsilon,elapsed_s,r_wet,r_wdc,r_es,r_sd,entropy,q_abs_mean,q_abs_max,dqn_q_abs_mean,dqn_q_abs_max,grad_norm_q,grad_norm_v,grad_norm_actor,grad_norm_dqn,r_bat,r_cmin,r_res,wn_min_data,uav_min_end_battery_j,xi_cmin,xi_res,r_pot,return_std,loss_bc";
/// `eval.csv`.
pub const EVAL_HEADER: &str = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95,wn_cmin_met_mean,uav_battery_ok_rate,safety_violations_mean,phase_split,run,episodes_trained,episodes_planned,policy_episode";
/// `phase_split.csv`.
pub const PHASE_SPLIT_HEADER: &str = "phase_split,episodes,c_total_mean,c_total_std,c_total_ci95,run,episodes_trained,episodes_planned,policy_episode,first_seed";
/// `episodes.csv`.
pub const EPISODES_HEADER: &str = "scheme,seed,episode,c_total,wn_min_data,wn_cmin_met,uav_min_end_battery_j,uav_battery_ok,safety_violations";
/// `slots.csv`.
pub const SLOTS_HEADER: &str = "scheme,episode,slot,c_total_cum,inodes";
/// `wn_trace.csv`.
pub const WN_TRACE_HEADER: &str = "scheme,episode,slot,wn,node_type,battery_j,harvested_j,data,hoe";
/// `uav_trace.csv`.
pub const UAV_TRACE_HEADER: &str =
    "scheme,episode,slot,uav,x,y,speed,wet,battery_j,energy_j,b_wet,b_wdc,b_es,b_sd,reward";
/// `schedule.csv`.
pub const SCHEDULE_HEADER: &str = "scheme,episode,slot,subslot,uav,wn,sinr,data,dqn_reward";

/// `Config::default()` with MODEL.md §7–§8's observation and reward: `o_u^S` without the
/// `[observe]` extras, the cumulative b_WDC, ξ2 = 0.01 and no shaping. The hand computations
/// and the reference model follow it; each departure is tested on its own.
pub fn model_config() -> Config {
    let mut c = Config {
        observe: ObserveConfig::PAPER,
        ..Config::default()
    };
    c.reward.wdc_form = WdcForm::Cumulative;
    c.reward.xi[1] = 0.01;
    c.reward.potential_weight = 0.0;
    c.reward.potential_lasting_weight = 0.0;
    c
}

/// configs/example.toml (2 UAVs, 4 WNs, K = 4) shrunk: 12 slots, 16-unit networks, batches
/// of 8 (the first gradient step is at slot 8 of episode 1), a 30 m × 30 m area so that WNs
/// become I-nodes and the DQNs get confirmed associations to learn from, a checkpoint every
/// episode; the last entry, the T̄ grid, matters to phase-division only.
pub const TINY: [&str; 10] = [
    "scenario.slots=12",
    "scenario.area_m=[30.0,30.0]",
    "sac.hidden=[16,16]",
    "dqn.hidden=[16,16]",
    "sac.batch=8",
    "dqn.batch=8",
    "sac.buffer=500",
    "dqn.buffer=500",
    "train.checkpoint_every=1",
    "schemes.phase_split_grid=[4,8]",
];
/// TINY's sizes: slots, UAVs, WNs, sub-slots.
pub const TINY_T: usize = 12;
pub const TINY_U: usize = 2;
pub const TINY_W: usize = 4;
pub const TINY_K: usize = 4;

/// Slow enough (~0.15 s an episode on one thread) to be caught in the middle of a run:
/// 200 slots, 32-unit networks, batches of 16; then a checkpoint every episode and a T̄
/// grid for phase-division.
pub const SLOW: [&str; 10] = [
    "scenario.slots=200",
    "scenario.area_m=[30.0,30.0]",
    "sac.hidden=[32,32]",
    "dqn.hidden=[32,32]",
    "sac.batch=16",
    "dqn.batch=16",
    "sac.buffer=500",
    "dqn.buffer=500",
    "train.checkpoint_every=1",
    "schemes.phase_split_grid=[50,100]",
];

/// `configs/example.toml`.
pub fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/example.toml")
}

/// A path as a command-line argument.
pub fn p(path: &Path) -> String {
    path.to_str().unwrap().to_string()
}

/// `[--threads N] CMD --config example.toml --set <sets>… <extra>…`
pub fn args(threads: Option<usize>, cmd: &str, sets: &[&str], extra: &[&str]) -> Vec<String> {
    let mut a = Vec::new();
    if let Some(n) = threads {
        a.extend(["--threads".to_string(), n.to_string()]);
    }
    a.extend([cmd.to_string(), "--config".to_string(), p(&example())]);
    for s in sets {
        a.extend(["--set".to_string(), s.to_string()]);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Runs the binary with `args` (stdin closed) and waits for it.
pub fn mahdrl<S: AsRef<OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run mahdrl")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs and asserts success; returns stderr.
pub fn ok<S: AsRef<OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let o = mahdrl(args);
    let e = stderr(&o);
    assert!(o.status.success(), "{args:?}: exit {:?}: {e}", o.status);
    e
}

/// Runs and asserts failure with exactly one `error:` line on stderr; returns that line.
pub fn fails<S: AsRef<OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    one_error_line(args, &mahdrl(args))
}

/// Asserts that `o`, the output of running `args`, is a failure with exactly one `error:`
/// line on stderr; returns that line.
pub fn one_error_line<S: std::fmt::Debug>(args: &[S], o: &Output) -> String {
    let e = stderr(o);
    assert!(!o.status.success(), "{args:?} should fail; stderr: {e}");
    let errors: Vec<&str> = e.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "one error line expected: {e}");
    errors[0].to_string()
}

/// A `train.csv`'s lines without `elapsed_s` (the 12th column), the one wall-clock quantity.
pub fn without_elapsed(path: &Path) -> Vec<String> {
    read(path)
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(11);
            f.join(",")
        })
        .collect()
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// (header, rows) of an unquoted CSV file.
pub fn csv(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = read(path);
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_string();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// The index of column `name` in a CSV header.
pub fn col(header: &str, name: &str) -> usize {
    header
        .split(',')
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header}"))
}

pub fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

/// Every parameter of `nets`, by full name, in order (for comparing agents' states).
pub fn params_of(nets: &[&mahdrl::agents::mlp::Mlp]) -> Vec<(String, Vec<f32>)> {
    nets.iter()
        .flat_map(|n| n.param_values().unwrap())
        .collect()
}
