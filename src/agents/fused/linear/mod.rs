//! [`FusedMlp`]: the Linear+ReLU stack of [`crate::agents::mlp::Mlp`] on one flat `f32`
//! parameter vector (`l0.weight [in, out]` row-major, `l0.bias [out]`, `l1.weight`, …, in
//! the order of `Mlp::named_vars`), with a batch forward into preallocated activations, a
//! backward pass that computes only what is asked for, and batch-1 inference.
//!
//! This file holds the network's parameters, their layout, target updates, checkpoint
//! and batch-1 inference; `batch.rs` the batch forward and backward passes (the `gemm`
//! products), `kernels.rs` the elementwise SIMD kernels and the weight transpose.

use std::cell::RefCell;

use anyhow::{anyhow, bail};
use rand_chacha::ChaCha8Rng;

use crate::agents::ckpt::{NetState, TensorFile};
use crate::agents::mlp::{draw_layer, layer_sizes, Mlp, NetBuild};
use crate::agents::Result;

use kernels::soft_update;

mod batch;
mod kernels;
#[cfg(test)]
mod tests;

/// `input → hidden[0] → … → output`, ReLU between layers, none on the output; parameters
/// `"{prefix}.l{i}.weight"` (`[in, out]`) and `"{prefix}.l{i}.bias"` (`[out]`).
#[derive(Debug, Clone, PartialEq)]
pub struct FusedMlp {
    prefix: String,
    /// `[input, hidden…, output]`.
    sizes: Vec<usize>,
    params: Vec<f32>,
    w_off: Vec<usize>,
    b_off: Vec<usize>,
}

/// Activations of one batch forward pass: `acts[l]` is the output of layer `l`
/// (`[batch, sizes[l+1]]`, after the ReLU for hidden layers, raw for the last one).
#[derive(Debug, Clone, Default)]
pub struct MlpCache {
    batch: usize,
    acts: Vec<Vec<f32>>,
}

impl MlpCache {
    /// Rows of the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// The network output `[batch, out]` of the last forward pass.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map(Vec::as_slice).unwrap_or(&[])
    }

    /// The output of layer `l`.
    pub fn layer(&self, l: usize) -> &[f32] {
        &self.acts[l]
    }

    fn ensure(&mut self, sizes: &[usize], batch: usize) {
        if self.acts.len() != sizes.len() - 1 {
            self.acts = vec![Vec::new(); sizes.len() - 1];
        }
        for (a, &w) in self.acts.iter_mut().zip(&sizes[1..]) {
            if a.len() != batch * w {
                a.resize(batch * w, 0.0);
            }
        }
        self.batch = batch;
    }
}

/// Scratch of a backward pass: two ping-pong buffers for the gradients of the hidden
/// pre-activations and a column of ones (the bias gradient is candle's `onesᵀ·g`).
#[derive(Debug, Clone, Default)]
pub struct BackScratch {
    ga: Vec<f32>,
    gb: Vec<f32>,
    ones: Vec<f32>,
    /// A transposed copy of the first layer's weight rows for an input-gradient block.
    wt: Vec<f32>,
    /// A full-width first-layer input gradient (single-column blocks of small batches).
    dx_full: Vec<f32>,
    /// Transposed weights of the network [`FusedMlp::backward`] was last called on.
    wts: WeightsT,
}

/// Transposed hidden-layer weights `W_lᵀ` (`[out, in]` row-major, layers `l ≥ 1`) of one
/// network's current parameters (filled by [`FusedMlp::transpose_weights`]); lets the
/// input-gradient products of a backward pass run on `gemm`'s fastest layout and lets two
/// backward passes through the same parameters share one transposition.
#[derive(Debug, Clone, Default)]
pub struct WeightsT {
    sizes: Vec<usize>,
    layers: Vec<Vec<f32>>,
}

impl BackScratch {
    /// A scratch large enough for a backward pass of any of `nets` on `batch` rows.
    pub fn for_nets(nets: &[&FusedMlp], batch: usize) -> Self {
        let mut s = Self::default();
        for n in nets {
            s.ensure(&n.sizes, batch);
        }
        s
    }

