//! SAC: losses and the temperature step checked against hand computations, the
//! frozen-critic property of the actor step, soft target arithmetic, a tiny learning
//! problem and the checkpoint round trip.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the formulas

use candle_core::{Device, Tensor};
use mahdrl::agents::ckpt::Checkpoint;
use mahdrl::agents::mlp::Mlp;
use mahdrl::agents::replay::SacBatch;
use mahdrl::agents::sac::{SacAgent, SacParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::params_of;

const O: usize = 2;
const S: usize = 3;
const A: usize = 3;
const B: usize = 4;

fn params() -> SacParams {
    SacParams {
        obs_dim: O,
        state_dim: S,
        act_dim: A,
        hidden: vec![4],
        lr: 1e-3,
        alpha_lr: 0.01,
        alpha0: 0.5,
        target_entropy: -3.0,
        gamma: 0.9,
        tau: 0.99,
        batch: B,
        alpha_min: 0.0,
        bc_weight: 0.0,
    }
}

struct Data {
    state: Vec<f32>,
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    next_state: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
    eps: Vec<f32>,
}

fn data(seed: u64) -> Data {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut v = |n: usize, lo: f32, hi: f32| -> Vec<f32> {
        (0..n).map(|_| r.random_range(lo..hi)).collect()
    };
    Data {
        state: v(B * S, -1.0, 1.0),
        obs: v(B * O, -1.0, 1.0),
        action: v(B * A, -1.0, 1.0),
        reward: v(B, -2.0, 2.0),
        next_state: v(B * S, -1.0, 1.0),
        next_obs: v(B * O, -1.0, 1.0),
        done: vec![0.0, 1.0, 0.0, 0.0],
        eps: v(B * A, -2.0, 2.0),
    }
}

fn batch(d: &Data) -> SacBatch {
    SacBatch::from_slices(
        B,
        &d.state,
        &d.obs,
        &d.action,
        &d.reward,
        &d.next_state,
        &d.next_obs,
        &d.done,
    )
    .unwrap()
}

fn eps_tensor(d: &Data) -> Tensor {
    Tensor::from_slice(&d.eps, (B, A), &Device::Cpu).unwrap()
}

fn f(net: &Mlp, x: &[f32]) -> f64 {
    net.forward_vec(x).unwrap()[0] as f64
}

fn close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol * want.abs().max(1.0),
        "{what}: got {got}, want {want}"
    );
}

/// −2·log cosh u, i.e. log(1 − tanh² u), without catastrophic cancellation.
fn log_sech2(u: f64) -> f64 {
    -2.0 * (u.abs() + ((1.0 + (-2.0 * u.abs()).exp()) / 2.0).ln())
}

