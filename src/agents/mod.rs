//! Learners of the two-tier trainer (MODEL.md §9): tier-1 SAC (and the DDPG benchmark),
//! tier-2 DQN, and their building blocks. Nothing here knows about radio physics; every
//! learner sees plain `f32` vectors.
//!
//! Two backends compute the same learners bit for bit: candle (graphs and autodiff, the
//! reference) and [`fused`] (hand-written forward and backward passes on preallocated
//! buffers, the faster default). What both share is written once, outside [`fused`]:
//!
//! * [`sac`], [`dqn`], [`ddpg`]: the hyper-parameters ([`sac::SacParams`], …), the loss
//!   definitions (module docs), the loss reports, the policy / greedy / exploration math,
//!   and the candle agents.
//! * [`adam`]: the Adam kernel and its per-step coefficients, the optimiser checkpoint
//!   keys, and the candle optimiser.
//! * [`replay`]: ring-buffer replay memories and the batches they sample, as tensors or as
//!   plain slices ([`replay::ContinuousSlices`], [`replay::DqnSlices`]).
//! * [`ckpt`]: the safetensors container and every learner's checkpoint layout
//!   ([`ckpt::AgentLayout`]), so a file written by one backend loads in the other.
//! * [`mlp`]: the candle Linear+ReLU stack with seeded PyTorch-style init, soft/hard target
//!   updates; [`fused::FusedMlp`] draws the same initial weights.
//! * [`fused`]: the fused backend's networks, Adam and agents.
//! * [`flops`]: operation counts of one update (for the benches).
//! * [`learner`]: the per-tier traits ([`learner::Tier1Learner`], [`learner::Tier2Learner`])
//!   both backends implement; the trainer and the test-stage controller use only these.
//!
//! Everything runs in `f32` on the CPU. The agents' randomness (initialisation, SAC's policy
//! noise, DDPG's exploration noise) comes from `rand_chacha::ChaCha8Rng` streams they own
//! and checkpoint, so runs are reproducible and resume exactly; DQN's ε-greedy exploration
//! and replay sampling are the trainer's, from its own stream.

