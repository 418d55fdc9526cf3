//! Schemes compose a tier-1 and a tier-2 decision maker over the environment (MODEL.md §10).
//!
//! [`kind`] is the scheme table: per scheme, who decides each tier, its configuration
//! change, masks, sweep and needs, and the factory of the controllers that need no
//! training ([`heuristics::RandomPolicy`], [`heuristics::HoverPolicy`],
//! [`greedy::GreedyPolicy`], [`trace::TracePolicy`]). Every slot, in training, evaluation
//! and simulation, is played by [`play_slot`] through a [`Controller`]; [`learned`] is the
//! test stage of a trained scheme, `crate::train` its training.

pub mod greedy;
pub mod heuristics;
pub mod kind;
pub mod learned;
pub mod ordered;
pub mod shield;
pub mod trace;

use crate::config::Config;
use crate::env::{Env, EpisodeSummary, PreferenceOrders, SlotRecord, Tier1Action};
use crate::output::EpisodeRows;
use anyhow::{Context, Result};

/// A decision maker for both tiers, queried by [`play_slot`] in the order of §11.
pub trait Controller {
    /// Called after `env.reset(episode_seed)`.
    fn begin_episode(&mut self, _env: &Env, _episode_seed: u64) -> Result<()> {
        Ok(())
    }
    /// Tier-1 actions for the current slot.
    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> Result<()>;
    /// Tier-2 preference orders for sub-slot `k` (1-based) of the current slot.
    fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders) -> Result<()>;
    /// Called once sub-slot `k` has been played (the trainer collects its associations).
    fn after_subslot(&mut self, _env: &Env, _k: usize) -> Result<()> {
        Ok(())
    }
    /// Called once the slot has closed (the trainer stores transitions and learns).
    fn after_slot(&mut self, _env: &Env) -> Result<()> {
        Ok(())
    }
}

/// One slot in the order of MODEL.md §11: tier 1, the slot's start, then for each
/// sub-slot k = 1..K tier 2 and the sub-slot, then the slot's end; the controller's hooks
/// run after each sub-slot and after the slot. Training, evaluation and simulation all
/// play their slots here.
pub fn play_slot<C: Controller + ?Sized>(
    env: &mut Env,
    ctl: &mut C,
    actions: &mut [Tier1Action],
    prefs: &mut PreferenceOrders,
) -> Result<()> {
    let t = env.slot();
    ctl.tier1(env, actions)
        .with_context(|| format!("slot {t}, tier 1"))?;
    env.begin_slot(actions);
    for k in 1..=env.p.subslots {
        ctl.tier2(env, k, prefs)
            .with_context(|| format!("slot {t}, sub-slot {k}, tier 2"))?;
        env.subslot(prefs);
        ctl.after_subslot(env, k)?;
    }
    env.end_slot();
    ctl.after_slot(env)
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
) -> Result<EpisodeSummary> {
    env.reset(episode_seed);
    ctl.begin_episode(env, episode_seed)?;
    let mut actions = vec![Tier1Action::default(); env.p.uavs];
    let mut prefs = PreferenceOrders::new(env.p.uavs, env.p.wns);
    while !env.done() {
        play_slot(env, ctl, &mut actions, &mut prefs)?;
        on_slot(env, env.record());
    }
    Ok(env.summary())
}

/// One played episode: its summary and, when recording, its formatted rows.
pub struct PlayedEpisode {
    pub episode: usize,
    pub seed: u64,
    pub summary: EpisodeSummary,
    pub rows: Option<EpisodeRows>,
}

/// Plays episodes `1..=episodes` (seeds `episode_seed(seed, e)`) on the worker threads
/// (`--threads`), each worker with its own environment and controller from `make`, and
/// hands them to `on_played` on the calling thread in episode order, as they finish
/// ([`ordered::run_ordered`]): at most [`EPISODES_IN_FLIGHT_PER_THREAD`] × threads episodes
/// are held at once. Returns the summaries in episode order. Episodes are independent, so
/// nothing depends on the thread count.
pub fn play_episodes<F>(
    cfg: &Config,
    make: F,
    scheme: &str,
    episodes: usize,
    seed: u64,
    record: bool,
    mut on_played: impl FnMut(PlayedEpisode) -> Result<()>,
) -> Result<Vec<EpisodeSummary>>
where
    F: Fn() -> Result<Box<dyn EvalController>> + Sync,
{
    let workers = rayon::current_num_threads().min(episodes).max(1);
    let mut summaries = Vec::with_capacity(episodes);
    ordered::run_ordered(
        episodes,
        workers,
        EPISODES_IN_FLIGHT_PER_THREAD * workers,
        || make().map(|ctl| (Env::new(cfg), ctl)),
        |(env, ctl), e| {
            let s = episode_seed(seed, e);
            let mut rows = record.then(EpisodeRows::new);
            let mut io: Result<()> = Ok(());
            let summary = run_episode(env, ctl.as_mut(), s, |_, rec| {
                if let (Some(r), true) = (rows.as_mut(), io.is_ok()) {
                    io = r.write_slot(scheme, e, rec);
                }
            })
            .with_context(|| format!("{scheme}: episode {e} (seed {s})"))?;
            io?;
            if let Some(r) = rows.as_mut() {
                r.write_episode(scheme, s, e, &summary)?;
            }
            Ok(PlayedEpisode {
                episode: e,
                seed: s,
                summary,
                rows,
            })
        },
        |_, played| {
            summaries.push(played.summary);
            on_played(played)
        },
    )?;
    Ok(summaries)
}