#[test]
fn update_losses_and_alpha_step_match_hand_computation() {
    let p = params();
    let mut agent = SacAgent::new(p.clone(), 7).unwrap();
    // push some log-stds outside [−20, 2] to exercise the clamp: bias of the log-std heads
    let mut bias = agent.actor().param_values().unwrap()[3].1.clone();
    assert_eq!(bias.len(), 2 * A);
    bias[A] = 6.0;
    bias[A + 1] = -30.0;
    agent.actor().set_param("l1.bias", &bias).unwrap();

    let d = data(1);
    let (alpha, log_alpha0) = (agent.alpha(), agent.log_alpha_value());
    close(alpha, 0.5, 1e-7, "alpha0");

    let mut lv = 0.0;
    let (mut lq1, mut lq2) = (0.0, 0.0);
    let mut lpi = 0.0;
    let mut sum_lp_h = 0.0;
    let mut sum_lp = 0.0;
    let (mut q_abs_sum, mut q_abs_max, mut v_err_mean) = (0.0, 0.0f64, 0.0);
    for b in 0..B {
        let obs = &d.obs[b * O..(b + 1) * O];
        let st = &d.state[b * S..(b + 1) * S];
        let (mean, log_std) = agent.policy(obs).unwrap();
        assert!(log_std.iter().all(|l| (-20.0..=2.0).contains(l)));
        let mut logp = 0.0;
        let mut sa = st.to_vec();
        for i in 0..A {
            let e = d.eps[b * A + i] as f64;
            let ls = log_std[i] as f64;
            let u = mean[i] as f64 + ls.exp() * e;
            logp += -0.5 * e * e - ls - 0.5 * (2.0 * std::f64::consts::PI).ln() - log_sech2(u);
            sa.push(u.tanh() as f32);
        }
        let qmin = f(agent.q1(), &sa).min(f(agent.q2(), &sa));
        let vt = qmin - alpha * logp;
        lv += 0.5 * (f(agent.v(), st) - vt).powi(2) / B as f64;
        // ∂L_V/∂(V's output bias) = mean(V(s) − target)
        v_err_mean += (f(agent.v(), st) - vt) / B as f64;
        let y = d.reward[b] as f64
            + p.gamma
                * (1.0 - d.done[b] as f64)
                * f(agent.v_target(), &d.next_state[b * S..(b + 1) * S]);
        let mut sa_buf = st.to_vec();
        sa_buf.extend_from_slice(&d.action[b * A..(b + 1) * A]);
        lq1 += 0.5 * (f(agent.q1(), &sa_buf) - y).powi(2) / B as f64;
        lq2 += 0.5 * (f(agent.q2(), &sa_buf) - y).powi(2) / B as f64;
        for q in [f(agent.q1(), &sa_buf), f(agent.q2(), &sa_buf)] {
            q_abs_sum += q.abs() / (2 * B) as f64;
            q_abs_max = q_abs_max.max(q.abs());
        }
        lpi += (alpha * logp - qmin) / B as f64;
        sum_lp_h += (logp + p.target_entropy) / B as f64;
        sum_lp += logp / B as f64;
    }
    let la = -log_alpha0 * sum_lp_h;

    let vt_before = agent.v_target().param_values().unwrap();
    let l = agent
        .update_with_noise(&batch(&d), &eps_tensor(&d))
        .unwrap();
    close(l.loss_v, lv, 1e-5, "loss_v");
    close(l.loss_q1, lq1, 1e-5, "loss_q1");
    close(l.loss_q2, lq2, 1e-5, "loss_q2");
    close(l.loss_q, 0.5 * (lq1 + lq2), 1e-5, "loss_q");
    close(l.loss_actor, lpi, 1e-5, "loss_actor");
    close(l.loss_alpha, la, 1e-5, "loss_alpha");
    close(l.log_prob, sum_lp, 1e-5, "log_prob");
    assert_eq!(l.alpha, alpha);
    close(l.q_abs_mean, q_abs_sum, 1e-6, "q_abs_mean");
    close(l.q_abs_max, q_abs_max, 1e-6, "q_abs_max");
    // gradient norms: after the first Adam step m = 0.1·g, so ‖g‖ = sqrt(Σ (m/0.1)²) over
    // each optimiser's moments; V's output-bias gradient is the mean error above
    let mut file = mahdrl::agents::ckpt::TensorFile::new();
    agent.export(&mut file).unwrap();
    let moments = |prefix: &str| -> Vec<(String, Vec<f32>)> {
        file.arrays
            .iter()
            .filter(|(k, _)| k.starts_with(&format!("{prefix}.m.")))
            .map(|(k, v)| match v {
                mahdrl::agents::ckpt::Array::F32 { data, .. } => (k.clone(), data.clone()),
                _ => panic!("{k}"),
            })
            .collect()
    };
    let norm = |m: &[(String, Vec<f32>)]| {
        m.iter()
            .flat_map(|(_, v)| v.iter().map(|&x| (x as f64 / 0.1).powi(2)))
            .sum::<f64>()
            .sqrt()
    };
    close(l.grad_norm_q, norm(&moments("opt.q")), 1e-5, "grad_norm_q");
    close(l.grad_norm_v, norm(&moments("opt.v")), 1e-5, "grad_norm_v");
    close(
        l.grad_norm_actor,
        norm(&moments("opt.actor")),
        1e-5,
        "grad_norm_actor",
    );
    let v_moments = moments("opt.v");
    let (_, v_out_bias) = v_moments
        .iter()
        .find(|(k, v)| k.ends_with("l1.bias") && v.len() == 1)
        .expect("V output bias moment");
    close(
        v_out_bias[0] as f64 / 0.1,
        v_err_mean,
        1e-5,
        "V output-bias gradient",
    );
    assert!(l.grad_norm_v >= (v_err_mean).abs());

    // temperature: dL/dlogα = −mean(logπ + H̃); Adam's first step moves log α by
    // −lr·g/(|g| + ε) ≈ −lr·sign(g)
    let g = -sum_lp_h;
    let want_log_alpha = log_alpha0 - p.alpha_lr * g / (g.abs() + 1e-8);
    close(
        agent.log_alpha_value(),
        want_log_alpha,
        1e-6,
        "log alpha after",
    );
    close(agent.alpha(), want_log_alpha.exp(), 1e-6, "alpha after");
    assert!((agent.log_alpha_value() - log_alpha0).abs() > 0.9 * p.alpha_lr);

    // target V: V̄ ← τ·V̄ + (1−τ)·V_new, element by element
    let v_new = agent.v().param_values().unwrap();
    let vt_after = agent.v_target().param_values().unwrap();
    for ((old, new), online) in vt_before.iter().zip(&vt_after).zip(&v_new) {
        for i in 0..old.1.len() {
            let want = p.tau * old.1[i] as f64 + (1.0 - p.tau) * online.1[i] as f64;
            assert!((new.1[i] as f64 - want).abs() < 1e-7, "{}[{i}]", new.0);
        }
    }
}