/// Defines a function whose body is compiled twice, for the baseline target and with
/// AVX2 enabled, and runs the AVX2 build when the CPU supports it (a cached atomic load
/// per call). The elementwise kernels (Adam, bias+ReLU, ReLU masks, soft updates) are
/// otherwise vectorised for SSE2 only. (AVX2 rather than AVX-512: `avx512f` as a
/// `target_feature` needs Rust 1.89, above this crate's MSRV, and on Zen 4 the two run
/// these memory-bound loops at the same speed.) Only the instruction set changes: Rust
/// never contracts `a·b + c` into an FMA, and vector `sqrt`, `÷`, `max` are exactly
/// rounded like their scalar forms, so both builds give bit-identical results.
///
/// `simd_fn! { features("avx2", "fma"); fn … }` enables (and checks for) other features;
/// with `fma`, an explicit `f32::mul_add` becomes one instruction instead of a library
/// call, exactly rounded either way.
macro_rules! simd_fn {
    (features($($feat:tt),+); $(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn imp($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature($(enable = $feat),+)]
                unsafe fn fast($($arg: $ty),*) {
                    imp($($arg),*)
                }
                if true $(&& std::arch::is_x86_feature_detected!($feat))+ {
                    // SAFETY: the CPU supports the features `fast` is compiled for.
                    return unsafe { fast($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $crate::agents::simd_fn! { features("avx2"); $(#[$m])* $vis fn $name($($arg: $ty),*) $body }
    };
}
pub(crate) use simd_fn;

pub mod adam;
pub mod ckpt;
pub mod ddpg;
pub mod dqn;
pub mod flops;
pub mod fused;
pub mod learner;
pub mod mlp;
pub mod replay;
pub mod reward_norm;
pub mod sac;

/// Result type of the learners (errors carry context via `anyhow`).
pub type Result<T> = anyhow::Result<T>;

/// The device every learner runs on (candle CPU).
pub const DEVICE: candle_core::Device = candle_core::Device::Cpu;

/// Exponential per-episode schedule: `start·(end/start)^(episode/(total−1))`.
///
/// `episode` is 0-based, so episode 0 gives `start` and episode `total−1` gives `end`;
/// with `total ≤ 1` the value is `start`. Episodes past the end keep following the curve
/// (callers should not go there). Used for the DQN learning rate and ε (MODEL.md §9).
pub fn exp_decay(start: f64, end: f64, episode: usize, total_episodes: usize) -> f64 {
    if total_episodes <= 1 {
        return start;
    }
    let frac = episode as f64 / (total_episodes - 1) as f64;
    start * (end / start).powf(frac)
}

/// `start·max(0, 1 − episode/over)`: a linear fall from `start` at episode 0 to 0 at
/// episode `over` and after (`episode` 0-based; `over` = 0 keeps `start`). Used for
/// `sac.bc_decay_episodes`.
pub fn linear_decay(start: f64, episode: usize, over: usize) -> f64 {
    if over == 0 {
        return start;
    }
    start * (1.0 - episode as f64 / over as f64).max(0.0)
}

/// `½·mean((pred − target)²)` over all elements (the paper's MSE losses).
pub(crate) fn half_mse(
    pred: &candle_core::Tensor,
    target: &candle_core::Tensor,
) -> Result<candle_core::Tensor> {
    Ok((pred.sub(target)?.sqr()?.mean_all()? * 0.5)?)
}

/// `mean(huber_δ(d))` over the TD errors `d`, with `huber_δ(d) = ½d²` for `|d| ≤ δ` and
/// `δ·(|d| − ½δ)` beyond (sequential `f32` sum, then `·f32(1/n)`), as `f64`; both backends
/// report it for a Huber DQN loss.
pub(crate) fn huber_value(diff: &[f32], delta: f32) -> f64 {
    let mut s = 0.0f32;
    for &d in diff {
        let a = d.abs();
        s += if a <= delta {
            0.5 * d * d
        } else {
            delta * (a - 0.5 * delta)
        };
    }
    (s * (1.0 / diff.len() as f64) as f32) as f64
}

/// The regression target `y' = q − clamp(q − y, −δ, δ)`: `½(q − y')²` has the gradient
/// `clamp(q − y, −δ, δ)` of `huber_δ(q − y)` (the TD-error clipping of Mnih et al. 2015).
#[inline]
pub(crate) fn huber_target(q: f32, y: f32, delta: f32) -> f32 {
    q - (q - y).clamp(-delta, delta)
}

/// `sqrt(Σ g²)` over every gradient in `f64`: element i of the concatenation goes to
/// accumulator i mod 8, and the 8 are added in order at the end, so the result does not
/// depend on how the gradients are split into slices (both backends split them
/// differently) and the sum is not one long dependency chain.
pub(crate) fn global_norm<'a>(grads: impl IntoIterator<Item = &'a [f32]>) -> f64 {
    const LANES: usize = 8;
    let mut acc = [0.0f64; LANES];
    let mut i = 0usize;
    for g in grads {
        // the head up to the next multiple of 8 of the running index, then whole chunks
        let head = ((LANES - i % LANES) % LANES).min(g.len());
        for &x in &g[..head] {
            acc[i % LANES] += x as f64 * x as f64;
            i += 1;
        }
        let mut chunks = g[head..].chunks_exact(LANES);
        for c in &mut chunks {
            for (a, &x) in acc.iter_mut().zip(c) {
                *a += x as f64 * x as f64;
            }
        }
        i += g.len() - head - chunks.remainder().len();
        for &x in chunks.remainder() {
            acc[i % LANES] += x as f64 * x as f64;
            i += 1;
        }
    }
    acc.iter().sum::<f64>().sqrt()
}

/// The factor `max_norm / (norm + 1e−6)` by which gradients of global norm `norm` are
/// scaled when it exceeds `max_norm` (PyTorch's `clip_grad_norm_`); `None`: no scaling.
pub(crate) fn clip_factor(norm: f64, max_norm: Option<f64>) -> Option<f32> {
    let max_norm = max_norm?;
    let c = max_norm / (norm + 1e-6);
    (c < 1.0).then_some(c as f32)
}

/// `(mean |x|, max |x|)` (mean summed in `f64`); `(NaN, NaN)` for no values.
pub(crate) fn abs_mean_max(x: &[f32]) -> (f64, f64) {
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut s = 0.0f64;
    let mut m = 0.0f64;
    for &v in x {
        let a = v.abs() as f64;
        s += a;
        m = m.max(a);
    }
    (s / x.len() as f64, m)
}

/// The value of a one-element tensor as `f64`.
pub(crate) fn scalar(t: &candle_core::Tensor) -> Result<f64> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?[0] as f64)
}

/// `n` standard-normal `f32` draws from `rng` (as [`fill_normals`]).
pub(crate) fn normals(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<f32> {
    let mut out = vec![0.0; n];
    fill_normals(rng, &mut out);
    out
}

/// Fills `out` with standard-normal `f32` draws from `rng`, in order (both backends draw
/// their policy and exploration noise this way, so they consume the stream identically).
pub(crate) fn fill_normals(rng: &mut rand_chacha::ChaCha8Rng, out: &mut [f32]) {
    use rand::Rng;
    for x in out {
        *x = rng.sample::<f32, _>(rand_distr::StandardNormal);
    }
}

#[cfg(test)]
mod tests {
    use super::{exp_decay, global_norm, linear_decay};

    #[test]
    fn global_norm_does_not_depend_on_the_slicing() {
        // 3² + 4² = 25 → 5
        assert_eq!(global_norm([[3.0f32, 4.0].as_slice()]), 5.0);
        let v: Vec<f32> = (0..1000)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) * 1e-3)
            .collect();
        let whole = global_norm([v.as_slice()]);
        let exact = v.iter().map(|&x| x as f64 * x as f64).sum::<f64>().sqrt();
        assert!((whole - exact).abs() < 1e-12 * exact);
        for cuts in [
            vec![1, 7, 9, 500],
            vec![3],
            vec![8, 16, 999],
            vec![0, 0, 13],
        ] {
            let mut parts = Vec::new();
            let mut at = 0;
            for &c in &cuts {
                parts.push(&v[at..c]);
                at = c;
            }
            parts.push(&v[at..]);
            assert_eq!(global_norm(parts), whole, "cuts {cuts:?}");
        }
        assert_eq!(global_norm(std::iter::empty::<&[f32]>()), 0.0);
    }

    #[test]
    fn linear_decay_by_hand() {
        // 100·(1 − 0/400) = 100; 100·(1 − 100/400) = 75; 100·(1 − 399/400) = 0.25
        assert_eq!(linear_decay(100.0, 0, 400), 100.0);
        assert_eq!(linear_decay(100.0, 100, 400), 75.0);
        assert!((linear_decay(100.0, 399, 400) - 0.25).abs() < 1e-12);
        // 0 from `over` on, never negative
        assert_eq!(linear_decay(100.0, 400, 400), 0.0);
        assert_eq!(linear_decay(100.0, 1000, 400), 0.0);
        assert_eq!(linear_decay(2.5, 7, 0), 2.5);
    }

    #[test]
    fn exp_decay_endpoints_and_midpoint() {
        assert_eq!(exp_decay(0.9, 0.02, 0, 2000), 0.9);
        assert!((exp_decay(0.9, 0.02, 1999, 2000) - 0.02).abs() < 1e-15);
        // geometric mean at the midpoint of a 3-episode run
        assert!((exp_decay(0.01, 1e-6, 1, 3) - (0.01f64 * 1e-6).sqrt()).abs() < 1e-15);
        assert_eq!(exp_decay(0.5, 0.1, 0, 1), 0.5);
        assert_eq!(exp_decay(0.5, 0.1, 7, 0), 0.5);
        // monotone decreasing
        let mut prev = f64::INFINITY;
        for e in 0..10 {
            let v = exp_decay(0.9, 0.02, e, 10);
            assert!(v < prev);
            prev = v;
        }
    }
}
