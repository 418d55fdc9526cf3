//! Elementwise kernels of the [`FusedMlp`](super::FusedMlp) passes (bias+ReLU, ReLU
//! mask, FMA continuation, soft update), compiled for AVX2 where available, and the
//! weight transpose.

/// `dst [cols, rows] = srcᵀ` for `src [rows, cols]` row-major (8×8 register tiles with
/// AVX when available, scalar edges).
pub(super) fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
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

crate::agents::fused::simd_fn! { features("avx2", "fma");
/// `z[r, :] ← fma(tail[r, t], W[t, :], z[r, :])` for the tail columns `t` in order, with
/// `w_tail` the weight rows of those columns (`[ntail, width]`): the continuation of the
/// sequential FMA chains `gemm`'s regular kernels accumulate. `f32::mul_add` is exactly
/// rounded once with or without hardware FMA, so the result is the same either way.
pub(super) fn fma_rows(z: &mut [f32], tail: &[f32], w_tail: &[f32], width: usize) {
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
pub(super) fn relu_mask(g: &mut [f32], y: &[f32]) {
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

crate::agents::fused::simd_fn! {
/// `z ← z + b` row by row (candle's `x·W + ones·b`), then `max(·, 0)` when `relu`.
pub(super) fn add_bias(z: &mut [f32], bias: &[f32], relu: bool) {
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

crate::agents::fused::simd_fn! {
/// `t ← keep·t + (1−keep)·o` elementwise in f64, rounded once to f32.
pub(crate) fn soft_update(t: &mut [f32], o: &[f32], keep: f64) {
    let c = 1.0 - keep;
    for (x, &y) in t.iter_mut().zip(o) {
        *x = (keep * *x as f64 + c * y as f64) as f32;
    }
}
}
