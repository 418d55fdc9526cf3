//! Replay memories: fixed-capacity ring buffers over contiguous `Vec<f32>` columns (one
//! row per transition, never a tensor per transition). Storage grows with the pushes up to
//! the capacity and is then overwritten oldest-first. `sample` draws indices uniformly
//! with replacement, gathers the rows into scratch vectors that are reused from call to
//! call, and builds exactly one tensor per field.
//!
//! [`ContinuousReplay`] (alias [`SacReplay`]) serves SAC and DDPG:
//! state `[S]`, obs `[O]`, action `[A]`, reward, next_state `[S]`, next_obs `[O]`, done.
//! [`DqnReplay`]: obs `[O]`, action index, reward, next_obs `[O]`, done, and optionally the
//! actions valid at next_obs `[A]` (1.0 / 0.0) for a target max restricted to them.
//! Both save/load their full contents (and ring position) to one safetensors file.

use anyhow::bail;
use candle_core::Tensor;
use rand::Rng;

use super::ckpt::{Checkpoint, TensorFile};
use super::{Result, DEVICE};

/// Ring-buffer bookkeeping shared by the buffers.
#[derive(Debug, Clone, PartialEq)]
struct Ring {
    capacity: usize,
    len: usize,
    pos: usize,
}

impl Ring {
    fn new(capacity: usize) -> Result<Self> {
        if capacity == 0 {
            bail!("replay capacity must be positive");
        }
        Ok(Self {
            capacity,
            len: 0,
            pos: 0,
        })
    }

    /// Slot for the next push, and whether it is a fresh (appended) row.
    fn next_slot(&self) -> (usize, bool) {
        (self.pos, self.len < self.capacity)
    }

    fn advance(&mut self) {
        self.pos = (self.pos + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    fn export(&self, file: &mut TensorFile) {
        file.set_meta("replay.capacity", self.capacity.to_string());
        file.set_meta("replay.len", self.len.to_string());
        file.set_meta("replay.pos", self.pos.to_string());
    }

    fn import(&mut self, file: &TensorFile) -> Result<()> {
        let cap: usize = file.meta_parse("replay.capacity")?;
        let len: usize = file.meta_parse("replay.len")?;
        let pos: usize = file.meta_parse("replay.pos")?;
        if cap != self.capacity {
            bail!(
                "replay file has capacity {cap}, buffer has {}",
                self.capacity
            );
        }
        if len > cap || pos >= cap || (len < cap && pos != len) {
            bail!("replay file has inconsistent len {len} / pos {pos} (capacity {cap})");
        }
        self.len = len;
        self.pos = pos;
        Ok(())
    }
}

fn write_row(col: &mut Vec<f32>, dim: usize, slot: usize, append: bool, row: &[f32]) {
    if append {
        col.extend_from_slice(row);
    } else {
        col[slot * dim..(slot + 1) * dim].copy_from_slice(row);
    }
}

/// `scratch ← col`'s rows `idx` (each `dim` wide), in that order (capacity kept).
pub(crate) fn gather_rows(col: &[f32], dim: usize, idx: &[usize], scratch: &mut Vec<f32>) {
    scratch.clear();
    for &i in idx {
        scratch.extend_from_slice(&col[i * dim..(i + 1) * dim]);
    }
}

fn rows_tensor(data: &[f32], rows: usize, dim: usize) -> Result<Tensor> {
    Ok(Tensor::from_slice(data, (rows, dim), &DEVICE)?)
}

fn check_dim(what: &str, got: usize, want: usize) -> Result<()> {
    if got != want {
        bail!("replay push: {what} has length {got}, expected {want}");
    }
    Ok(())
}

fn check_indices(idx: &[usize], len: usize) -> Result<()> {
    if idx.is_empty() {
        bail!("replay: empty batch");
    }
    if let Some(&i) = idx.iter().find(|&&i| i >= len) {
        bail!("replay: index {i} out of range (len {len})");
    }
    Ok(())
}

fn draw_indices<R: Rng + ?Sized>(
    len: usize,
    batch: usize,
    rng: &mut R,
    out: &mut Vec<usize>,
) -> Result<()> {
    if len == 0 {
        bail!("replay: cannot sample from an empty buffer");
    }
    out.clear();
    out.extend((0..batch).map(|_| rng.random_range(0..len)));
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Continuous (SAC / DDPG)
// ---------------------------------------------------------------------------------------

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
}

/// A sampled batch: `state [B,S]`, `obs [B,O]`, `action [B,A]`, `reward [B,1]`,
/// `next_state [B,S]`, `next_obs [B,O]`, `done [B,1]` (1.0 = terminal), all f32.
#[derive(Debug, Clone)]
pub struct ContinuousBatch {
    pub state: Tensor,
    pub obs: Tensor,
    pub action: Tensor,
    pub reward: Tensor,
    pub next_state: Tensor,
    pub next_obs: Tensor,
    pub done: Tensor,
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
        })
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
            scratch: vec![Vec::new(); 7],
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
        let mut idx = std::mem::take(&mut self.idx);
        draw_indices(self.ring.len, batch, rng, &mut idx)?;
        let filled = self.fill_scratch(&idx);
        self.idx = idx;
        filled?;
        Ok(self.scratch_slices())
    }

    /// Copies the rows at storage slots `idx` into the scratch memory, one field each.
    fn fill_scratch(&mut self, idx: &[usize]) -> Result<()> {
        check_indices(idx, self.ring.len)?;
        let (sd, od, ad) = (self.state_dim, self.obs_dim, self.act_dim);
        let cols: [(&[f32], usize); 7] = [
            (&self.state, sd),
            (&self.obs, od),
            (&self.action, ad),
            (&self.reward, 1),
            (&self.next_state, sd),
            (&self.next_obs, od),
            (&self.done, 1),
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
        ] {
            c.clear();
        }
    }
}

