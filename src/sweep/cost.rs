//! The estimated cost of a task: the FLOP model of [`crate::agents::flops`] (U SAC + U DQN
//! updates per training slot, `train.updates_per_slot` times; phase-division trains one model
//! per T̄) at the single-thread matmul rate measured by a short calibration of `gemm`.
//! Environment steps, inference and start-up are not counted, so small networks take
//! longer than the estimate; the measured times are in `summary.csv` after a run.

use crate::agents::flops;
use crate::config::Config;
use crate::env::observe;
use std::time::{Duration, Instant};

/// FLOP/s of one thread on `gemm`'s 128×256×256 f32 product (a paper-scale layer of a
/// batch), measured for about `budget`.
pub fn calibrate(budget: Duration) -> f64 {
    let (m, n, k) = (128usize, 256usize, 256usize);
    let lhs: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
    let rhs: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
    let mut dst = vec![0f32; m * n];
    let product = |dst: &mut [f32]| {
        // SAFETY: row-major m×k, k×n and m×n buffers of exactly those sizes.
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                dst.as_mut_ptr(),
                1,
                n as isize,
                false,
                lhs.as_ptr(),
                1,
                k as isize,
                rhs.as_ptr(),
                1,
                n as isize,
                0.0,
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::None,
            )
        }
    };
    product(&mut dst); // warm-up
    let start = Instant::now();
    let mut calls = 0u64;
    while start.elapsed() < budget || calls < 3 {
        product(&mut dst);
        calls += 1;
    }
    std::hint::black_box(&dst);
    2.0 * (m * n * k) as f64 * calls as f64 / start.elapsed().as_secs_f64()
}

/// FLOPs of one training slot of `cfg` (all UAVs).
pub fn train_slot_flops(cfg: &Config) -> f64 {
    let u = cfg.scenario.uavs;
    let w = cfg.scenario.wns;
    let obs = observe::tier1_len_of(cfg);
    let sac = flops::sac_update(obs, u * obs, 3, &cfg.sac.hidden, cfg.sac.batch);
    let dqn = flops::dqn_update(observe::tier2_len(w), w, &cfg.dqn.hidden, cfg.dqn.batch);
    u as f64 * cfg.train.updates_per_slot as f64 * (sac + dqn)
}

/// Estimated seconds of a task on `threads` threads at `rate` FLOP/s per thread: the U
/// agents' updates of a slot run in parallel, so at most U threads help.
pub fn task_seconds(
    cfg: &Config,
    scheme: &str,
    train_episodes: usize,
    threads: usize,
    rate: f64,
) -> f64 {
    if !super::is_learning(scheme) {
        return 0.0;
    }
    let models = if scheme == "phase-division" {
        cfg.schemes.phase_split_grid.len()
    } else {
        1
    };
    let slots = (train_episodes * cfg.scenario.slots * models) as f64;
    let used = threads.clamp(1, cfg.scenario.uavs.max(1)) as f64;
    slots * train_slot_flops(cfg) / (rate * used)
}

/// `3.2 s`, `4.5 min`, `2.1 h`, `3.0 days`.
pub fn human(seconds: f64) -> String {
    if seconds < 120.0 {
        format!("{seconds:.1} s")
    } else if seconds < 2.0 * 3600.0 {
        format!("{:.1} min", seconds / 60.0)
    } else if seconds < 2.0 * 86400.0 {
        format!("{:.1} h", seconds / 3600.0)
    } else {
        format!("{:.1} days", seconds / 86400.0)
    }
}