    fn ensure(&mut self, sizes: &[usize], batch: usize) {
        let w = sizes[1..sizes.len() - 1].iter().copied().max().unwrap_or(0);
        for g in [&mut self.ga, &mut self.gb] {
            if g.len() < batch * w {
                g.resize(batch * w, 0.0);
            }
        }
        if self.ones.len() < batch {
            self.ones.resize(batch, 1.0);
        }
        if self.wt.len() < sizes[0] * sizes[1] {
            self.wt.resize(sizes[0] * sizes[1], 0.0);
        }
        if self.dx_full.len() < batch * sizes[0] {
            self.dx_full.resize(batch * sizes[0], 0.0);
        }
    }
}

/// Gradient with respect to a block of input columns: `out [batch, ncols]` receives
/// `∂/∂x[:, first_col .. first_col + ncols]`.
#[derive(Debug)]
pub struct InputGrad<'a> {
    pub first_col: usize,
    pub out: &'a mut [f32],
}

/// Inner sizes up to which `gemm` accumulates each output in one block (its `kc` is at
/// least 512, capped at `k`), i.e. as one sequential FMA chain.
pub const GEMM_ONE_BLOCK_K: usize = 512;

/// Buffers of [`FusedMlp::input_grad_rows`]: the gathered rows of a batch (grown once to
/// the largest subset, then reused).
#[derive(Debug, Clone, Default)]
pub struct RowSubset {
    cache: MlpCache,
    gout: Vec<f32>,
    dx: Vec<f32>,
}

