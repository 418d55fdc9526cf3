//! The tanh-squashed Gaussian log-density used by SAC, against direct f64 evaluations of
//! the density of a = tanh(u), u ~ N(μ, σ²).

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the formulas

use candle_core::{Device, Tensor};
use mahdrl::agents::sac::{tanh_gaussian_log_prob_f64, tanh_gaussian_sample};

fn t(v: &[f32], b: usize) -> Tensor {
    Tensor::from_slice(v, (b, v.len() / b), &Device::Cpu).unwrap()
}

/// log p_a(a) = log φ((atanh a − μ)/σ) − log σ − log(1 − a²), straight from the definition.
fn direct_log_density(mu: f64, sigma: f64, a: f64) -> f64 {
    let u = a.atanh();
    let z = (u - mu) / sigma;
    let phi = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    (phi / sigma / (1.0 - a * a)).ln()
}

/// Runs the library's tensor implementation on a batch of 1-D points.
fn lib_log_probs(mu: &[f32], log_std: &[f32], u: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let b = u.len();
    let eps: Vec<f32> = (0..b)
        .map(|i| ((u[i] as f64 - mu[i] as f64) / (log_std[i] as f64).exp()) as f32)
        .collect();
    let (a, lp) = tanh_gaussian_sample(&t(mu, b), &t(log_std, b), &t(&eps, b)).unwrap();
    (
        a.flatten_all().unwrap().to_vec1().unwrap(),
        lp.flatten_all().unwrap().to_vec1().unwrap(),
    )
}

#[test]
fn log_prob_matches_direct_density_1d() {
    let cases: &[(f32, f32, f32)] = &[
        (0.0, 0.0, 0.3),
        (0.5, -0.5, 0.1),
        (-1.0, 0.3, -2.0),
        (2.0, -1.0, 2.5),
        (0.2, 1.0, -3.5),
        (-0.7, -2.0, -0.75),
        (1.5, 0.7, 4.0),
    ];
    let mu: Vec<f32> = cases.iter().map(|c| c.0).collect();
    let ls: Vec<f32> = cases.iter().map(|c| c.1).collect();
    let u: Vec<f32> = cases.iter().map(|c| c.2).collect();
    let (a, lp) = lib_log_probs(&mu, &ls, &u);
    for i in 0..cases.len() {
        let ai = (u[i] as f64).tanh();
        assert!((a[i] as f64 - ai).abs() < 1e-6);
        let want = direct_log_density(mu[i] as f64, (ls[i] as f64).exp(), ai);
        assert!(
            (lp[i] as f64 - want).abs() < 1e-4,
            "case {i}: {} vs {want}",
            lp[i]
        );
        let f64_impl = tanh_gaussian_log_prob_f64(&[mu[i] as f64], &[ls[i] as f64], &[u[i] as f64]);
        assert!((f64_impl - want).abs() < 1e-9, "f64 helper case {i}");
    }
}

#[test]
fn density_integrates_to_one() {
    // ∫_{-1}^{1} p_a(a) da = 1, midpoint rule on the library's density
    for &(mu, ls) in &[(0.3f32, -0.4f32), (-0.8, 0.0), (0.0, -1.5)] {
        let n = 20_000;
        let h = 2.0 / n as f64;
        let a: Vec<f64> = (0..n).map(|i| -1.0 + (i as f64 + 0.5) * h).collect();
        let u: Vec<f32> = a.iter().map(|x| x.atanh() as f32).collect();
        let (_, lp) = lib_log_probs(&vec![mu; n], &vec![ls; n], &u);
        let total: f64 = lp.iter().map(|l| (*l as f64).exp() * h).sum();
        assert!((total - 1.0).abs() < 2e-3, "μ {mu} log σ {ls}: ∫ = {total}");
    }
}

#[test]
fn log_prob_is_stable_when_tanh_saturates() {
    // In f32, tanh(u) rounds to ±1 here and a naive log(1 − a²) would be −∞.
    let u = [9.0f32, -12.0, 20.0, -30.0];
    let mu = [8.0f32, -11.0, 19.0, -29.0];
    let ls = [0.0f32; 4];
    let (_, lp) = lib_log_probs(&mu, &ls, &u);
    for i in 0..4 {
        let uu = u[i] as f64;
        // log(1 − tanh² u) = −2·log cosh u = −2(|u| + log((1 + e^{−2|u|})/2))
        let log_det = -2.0 * (uu.abs() + ((1.0 + (-2.0 * uu.abs()).exp()) / 2.0).ln());
        let z = uu - mu[i] as f64;
        let want = -0.5 * z * z - 0.5 * (2.0 * std::f64::consts::PI).ln() - log_det;
        assert!(lp[i].is_finite());
        assert!(
            (lp[i] as f64 - want).abs() < 1e-4,
            "u {uu}: {} vs {want}",
            lp[i]
        );
    }
}

#[test]
fn log_prob_sums_over_dimensions() {
    let mu = [0.1f32, -0.4, 0.9];
    let ls = [-0.2f32, 0.4, -1.0];
    let eps = [0.5f32, -1.2, 2.0];
    let (_, lp) = tanh_gaussian_sample(&t(&mu, 1), &t(&ls, 1), &t(&eps, 1)).unwrap();
    let lp = lp.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(lp.len(), 1);
    let mut want = 0.0;
    for i in 0..3 {
        let u = mu[i] as f64 + (ls[i] as f64).exp() * eps[i] as f64;
        want += direct_log_density(mu[i] as f64, (ls[i] as f64).exp(), u.tanh());
    }
    assert!((lp[0] as f64 - want).abs() < 1e-4);
}