/// `L_BC = λ·(1/B)·Σ_b d_b·Σᵢ(tanh μ_bi − a_bi)²`, λ = β·mean_b |min(Q1,Q2)(s_b, a_θ,b)|, on
/// rows 0 and 2 of 4 flagged as demonstrations, β = 0.4. Its gradient at the actor's output
/// bias of mean head i is `λ/B·Σ_b d_b·2(tanh μ_bi − a_bi)(1 − tanh²μ_bi)`, and nothing at the
/// log-std heads: compared as the difference of the first Adam moments (m = 0.1·g) of two
/// agents alike but for β. Every other network and α are untouched by it.
#[test]
fn the_behaviour_cloning_term_and_its_gradient_by_hand() {
    let beta = 0.4;
    let with_bc = SacParams {
        bc_weight: beta,
        ..params()
    };
    let mut agent = SacAgent::new(with_bc, 7).unwrap();
    let mut plain = SacAgent::new(params(), 7).unwrap();
    let d = data(1);
    let demo = [1.0f32, 0.0, 1.0, 0.0];
    let (mut q_abs, mut squares) = (0.0, 0.0);
    let mut d_bias = [0.0f64; A];
    for b in 0..B {
        let obs = &d.obs[b * O..(b + 1) * O];
        let (mean, log_std) = agent.policy(obs).unwrap();
        let mut sa = d.state[b * S..(b + 1) * S].to_vec();
        for i in 0..A {
            let u = mean[i] as f64 + (log_std[i] as f64).exp() * d.eps[b * A + i] as f64;
            sa.push(u.tanh() as f32);
        }
        q_abs += f(agent.q1(), &sa).min(f(agent.q2(), &sa)).abs() / B as f64;
        for i in 0..A {
            let t = (mean[i] as f64).tanh();
            let diff = t - d.action[b * A + i] as f64;
            squares += demo[b] as f64 * diff * diff;
            d_bias[i] += demo[b] as f64 * 2.0 * diff * (1.0 - t * t);
        }
    }
    let lambda = beta * q_abs;
    let flagged = batch(&d).with_demo(&demo).unwrap();
    let l = agent.update_with_noise(&flagged, &eps_tensor(&d)).unwrap();
    let l0 = plain.update_with_noise(&flagged, &eps_tensor(&d)).unwrap();
    close(l.loss_bc, lambda * squares / B as f64, 1e-5, "loss_bc");
    assert_eq!(l0.loss_bc, 0.0);
    // the other losses are those of the plain update
    assert_eq!(
        (l.loss_actor, l.loss_q, l.loss_v),
        (l0.loss_actor, l0.loss_q, l0.loss_v)
    );
    let first_moment = |a: &SacAgent, key: &str| -> Vec<f32> {
        let mut file = mahdrl::agents::ckpt::TensorFile::new();
        a.export(&mut file).unwrap();
        file.f32(key).unwrap().1.to_vec()
    };
    let key = "opt.actor.m.actor.l1.bias";
    let (m, m0) = (first_moment(&agent, key), first_moment(&plain, key));
    for i in 0..A {
        let g = (m[i] as f64 - m0[i] as f64) / 0.1;
        close(
            g,
            lambda * d_bias[i] / B as f64,
            1e-4,
            &format!("∂L_BC/∂bias[{i}]"),
        );
    }
    assert_eq!(
        m[A..],
        m0[A..],
        "the log-std heads get no gradient from L_BC"
    );
    for key in ["opt.q.m.q1.l0.weight", "opt.v.m.v.l0.weight", "log_alpha"] {
        assert_eq!(
            first_moment(&agent, key),
            first_moment(&plain, key),
            "{key}"
        );
    }
    // a batch without flags clones nothing
    let mut again = SacAgent::new(
        SacParams {
            bc_weight: beta,
            ..params()
        },
        7,
    )
    .unwrap();
    let l2 = again
        .update_with_noise(&batch(&d), &eps_tensor(&d))
        .unwrap();
    assert_eq!(l2, l0);
}

