//! [`FusedMlp`]: the Linear+ReLU stack of [`crate::agents::mlp::Mlp`] on one flat `f32`
//! parameter vector (`l0.weight [in, out]` row-major, `l0.bias [out]`, `l1.weight`, …, in
//! the order of `Mlp::named_vars`), with a batch forward into preallocated activations, a
//! backward pass that computes only what is asked for, and batch-1 inference.

use std::cell::RefCell;

use anyhow::{anyhow, bail};
use rand_chacha::ChaCha8Rng;

use super::matmul;
use crate::agents::ckpt::{NetState, TensorFile};
use crate::agents::mlp::{draw_layer, layer_sizes, Mlp, NetBuild};
use crate::agents::replay::gather_rows;
use crate::agents::Result;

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

    /// A cache sized for `batch` rows.
    pub fn cache(&self, batch: usize) -> MlpCache {
        let mut c = MlpCache::default();
        c.ensure(&self.sizes, batch);
        c
    }

    /// A backward scratch sized for `batch` rows.
    pub fn back_scratch(&self, batch: usize) -> BackScratch {
        let mut s = BackScratch::default();
        s.ensure(&self.sizes, batch);
        s
    }

    /// Batch forward of `x [batch, in]` (row-major) into `cache`: per layer one gemm
    /// `x·W` (candle's call), then one pass adding the bias and applying the ReLU.
    pub fn forward_batch(&self, x: &[f32], batch: usize, cache: &mut MlpCache) {
        assert_eq!(
            x.len(),
            batch * self.sizes[0],
            "mlp {}: input size",
            self.prefix
        );
        cache.ensure(&self.sizes, batch);
        let fin = self.sizes[0];
        self.first_layer_lead(x, fin, fin, batch, &mut cache.acts[0]);
        self.forward_from_first_product(batch, cache);
    }

    /// Whether the first layer's product can be split at input column `cols`
    /// ([`FusedMlp::first_layer_lead`], then [`FusedMlp::forward_batch_from_lead`])
    /// bit-identically to [`FusedMlp::forward_batch`]: both products then run on `gemm`'s
    /// regular kernels, which accumulate each output as one sequential FMA chain over the
    /// input columns (its horizontal, matrix-vector and `k ≤ 2` paths are avoided;
    /// `gemm` sums inner sizes above 512 in blocks, so those are not split.)
    pub fn first_layer_splits(&self, batch: usize, cols: usize) -> bool {
        batch >= 2
            && self.sizes[1] >= 2
            && cols >= 3
            && cols < self.sizes[0]
            && self.sizes[0] <= GEMM_ONE_BLOCK_K
    }

    /// `lead [batch, h₁] = x[:, ..cols]·W₀[..cols, :]` for `x` row-major with row stride
    /// `x_rs`: the part of the first layer's product that inputs agreeing in their
    /// leading `cols` columns share (SAC's `[s, a]` and `[s, a_θ]` through one Q net).
    pub fn first_layer_lead(
        &self,
        x: &[f32],
        x_rs: usize,
        cols: usize,
        batch: usize,
        lead: &mut [f32],
    ) {
        let fout = self.sizes[1];
        assert!(
            cols <= self.sizes[0] && cols <= x_rs && lead.len() == batch * fout,
            "mlp {}: first-layer lead shape",
            self.prefix
        );
        matmul(
            batch,
            fout,
            cols,
            lead,
            fout,
            1,
            x,
            x_rs,
            1,
            self.weight(0),
            fout,
            1,
            false,
        );
    }

    /// [`FusedMlp::forward_batch`] of the inputs `[lead columns, tail]` from their lead
    /// product (`lead [batch, h₁]`, [`FusedMlp::first_layer_lead`]): each first-layer
    /// output's FMA chain is continued over the columns of `tail [batch, in − cols]` in
    /// order, so where [`FusedMlp::first_layer_splits`] holds the result is
    /// bit-identical to the full forward pass.
    pub fn forward_batch_from_lead(
        &self,
        lead: &[f32],
        tail: &[f32],
        batch: usize,
        cache: &mut MlpCache,
    ) {
        let fout = self.sizes[1];
        let ntail = tail.len() / batch.max(1);
        assert!(
            lead.len() == batch * fout && tail.len() == batch * ntail && ntail < self.sizes[0],
            "mlp {}: lead/tail shape",
            self.prefix
        );
        cache.ensure(&self.sizes, batch);
        let z = &mut cache.acts[0];
        z.copy_from_slice(lead);
        let w0 = self.weight(0);
        fma_rows(z, tail, &w0[(self.sizes[0] - ntail) * fout..], fout);
        self.forward_from_first_product(batch, cache);
    }

    /// The rest of a batch forward pass once `cache.acts[0]` holds the first layer's
    /// product: its bias and ReLU, then the other layers.
    fn forward_from_first_product(&self, batch: usize, cache: &mut MlpCache) {
        let nl = self.num_layers();
        add_bias(&mut cache.acts[0], self.bias(0), nl > 1);
        for l in 1..nl {
            let (fin, fout) = (self.sizes[l], self.sizes[l + 1]);
            let (before, rest) = cache.acts.split_at_mut(l);
            let z = &mut rest[0];
            matmul(
                batch,
                fout,
                fin,
                z,
                fout,
                1,
                &before[l - 1],
                fin,
                1,
                self.weight(l),
                fout,
                1,
                false,
            );
            add_bias(z, self.bias(l), l + 1 < nl);
        }
    }

    /// Backward pass of the forward pass held in `cache` (input `x`), from `gout`
    /// (`∂L/∂output`, `[batch, out]`). `x` is read for the weight gradients only and may
    /// be empty when `grads` is `None`.
    ///
    /// * `grads`: when given (laid out like [`FusedMlp::params`]), receives every weight
    ///   and bias gradient (overwritten, not accumulated);
    /// * `dx`: when given, receives the gradient w.r.t. a block of input columns only.
    ///
    /// Nothing else is computed: no parameter gradients for a frozen network (`None`),
    /// and the first layer's input gradient only for the columns asked for. The hidden
    /// weights are transposed into the scratch first (see [`WeightsT`]); use
    /// [`FusedMlp::backward_transposed`] to share one transposition between passes.
    pub fn backward(
        &self,
        x: &[f32],
        cache: &MlpCache,
        gout: &[f32],
        scratch: &mut BackScratch,
        grads: Option<&mut [f32]>,
        dx: Option<InputGrad<'_>>,
    ) {
        let mut wts = std::mem::take(&mut scratch.wts);
        self.transpose_weights(&mut wts);
        self.backward_transposed(x, cache, gout, scratch, &wts, grads, dx);
        scratch.wts = wts;
    }

    /// Fills `t` with the transposed hidden-layer weights `W_lᵀ` (`[out, in]` row-major,
    /// layers `l ≥ 1`) of the current parameters, for [`FusedMlp::backward_transposed`].
    pub fn transpose_weights(&self, t: &mut WeightsT) {
        let nl = self.num_layers();
        if t.layers.len() != nl {
            t.layers = vec![Vec::new(); nl];
        }
        for l in 1..nl {
            let (fin, fout) = (self.sizes[l], self.sizes[l + 1]);
            let dst = &mut t.layers[l];
            if dst.len() != fin * fout {
                dst.resize(fin * fout, 0.0);
            }
            transpose(self.weight(l), fin, fout, dst);
        }
        t.sizes.clone_from(&self.sizes);
    }

    /// [`FusedMlp::backward`] with the transposed weights `wts` already computed (by
    /// [`FusedMlp::transpose_weights`], for the current parameters).
    ///
    /// The products `gz·W_lᵀ` then read `W_lᵀ` row-major (the layout of the forward
    /// products, so `gemm` needs no repacking); for each output element `gemm`'s regular
    /// kernels accumulate the same sequential FMA chain over `k` whatever the operand
    /// strides, so the result is bit-identical to candle's strided `grad.matmul(w.t())`.
    /// Where candle's call would take one of `gemm`'s special paths (horizontal kernels
    /// for at most 16×16 outputs, matrix-vector or `k ≤ 2` paths), the strided call is
    /// made instead.
    #[allow(clippy::too_many_arguments)]
    pub fn backward_transposed(
        &self,
        x: &[f32],
        cache: &MlpCache,
        gout: &[f32],
        scratch: &mut BackScratch,
        wts: &WeightsT,
        mut grads: Option<&mut [f32]>,
        dx: Option<InputGrad<'_>>,
    ) {
        let b = cache.batch;
        let nl = self.num_layers();
        assert!(
            x.len() == b * self.sizes[0] || (grads.is_none() && x.is_empty()),
            "mlp {}: input size",
            self.prefix
        );
        assert_eq!(
            gout.len(),
            b * self.output_dim(),
            "mlp {}: gout size",
            self.prefix
        );
        assert_eq!(
            wts.sizes, self.sizes,
            "mlp {}: transposed weights",
            self.prefix
        );
        if let Some(g) = grads.as_deref() {
            assert_eq!(
                g.len(),
                self.params.len(),
                "mlp {}: grads size",
                self.prefix
            );
        }
        scratch.ensure(&self.sizes, b);
        let BackScratch {
            ga,
            gb,
            ones,
            wt,
            dx_full,
            ..
        } = scratch;
        let mut cur_is_a = true;
        let mut dx = dx;
        for l in (0..nl).rev() {
            let (fin, fout) = (self.sizes[l], self.sizes[l + 1]);
            let (cur, other) = if cur_is_a {
                (&mut *ga, &mut *gb)
            } else {
                (&mut *gb, &mut *ga)
            };
            let gz: &[f32] = if l + 1 == nl { gout } else { &cur[..b * fout] };
            let input: &[f32] = if l == 0 { x } else { &cache.acts[l - 1] };
            if let Some(g) = grads.as_deref_mut() {
                let (w, bo) = (self.w_off[l], self.b_off[l]);
                // dW = xᵀ·gz: candle's `lhs.t().matmul(grad)`
                matmul(
                    fin,
                    fout,
                    b,
                    &mut g[w..w + fin * fout],
                    fout,
                    1,
                    input,
                    1,
                    fin,
                    gz,
                    fout,
                    1,
                    false,
                );
                // db = onesᵀ·gz: the bias enters as `ones[B,1]·b[1,out]`
                matmul(
                    1,
                    fout,
                    b,
                    &mut g[bo..bo + fout],
                    fout,
                    1,
                    ones,
                    1,
                    1,
                    gz,
                    fout,
                    1,
                    false,
                );
            }
            if l > 0 {
                // dh = gz·Wᵀ (candle's `grad.matmul(rhs.t())`), then the ReLU mask
                let dh = &mut other[..b * fin];
                let regular = b >= 2 && fin >= 2 && fout > 2 && b * fin > 16 * 16;
                if regular {
                    matmul(
                        b,
                        fin,
                        fout,
                        dh,
                        fin,
                        1,
                        gz,
                        fout,
                        1,
                        &wts.layers[l],
                        fin,
                        1,
                        false,
                    );
                } else {
                    matmul(
                        b,
                        fin,
                        fout,
                        dh,
                        fin,
                        1,
                        gz,
                        fout,
                        1,
                        self.weight(l),
                        1,
                        fout,
                        false,
                    );
                }
                relu_mask(dh, input);
                cur_is_a = !cur_is_a;
            } else if let Some(d) = dx.take() {
                let ncols = d.out.len() / b.max(1);
                assert!(
                    d.out.len() == b * ncols && d.first_col + ncols <= fin,
                    "mlp {}: input-gradient block out of range",
                    self.prefix
                );
                input_grad_block(
                    self.weight(0),
                    fin,
                    fout,
                    gz,
                    b,
                    d.first_col,
                    d.out,
                    wt,
                    dx_full,
                );
            }
        }
    }

    /// Whether [`FusedMlp::input_grad_rows`] on `n` of `b` rows (input-gradient block of
    /// `ncols` columns) runs every product on the kernel family of the full pass, so each
    /// computed row is bit-identical to it: `gemm`'s regular kernels (one sequential FMA
    /// chain per output, over at most [`GEMM_ONE_BLOCK_K`] terms) for the hidden layers'
    /// input gradients and the input block at both sizes, or its elementwise `k ≤ 2`
    /// path where a layer has at most 2 outputs. Small subsets of small layers, where the
    /// full pass would be on `gemm`'s horizontal kernels or the subset would, are not
    /// split.
    pub fn row_subset_exact(&self, b: usize, n: usize, ncols: usize) -> bool {
        // products with at most 16×16 outputs may take gemm's horizontal kernels
        let small = |rows: usize, cols: usize| rows * cols <= 16 * 16;
        let nl = self.num_layers();
        let widths_ok = self.sizes[1..nl].iter().all(|&w| w <= GEMM_ONE_BLOCK_K);
        let hidden_ok = (1..nl).all(|l| {
            let (fin, fout) = (self.sizes[l], self.sizes[l + 1]);
            fout <= 2 || (fin >= 2 && !small(n, fin) && !small(b, fin))
        });
        let fin0 = self.sizes[0];
        let input_ok = ncols >= 2 && !small(n, fin0) && !small(b, fin0);
        n >= 2 && n <= b && widths_ok && hidden_ok && input_ok
    }

    /// The input-gradient block of a frozen network (no parameter gradients, as
    /// [`FusedMlp::backward_transposed`] with `grads = None`) computed on the rows `rows`
    /// (ascending) of the batch in `cache` only; the other rows of `dx.out` are set to
    /// zero, which is what the full pass gives rows whose `gout` is zero, up to the sign
    /// of zero. SAC's actor loss is such a case: min(Q1, Q2) sends each row's gradient
    /// through one of the two nets, so each net's pass needs about half the rows.
    ///
    /// Each row's input gradient depends on that row alone and the gathered products stay
    /// on the kernels of the full pass (`tests/fused_gate.rs` compares the result with the
    /// candle backend's full pass), so the rows computed are bit-identical to the full
    /// pass's. Where that cannot be guaranteed ([`FusedMlp::row_subset_exact`]), or for
    /// all rows, the full pass runs.
    #[allow(clippy::too_many_arguments)]
    pub fn input_grad_rows(
        &self,
        cache: &MlpCache,
        gout: &[f32],
        rows: &[usize],
        scratch: &mut BackScratch,
        wts: &WeightsT,
        sub: &mut RowSubset,
        dx: InputGrad<'_>,
    ) {
        let b = cache.batch;
        let nout = self.output_dim();
        let ncols = dx.out.len() / b.max(1);
        assert!(
            rows.windows(2).all(|w| w[0] < w[1]) && rows.last().is_none_or(|&r| r < b),
            "mlp {}: rows must ascend inside the batch",
            self.prefix
        );
        if rows.len() == b || !self.row_subset_exact(b, rows.len(), ncols) {
            self.backward_transposed(&[], cache, gout, scratch, wts, None, Some(dx));
            return;
        }
        let n = rows.len();
        sub.cache.ensure(&self.sizes, n);
        let nl = self.num_layers();
        // the hidden activations the ReLU masks read (the output layer's are not needed)
        for l in 0..nl - 1 {
            gather_rows(
                &cache.acts[l],
                self.sizes[l + 1],
                rows,
                &mut sub.cache.acts[l],
            );
        }
        gather_rows(gout, nout, rows, &mut sub.gout);
        sub.dx.resize(n * ncols, 0.0);
        self.backward_transposed(
            &[],
            &sub.cache,
            &sub.gout,
            scratch,
            wts,
            None,
            Some(InputGrad {
                first_col: dx.first_col,
                out: &mut sub.dx,
            }),
        );
        dx.out.fill(0.0);
        for (i, &r) in rows.iter().enumerate() {
            dx.out[r * ncols..(r + 1) * ncols].copy_from_slice(&sub.dx[i * ncols..(i + 1) * ncols]);
        }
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

/// `out [b, ncols] = gz [b, fout] · W[first_col .. first_col+ncols, :]ᵀ`, bit-identical to
/// the same columns of candle's full `gz·Wᵀ` (`[b, fin]`).
///
/// For one output `gemm`'s regular kernels accumulate `Σ_k` as one sequential FMA chain,
/// whatever the shape, so a column block of the product equals the same columns of the
/// full product — except when the destination has at most 16×16 elements and both
/// operands are unit-stride along `k`: then `gemm` switches to its "horizontal" kernels,
/// which sum in another order. Candle's full-width call is never that small where ours
/// is, so for small blocks the weight rows are first copied `k`-major (`wt [fout, ncols]`,
/// a few hundred values), which keeps `gemm` on its regular kernels. A single-column
/// block (or a single row), where `gemm` would take its matrix-vector paths, falls back
/// to the full-width product.
#[allow(clippy::too_many_arguments)]
fn input_grad_block(
    w: &[f32],
    fin: usize,
    fout: usize,
    gz: &[f32],
    b: usize,
    first_col: usize,
    out: &mut [f32],
    wt: &mut [f32],
    dx_full: &mut [f32],
) {
    let ncols = out.len() / b.max(1);
    let horizontal = |m: usize, n: usize| m * n <= 16 * 16;
    if ncols >= 2 && b >= 2 && (!horizontal(b, ncols) || horizontal(b, fin)) {
        // same kernel family as candle's call: compute the block directly
        matmul(
            b,
            ncols,
            fout,
            out,
            ncols,
            1,
            gz,
            fout,
            1,
            &w[first_col * fout..],
            1,
            fout,
            false,
        );
    } else if ncols >= 2 && b >= 2 {
        let wt = &mut wt[..fout * ncols];
        for j in 0..ncols {
            let row = &w[(first_col + j) * fout..(first_col + j + 1) * fout];
            for (k, &v) in row.iter().enumerate() {
                wt[k * ncols + j] = v;
            }
        }
        matmul(
            b, ncols, fout, out, ncols, 1, gz, fout, 1, wt, ncols, 1, false,
        );
    } else {
        let full = &mut dx_full[..b * fin];
        matmul(b, fin, fout, full, fin, 1, gz, fout, 1, w, 1, fout, false);
        for (o, row) in out.chunks_exact_mut(ncols).zip(full.chunks_exact(fin)) {
            o.copy_from_slice(&row[first_col..first_col + ncols]);
        }
    }
}

/// `dst [cols, rows] = srcᵀ` for `src [rows, cols]` row-major (8×8 register tiles with
/// AVX when available, scalar edges).
fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    assert!(src.len() >= rows * cols && dst.len() >= rows * cols);
    let (r8, c8) = (rows / 8 * 8, cols / 8 * 8);
    #[cfg(target_arch = "x86_64")]
    let tiled = if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX is available; every tile lies inside both slices (checked above).
        unsafe { transpose_tiles_avx(src, rows, cols, dst, r8, c8) };
        true
    } else {
        false
    };
    #[cfg(not(target_arch = "x86_64"))]
    let tiled = false;
    let (r0, c0) = if tiled { (r8, c8) } else { (0, 0) };
    // whatever the tiles did not cover: rows ≥ r0 (all columns), and columns ≥ c0
    for r in 0..rows {
        let row = &src[r * cols..(r + 1) * cols];
        let from = if r < r0 { c0 } else { 0 };
        for (c, &v) in row.iter().enumerate().skip(from) {
            dst[c * rows + r] = v;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn transpose_tiles_avx(
    src: &[f32],
    rows: usize,
    cols: usize,
    dst: &mut [f32],
    r8: usize,
    c8: usize,
) {
    use std::arch::x86_64::*;
    let (s, d) = (src.as_ptr(), dst.as_mut_ptr());
    for r in (0..r8).step_by(8) {
        for c in (0..c8).step_by(8) {
            let ld = |i: usize| _mm256_loadu_ps(s.add((r + i) * cols + c));
            let (a0, a1, a2, a3, a4, a5, a6, a7) =
                (ld(0), ld(1), ld(2), ld(3), ld(4), ld(5), ld(6), ld(7));
            let t0 = _mm256_unpacklo_ps(a0, a1);
            let t1 = _mm256_unpackhi_ps(a0, a1);
            let t2 = _mm256_unpacklo_ps(a2, a3);
            let t3 = _mm256_unpackhi_ps(a2, a3);
            let t4 = _mm256_unpacklo_ps(a4, a5);
            let t5 = _mm256_unpackhi_ps(a4, a5);
            let t6 = _mm256_unpacklo_ps(a6, a7);
            let t7 = _mm256_unpackhi_ps(a6, a7);
            let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
            let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
            let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
            let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
            let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
            let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
            let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
            let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
            let st = |i: usize, v: __m256| _mm256_storeu_ps(d.add((c + i) * rows + r), v);
            st(0, _mm256_permute2f128_ps::<0x20>(u0, u4));
            st(1, _mm256_permute2f128_ps::<0x20>(u1, u5));
            st(2, _mm256_permute2f128_ps::<0x20>(u2, u6));
            st(3, _mm256_permute2f128_ps::<0x20>(u3, u7));
            st(4, _mm256_permute2f128_ps::<0x31>(u0, u4));
            st(5, _mm256_permute2f128_ps::<0x31>(u1, u5));
            st(6, _mm256_permute2f128_ps::<0x31>(u2, u6));
            st(7, _mm256_permute2f128_ps::<0x31>(u3, u7));
        }
    }
}

super::simd_fn! { features("avx2", "fma");
/// `z[r, :] ← fma(tail[r, t], W[t, :], z[r, :])` for the tail columns `t` in order, with
/// `w_tail` the weight rows of those columns (`[ntail, width]`): the continuation of the
/// sequential FMA chains `gemm`'s regular kernels accumulate. `f32::mul_add` is exactly
/// rounded once with or without hardware FMA, so the result is the same either way.
fn fma_rows(z: &mut [f32], tail: &[f32], w_tail: &[f32], width: usize) {
    let ntail = w_tail.len() / width;
    for (zr, tr) in z.chunks_exact_mut(width).zip(tail.chunks_exact(ntail)) {
        for (&a, wr) in tr.iter().zip(w_tail.chunks_exact(width)) {
            for (v, &w) in zr.iter_mut().zip(wr) {
                *v = a.mul_add(w, *v);
            }
        }
    }
}
}

/// `g ← g·[y > 0]` (candle's fused ReLU backward: `if y > 0 { g } else { 0 }`).
fn relu_mask(g: &mut [f32], y: &[f32]) {
    assert_eq!(g.len(), y.len());
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX is available; the kernel stays inside both slices.
        done = unsafe { relu_mask_avx(g, y) };
    }
    for (g, &y) in g[done..].iter_mut().zip(&y[done..]) {
        *g = if y > 0.0 { *g } else { 0.0 };
    }
}

/// The 8-aligned head of [`relu_mask`] as compare-and-AND (autovectorised, the loop
/// becomes masked stores, which are microcoded and very slow on AMD); returns the count.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn relu_mask_avx(g: &mut [f32], y: &[f32]) -> usize {
    use std::arch::x86_64::*;
    let n = g.len().min(y.len()) / 8 * 8;
    let zero = _mm256_setzero_ps();
    let (gp, yp) = (g.as_mut_ptr(), y.as_ptr());
    for i in (0..n).step_by(8) {
        let keep = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_loadu_ps(yp.add(i)), zero);
        _mm256_storeu_ps(gp.add(i), _mm256_and_ps(_mm256_loadu_ps(gp.add(i)), keep));
    }
    n
}

