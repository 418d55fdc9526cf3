//! `peak`: what this machine can do at all, so the training benchmarks' GFLOP/s can be read
//! as a fraction of it.
//!
//! * `fma/one_core`, `fma/all_cores`: the fp32 FMA peak, measured by a loop of independent
//!   256-bit FMAs (12 accumulators held in registers, enough to cover the FMA latency on both pipes) on one
//!   thread, and on one thread per core at once. On Zen 4 a 512-bit FMA issues as two
//!   256-bit halves, so AVX2 and AVX-512 have the same peak; AVX2 needs no newer compiler.
//! * `gemm/*`: the single-threaded `gemm` products one paper-scale update is made of
//!   (batch 128, 256-wide layers), called exactly as the fused backend calls them: the
//!   forward `x·W`, the weight gradient `xᵀ·gz` and the input gradient `gz·Wᵀ`.
//!
//! Throughput is in FLOP/s (2 per multiply-add): criterion's "elem/s".

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mahdrl::agents::fused::matmul;
use std::hint::black_box;
use std::time::Duration;

/// FLOP per call: 12 accumulators × 8 lanes × 2 FLOP × ITERS.
const ITERS: usize = 200_000;
const ACC: usize = 12;
const FLOP_PER_CALL: u64 = (ITERS * ACC * 8 * 2) as u64;

/// `ITERS` rounds of `ACC` independent `acc = acc·m + a` FMAs; returns a lane sum so the work
/// cannot be optimised away. Falls back to a plain loop without FMA (the figure is then
/// not a peak and the bench says so).
fn fma_loop(seed: f32) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { fma_loop_avx2(seed) };
        }
    }
    eprintln!("peak: no AVX2+FMA; the fma figures are not a hardware peak");
    let mut acc = [seed; ACC * 8];
    for _ in 0..ITERS {
        for a in acc.iter_mut() {
            *a = *a * 0.999_999 + 1e-7;
        }
    }
    acc.iter().sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop_avx2(seed: f32) -> f32 {
    use std::arch::x86_64::*;
    let m = _mm256_set1_ps(0.999_999);
    let a = _mm256_set1_ps(1e-7);
    let mut acc = [_mm256_set1_ps(seed); ACC];
    for _ in 0..ITERS {
        for r in acc.iter_mut() {
            *r = _mm256_fmadd_ps(*r, m, a);
        }
    }
    let mut s = _mm256_setzero_ps();
    for r in acc {
        s = _mm256_add_ps(s, r);
    }
    let mut lanes = [0.0f32; 8];
    _mm256_storeu_ps(lanes.as_mut_ptr(), s);
    lanes.iter().sum()
}

fn fma(c: &mut Criterion) {
    // one pool thread per core (the global pool `mahdrl::parallel::init` builds)
    let cores = mahdrl::parallel::init(None);
    let mut group = c.benchmark_group("fma");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    group.throughput(Throughput::Elements(FLOP_PER_CALL));
    group.bench_function("one_core", |b| b.iter(|| fma_loop(black_box(1.0))));
    group.throughput(Throughput::Elements(FLOP_PER_CALL * cores as u64));
    group.bench_function(format!("all_cores_{cores}"), |b| {
        b.iter(|| {
            rayon::broadcast(|ctx| fma_loop(black_box(1.0 + ctx.index() as f32)))
                .into_iter()
                .sum::<f32>()
        })
    });
    group.finish();
}

fn gemm_shapes(c: &mut Criterion) {
    let (b, h) = (128usize, 256usize);
    let fill = |n: usize| -> Vec<f32> { (0..n).map(|i| ((i % 97) as f32 - 48.0) / 97.0).collect() };
    let (x, w, gz) = (fill(b * h), fill(h * h), fill(b * h));
    let wt = fill(h * h);
    let mut dst = vec![0.0f32; h * h];
    let mut group = c.benchmark_group("gemm");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements((2 * b * h * h) as u64));
    // z [B, out] = x [B, in] · W [in, out]
    group.bench_function("forward_128x256x256", |bch| {
        bch.iter(|| {
            matmul(b, h, h, &mut dst, h, 1, &x, h, 1, &w, h, 1, false);
            black_box(&dst);
        })
    });
    // dW [in, out] = xᵀ · gz
    group.bench_function("weight_grad_256x256x128", |bch| {
        bch.iter(|| {
            matmul(h, h, b, &mut dst, h, 1, &x, 1, h, &gz, h, 1, false);
            black_box(&dst);
        })
    });
    // dh [B, in] = gz · Wᵀ, with Wᵀ stored row-major (as `WeightsT`)
    group.bench_function("input_grad_128x256x256", |bch| {
        bch.iter(|| {
            matmul(b, h, h, &mut dst, h, 1, &gz, h, 1, &wt, h, 1, false);
            black_box(&dst);
        })
    });
    group.finish();
}

criterion_group!(benches, fma, gemm_shapes);
criterion_main!(benches);
