//! The continuous-action replay of SAC and DDPG ([`ContinuousReplay`]): state `[S]`, obs
//! `[O]`, action `[A]`, reward, next_state `[S]`, next_obs `[O]`, done, and whether the
//! action is a demonstration's (`train.warm_up_policy = "greedy"`; read by `sac.bc_weight`);
//! its batches as tensors ([`ContinuousBatch`]) or slices ([`ContinuousSlices`]), and its
//! checkpoint.

use anyhow::bail;
use candle_core::Tensor;
use rand::Rng;

use super::{
    check_dim, check_indices, check_rows, draw_indices, gather_rows, rows_tensor, write_row, Ring,
};
use crate::agents::ckpt::{Checkpoint, TensorFile};
use crate::agents::{Result, DEVICE};

/// One continuous-action transition (borrowed).
#[derive(Debug, Clone, Copy)]
pub struct ContinuousTransition<'a> {
    pub state: &'a [f32],
    pub obs: &'a [f32],
    pub action: &'a [f32],
    pub reward: f32,
    pub next_state: &'a [f32],
    pub next_obs: &'a [f32],
    pub done: bool,
    /// The action is a demonstrator's, not the learner's own.
    pub demo: bool,
}

/// A sampled batch: `state [B,S]`, `obs [B,O]`, `action [B,A]`, `reward [B,1]`,
/// `next_state [B,S]`, `next_obs [B,O]`, `done [B,1]` (1.0 = terminal), all f32, and
/// `demo [B,1]` (1.0 = a demonstration's action; `None`: no row is).
#[derive(Debug, Clone)]
pub struct ContinuousBatch {
    pub state: Tensor,
    pub obs: Tensor,
    pub action: Tensor,
    pub reward: Tensor,
    pub next_state: Tensor,
    pub next_obs: Tensor,
    pub done: Tensor,
    pub demo: Option<Tensor>,
}

pub type SacBatch = ContinuousBatch;
pub type SacReplay = ContinuousReplay;

impl ContinuousBatch {
    /// Builds a batch from row-major slices (`b` rows each); handy for tests and callers
    /// that assemble batches themselves.
    #[allow(clippy::too_many_arguments)]
    pub fn from_slices(
        b: usize,
        state: &[f32],
        obs: &[f32],
        action: &[f32],
        reward: &[f32],
        next_state: &[f32],
        next_obs: &[f32],
        done: &[f32],
    ) -> Result<Self> {
        let t = |v: &[f32]| -> Result<Tensor> {
            if b == 0 || v.len() % b != 0 {
                bail!(
                    "batch field of length {} does not split into {b} rows",
                    v.len()
                );
            }
            Ok(Tensor::from_slice(v, (b, v.len() / b), &DEVICE)?)
        };
        Ok(Self {
            state: t(state)?,
            obs: t(obs)?,
            action: t(action)?,
            reward: t(reward)?,
            next_state: t(next_state)?,
            next_obs: t(next_obs)?,
            done: t(done)?,
            demo: None,
        })
    }

    /// The same batch with the demonstration flags `demo` (`b` values, 1.0 / 0.0; empty:
    /// no row is a demonstration's).
    pub fn with_demo(mut self, demo: &[f32]) -> Result<Self> {
        self.demo = match demo.len() {
            0 => None,
            n if n == self.len() => Some(Tensor::from_slice(demo, (n, 1), &DEVICE)?),
            n => bail!("{n} demonstration flags for a batch of {} rows", self.len()),
        };
        Ok(self)
    }