super::simd_fn! {
/// `z ← z + b` row by row (candle's `x·W + ones·b`), then `max(·, 0)` when `relu`.
fn add_bias(z: &mut [f32], bias: &[f32], relu: bool) {
    let n = bias.len();
    if relu {
        for row in z.chunks_exact_mut(n) {
            for (v, &b) in row.iter_mut().zip(bias) {
                *v = (*v + b).max(0.0);
            }
        }
    } else {
        for row in z.chunks_exact_mut(n) {
            for (v, &b) in row.iter_mut().zip(bias) {
                *v += b;
            }
        }
    }
}
}

super::simd_fn! {
/// `t ← keep·t + (1−keep)·o` elementwise in f64, rounded once to f32.
pub(crate) fn soft_update(t: &mut [f32], o: &[f32], keep: f64) {
    let c = 1.0 - keep;
    for (x, &y) in t.iter_mut().zip(o) {
        *x = (keep * *x as f64 + c * y as f64) as f32;
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    use rand::{Rng, SeedableRng};

    fn uniform(r: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| r.random_range(-1.0f32..1.0)).collect()
    }

    /// `input_grad_rows` on subsets of every size equals the full pass: bit for bit on
    /// the rows computed (where `row_subset_exact` allows the split; the full pass runs
    /// otherwise), and zero (as the full pass's ±0) on the others. Sizes include the
    /// learning check's nets (15 → 64² → 1, batch 64), where small subsets must not split.
    #[test]
    fn row_subsets_match_the_full_input_gradient() {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        for (inp, hidden, b, ncols) in [
            (15, vec![64, 64], 64, 3),
            (24, vec![16, 16], 32, 3),
            (135, vec![256, 256, 256], 128, 3),
            (9, vec![8], 6, 2),
        ] {
            let net = FusedMlp::new("q", inp, &hidden, 1, &mut r).unwrap();
            let x = uniform(&mut r, b * inp);
            let mut cache = net.cache(b);
            net.forward_batch(&x, b, &mut cache);
            let mut wts = WeightsT::default();
            net.transpose_weights(&mut wts);
            let mut scratch = BackScratch::for_nets(&[&net], b);
            let mut sub = RowSubset::default();
            let mut split_seen = false;
            for n in 0..=b {
                // n rows chosen at random carry −1/B, the rest −0 (SAC's min mask)
                let mut rows: Vec<usize> = (0..b).collect();
                for i in 0..b {
                    rows.swap(i, r.random_range(i..b));
                }
                rows.truncate(n);
                rows.sort_unstable();
                let mut gout = vec![-0.0f32; b];
                for &i in &rows {
                    gout[i] = -1.0 / b as f32;
                }
                let first_col = inp - ncols;
                let mut full = vec![0.0; b * ncols];
                net.backward_transposed(
                    &[],
                    &cache,
                    &gout,
                    &mut scratch,
                    &wts,
                    None,
                    Some(InputGrad {
                        first_col,
                        out: &mut full,
                    }),
                );
                let mut part = vec![7.0; b * ncols];
                net.input_grad_rows(
                    &cache,
                    &gout,
                    &rows,
                    &mut scratch,
                    &wts,
                    &mut sub,
                    InputGrad {
                        first_col,
                        out: &mut part,
                    },
                );
                split_seen |= n < b && net.row_subset_exact(b, n, ncols);
                for i in 0..b * ncols {
                    let row = i / ncols;
                    if rows.binary_search(&row).is_ok() {
                        assert_eq!(
                            full[i].to_bits(),
                            part[i].to_bits(),
                            "{inp}→{hidden:?}, {n} of {b} rows: row {row}"
                        );
                    } else {
                        assert!(full[i] == 0.0 && part[i] == 0.0, "row {row} not zero");
                    }
                }
            }
            if hidden[0] >= 16 {
                assert!(split_seen, "{inp}→{hidden:?}: the subset path never ran");
            }
        }
    }

    /// The first layer split at the state columns (lead product, then the FMA chains
    /// continued over the action columns) equals the full forward pass bit for bit where
    /// `first_layer_splits` holds, and is refused where `gemm` would sum in blocks.
    #[test]
    fn split_first_layer_matches_the_full_forward() {
        let mut r = ChaCha8Rng::seed_from_u64(12);
        for (cols, tail, hidden, b) in [
            (132, 3, vec![256, 256, 256], 128),
            (12, 3, vec![64, 64], 64),
            (21, 3, vec![16, 16], 32),
            (3, 2, vec![4], 2),
            (500, 12, vec![32], 16),
        ] {
            let net = FusedMlp::new("q", cols + tail, &hidden, 1, &mut r).unwrap();
            assert!(net.first_layer_splits(b, cols));
            let lead_x = uniform(&mut r, b * cols);
            let tail_x = uniform(&mut r, b * tail);
            let mut x = vec![0.0; b * (cols + tail)];
            super::super::concat_rows(&mut x, &lead_x, cols, &tail_x, tail);
            let mut full = net.cache(b);
            net.forward_batch(&x, b, &mut full);
            let mut lead = vec![0.0; b * hidden[0]];
            net.first_layer_lead(&lead_x, cols, cols, b, &mut lead);
            let mut split = net.cache(b);
            net.forward_batch_from_lead(&lead, &tail_x, b, &mut split);
            for l in 0..hidden.len() + 1 {
                let (a, c) = (full.layer(l), split.layer(l));
                assert!(
                    a.iter().zip(c).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{cols}+{tail} → {hidden:?}, batch {b}: layer {l} differs"
                );
            }
        }
        let big = FusedMlp::new("q", 600, &[8], 1, &mut r).unwrap();
        assert!(!big.first_layer_splits(4, 590), "k > 512 must not split");
        assert!(!big.first_layer_splits(1, 300), "batch 1 must not split");
        let small = FusedMlp::new("q", 5, &[8], 1, &mut r).unwrap();
        assert!(!small.first_layer_splits(4, 2), "k ≤ 2 must not split");
    }

    #[test]
    fn transpose_any_shape() {
        for (r, c) in [
            (1, 1),
            (8, 8),
            (13, 7),
            (16, 24),
            (9, 8),
            (8, 9),
            (33, 256),
            (256, 6),
        ] {
            let src: Vec<f32> = (0..r * c).map(|i| i as f32).collect();
            let mut dst = vec![-1.0; r * c];
            transpose(&src, r, c, &mut dst);
            for i in 0..r {
                for j in 0..c {
                    assert_eq!(dst[j * r + i], src[i * c + j], "{r}×{c} at ({i}, {j})");
                }
            }
        }
    }
}
