//! A second, allocation-free training backend for the learners: the same networks, losses,
//! gradients and Adam updates as the candle backend ([`crate::agents::sac`],
//! [`crate::agents::dqn`], [`crate::agents::ddpg`]), written directly on preallocated `f32`
//! buffers with the `gemm` crate (AVX-512 kernels, `Parallelism::None`: the caller runs the
//! per-UAV agents in parallel).
//!
//! * [`linear`]: [`FusedMlp`], the Linear+ReLU stack with the candle [`Mlp`]'s parameter
//!   layout, names and seeded initialisation; batch forward into an [`MlpCache`], a backward
//!   pass that computes only the gradients asked for, and batch-1 inference.
//! * [`adam`]: [`FusedAdam`], the candle [`Adam`] over flat moment vectors, stepping with
//!   the shared kernel [`crate::agents::adam::adam_update`].
//! * [`dqn`], [`sac`], [`ddpg`]: [`FusedDqn`], [`FusedSac`], [`FusedDdpg`], with the public
//!   API of the candle agents, the same losses in the same order and the same checkpoint
//!   format (a checkpoint written by one backend loads in the other).
//!
//! ## Numerics
//! Every step mirrors the candle graph operation by operation: each matrix product is the
//! same `gemm` call candle's CPU backend makes (same shape and strides, so the same kernel
//! and summation order), the bias is added after the product (candle adds `ones·b` to
//! `x·W`), and the elementwise parts of the losses and of their backward passes use
//! candle's formulas with its rounding (e.g. `(d·c)·2` for the MSE gradient) and its order
//! of gradient accumulation. The result agrees with the candle backend to a few ulps and is
//! usually bit-identical (`tests/fused_gate.rs` checks it).
//!
//! ## Allocation
//! Every buffer an update needs is allocated when the agent is built (for `params.batch`
//! rows) and reused; an update with a different batch size resizes the buffers once. The
//! only allocations left inside an update are the packing buffers `gemm` itself takes
//! for its larger products (its public API offers no way to pass them in).
//!
//! ## Speed
//! One SAC update at paper scale (obs 33, state 132, 256³, batch 128; ≈ 656 MFLOP by
//! [`crate::agents::flops::sac_update`], of which this backend executes ≈ 605) takes
//! ≈ 6.8–7.2 ms single-threaded on the 2-core AMD EPYC (Zen 4) build machine against
//! ≈ 12.2 ms for candle; one DQN update (13 → 256³ → 10, ≈ 139 MFLOP) ≈ 1.45 ms against
//! ≈ 1.9–2.0 ms (`benches/fused.rs`). About 85 % of the time is `gemm`'s microkernel at
//! ≈ 92 % of the core's measured FMA peak (≈ 115 GFLOP/s, `benches/peak.rs`); the rest is
//! the Adam passes (memory- and `sqrt`/`÷`-bound), the weight transposes, operand packing
//! and the elementwise passes. The savings over candle come from not building a graph,
//! not allocating tensors, skipping the unused gradients (frozen and target nets,
//! first-layer inputs, the state columns of `[s, a]`), work candle's graph repeats (each
//! Q net's state-column product shared by its two passes; each frozen Q net's actor-loss
//! backward on only the rows it is the minimum of), fusing the elementwise passes and
//! vectorising them, and not letting `gemm` pack operands that already sit in L2
//! ([`tune_gemm`]).
//!
//! [`Mlp`]: crate::agents::mlp::Mlp
//! [`Adam`]: crate::agents::adam::Adam

pub(crate) use crate::agents::simd_fn;

pub mod adam;
pub mod ddpg;
pub mod dqn;
pub mod linear;
pub mod sac;

/// Re-exported from [`crate::agents::replay`], where it lives beside [`DqnSlices`].
///
/// [`DqnSlices`]: crate::agents::replay::DqnSlices
pub use crate::agents::replay::ContinuousSlices;
pub use adam::FusedAdam;
pub use ddpg::FusedDdpg;
pub use dqn::FusedDqn;
pub use linear::{BackScratch, FusedMlp, InputGrad, MlpCache, WeightsT};
pub use sac::FusedSac;

