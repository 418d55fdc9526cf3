//! `train_slot`: one training slot at configs/paper.toml (4 UAVs, 10 WNs): the tier-1 and
//! tier-2 inference, the environment step, and 4 SAC + 4 DQN updates sampled from full
//! replay memories (filled with random transitions so every update runs), for both
//! training backends side by side.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mahdrl::agents::flops;
use mahdrl::config::{Backend, Config};
use mahdrl::env::observe;
use mahdrl::schemes::kind::{Mask, Scheme};
use mahdrl::train::{fill_replay_with_noise, Trainer};
use std::time::Duration;

fn train_slot(c: &mut Criterion) {
    mahdrl::parallel::init(None);
    let mut group = c.benchmark_group("train_slot");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(15));
    for (backend, name) in [(Backend::Fused, "fused"), (Backend::Candle, "candle")] {
        let mut cfg = Config::default();
        cfg.train.backend = backend;
        let (u, w) = (cfg.scenario.uavs, cfg.scenario.wns);
        let obs = observe::tier1_len(w);
        let per_uav = flops::sac_update(obs, u * obs, 3, &cfg.sac.hidden, cfg.sac.batch)
            + flops::dqn_update(observe::tier2_len(w), w, &cfg.dqn.hidden, cfg.dqn.batch);
        group.throughput(Throughput::Elements((u as f64 * per_uav) as u64));
        let mut trainer =
            Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 2000, 1).expect("trainer");
        fill_replay_with_noise(&mut trainer, 7).expect("fill replay");
        trainer.begin_episode();
        group.bench_function(format!("paper_u4_w10_{name}"), |b| {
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

criterion_group!(benches, train_slot);
criterion_main!(benches);
