//! The test stage of a learned scheme (MODEL.md §10): each UAV's tier-1 learner acts
//! deterministically (SAC: tanh(mean); DDPG: μ(o); or, with `schemes.test_tier1 =
//! "sample"`, as in training, from a stream per episode and UAV), tier 2 follows the scheme's rule
//! (greedy DQN or random orders; with `schemes.test_tier2 = "random"` random orders for every
//! scheme), and the scheme's masks apply, then, where `schemes.separation_shield` is on,
//! the separation shield ([`super::shield`]). Training (Algorithm 1)
//! lives in `crate::train`, which builds the learners this controller is given.

use super::kind::{Mask, Tier2Kind, Tier2Rule};
use super::Controller;
use crate::agents::learner::{Mode, Tier1Learner, Tier2Learner, ACTION_DIM};
use crate::config::{ShieldRule, TestTier1, TestTier2};
use crate::env::{Env, Params, PreferenceOrders, Tier1Action};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// UAV u's tier-1 action: the learner's squashed action for `obs` in `mode` (into
/// `squashed`), mapped to heading, speed and WET bit (MODEL.md §9) by `p`'s mapping.
pub fn learned_tier1(
    learner: &mut dyn Tier1Learner,
    obs: &[f32],
    mode: Mode,
    p: &Params,
    squashed: &mut [f32; ACTION_DIM],
) -> Result<Tier1Action> {
    learner.act(obs, mode, squashed)?;
    Ok(Tier1Action::from_squashed(*squashed, p.v_max, p.speed_map))
}

/// UAV u's preference order: WNs by descending Q-value of `obs` (`q`: W values of scratch).
pub fn learned_tier2(
    learner: &dyn Tier2Learner,
    obs: &[f32],
    u: usize,
    q: &mut [f32],
    prefs: &mut PreferenceOrders,
) -> Result<()> {
    learner.q_values_into(obs, q)?;
    prefs.set_by_scores(u, q);
    Ok(())
}

/// The test stage of a learned scheme.
pub struct LearnedController {
    mask: Mask,
    tier2_kind: Tier2Kind,
    /// Tier 1's mode: [`Mode::Test`], or [`Mode::Explore`] for a sampled test stage.
    tier1_mode: Mode,
    tier1: Vec<Box<dyn Tier1Learner>>,
    /// One DQN per UAV where the scheme's tier 2 is [`Tier2Kind::Dqn`].
    tier2: Vec<Box<dyn Tier2Learner>>,
    obs: Vec<f32>,
    q: Vec<f32>,
    squashed: [f32; ACTION_DIM],
    /// Whether the separation shield applies (`schemes.separation_shield`), and its output.
    shield: Option<ShieldRule>,
    replaced: Vec<Option<[f32; ACTION_DIM]>>,
    /// The stream of the random tier-2 rule (`random-wdc`).
    rng: ChaCha8Rng,
}

impl LearnedController {
    /// The controller of `mask`'s learned scheme with its learners (one DQN per UAV where
    /// its tier 2 is one, else none), its tier 1 acting as `test_tier1` says and its tier 2
    /// as `test_tier2` says (a DQN given with [`TestTier2::Random`] is not consulted).
    pub fn new(
        mask: Mask,
        tier1: Vec<Box<dyn Tier1Learner>>,
        tier2: Vec<Box<dyn Tier2Learner>>,
        test_tier1: TestTier1,
        test_tier2: TestTier2,
        shield: Option<ShieldRule>,
    ) -> Result<Self> {
        let Some(own_tier2) = mask.scheme.tier2() else {
            bail!("scheme `{}` has no learners", mask.scheme);
        };
        let tier2_kind = match test_tier2 {
            TestTier2::Learned => own_tier2,
            TestTier2::Random => Tier2Kind::Fixed(Tier2Rule::Random),
        };
        Ok(Self {
            mask,
            tier2_kind,
            tier1_mode: match test_tier1 {
                TestTier1::Mean => Mode::Test,
                TestTier1::Sample => Mode::Explore,
            },
            tier1,
            tier2,
            obs: Vec::new(),
            q: Vec::new(),
            squashed: [0.0; ACTION_DIM],
            shield,
            replaced: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
        })
    }
}

impl Controller for LearnedController {
    fn begin_episode(&mut self, _env: &Env, episode_seed: u64) -> Result<()> {
        self.rng = ChaCha8Rng::seed_from_u64(episode_seed);
        self.rng.set_stream(1);
        if self.tier1_mode == Mode::Explore {
            let mut seeds = ChaCha8Rng::seed_from_u64(episode_seed);
            seeds.set_stream(2);
            for learner in &mut self.tier1 {
                learner.reseed_exploration(seeds.random());
            }
        }
        Ok(())
    }

    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> Result<()> {
        self.obs.resize(env.tier1_obs_len(), 0.0);
        for (u, a) in actions.iter_mut().enumerate() {
            env.tier1_obs(u, &mut self.obs);
            *a = learned_tier1(
                self.tier1[u].as_mut(),
                &self.obs,
                self.tier1_mode,
                &env.p,
                &mut self.squashed,
            )
            .with_context(|| format!("UAV {}", u + 1))?;
        }
        self.mask.tier1(env, actions);
        if let Some(rule) = self.shield {
            self.replaced.resize(actions.len(), None);
            super::shield::separate(env, actions, &mut self.replaced, rule);
        }
        Ok(())
    }

    fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders) -> Result<()> {
        self.obs.resize(env.tier2_obs_len(), 0.0);
        self.q.resize(env.p.wns, 0.0);
        for u in 0..env.p.uavs {
            match self.tier2_kind {
                Tier2Kind::Dqn => {
                    env.tier2_obs(u, k, &mut self.obs);
                    learned_tier2(self.tier2[u].as_ref(), &self.obs, u, &mut self.q, prefs)
                        .with_context(|| format!("UAV {}", u + 1))?;
                }
                Tier2Kind::Fixed(rule) => rule.fill(env, u, &mut self.rng, prefs),
            }
        }
        self.mask.tier2(env, prefs);
        Ok(())
    }
}
