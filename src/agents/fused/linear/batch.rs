//! The batch passes of [`FusedMlp`]: forward into an [`MlpCache`], backward into the
//! gradients asked for, and input gradients on a subset of rows, each product one `gemm`
//! call shaped like candle's.

use super::kernels::{add_bias, fma_rows, relu_mask, transpose};
use super::{BackScratch, FusedMlp, InputGrad, MlpCache, RowSubset, WeightsT, GEMM_ONE_BLOCK_K};
use crate::agents::fused::matmul;
use crate::agents::replay::gather_rows;

impl FusedMlp {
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
