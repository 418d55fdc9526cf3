//! The `random` floor and the `hover` reference (MODEL.md §10).

use super::{prefer_by_gain, Controller};
use crate::env::{Env, PreferenceOrders, Tier1Action};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniform heading in [0, 2π), speed in [0, V_max], fair WET bit; random preference orders.
#[derive(Debug, Clone)]
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    pub fn new() -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Default for RandomPolicy {
    fn default() -> Self {
        Self::new()
    }
}

impl Controller for RandomPolicy {
    fn begin_episode(&mut self, _env: &Env, episode_seed: u64) -> anyhow::Result<()> {
        // Its own stream, independent of the environment's draws for the same seed.
        self.rng = ChaCha8Rng::seed_from_u64(episode_seed);
        self.rng.set_stream(1);
        Ok(())
    }

    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> anyhow::Result<()> {
        for a in actions.iter_mut() {
            *a = Tier1Action {
                heading: self.rng.random::<f64>() * std::f64::consts::TAU,
                speed: self.rng.random::<f64>() * env.p.v_max,
                wet: self.rng.random::<bool>(),
            };
        }
        Ok(())
    }

    fn tier2(&mut self, env: &Env, _k: usize, prefs: &mut PreferenceOrders) -> anyhow::Result<()> {
        for u in 0..env.p.uavs {
            prefs.set_random(u, &mut self.rng);
        }
        Ok(())
    }
}

/// Every UAV stays where it starts with WET on; tier-2 prefers the highest SINR.
#[derive(Debug, Clone, Default)]
pub struct HoverPolicy;

impl Controller for HoverPolicy {
    fn tier1(&mut self, _env: &Env, actions: &mut [Tier1Action]) -> anyhow::Result<()> {
        actions.fill(Tier1Action {
            heading: 0.0,
            speed: 0.0,
            wet: true,
        });
        Ok(())
    }

    fn tier2(&mut self, env: &Env, _k: usize, prefs: &mut PreferenceOrders) -> anyhow::Result<()> {
        for u in 0..env.p.uavs {
            prefer_by_gain(env, u, prefs);
        }
        Ok(())
    }
}