/// Checks that `len` values split into `b` rows of `width`.
pub(crate) fn check_rows(what: &str, len: usize, b: usize, width: usize) -> Result<()> {
    if len != b * width {
        bail!("batch field {what}: {len} values, expected {b}×{width}");
    }
    Ok(())
}

/// A continuous-action batch as plain row-major slices (`B` rows): `state [B,S]`,
/// `obs [B,O]`, `action [B,A]`, `reward [B]`, `next_state [B,S]`, `next_obs [B,O]`,
/// `done [B]` (1.0 = terminal) — the fields of a `ContinuousBatch` without tensors.
#[derive(Debug, Clone, Copy)]
pub struct ContinuousSlices<'a> {
    pub state: &'a [f32],
    pub obs: &'a [f32],
    pub action: &'a [f32],
    pub reward: &'a [f32],
    pub next_state: &'a [f32],
    pub next_obs: &'a [f32],
    pub done: &'a [f32],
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
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// DQN
// ---------------------------------------------------------------------------------------

/// A sampled DQN batch as borrowed slices: `obs [B·O]`, `action [B]`, `reward [B]`,
/// `next_obs [B·O]`, `done [B]`, and `next_valid [B·A]` when the replay stores it.
#[derive(Debug, Clone, Copy)]
pub struct DqnSlices<'a> {
    pub obs: &'a [f32],
    pub action: &'a [u32],
    pub reward: &'a [f32],
    pub next_obs: &'a [f32],
    pub done: &'a [f32],
    pub next_valid: Option<&'a [f32]>,
}

/// A sampled DQN batch: `obs [B,O]`, `action [B,1]` (u32 indices), `reward [B,1]`,
/// `next_obs [B,O]`, `done [B,1]`.
#[derive(Debug, Clone)]
pub struct DqnBatch {
    pub obs: Tensor,
    pub action: Tensor,
    pub reward: Tensor,
    pub next_obs: Tensor,
    pub done: Tensor,
    /// `[B, A]`: 1.0 where the action may be taken at `next_obs` (`None`: every action).
    pub next_valid: Option<Tensor>,
}

impl DqnBatch {
    /// The same batch with the target max restricted to `next_valid [B·A]` (1.0 / 0.0).
    pub fn with_next_valid(mut self, next_valid: &[f32]) -> Result<Self> {
        let b = self.len();
        if b == 0 || next_valid.len() % b != 0 {
            bail!(
                "dqn batch: next_valid of length {} for {b} rows",
                next_valid.len()
            );
        }
        self.next_valid = Some(Tensor::from_slice(
            next_valid,
            (b, next_valid.len() / b),
            &DEVICE,
        )?);
        Ok(self)
    }

    /// Builds a batch from row-major slices (`b` rows).
    pub fn from_slices(
        b: usize,
        obs: &[f32],
        action: &[u32],
        reward: &[f32],
        next_obs: &[f32],
        done: &[f32],
    ) -> Result<Self> {
        if b == 0 || obs.len() % b != 0 || next_obs.len() != obs.len() {
            bail!("dqn batch: obs of length {} for {b} rows", obs.len());
        }
        if action.len() != b || reward.len() != b || done.len() != b {
            bail!("dqn batch: action/reward/done must have {b} entries");
        }
        let od = obs.len() / b;
        Ok(Self {
            obs: Tensor::from_slice(obs, (b, od), &DEVICE)?,
            action: Tensor::from_slice(action, (b, 1), &DEVICE)?,
            reward: Tensor::from_slice(reward, (b, 1), &DEVICE)?,
            next_obs: Tensor::from_slice(next_obs, (b, od), &DEVICE)?,
            done: Tensor::from_slice(done, (b, 1), &DEVICE)?,
            next_valid: None,
        })
    }