#[test]
fn the_temperature_stops_at_its_floor() {
    // H̃ = −100: dL/dlog α = −mean(log π + H̃) > 0 for any log π here, so Adam's first step
    // lowers log α by ≈ alpha_lr = 0.5: ln 0.5 − 0.5 → α ≈ 0.30 without a floor; with
    // alpha_min = 0.45 log α stops at f32(ln 0.45).
    let d = data(1);
    let mut p = params();
    p.target_entropy = -100.0;
    p.alpha_lr = 0.5;
    let mut free = SacAgent::new(p.clone(), 7).unwrap();
    free.update_with_noise(&batch(&d), &eps_tensor(&d)).unwrap();
    close(
        free.alpha(),
        (0.5f64.ln() - 0.5).exp(),
        1e-4,
        "alpha without a floor",
    );
    p.alpha_min = 0.45;
    let mut floored = SacAgent::new(p, 7).unwrap();
    let l = floored
        .update_with_noise(&batch(&d), &eps_tensor(&d))
        .unwrap();
    close(l.alpha, 0.5, 1e-7, "the update used the α before its step");
    assert_eq!(floored.log_alpha_value(), (0.45f64.ln() as f32) as f64);
    let mut bad = params();
    bad.alpha_min = -1.0;
    assert!(SacAgent::new(bad, 1).is_err());
}

#[test]
fn actor_step_leaves_critics_untouched() {
    let mut agent = SacAgent::new(params(), 3).unwrap();
    let d = data(2);
    let frozen_before = params_of(&[agent.q1(), agent.q2(), agent.v(), agent.v_target()]);
    let actor_before = agent.actor().param_values().unwrap();
    let la_before = agent.log_alpha_value();
    agent.actor_step(&batch(&d), &eps_tensor(&d)).unwrap();
    let frozen_after = params_of(&[agent.q1(), agent.q2(), agent.v(), agent.v_target()]);
    assert_eq!(frozen_before, frozen_after, "actor step changed a critic");
    assert_eq!(la_before, agent.log_alpha_value());
    let actor_after = agent.actor().param_values().unwrap();
    let changed = actor_before
        .iter()
        .zip(&actor_after)
        .filter(|(a, b)| a.1 != b.1)
        .count();
    assert_eq!(
        changed,
        actor_before.len(),
        "every actor tensor should move"
    );
}

#[test]
fn full_update_equals_its_separate_parts() {
    // Each network of the full update moves exactly as it would under its own loss alone:
    // in particular Q gets nothing from the actor loss and the actor nothing from V/Q losses.
    let d = data(4);
    let (b, e) = (batch(&d), eps_tensor(&d));
    let mut full = SacAgent::new(params(), 11).unwrap();
    let mut q_only = SacAgent::new(params(), 11).unwrap();
    let mut v_only = SacAgent::new(params(), 11).unwrap();
    let mut pi_only = SacAgent::new(params(), 11).unwrap();
    let mut a_only = SacAgent::new(params(), 11).unwrap();
    full.update_with_noise(&b, &e).unwrap();
    q_only.q_step(&b).unwrap();
    v_only.v_step(&b, &e).unwrap();
    pi_only.actor_step(&b, &e).unwrap();
    a_only.alpha_step(&b, &e).unwrap();
    assert_eq!(
        params_of(&[full.q1(), full.q2()]),
        params_of(&[q_only.q1(), q_only.q2()])
    );
    assert_eq!(params_of(&[full.v()]), params_of(&[v_only.v()]));
    assert_eq!(params_of(&[full.actor()]), params_of(&[pi_only.actor()]));
    assert_eq!(full.log_alpha_value(), a_only.log_alpha_value());
    // and the single-part agents left everything else alone
    let fresh = SacAgent::new(params(), 11).unwrap();
    assert_eq!(
        params_of(&[q_only.actor(), q_only.v(), q_only.v_target()]),
        params_of(&[fresh.actor(), fresh.v(), fresh.v_target()])
    );
    assert_eq!(
        params_of(&[v_only.q1(), v_only.q2(), v_only.actor(), v_only.v_target()]),
        params_of(&[fresh.q1(), fresh.q2(), fresh.actor(), fresh.v_target()])
    );
    assert_ne!(
        params_of(&[full.v_target()]),
        params_of(&[fresh.v_target()])
    );
}

