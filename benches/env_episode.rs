//! One full episode (T = 300 slots) at the paper configuration (`Config::default()`: U = 4,
//! W = 10, K = 4) driven by the `random` policy, recording off. Throughput is reported in
//! slots per second (target ≥ 100 000 slots/s, i.e. ≤ 3 ms per episode).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mahdrl::config::Config;
use mahdrl::env::Env;
use mahdrl::schemes::heuristics::RandomPolicy;
use mahdrl::schemes::run_episode;

fn env_episode(c: &mut Criterion) {
    let config = Config::default();
    config.validate().expect("default config is valid");
    let mut env = Env::new(&config);
    let mut policy = RandomPolicy::new();
    let mut group = c.benchmark_group("env_episode");
    group.throughput(Throughput::Elements(config.scenario.slots as u64));
    let mut seed = 0u64;
    group.bench_function("paper_random_300_slots", |b| {
        b.iter(|| {
            seed = seed.wrapping_add(1);
            let summary =
                run_episode(&mut env, &mut policy, black_box(seed), |_, _| {}).expect("episode");
            black_box(summary)
        })
    });
    group.finish();
}

criterion_group!(benches, env_episode);
criterion_main!(benches);