    pub fn len(&self) -> usize {
        self.reward.dims()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Ring buffer of discrete-action transitions.
#[derive(Debug, Clone)]
pub struct DqnReplay {
    ring: Ring,
    obs_dim: usize,
    obs: Vec<f32>,
    action: Vec<u32>,
    reward: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
    /// Width of the `next_valid` rows (0: not stored).
    mask_dim: usize,
    next_valid: Vec<f32>,
    scratch: Vec<Vec<f32>>,
    scratch_a: Vec<u32>,
    idx: Vec<usize>,
}

impl DqnReplay {
    pub fn new(capacity: usize, obs_dim: usize) -> Result<Self> {
        Self::with_action_mask(capacity, obs_dim, 0)
    }

    /// A replay that also stores which of `n_actions` actions are valid at each next_obs
    /// (`n_actions = 0`: none stored, as [`DqnReplay::new`]).
    pub fn with_action_mask(capacity: usize, obs_dim: usize, n_actions: usize) -> Result<Self> {
        Ok(Self {
            ring: Ring::new(capacity)?,
            obs_dim,
            obs: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            next_obs: Vec::new(),
            done: Vec::new(),
            mask_dim: n_actions,
            next_valid: Vec::new(),
            scratch: vec![Vec::new(); 5],
            scratch_a: Vec::new(),
            idx: Vec::new(),
        })
    }

    /// Width of the stored `next_valid` rows (0: none stored).
    pub fn mask_dim(&self) -> usize {
        self.mask_dim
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

    pub fn position(&self) -> usize {
        self.ring.pos
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Appends a transition, overwriting the oldest one when full.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: usize,
        reward: f32,
        next_obs: &[f32],
        done: bool,
    ) -> Result<()> {
        if self.mask_dim > 0 {
            bail!("dqn replay: this replay stores next_valid; use push_masked");
        }
        self.push_row(obs, action, reward, next_obs, done)
    }

    /// [`DqnReplay::push`] with the actions valid at `next_obs` (`[A]`, 1.0 / 0.0).
    pub fn push_masked(
        &mut self,
        obs: &[f32],
        action: usize,
        reward: f32,
        next_obs: &[f32],
        next_valid: &[f32],
        done: bool,
    ) -> Result<()> {
        if self.mask_dim == 0 {
            bail!("dqn replay: this replay stores no next_valid");
        }
        check_dim("next_valid", next_valid.len(), self.mask_dim)?;
        let (slot, app) = self.ring.next_slot();
        self.push_row(obs, action, reward, next_obs, done)?;
        write_row(&mut self.next_valid, self.mask_dim, slot, app, next_valid);
        Ok(())
    }

    fn push_row(
        &mut self,
        obs: &[f32],
        action: usize,
        reward: f32,
        next_obs: &[f32],
        done: bool,
    ) -> Result<()> {
        check_dim("obs", obs.len(), self.obs_dim)?;
        check_dim("next_obs", next_obs.len(), self.obs_dim)?;
        let a = u32::try_from(action)?;
        let (slot, app) = self.ring.next_slot();
        write_row(&mut self.obs, self.obs_dim, slot, app, obs);
        if app {
            self.action.push(a);
        } else {
            self.action[slot] = a;
        }
        write_row(&mut self.reward, 1, slot, app, &[reward]);
        write_row(&mut self.next_obs, self.obs_dim, slot, app, next_obs);
        write_row(
            &mut self.done,
            1,
            slot,
            app,
            &[if done { 1.0 } else { 0.0 }],
        );
        self.ring.advance();
        Ok(())
    }

    /// `batch` rows drawn uniformly with replacement.
    pub fn sample<R: Rng + ?Sized>(&mut self, batch: usize, rng: &mut R) -> Result<DqnBatch> {
        let mut idx = std::mem::take(&mut self.idx);
        draw_indices(self.ring.len, batch, rng, &mut idx)?;
        let out = self.gather(&idx);
        self.idx = idx;
        out
    }

    /// `batch` rows drawn like [`DqnReplay::sample`], lent out as slices of the reused
    /// scratch memory (no tensor, no allocation once grown).
    pub fn sample_slices<R: Rng + ?Sized>(
        &mut self,
        batch: usize,
        rng: &mut R,
    ) -> Result<DqnSlices<'_>> {
        let mut idx = std::mem::take(&mut self.idx);
        draw_indices(self.ring.len, batch, rng, &mut idx)?;
        let filled = self.fill_scratch(&idx);
        self.idx = idx;
        filled?;
        let s = &self.scratch;
        Ok(DqnSlices {
            obs: &s[0],
            action: &self.scratch_a,
            reward: &s[1],
            next_obs: &s[2],
            done: &s[3],
            next_valid: (self.mask_dim > 0).then_some(s[4].as_slice()),
        })
    }

    /// Copies the rows at storage slots `idx` into the scratch memory.
    fn fill_scratch(&mut self, idx: &[usize]) -> Result<()> {
        check_indices(idx, self.ring.len)?;
        let od = self.obs_dim;
        self.scratch_a.clear();
        self.scratch_a.extend(idx.iter().map(|&i| self.action[i]));
        let cols: [(&[f32], usize); 4] = [
            (&self.obs, od),
            (&self.reward, 1),
            (&self.next_obs, od),
            (&self.done, 1),
        ];
        for ((col, dim), scratch) in cols.into_iter().zip(self.scratch.iter_mut()) {
            gather_rows(col, dim, idx, scratch);
        }
        if self.mask_dim > 0 {
            gather_rows(&self.next_valid, self.mask_dim, idx, &mut self.scratch[4]);
        }
        Ok(())
    }

    /// The rows at storage slots `idx`.
    pub fn gather(&mut self, idx: &[usize]) -> Result<DqnBatch> {
        self.fill_scratch(idx)?;
        let (n, od) = (idx.len(), self.obs_dim);
        let s = &self.scratch;
        Ok(DqnBatch {
            obs: rows_tensor(&s[0], n, od)?,
            action: Tensor::from_slice(self.scratch_a.as_slice(), (n, 1), &DEVICE)?,
            reward: rows_tensor(&s[1], n, 1)?,
            next_obs: rows_tensor(&s[2], n, od)?,
            done: rows_tensor(&s[3], n, 1)?,
            next_valid: match self.mask_dim {
                0 => None,
                m => Some(rows_tensor(&s[4], n, m)?),
            },
        })
    }

    pub fn clear(&mut self) {
        self.ring.len = 0;
        self.ring.pos = 0;
        self.obs.clear();
        self.action.clear();
        self.reward.clear();
        self.next_obs.clear();
        self.done.clear();
        self.next_valid.clear();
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
        self.ring = ring;
        Ok(())
    }
}

impl Checkpoint for DqnReplay {
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        let n = self.ring.len;
        file.set_meta("replay.kind", "dqn");
        file.set_meta("replay.dims", self.obs_dim.to_string());
        self.ring.export(file);
        file.put_f32("obs", &[n, self.obs_dim], self.obs.clone())?;
        file.put_u32("action", &[n], self.action.clone())?;
        file.put_f32("reward", &[n], self.reward.clone())?;
        file.put_f32("next_obs", &[n, self.obs_dim], self.next_obs.clone())?;
        file.put_f32("done", &[n], self.done.clone())?;
        if self.mask_dim > 0 {
            file.set_meta("replay.mask_dim", self.mask_dim.to_string());
            let shape = [n, self.mask_dim];
            file.put_f32("next_valid", &shape, self.next_valid.clone())?;
        }
        Ok(())
    }
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        if file.meta("replay.kind")? != "dqn" {
            bail!("not a DQN replay file");
        }
        if file.meta("replay.dims")? != self.obs_dim.to_string() {
            bail!(
                "replay file obs dim {} differs from {}",
                file.meta("replay.dims")?,
                self.obs_dim
            );
        }
        let mut ring = self.ring.clone();
        ring.import(file)?;
        let n = ring.len;
        let od = self.obs_dim;
        self.obs = file.f32_shaped("obs", &[n, od])?.to_vec();
        let (shape, a) = file.u32("action")?;
        if shape != [n] {
            bail!("replay file action shape {shape:?}, expected [{n}]");
        }
        self.action = a.to_vec();
        self.reward = file.f32_shaped("reward", &[n])?.to_vec();
        self.next_obs = file.f32_shaped("next_obs", &[n, od])?.to_vec();
        self.done = file.f32_shaped("done", &[n])?.to_vec();
        let stored_mask: usize = match file.metadata.get("replay.mask_dim") {
            Some(m) => m.parse()?,
            None => 0,
        };
        if stored_mask != self.mask_dim {
            bail!(
                "replay file stores next_valid of width {stored_mask}, expected {} (dqn.target_actions differs)",
                self.mask_dim
            );
        }
        if self.mask_dim > 0 {
            self.next_valid = file.f32_shaped("next_valid", &[n, self.mask_dim])?.to_vec();
        }
        self.ring = ring;
        Ok(())
    }
}
