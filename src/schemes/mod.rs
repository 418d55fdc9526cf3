//! Schemes compose a tier-1 and a tier-2 decision maker over the environment (MODEL.md §10).
//!
//! Every scheme, learned or not, is driven through [`Controller`] during evaluation; the
//! non-learning ones live here: [`heuristics::RandomPolicy`], [`heuristics::HoverPolicy`],
//! [`greedy::GreedyPolicy`] and [`trace::TracePolicy`].

pub mod greedy;
pub mod heuristics;
pub mod kind;
pub mod learned;
pub mod trace;

use crate::env::{Env, EpisodeSummary, PreferenceOrders, SlotRecord, Tier1Action};

/// A decision maker for both tiers, queried by [`run_episode`] in the order of §11.
pub trait Controller {
    /// Called after `env.reset(episode_seed)`.
    fn begin_episode(&mut self, _env: &Env, _episode_seed: u64) {}
    /// Tier-1 actions for the current slot.
    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]);
    /// Tier-2 preference orders for sub-slot `k` (1-based) of the current slot.
    fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders);
}

/// The environment seed of episode `episode` (1-based) of a run started with `seed`:
/// `seed + episode − 1`, so `--seed S --episodes 1` with S = that value replays it alone.
pub fn episode_seed(seed: u64, episode: usize) -> u64 {
    seed.wrapping_add(episode as u64 - 1)
}

/// Plays one episode; `on_slot` sees every closed slot's record.
pub fn run_episode<C: Controller + ?Sized>(
    env: &mut Env,
    ctl: &mut C,
    episode_seed: u64,
    mut on_slot: impl FnMut(&Env, &SlotRecord),
) -> EpisodeSummary {
    env.reset(episode_seed);
    ctl.begin_episode(env, episode_seed);
    let mut actions = vec![Tier1Action::default(); env.p.uavs];
    let mut prefs = PreferenceOrders::new(env.p.uavs, env.p.wns);
    while !env.done() {
        ctl.tier1(env, &mut actions);
        env.begin_slot(&actions);
        for k in 1..=env.p.subslots {
            ctl.tier2(env, k, &mut prefs);
            env.subslot(&prefs);
        }
        env.end_slot();
        on_slot(env, env.record());
    }
    env.summary()
}

/// Preference by SINR: WNs in descending channel gain from UAV u (without interference,
/// SINR is increasing in the gain).
pub fn prefer_by_gain(env: &Env, u: usize, prefs: &mut PreferenceOrders) {
    prefs.set_by_scores(u, env.gains(u));
}
