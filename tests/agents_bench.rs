//! Hand-run micro-measurement of update costs at paper scale (MODEL.md §9):
//! `cargo test --release --test agents_bench -- --ignored --nocapture`.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the formulas

use std::time::Instant;

use mahdrl::agents::ddpg::{DdpgAgent, DdpgParams};
use mahdrl::agents::dqn::{DqnAgent, DqnParams};
use mahdrl::agents::replay::{ContinuousReplay, ContinuousTransition, DqnReplay};
use mahdrl::agents::sac::{SacAgent, SacParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn time<F: FnMut()>(label: &str, reps: usize, mut f: F) {
    for _ in 0..3 {
        f();
    }
    let mut ts: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mean = ts.iter().sum::<f64>() / reps as f64;
    println!(
        "{label:<44} median {:8.3} ms   mean {mean:8.3} ms   min {:8.3} ms",
        ts[reps / 2],
        ts[0]
    );
}

#[test]
#[ignore]
fn update_times_at_paper_scale() {
    let mut r = ChaCha8Rng::seed_from_u64(0);
    let (o, s) = (33, 132);
    let mut buf = ContinuousReplay::new(4096, s, o, 3).unwrap();
    for _ in 0..4096 {
        let v = |r: &mut ChaCha8Rng, n| -> Vec<f32> {
            (0..n).map(|_| r.random_range(-1.0..1.0)).collect()
        };
        let (st, ob, ac, ns, no) = (
            v(&mut r, s),
            v(&mut r, o),
            v(&mut r, 3),
            v(&mut r, s),
            v(&mut r, o),
        );
        buf.push(ContinuousTransition {
            state: &st,
            obs: &ob,
            action: &ac,
            reward: r.random_range(-1.0..1.0),
            next_state: &ns,
            next_obs: &no,
            done: false,
        })
        .unwrap();
    }
    let mut sac = SacAgent::new(SacParams::paper(o, s), 1).unwrap();
    let batch = buf.sample(128, &mut r).unwrap();
    println!(
        "threads: candle/gemm default (RAYON_NUM_THREADS={:?})",
        std::env::var("RAYON_NUM_THREADS").ok()
    );
    time("replay sample (S132/O33, B128)", 50, || {
        buf.sample(128, &mut r).unwrap();
    });
    time("SAC update (o33 s132 h256x3 B128)", 30, || {
        sac.update(&batch).unwrap();
    });
    let obs = vec![0.1f32; o];
    time("SAC act (batch-1, stochastic)", 200, || {
        sac.act(&obs, false).unwrap();
    });

    let mut ddpg = DdpgAgent::new(DdpgParams::paper(o, s), 1).unwrap();
    time("DDPG update (o33 s132 h256x3 B128)", 30, || {
        ddpg.update(&batch).unwrap();
    });

    let mut dbuf = DqnReplay::new(4096, 13).unwrap();
    for _ in 0..4096 {
        let ob: Vec<f32> = (0..13).map(|_| r.random_range(0.0..1.0)).collect();
        dbuf.push(
            &ob,
            r.random_range(0..10),
            r.random_range(0.0..1.0),
            &ob,
            false,
        )
        .unwrap();
    }
    let mut dqn = DqnAgent::new(DqnParams::paper(13, 10), 1).unwrap();
    let db = dbuf.sample(128, &mut r).unwrap();
    time("DQN update (o13 a10 h256x3 B128)", 50, || {
        dqn.update(&db).unwrap();
    });
    let ob = vec![0.5f32; 13];
    time("DQN q_values (batch-1)", 500, || {
        dqn.q_values(&ob).unwrap();
    });
}
