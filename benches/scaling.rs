//! `train_slot` at U ∈ {1, 2, 4, 8, 16, 30} UAVs with W = 2U WNs (the paper's scalability
//! setting), paper networks and batch. Throughput is reported in FLOP/s of useful work
//! (`agents::flops`: U SAC + U DQN updates per slot). The replay memories hold 256
//! transitions (filled with noise); both backends are measured at every size: an update's cost does not depend on the memory size, and
//! 131 072 transitions of a 30-UAV central state would need ≈ 170 GB.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mahdrl::agents::flops;
use mahdrl::config::{Backend, Config};
use mahdrl::env::observe;
use mahdrl::schemes::kind::{Mask, Scheme};
use mahdrl::train::{fill_replay_with_noise, Trainer};
use std::time::Duration;

fn scaling(c: &mut Criterion) {
    mahdrl::parallel::init(None);
    let mut group = c.benchmark_group("train_slot_scaling");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    let backends = [(Backend::Fused, "fused"), (Backend::Candle, "candle")];
    for (uavs, &(backend, name)) in [1usize, 2, 4, 8, 16, 30]
        .iter()
        .flat_map(|&u| backends.iter().map(move |b| (u, b)))
    {
        let mut cfg = Config::default();
        cfg.train.backend = backend;
        cfg.scenario.uavs = uavs;
        cfg.scenario.wns = 2 * uavs;
        cfg.sac.buffer = 256;
        cfg.dqn.buffer = 256;
        let w = cfg.scenario.wns;
        let obs = observe::tier1_len(w);
        let per_uav = flops::sac_update(obs, uavs * obs, 3, &cfg.sac.hidden, cfg.sac.batch)
            + flops::dqn_update(observe::tier2_len(w), w, &cfg.dqn.hidden, cfg.dqn.batch);
        group.throughput(Throughput::Elements((uavs as f64 * per_uav) as u64));
        let mut trainer =
            Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 2000, 1).expect("trainer");
        fill_replay_with_noise(&mut trainer, 7).expect("fill replay");
        trainer.begin_episode();
        group.bench_function(format!("{name}_u{uavs}_w{w}"), |b| {
            b.iter(|| {
                if trainer.episode_over() {
                    trainer.finish_episode();
                    trainer.begin_episode();
                }
                trainer.train_slot().expect("slot");
            })
        });
    }
    group.finish();
}

criterion_group!(benches, scaling);
criterion_main!(benches);