/// Episodes in flight (being played or waiting to be written) per worker thread.
pub const EPISODES_IN_FLIGHT_PER_THREAD: usize = 2;

/// What [`play_episodes`] runs on its workers.
pub trait EvalController: Controller + Send {}
impl<T: Controller + Send> EvalController for T {}

/// Preference by SINR: WNs in descending channel gain from UAV u (without interference,
/// SINR is increasing in the gain).
pub fn prefer_by_gain(env: &Env, u: usize, prefs: &mut PreferenceOrders) {
    prefs.set_by_scores(u, env.gains(u));
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::bail;

    fn tiny() -> Config {
        let sets: Vec<String> = [
            "scenario.uavs=2",
            "scenario.wns=4",
            "scenario.slots=2",
            "scenario.subslots=2",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        Config::load(None, &sets).unwrap()
    }

    /// Hover with every call logged as (hook, env.slot(), k); tier 2 fails at `fail_at`.
    struct Logger {
        log: Vec<(&'static str, usize, usize)>,
        fail_at: Option<(usize, usize)>,
    }

    impl Controller for Logger {
        fn begin_episode(&mut self, env: &Env, _episode_seed: u64) -> Result<()> {
            self.log.push(("begin_episode", env.slot(), 0));
            Ok(())
        }
        fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> Result<()> {
            self.log.push(("tier1", env.slot(), 0));
            heuristics::HoverPolicy.tier1(env, actions)
        }
        fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders) -> Result<()> {
            self.log.push(("tier2", env.slot(), k));
            if self.fail_at == Some((env.slot(), k)) {
                bail!("no Q-values");
            }
            heuristics::HoverPolicy.tier2(env, k, prefs)
        }
        fn after_subslot(&mut self, env: &Env, k: usize) -> Result<()> {
            self.log.push(("after_subslot", env.slot(), k));
            Ok(())
        }
        fn after_slot(&mut self, env: &Env) -> Result<()> {
            // the closed slot's record is there; env.slot() has moved on
            self.log.push(("after_slot", env.record().slot, 0));
            Ok(())
        }
    }

    #[test]
    fn play_slot_calls_the_hooks_in_the_order_of_section_11() {
        let mut env = Env::new(&tiny());
        let mut ctl = Logger {
            log: Vec::new(),
            fail_at: None,
        };
        let mut slots = Vec::new();
        run_episode(&mut env, &mut ctl, 3, |_, rec| slots.push(rec.slot)).unwrap();
        let slot = |t| {
            [
                ("tier1", t, 0),
                ("tier2", t, 1),
                ("after_subslot", t, 1),
                ("tier2", t, 2),
                ("after_subslot", t, 2),
                ("after_slot", t, 0),
            ]
        };
        let mut want = vec![("begin_episode", 1, 0)];
        want.extend(slot(1));
        want.extend(slot(2));
        assert_eq!(ctl.log, want);
        assert_eq!(slots, [1, 2]);
    }

    #[test]
    fn a_failing_controller_stops_the_episode_naming_slot_and_subslot() {
        let cfg = tiny();
        let mut env = Env::new(&cfg);
        let mut ctl = Logger {
            log: Vec::new(),
            fail_at: Some((2, 1)),
        };
        let err = run_episode(&mut env, &mut ctl, 3, |_, _| {}).unwrap_err();
        assert_eq!(
            format!("{err:#}"),
            "slot 2, sub-slot 1, tier 2: no Q-values"
        );
        assert_eq!(ctl.log.last(), Some(&("tier2", 2, 1)));
        // play_episodes adds the scheme and the episode
        let make = || -> Result<Box<dyn EvalController>> {
            Ok(Box::new(Logger {
                log: Vec::new(),
                fail_at: Some((1, 2)),
            }))
        };
        let err = play_episodes(&cfg, make, "logger", 1, 5, false, |_| Ok(())).unwrap_err();
        assert_eq!(
            format!("{err:#}"),
            "logger: episode 1 (seed 5): slot 1, sub-slot 2, tier 2: no Q-values"
        );
    }
}
