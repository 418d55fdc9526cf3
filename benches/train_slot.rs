//! `train_slot`: one training slot at configs/paper.toml (4 UAVs, 10 WNs): the tier-1 and
//! tier-2 inference, the environment step, and 4 SAC + 4 DQN updates sampled from full
//! replay memories (filled with random transitions so every update runs).

use criterion::{criterion_group, criterion_main, Criterion};
use mahdrl::config::Config;
use mahdrl::schemes::kind::{Mask, Scheme};
use mahdrl::schemes::learned::Trainer;
use std::time::Duration;

fn train_slot(c: &mut Criterion) {
    mahdrl::parallel::init(None);
    let cfg = Config::default();
    let mut trainer =
        Trainer::new(&cfg, Mask::new(Scheme::Mahdrl, None), 2000, 1).expect("trainer");
    trainer.fill_replay_with_noise(7).expect("fill replay");
    trainer.begin_episode();
    let mut group = c.benchmark_group("train_slot");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(20));
    group.bench_function("paper_u4_w10_candle", |b| {
        b.iter(|| {
            if trainer.episode_over() {
                trainer.finish_episode();
                trainer.begin_episode();
            }
            trainer.train_slot().expect("slot");
        })
    });
    group.finish();
}

criterion_group!(benches, train_slot);
criterion_main!(benches);
