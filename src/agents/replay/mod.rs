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
//! [`NStep`] holds tier-1 steps back until their n-step return is known.
//! Both save/load their full contents (and ring position) to one safetensors file.
//!
//! This file holds the ring bookkeeping and the row gathering, index drawing and length
//! checks both buffers share; `continuous.rs` and `dqn.rs` hold the two buffers, their
//! batches and slices, and their checkpoint layouts (re-exported here).

use anyhow::bail;
use candle_core::Tensor;
use rand::Rng;

use super::ckpt::TensorFile;
use super::{Result, DEVICE};

mod continuous;
mod dqn;
mod nstep;

pub use continuous::{
    ContinuousBatch, ContinuousReplay, ContinuousSlices, ContinuousTransition, SacBatch, SacReplay,
};
pub use dqn::{DqnBatch, DqnReplay, DqnSlices};
pub use nstep::NStep;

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

/// Checks that `len` values split into `b` rows of `width`.
pub(crate) fn check_rows(what: &str, len: usize, b: usize, width: usize) -> Result<()> {
    if len != b * width {
        bail!("batch field {what}: {len} values, expected {b}×{width}");
    }
    Ok(())
}
