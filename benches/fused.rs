//! `fused`: one SAC update, one DQN update and batch-1 inference at paper scale (SAC obs 33, state 132,
//! hidden [256, 256, 256], batch 128; DQN obs 13 → 10 actions), the candle backend and
//! the fused backend side by side, single-threaded (candle's matmuls on one thread, fused
//! `gemm` with `Parallelism::None`). Throughput is in FLOP/s of useful work
//! (`agents::flops`).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mahdrl::agents::dqn::{DqnAgent, DqnParams};
use mahdrl::agents::flops;
use mahdrl::agents::fused::{FusedDqn, FusedSac};
use mahdrl::agents::replay::{ContinuousBatch, ContinuousSlices, DqnBatch};
use mahdrl::agents::sac::SacAgent;
use mahdrl::config::Config;
use mahdrl::train::learners::{dqn_params, sac_params};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

const B: usize = 128;
const NBATCH: usize = 8;

struct Cont {
    state: Vec<f32>,
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    next_state: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
}

fn v(r: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| r.random_range(-1.0..1.0)).collect()
}

fn cont(seed: u64, s: usize, o: usize) -> Cont {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    Cont {
        state: v(&mut r, B * s),
        obs: v(&mut r, B * o),
        action: v(&mut r, B * 3),
        reward: v(&mut r, B),
        next_state: v(&mut r, B * s),
        next_obs: v(&mut r, B * o),
        done: vec![0.0; B],
    }
}

fn sac(c: &mut Criterion) {
    mahdrl::parallel::init(Some(1));
    let (o, s) = (33, 132);
    let p = sac_params(&Config::default(), o, s);
    let data: Vec<Cont> = (0..NBATCH as u64).map(|i| cont(i, s, o)).collect();
    let batches: Vec<ContinuousBatch> = data
        .iter()
        .map(|d| {
            ContinuousBatch::from_slices(
                B,
                &d.state,
                &d.obs,
                &d.action,
                &d.reward,
                &d.next_state,
                &d.next_obs,
                &d.done,
            )
            .unwrap()
        })
        .collect();
    let mut group = c.benchmark_group("sac_update_paper");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(8))
        .throughput(Throughput::Elements(
            flops::sac_update(o, s, 3, &p.hidden, B) as u64,
        ));
    let mut candle = SacAgent::new(p.clone(), 1).unwrap();
    let mut i = 0;
    group.bench_function("candle", |bch| {
        bch.iter(|| {
            i = (i + 1) % NBATCH;
            candle.update(&batches[i]).unwrap()
        })
    });
    let mut fused = FusedSac::new(p.clone(), 1).unwrap();
    group.bench_function("fused", |bch| {
        bch.iter(|| {
            i = (i + 1) % NBATCH;
            fused.update(&batches[i]).unwrap()
        })
    });
    let mut fused_s = FusedSac::new(p.clone(), 1).unwrap();
    group.bench_function("fused_slices", |bch| {
        bch.iter(|| {
            i = (i + 1) % NBATCH;
            let d = &data[i];
            fused_s
                .update_slices(&ContinuousSlices {
                    state: &d.state,
                    obs: &d.obs,
                    action: &d.action,
                    reward: &d.reward,
                    next_state: &d.next_state,
                    next_obs: &d.next_obs,
                    done: &d.done,
                    demo: &[],
                })
                .unwrap()
        })
    });
    group.finish();
}

fn dqn(c: &mut Criterion) {
    mahdrl::parallel::init(Some(1));
    let (o, na) = (13, 10);
    let p = DqnParams {
        obs_dim: o,
        n_actions: na,
        ..dqn_params(&Config::default())
    };
    let batches: Vec<DqnBatch> = (0..NBATCH as u64)
        .map(|i| {
            let mut r = ChaCha8Rng::seed_from_u64(100 + i);
            let obs = v(&mut r, B * o);
            let act: Vec<u32> = (0..B).map(|_| r.random_range(0..na as u32)).collect();
            let rew = v(&mut r, B);
            let next = v(&mut r, B * o);
            DqnBatch::from_slices(B, &obs, &act, &rew, &next, &vec![0.0; B]).unwrap()
        })
        .collect();
    let mut group = c.benchmark_group("dqn_update_paper");
    group
        .sample_size(50)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(5))
        .throughput(Throughput::Elements(
            flops::dqn_update(o, na, &p.hidden, B) as u64
        ));
    let mut candle = DqnAgent::new(p.clone(), 1).unwrap();
    let mut i = 0;
    group.bench_function("candle", |bch| {
        bch.iter(|| {
            i = (i + 1) % NBATCH;
            candle.update(&batches[i]).unwrap()
        })
    });
    let mut fused = FusedDqn::new(p.clone(), 1).unwrap();
    group.bench_function("fused", |bch| {
        bch.iter(|| {
            i = (i + 1) % NBATCH;
            fused.update(&batches[i]).unwrap()
        })
    });
    group.finish();
}

/// Batch-1 inference as the trainer and the test stage run it: the actor on one o_u^S
/// (33 inputs) and the DQN on one o_u^D (13 inputs), both backends.
fn inference(c: &mut Criterion) {
    mahdrl::parallel::init(Some(1));
    let mut r = ChaCha8Rng::seed_from_u64(3);
    let (obs1, obs2) = (v(&mut r, 33), v(&mut r, 13));
    let mut group = c.benchmark_group("inference_batch1");
    let mut sac_c = SacAgent::new(sac_params(&Config::default(), 33, 132), 1).unwrap();
    group.bench_function("actor_candle", |b| {
        b.iter(|| sac_c.act(&obs1, true).unwrap())
    });
    let mut sac_f = FusedSac::new(sac_params(&Config::default(), 33, 132), 1).unwrap();
    let mut a = [0f32; 3];
    group.bench_function("actor_fused", |b| {
        b.iter(|| sac_f.act_into(&obs1, true, &mut a).unwrap())
    });
    let dqn_c = DqnAgent::new(dqn_params(&Config::default()), 1).unwrap();
    group.bench_function("dqn_candle", |b| b.iter(|| dqn_c.q_values(&obs2).unwrap()));
    let dqn_f = FusedDqn::new(dqn_params(&Config::default()), 1).unwrap();
    let mut q = [0f32; 10];
    group.bench_function("dqn_fused", |b| {
        b.iter(|| dqn_f.q_values_into(&obs2, &mut q).unwrap())
    });
    group.finish();
}

criterion_group!(benches, sac, dqn, inference);
criterion_main!(benches);