use anyhow::{anyhow, bail};
use candle_core::{CpuStorage, Storage, Tensor};

use super::Result;

/// `dst = [dst +] lhs·rhs` for an `m×n` destination and inner size `k`, all operands given
/// by row and column strides (so any transpose is free). With `accumulate = false` the
/// call is exactly the one candle's CPU matmul makes (`read_dst = false`, α = 0, β = 1).
/// Bounds are checked; the destination must not overlap itself.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    dst_cs: usize,
    lhs: &[f32],
    lhs_rs: usize,
    lhs_cs: usize,
    rhs: &[f32],
    rhs_rs: usize,
    rhs_cs: usize,
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    let span = |r: usize, c: usize, rs: usize, cs: usize| (r - 1) * rs + (c - 1) * cs + 1;
    assert!(
        span(m, n, dst_rs, dst_cs) <= dst.len(),
        "matmul: dst too short"
    );
    assert!(
        (dst_cs >= 1 && (m == 1 || dst_rs > (n - 1) * dst_cs))
            || (dst_rs >= 1 && (n == 1 || dst_cs > (m - 1) * dst_rs)),
        "matmul: overlapping destination strides"
    );
    if k > 0 {
        assert!(
            span(m, k, lhs_rs, lhs_cs) <= lhs.len(),
            "matmul: lhs too short"
        );
        assert!(
            span(k, n, rhs_rs, rhs_cs) <= rhs.len(),
            "matmul: rhs too short"
        );
    }
    tune_gemm();
    // SAFETY: every element gemm touches lies inside the slices (checked above); `dst` is
    // an exclusive borrow, so it overlaps neither operand, and its strides do not alias.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_cs as isize,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            if accumulate { 1.0 } else { 0.0 },
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

/// Single-threaded `gemm` copies ("packs") a column-major left operand into panels once
/// the product has more than 8·6 = 48 columns; at these sizes (a 256×256 weight matrix,
/// 128–256 batch rows, all in L2) packing costs more than it saves, so it is raised to
/// 64·6 = 384 columns, process-wide, on the first product. Packing only copies operands:
/// the kernels, and so every result, are unchanged (candle's products included).
/// [`crate::parallel::init`] calls it too, so both backends run with it.
pub fn tune_gemm() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| gemm::set_lhs_packing_threshold_single_thread(64));
}

/// `½·mean((pred − target)²)` exactly as candle evaluates `half_mse` in `f32`
/// (sequential sum, then `·(1/n)`, then `·0.5`), returned as `f64`.
pub(crate) fn half_mse_value(diff: &[f32]) -> f64 {
    let mut s = 0.0f32;
    for &d in diff {
        s += d * d;
    }
    let inv_n = (1.0 / diff.len() as f64) as f32;
    (((s * inv_n) + 0.0) * 0.5 + 0.0) as f64
}

/// `mean(x)` as candle's `mean_all` in `f32` (sequential sum, then `·(1/n)`), as `f64`.
pub(crate) fn mean_value(x: &[f32]) -> f64 {
    let mut s = 0.0f32;
    for &v in x {
        s += v;
    }
    (s * (1.0 / x.len() as f64) as f32 + 0.0) as f64
}

/// The factor candle's backward of `half_mse` applies to `pred − target`:
/// `d loss / d pred = ((pred − target)·c)·2` with `c = 0.5·f32(1/n)`.
pub(crate) fn half_mse_grad_scale(n: usize) -> f32 {
    (1.0f32 * 0.5 + 0.0) * (1.0 / n as f64) as f32 + 0.0
}

/// `r + γ·(1 − done)·next` in candle's operation order and rounding.
#[inline]
pub(crate) fn td_target(reward: f32, done: f32, next: f32, gamma: f32) -> f32 {
    let not_done = (-done) * 1.0 + 1.0;
    reward + ((not_done * next) * gamma + 0.0)
}