    pub fn len(&self) -> usize {
        self.reward.dims()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Ring buffer of continuous-action transitions.
#[derive(Debug, Clone)]
pub struct ContinuousReplay {
    ring: Ring,
    state_dim: usize,
    obs_dim: usize,
    act_dim: usize,
    state: Vec<f32>,
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    next_state: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
    demo: Vec<f32>,
    scratch: Vec<Vec<f32>>,
    idx: Vec<usize>,
}

impl ContinuousReplay {
    pub fn new(capacity: usize, state_dim: usize, obs_dim: usize, act_dim: usize) -> Result<Self> {
        Ok(Self {
            ring: Ring::new(capacity)?,
            state_dim,
            obs_dim,
            act_dim,
            state: Vec::new(),
            obs: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            next_state: Vec::new(),
            next_obs: Vec::new(),
            done: Vec::new(),
            demo: Vec::new(),
            scratch: vec![Vec::new(); 8],
            idx: Vec::new(),
        })
    }

    pub fn capacity(&self) -> usize {
        self.ring.capacity
    }

    pub fn len(&self) -> usize {
        self.ring.len
    }

    pub fn is_empty(&self) -> bool {
        self.ring.len == 0
    }

    /// Slot that the next push writes.
    pub fn position(&self) -> usize {
        self.ring.pos
    }

    pub fn dims(&self) -> (usize, usize, usize) {
        (self.state_dim, self.obs_dim, self.act_dim)
    }

    /// Appends a transition, overwriting the oldest one when full.
    pub fn push(&mut self, t: ContinuousTransition<'_>) -> Result<()> {
        check_dim("state", t.state.len(), self.state_dim)?;
        check_dim("obs", t.obs.len(), self.obs_dim)?;
        check_dim("action", t.action.len(), self.act_dim)?;
        check_dim("next_state", t.next_state.len(), self.state_dim)?;
        check_dim("next_obs", t.next_obs.len(), self.obs_dim)?;
        let (slot, app) = self.ring.next_slot();
        write_row(&mut self.state, self.state_dim, slot, app, t.state);
        write_row(&mut self.obs, self.obs_dim, slot, app, t.obs);
        write_row(&mut self.action, self.act_dim, slot, app, t.action);
        write_row(&mut self.reward, 1, slot, app, &[t.reward]);
        write_row(
            &mut self.next_state,
            self.state_dim,
            slot,
            app,
            t.next_state,
        );
        write_row(&mut self.next_obs, self.obs_dim, slot, app, t.next_obs);
        write_row(
            &mut self.done,
            1,
            slot,
            app,
            &[if t.done { 1.0 } else { 0.0 }],
        );
        write_row(
            &mut self.demo,
            1,
            slot,
            app,
            &[if t.demo { 1.0 } else { 0.0 }],
        );
        self.ring.advance();
        Ok(())
    }

    /// `batch` rows drawn uniformly with replacement.
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        batch: usize,
        rng: &mut R,
    ) -> Result<ContinuousBatch> {
        let mut idx = std::mem::take(&mut self.idx);
        draw_indices(self.ring.len, batch, rng, &mut idx)?;
        let out = self.gather(&idx);
        self.idx = idx;
        out
    }

    /// `batch` rows drawn like [`ContinuousReplay::sample`] (same RNG use, same rows),
    /// gathered into the reused scratch memory and lent out as slices: no tensor and no
    /// allocation once the scratch has grown to the batch size.
    pub fn sample_slices<R: Rng + ?Sized>(
        &mut self,
        batch: usize,
        rng: &mut R,
    ) -> Result<ContinuousSlices<'_>> {
        self.sample_slices_scaled(batch, rng, 1.0)
    }

    /// [`Self::sample_slices`] with every reward of the batch multiplied by `reward_factor`
    /// (`agents::reward_norm`); the stored rewards are left as they are.
    pub fn sample_slices_scaled<R: Rng + ?Sized>(
        &mut self,
        batch: usize,
        rng: &mut R,
        reward_factor: f32,
    ) -> Result<ContinuousSlices<'_>> {
        let mut idx = std::mem::take(&mut self.idx);
        draw_indices(self.ring.len, batch, rng, &mut idx)?;
        let filled = self.fill_scratch(&idx);
        self.idx = idx;
        filled?;
        if reward_factor != 1.0 {
            self.scratch[3].iter_mut().for_each(|r| *r *= reward_factor);
        }
        Ok(self.scratch_slices())
    }

    /// Copies the rows at storage slots `idx` into the scratch memory, one field each.
    fn fill_scratch(&mut self, idx: &[usize]) -> Result<()> {
        check_indices(idx, self.ring.len)?;
        let (sd, od, ad) = (self.state_dim, self.obs_dim, self.act_dim);
        let cols: [(&[f32], usize); 8] = [
            (&self.state, sd),
            (&self.obs, od),
            (&self.action, ad),
            (&self.reward, 1),
            (&self.next_state, sd),
            (&self.next_obs, od),
            (&self.done, 1),
            (&self.demo, 1),
        ];
        for ((col, dim), scratch) in cols.into_iter().zip(self.scratch.iter_mut()) {
            gather_rows(col, dim, idx, scratch);
        }
        Ok(())
    }

    fn scratch_slices(&self) -> ContinuousSlices<'_> {
        let s = &self.scratch;
        ContinuousSlices {
            state: &s[0],
            obs: &s[1],
            action: &s[2],
            reward: &s[3],
            next_state: &s[4],
            next_obs: &s[5],
            done: &s[6],
            demo: &s[7],
        }
    }

    /// The rows at storage slots `idx` (slot `i` holds the `i`-th push modulo capacity).
    pub fn gather(&mut self, idx: &[usize]) -> Result<ContinuousBatch> {
        self.fill_scratch(idx)?;
        let (n, sd, od, ad) = (idx.len(), self.state_dim, self.obs_dim, self.act_dim);
        let s = &self.scratch;
        Ok(ContinuousBatch {
            state: rows_tensor(&s[0], n, sd)?,
            obs: rows_tensor(&s[1], n, od)?,
            action: rows_tensor(&s[2], n, ad)?,
            reward: rows_tensor(&s[3], n, 1)?,
            next_state: rows_tensor(&s[4], n, sd)?,
            next_obs: rows_tensor(&s[5], n, od)?,
            done: rows_tensor(&s[6], n, 1)?,
            demo: Some(rows_tensor(&s[7], n, 1)?),
        })
    }

    pub fn clear(&mut self) {
        self.ring.len = 0;
        self.ring.pos = 0;
        for c in [
            &mut self.state,
            &mut self.obs,
            &mut self.action,
            &mut self.reward,
            &mut self.next_state,
            &mut self.next_obs,
            &mut self.done,
            &mut self.demo,
        ] {
            c.clear();
        }
    }
}