thread_local! {
    /// Scratch of the `&self` batch-1 helpers (grows once per thread, then reused).
    static ONE_SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

impl FusedMlp {
    /// Builds the stack with exactly [`Mlp::new`]'s draws: layer by layer, the weight in
    /// storage order then the bias, uniform in `±1/sqrt(fan_in)`, from `rng`.
    pub fn new(
        prefix: &str,
        input: usize,
        hidden: &[usize],
        output: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let sizes = layer_sizes(prefix, input, hidden, output)?;
        let mut net = Self::zeros(prefix, &sizes);
        for l in 0..sizes.len() - 1 {
            let (fan_in, fan_out) = (sizes[l], sizes[l + 1]);
            let (w, b) = (net.w_off[l], net.b_off[l]);
            // the bias follows its weight in `params`
            debug_assert_eq!(b, w + fan_in * fan_out);
            let (weight, rest) = net.params[w..].split_at_mut(fan_in * fan_out);
            draw_layer(rng, fan_in, weight, &mut rest[..fan_out]);
        }
        Ok(net)
    }

    fn zeros(prefix: &str, sizes: &[usize]) -> Self {
        let mut w_off = Vec::with_capacity(sizes.len() - 1);
        let mut b_off = Vec::with_capacity(sizes.len() - 1);
        let mut n = 0;
        for w in sizes.windows(2) {
            w_off.push(n);
            n += w[0] * w[1];
            b_off.push(n);
            n += w[1];
        }
        Self {
            prefix: prefix.to_string(),
            sizes: sizes.to_vec(),
            params: vec![0.0; n],
            w_off,
            b_off,
        }
    }

    /// A copy of a candle [`Mlp`] (same prefix, shapes and values).
    pub fn from_mlp(mlp: &Mlp) -> Result<Self> {
        let mut sizes = vec![mlp.input_dim()];
        sizes.extend(mlp.layers().iter().map(|l| l.out_dim));
        let mut net = Self::zeros(mlp.prefix(), &sizes);
        let mut off = 0;
        for (_, v) in mlp.param_values()? {
            net.params[off..off + v.len()].copy_from_slice(&v);
            off += v.len();
        }
        Ok(net)
    }

    /// Writes these parameters into a candle [`Mlp`] of the same shapes.
    pub fn write_to_mlp(&self, mlp: &Mlp) -> Result<()> {
        if mlp.num_params() != self.num_params() || mlp.layers().len() != self.num_layers() {
            bail!("mlp {}: shapes differ from {}", mlp.prefix(), self.prefix);
        }
        for l in 0..self.num_layers() {
            mlp.set_param(&format!("l{l}.weight"), self.weight(l))?;
            mlp.set_param(&format!("l{l}.bias"), self.bias(l))?;
        }
        Ok(())
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// `[input, hidden…, output]`.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Total number of scalar parameters (the length of [`FusedMlp::params`]).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// Widest activation (hidden or output).
    pub fn max_width(&self) -> usize {
        self.sizes[1..].iter().copied().max().unwrap_or(0)
    }

    /// All parameters, flat, in `Mlp::named_vars` order.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Weight of layer `l`, `[in, out]` row-major.
    pub fn weight(&self, l: usize) -> &[f32] {
        let (a, b) = (self.sizes[l], self.sizes[l + 1]);
        &self.params[self.w_off[l]..self.w_off[l] + a * b]
    }

    /// Bias of layer `l`, `[out]`.
    pub fn bias(&self, l: usize) -> &[f32] {
        &self.params[self.b_off[l]..self.b_off[l] + self.sizes[l + 1]]
    }

    /// `(full name, shape, offset)` of every parameter in flat order.
    pub fn layout(&self) -> Vec<(String, Vec<usize>, usize)> {
        let mut out = Vec::with_capacity(2 * self.num_layers());
        for l in 0..self.num_layers() {
            let (a, b) = (self.sizes[l], self.sizes[l + 1]);
            out.push((
                format!("{}.l{l}.weight", self.prefix),
                vec![a, b],
                self.w_off[l],
            ));
            out.push((format!("{}.l{l}.bias", self.prefix), vec![b], self.b_off[l]));
        }
        out
    }

    /// `(full name, shape)` of every parameter (the optimiser's layout).
    pub fn named_shapes(&self) -> Vec<(String, Vec<usize>)> {
        self.layout().into_iter().map(|(n, s, _)| (n, s)).collect()
    }

    /// Splits a flat vector laid out like [`FusedMlp::params`] into `(full name, values)`.
    pub fn split_named<'a>(&self, flat: &'a [f32]) -> Vec<(String, &'a [f32])> {
        self.layout()
            .into_iter()
            .map(|(n, s, o)| {
                let len: usize = s.iter().product();
                (n, &flat[o..o + len])
            })
            .collect()
    }

    /// Snapshot of every parameter: `(full name, values)` (as `Mlp::param_values`).
    pub fn param_values(&self) -> Vec<(String, Vec<f32>)> {
        self.split_named(&self.params)
            .into_iter()
            .map(|(n, v)| (n, v.to_vec()))
            .collect()
    }

    /// Overwrites one parameter by its local name (`"l0.weight"`, …).
    pub fn set_param(&mut self, local_name: &str, data: &[f32]) -> Result<()> {
        let full = format!("{}.{local_name}", self.prefix);
        let (_, shape, off) = self
            .layout()
            .into_iter()
            .find(|(n, _, _)| *n == full)
            .ok_or_else(|| anyhow!("mlp {} has no parameter {local_name}", self.prefix))?;
        let len: usize = shape.iter().product();
        if data.len() != len {
            bail!("parameter {full}: {} values, expected {len}", data.len());
        }
        self.params[off..off + len].copy_from_slice(data);
        Ok(())
    }

    fn check_same_shape(&self, other: &FusedMlp) -> Result<()> {
        if self.sizes != other.sizes {
            bail!(
                "mlp {} has sizes {:?}, {} has {:?}",
                self.prefix,
                self.sizes,
                other.prefix,
                other.sizes
            );
        }
        Ok(())
    }

    /// Soft target update `self ← keep·self + (1−keep)·online` (f64 blend, rounded once,
    /// as `Mlp::soft_update_from`).
    pub fn soft_update_from(&mut self, online: &FusedMlp, keep: f64) -> Result<()> {
        self.check_same_shape(online)?;
        soft_update(&mut self.params, &online.params, keep);
        Ok(())
    }

    /// Hard copy `self ← online`.
    pub fn copy_from(&mut self, online: &FusedMlp) -> Result<()> {
        self.check_same_shape(online)?;
        self.params.copy_from_slice(&online.params);
        Ok(())
    }

    /// Stores every parameter under its full name (as `Mlp::export`).
    pub fn export(&self, file: &mut TensorFile) -> Result<()> {
        for (n, s, o) in self.layout() {
            let len: usize = s.iter().product();
            file.put_f32(n, &s, self.params[o..o + len].to_vec())?;
        }
        Ok(())
    }

    /// Loads every parameter from its full name (shapes must match).
    pub fn import(&mut self, file: &TensorFile) -> Result<()> {
        for (n, s, o) in self.layout() {
            let data = file.f32_shaped(&n, &s)?;
            self.params[o..o + data.len()].copy_from_slice(data);
        }
        Ok(())
    }

    /// Batch-1 inference into `out` (length `output_dim()`) using the two scratch vectors
    /// (grown on first use, never shrunk): the same arithmetic as `Mlp::forward_into`, so
    /// the result is bit-identical to the candle backend's batch-1 path.
    pub fn forward_one(
        &self,
        x: &[f32],
        out: &mut [f32],
        scratch: &mut (Vec<f32>, Vec<f32>),
    ) -> Result<()> {
        if x.len() != self.input_dim() {
            bail!(
                "mlp {}: input of length {}, expected {}",
                self.prefix,
                x.len(),
                self.input_dim()
            );
        }
        if out.len() != self.output_dim() {
            bail!(
                "mlp {}: output buffer of length {}, expected {}",
                self.prefix,
                out.len(),
                self.output_dim()
            );
        }
        let width = self.sizes.iter().copied().max().unwrap_or(0);
        let (cur, next) = scratch;
        if cur.len() < width {
            cur.resize(width, 0.0);
        }
        if next.len() < width {
            next.resize(width, 0.0);
        }
        cur[..x.len()].copy_from_slice(x);
        let nl = self.num_layers();
        for l in 0..nl {
            let (fin, fout) = (self.sizes[l], self.sizes[l + 1]);
            let y = &mut next[..fout];
            y.copy_from_slice(self.bias(l));
            let w = self.weight(l);
            for (i, &xi) in cur[..fin].iter().enumerate() {
                if xi != 0.0 {
                    let row = &w[i * fout..(i + 1) * fout];
                    for (y, &wv) in y.iter_mut().zip(row) {
                        *y += xi * wv;
                    }
                }
            }
            if l + 1 < nl {
                for v in y.iter_mut() {
                    *v = v.max(0.0);
                }
            }
            std::mem::swap(cur, next);
        }
        out.copy_from_slice(&cur[..self.output_dim()]);
        Ok(())
    }

    /// Batch-1 inference with a thread-local scratch (no allocation after the first call
    /// on a thread); `out` must have length `output_dim()`.
    pub fn forward_into(&self, x: &[f32], out: &mut [f32]) -> Result<()> {
        ONE_SCRATCH.with(|s| self.forward_one(x, out, &mut s.borrow_mut()))
    }

    /// Batch-1 inference returning a new vector (as `Mlp::forward_vec`).
    pub fn forward_vec(&self, x: &[f32]) -> Result<Vec<f32>> {
        let mut out = vec![0.0; self.output_dim()];
        self.forward_into(x, &mut out)?;
        Ok(out)
    }
}

impl NetBuild for FusedMlp {
    fn build(
        prefix: &str,
        input: usize,
        hidden: &[usize],
        output: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        FusedMlp::new(prefix, input, hidden, output, rng)
    }
    fn copy_params(&mut self, online: &Self) -> Result<()> {
        self.copy_from(online)
    }
}

impl NetState for FusedMlp {
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        FusedMlp::export(self, file)
    }
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        FusedMlp::import(self, file)
    }
}