/// A read guard on a tensor's CPU storage plus its contiguous element range.
pub(crate) struct TensorView<'a> {
    guard: std::sync::RwLockReadGuard<'a, Storage>,
    range: (usize, usize),
}

impl TensorView<'_> {
    pub(crate) fn f32(&self) -> Result<&[f32]> {
        match &*self.guard {
            Storage::Cpu(CpuStorage::F32(v)) => Ok(&v[self.range.0..self.range.1]),
            _ => bail!("expected a CPU f32 tensor"),
        }
    }

    pub(crate) fn u32(&self) -> Result<&[u32]> {
        match &*self.guard {
            Storage::Cpu(CpuStorage::U32(v)) => Ok(&v[self.range.0..self.range.1]),
            _ => bail!("expected a CPU u32 tensor"),
        }
    }
}

/// A contiguous version of `t` (the tensor itself, an `Arc` clone, when it already is).
pub(crate) fn contiguous(t: &Tensor) -> Result<Tensor> {
    Ok(if t.is_contiguous() {
        t.clone()
    } else {
        t.contiguous()?
    })
}

/// Borrows the data of a contiguous tensor (no copy).
pub(crate) fn view(t: &Tensor) -> Result<TensorView<'_>> {
    let (guard, layout) = t.storage_and_layout();
    let range = layout
        .contiguous_offsets()
        .ok_or_else(|| anyhow!("tensor is not contiguous"))?;
    Ok(TensorView { guard, range })
}

/// Largest elementwise relative difference `|a − b| / max(|a|, |b|, floor)` between two
/// slices (`f64::INFINITY` if the lengths differ). Handy for comparing backends.
pub fn max_rel_diff(a: &[f32], b: &[f32], floor: f64) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let (x, y) = (x as f64, y as f64);
            if x == y {
                0.0
            } else {
                (x - y).abs() / x.abs().max(y.abs()).max(floor)
            }
        })
        .fold(0.0, f64::max)
}

/// Runs `f` on the data of a `ContinuousBatch`, borrowed from its tensors (no copy when
/// they are contiguous, as replay batches always are).
pub(crate) fn with_continuous<R>(
    batch: &crate::agents::replay::ContinuousBatch,
    f: impl FnOnce(ContinuousSlices<'_>) -> Result<R>,
) -> Result<R> {
    let t = [
        contiguous(&batch.state)?,
        contiguous(&batch.obs)?,
        contiguous(&batch.action)?,
        contiguous(&batch.reward)?,
        contiguous(&batch.next_state)?,
        contiguous(&batch.next_obs)?,
        contiguous(&batch.done)?,
    ];
    let v = [
        view(&t[0])?,
        view(&t[1])?,
        view(&t[2])?,
        view(&t[3])?,
        view(&t[4])?,
        view(&t[5])?,
        view(&t[6])?,
    ];
    let demo = batch.demo.as_ref().map(contiguous).transpose()?;
    let demo_view = demo.as_ref().map(view).transpose()?;
    f(ContinuousSlices {
        state: v[0].f32()?,
        obs: v[1].f32()?,
        action: v[2].f32()?,
        reward: v[3].f32()?,
        next_state: v[4].f32()?,
        next_obs: v[5].f32()?,
        done: v[6].f32()?,
        demo: match &demo_view {
            Some(d) => d.f32()?,
            None => &[],
        },
    })
}

/// Writes rows `[left | right]` (widths `wl`, `wr`) into `dst [B, wl + wr]`.
pub(crate) fn concat_rows(dst: &mut [f32], left: &[f32], wl: usize, right: &[f32], wr: usize) {
    for ((d, l), r) in dst
        .chunks_exact_mut(wl + wr)
        .zip(left.chunks_exact(wl))
        .zip(right.chunks_exact(wr))
    {
        d[..wl].copy_from_slice(l);
        d[wl..].copy_from_slice(r);
    }
}
