//! n-step returns for the continuous replay ([`NStep`]): each step is held back until the
//! n − 1 rewards after it are known, then stored as one transition
//! (s_t, o_t, a_t, Σ_{i<n} γ^i r_{t+i}, s_{t+n}, o_{t+n}, d_{t+n−1}), whose target then
//! bootstraps with γ^n ([`NStep::bootstrap_discount`]). At a terminal step the held-back
//! steps are stored with the rewards up to the end and `done`, so no bootstrap is needed.
//! n = 1 stores every transition as it comes (the one-step target, MODEL.md §9). As in
//! Rainbow and D4PG, the off-policy n-step return is not corrected for the behaviour policy.

use anyhow::bail;
use std::collections::VecDeque;

use super::{ContinuousReplay, ContinuousTransition};
use crate::agents::Result;

/// A step whose n-step return is not complete yet.
#[derive(Debug, Clone, Default)]
struct Held {
    state: Vec<f32>,
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: f64,
    demo: bool,
}

/// One UAV's n-step accumulator in front of its [`ContinuousReplay`].
#[derive(Debug, Clone)]
pub struct NStep {
    n: usize,
    gamma: f64,
    held: VecDeque<Held>,
    /// Emptied steps kept for reuse.
    spare: Vec<Held>,
}

impl NStep {
    /// An accumulator of `n` ≥ 1 steps with discount `gamma`.
    pub fn new(n: usize, gamma: f64) -> Result<Self> {
        if n == 0 {
            bail!("n-step returns need n >= 1");
        }
        Ok(Self {
            n,
            gamma,
            held: VecDeque::with_capacity(n),
            spare: Vec::new(),
        })
    }

    /// γ^n, the discount of the stored transitions' bootstrap term, as n products (γ
    /// itself for n = 1; `powi` may round differently where it is constant-folded).
    pub fn bootstrap_discount(n: usize, gamma: f64) -> f64 {
        (0..n).fold(1.0, |d, _| d * gamma)
    }

    /// Steps held back (0 after a terminal step).
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Adds step `t` and stores in `replay` every transition whose n-step return is now
    /// known (the sum is taken in f64 and stored as f32).
    pub fn push(
        &mut self,
        t: ContinuousTransition<'_>,
        replay: &mut ContinuousReplay,
    ) -> Result<()> {
        if self.n == 1 {
            return replay.push(t);
        }
        let mut h = self.spare.pop().unwrap_or_default();
        for (dst, src) in [
            (&mut h.state, t.state),
            (&mut h.obs, t.obs),
            (&mut h.action, t.action),
        ] {
            dst.clear();
            dst.extend_from_slice(src);
        }
        h.reward = f64::from(t.reward);
        h.demo = t.demo;
        self.held.push_back(h);
        if self.held.len() == self.n {
            self.store_oldest(&t, t.done, replay)?;
        }
        if t.done {
            while !self.held.is_empty() {
                self.store_oldest(&t, true, replay)?;
            }
        }
        Ok(())
    }

    /// Stores the oldest held step with the discounted sum of the held rewards and `t`'s
    /// next state.
    fn store_oldest(
        &mut self,
        t: &ContinuousTransition<'_>,
        done: bool,
        replay: &mut ContinuousReplay,
    ) -> Result<()> {
        let mut ret = 0.0;
        let mut discount = 1.0;
        for h in &self.held {
            ret += discount * h.reward;
            discount *= self.gamma;
        }
        let h = self.held.pop_front().expect("a held step");
        let stored = replay.push(ContinuousTransition {
            state: &h.state,
            obs: &h.obs,
            action: &h.action,
            reward: ret as f32,
            next_state: t.next_state,
            next_obs: t.next_obs,
            done,
            demo: h.demo,
        });
        self.spare.push(h);
        stored
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(i: usize, done: bool) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>, bool) {
        let v = i as f32;
        (vec![v], vec![10.0 + v], vec![20.0 + v], vec![v + 1.0], done)
    }

    /// Rewards 1, 2, 4, 8 over a 4-step episode, n = 3, γ = 0.5:
    /// t=0: 1 + 0.5·2 + 0.25·4 = 3, next s_3, not done;
    /// t=1: 2 + 0.5·4 + 0.25·8 = 6, next s_4, done (the episode's last step);
    /// t=2: 4 + 0.5·8 = 8, done; t=3: 8, done. Step 1 alone is a demonstration.
    #[test]
    fn three_step_returns_by_hand() {
        let mut replay = ContinuousReplay::new(16, 1, 1, 1).unwrap();
        let mut acc = NStep::new(3, 0.5).unwrap();
        let rewards = [1.0, 2.0, 4.0, 8.0];
        let mut stored_after = Vec::new();
        for (i, r) in rewards.iter().enumerate() {
            let (s, o, a, s1, d) = step(i, i == 3);
            let o1 = vec![s1[0] + 10.0];
            acc.push(
                ContinuousTransition {
                    state: &s,
                    obs: &o,
                    action: &a,
                    reward: *r,
                    next_state: &s1,
                    next_obs: &o1,
                    done: d,
                    demo: i == 1,
                },
                &mut replay,
            )
            .unwrap();
            stored_after.push(replay.len());
        }
        assert_eq!(stored_after, vec![0, 0, 1, 4]);
        assert_eq!(acc.held(), 0);
        let b = replay.gather(&[0, 1, 2, 3]).unwrap();
        let col = |t: &candle_core::Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(col(&b.state), vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(col(&b.obs), vec![10.0, 11.0, 12.0, 13.0]);
        assert_eq!(col(&b.action), vec![20.0, 21.0, 22.0, 23.0]);
        assert_eq!(col(&b.reward), vec![3.0, 6.0, 8.0, 8.0]);
        assert_eq!(col(&b.next_state), vec![3.0, 4.0, 4.0, 4.0]);
        assert_eq!(col(&b.next_obs), vec![13.0, 14.0, 14.0, 14.0]);
        assert_eq!(col(&b.done), vec![0.0, 1.0, 1.0, 1.0]);
        // the flag is the held step's own (its action's), not that of the step closing it
        assert_eq!(col(b.demo.as_ref().unwrap()), vec![0.0, 1.0, 0.0, 0.0]);
        assert_eq!(NStep::bootstrap_discount(3, 0.5), 0.125);
    }

    /// n = 1 stores each step at once with its own reward, as the plain replay does.
    #[test]
    fn one_step_is_the_plain_replay() {
        let mut replay = ContinuousReplay::new(4, 1, 1, 1).unwrap();
        let mut acc = NStep::new(1, 0.9).unwrap();
        let (s, o, a, s1, _) = step(0, false);
        let t = ContinuousTransition {
            state: &s,
            obs: &o,
            action: &a,
            reward: 0.1,
            next_state: &s1,
            next_obs: &s1,
            done: false,
            demo: false,
        };
        acc.push(t, &mut replay).unwrap();
        assert_eq!(replay.len(), 1);
        let b = replay.gather(&[0]).unwrap();
        assert_eq!(
            b.reward.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            vec![0.1f32]
        );
        assert_eq!(NStep::bootstrap_discount(1, 0.9), 0.9);
        assert!(NStep::new(0, 0.9).is_err());
    }
}
