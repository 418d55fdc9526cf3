//! The discrete-action replay of the DQN ([`DqnReplay`]): obs `[O]`, action index, reward,
//! next_obs `[O]`, done, and optionally the actions valid at next_obs `[A]`; its batches as
//! tensors ([`DqnBatch`]) or slices ([`DqnSlices`]), and its checkpoint.

use anyhow::bail;
use candle_core::Tensor;
use rand::Rng;

use super::{check_dim, check_indices, draw_indices, gather_rows, rows_tensor, write_row, Ring};
use crate::agents::ckpt::{Checkpoint, TensorFile};
use crate::agents::{Result, DEVICE};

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