/// A continuous-action batch as plain row-major slices (`B` rows): `state [B,S]`,
/// `obs [B,O]`, `action [B,A]`, `reward [B]`, `next_state [B,S]`, `next_obs [B,O]`,
/// `done [B]` (1.0 = terminal), `demo [B]` (1.0 = a demonstration's action; empty: no row
/// is) — the fields of a `ContinuousBatch` without tensors.
#[derive(Debug, Clone, Copy)]
pub struct ContinuousSlices<'a> {
    pub state: &'a [f32],
    pub obs: &'a [f32],
    pub action: &'a [f32],
    pub reward: &'a [f32],
    pub next_state: &'a [f32],
    pub next_obs: &'a [f32],
    pub done: &'a [f32],
    pub demo: &'a [f32],
}

impl ContinuousSlices<'_> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.reward.len()
    }

    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }

    /// Checks every field against `(state_dim, obs_dim, act_dim)`.
    pub fn check(&self, s: usize, o: usize, a: usize) -> Result<()> {
        let b = self.len();
        if b == 0 {
            bail!("empty batch");
        }
        check_rows("state", self.state.len(), b, s)?;
        check_rows("obs", self.obs.len(), b, o)?;
        check_rows("action", self.action.len(), b, a)?;
        check_rows("next_state", self.next_state.len(), b, s)?;
        check_rows("next_obs", self.next_obs.len(), b, o)?;
        check_rows("done", self.done.len(), b, 1)?;
        if !self.demo.is_empty() {
            check_rows("demo", self.demo.len(), b, 1)?;
        }
        Ok(())
    }
}

impl Checkpoint for ContinuousReplay {
    /// Stores every field (`{name}: [len, dim]`) and the ring state in `file`.
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        let n = self.ring.len;
        file.set_meta("replay.kind", "continuous");
        file.set_meta(
            "replay.dims",
            format!("{},{},{}", self.state_dim, self.obs_dim, self.act_dim),
        );
        self.ring.export(file);
        file.put_f32("state", &[n, self.state_dim], self.state.clone())?;
        file.put_f32("obs", &[n, self.obs_dim], self.obs.clone())?;
        file.put_f32("action", &[n, self.act_dim], self.action.clone())?;
        file.put_f32("reward", &[n], self.reward.clone())?;
        file.put_f32("next_state", &[n, self.state_dim], self.next_state.clone())?;
        file.put_f32("next_obs", &[n, self.obs_dim], self.next_obs.clone())?;
        file.put_f32("done", &[n], self.done.clone())?;
        file.put_f32("demo", &[n], self.demo.clone())?;
        Ok(())
    }
    /// Restores what [`ContinuousReplay::export`] stored (dims and capacity must match).
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        if file.meta("replay.kind")? != "continuous" {
            bail!("not a continuous replay file");
        }
        let dims = format!("{},{},{}", self.state_dim, self.obs_dim, self.act_dim);
        if file.meta("replay.dims")? != dims {
            bail!(
                "replay file dims {} differ from {dims}",
                file.meta("replay.dims")?
            );
        }
        let mut ring = self.ring.clone();
        ring.import(file)?;
        let n = ring.len;
        let (sd, od, ad) = (self.state_dim, self.obs_dim, self.act_dim);
        self.state = file.f32_shaped("state", &[n, sd])?.to_vec();
        self.obs = file.f32_shaped("obs", &[n, od])?.to_vec();
        self.action = file.f32_shaped("action", &[n, ad])?.to_vec();
        self.reward = file.f32_shaped("reward", &[n])?.to_vec();
        self.next_state = file.f32_shaped("next_state", &[n, sd])?.to_vec();
        self.next_obs = file.f32_shaped("next_obs", &[n, od])?.to_vec();
        self.done = file.f32_shaped("done", &[n])?.to_vec();
        // files written before the flag existed hold no demonstration
        self.demo = if file.contains("demo") {
            file.f32_shaped("demo", &[n])?.to_vec()
        } else {
            vec![0.0; n]
        };
        self.ring = ring;
        Ok(())
    }
}