#[test]
fn act_modes_and_reproducibility() {
    let mut a = SacAgent::new(params(), 5).unwrap();
    let mut b = SacAgent::new(params(), 5).unwrap();
    let obs = [0.3f32, -0.6];
    let (mean, _) = a.policy(&obs).unwrap();
    let det = a.act(&obs, true).unwrap();
    for i in 0..A {
        assert!((det[i] - mean[i].tanh()).abs() < 1e-7);
    }
    assert_eq!(
        a.act(&obs, true).unwrap(),
        det,
        "deterministic act must not vary"
    );
    let s1 = a.act(&obs, false).unwrap();
    let s2 = a.act(&obs, false).unwrap();
    assert_ne!(s1, s2);
    assert!(s1.iter().chain(&s2).all(|x| x.abs() < 1.0));
    // same seed → same stream
    b.act(&obs, true).unwrap();
    assert_eq!(b.act(&obs, false).unwrap(), s1);
    assert_eq!(b.act(&obs, false).unwrap(), s2);
}

#[test]
fn learns_a_one_step_continuous_bandit() {
    // r = −4(a0 − 0.5)², terminal; the greedy action should approach a0 = 0.5.
    let p = SacParams {
        obs_dim: 1,
        state_dim: 1,
        act_dim: 1,
        hidden: vec![32, 32],
        lr: 3e-3,
        alpha_lr: 3e-3,
        alpha0: 0.2,
        target_entropy: -1.0,
        gamma: 0.99,
        tau: 0.99,
        batch: 64,
        alpha_min: 0.0,
        bc_weight: 0.0,
    };
    let mut agent = SacAgent::new(p, 21).unwrap();
    let mut r = ChaCha8Rng::seed_from_u64(9);
    let n = 64;
    for _ in 0..800 {
        let act: Vec<f32> = (0..n).map(|_| r.random_range(-1.0..1.0)).collect();
        let rew: Vec<f32> = act.iter().map(|a| -4.0 * (a - 0.5) * (a - 0.5)).collect();
        let ones = vec![1.0f32; n];
        let b = SacBatch::from_slices(n, &ones, &ones, &act, &rew, &ones, &ones, &ones).unwrap();
        agent.update(&b).unwrap();
    }
    let a = agent.act(&[1.0], true).unwrap()[0];
    assert!((a - 0.5).abs() < 0.15, "greedy action {a}");
}

#[test]
fn checkpoint_round_trip_resumes_exactly() {
    let d = data(6);
    let b = batch(&d);
    let mut a = SacAgent::new(params(), 1).unwrap();
    for _ in 0..3 {
        a.update(&b).unwrap();
    }
    a.act(&[0.1, 0.2], false).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sac.safetensors");
    a.save(&path).unwrap();

    let mut c = SacAgent::new(params(), 999).unwrap();
    c.load(&path).unwrap();
    let all = |x: &SacAgent| params_of(&[x.actor(), x.v(), x.v_target(), x.q1(), x.q2()]);
    assert_eq!(all(&a), all(&c));
    assert_eq!(a.log_alpha_value(), c.log_alpha_value());
    assert_eq!(a.updates(), c.updates());
    let obs = [0.5f32, -0.5];
    assert_eq!(a.act(&obs, true).unwrap(), c.act(&obs, true).unwrap());
    assert_eq!(a.act(&obs, false).unwrap(), c.act(&obs, false).unwrap());
    for _ in 0..2 {
        let la = a.update(&b).unwrap();
        let lc = c.update(&b).unwrap();
        assert_eq!(la, lc);
    }
    assert_eq!(all(&a), all(&c));
    assert_eq!(a.alpha(), c.alpha());

    // wrong shapes are refused
    let mut other = params();
    other.hidden = vec![5];
    let mut wrong = SacAgent::new(other, 1).unwrap();
    assert!(wrong.load(&path).is_err());
}
