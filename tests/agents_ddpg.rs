//! DDPG: critic/actor losses against hand computations, the frozen critic in the actor
//! step, exploration noise, soft targets, a tiny learning problem and the checkpoint round trip.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the formulas

use mahdrl::agents::ckpt::Checkpoint;
use mahdrl::agents::ddpg::{DdpgAgent, DdpgParams};
use mahdrl::agents::mlp::Mlp;
use mahdrl::agents::replay::ContinuousBatch;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::params_of;

const O: usize = 2;
const S: usize = 3;
const A: usize = 2;
const B: usize = 4;

fn params() -> DdpgParams {
    DdpgParams {
        obs_dim: O,
        state_dim: S,
        act_dim: A,
        hidden: vec![5],
        lr: 1e-3,
        gamma: 0.9,
        tau: 0.99,
        batch: B,
        noise_std: 0.1,
    }
}

#[allow(clippy::type_complexity)]
fn data(
    seed: u64,
) -> (
    Vec<f32>,
    Vec<f32>,
    Vec<f32>,
    Vec<f32>,
    Vec<f32>,
    Vec<f32>,
    Vec<f32>,
) {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut v = |n: usize| -> Vec<f32> { (0..n).map(|_| r.random_range(-1.0..1.0)).collect() };
    (
        v(B * S),
        v(B * O),
        v(B * A),
        v(B),
        v(B * S),
        v(B * O),
        vec![0.0, 0.0, 1.0, 0.0],
    )
}

fn batch(seed: u64) -> ContinuousBatch {
    let (s, o, a, r, ns, no, d) = data(seed);
    ContinuousBatch::from_slices(B, &s, &o, &a, &r, &ns, &no, &d).unwrap()
}

fn f(net: &Mlp, x: &[f32]) -> Vec<f32> {
    net.forward_vec(x).unwrap()
}

#[test]
fn losses_match_hand_computation_and_targets_soft_update() {
    let p = params();
    let mut ag = DdpgAgent::new(p.clone(), 3).unwrap();
    // make the targets differ from the online nets
    ag.update(&batch(100)).unwrap();
    let (s, o, a, r, ns, no, d) = data(1);
    let (mut lq, mut lpi) = (0.0f64, 0.0f64);
    for b in 0..B {
        let an: Vec<f32> = f(ag.actor_target(), &no[b * O..(b + 1) * O])
            .iter()
            .map(|x| x.tanh())
            .collect();
        let mut x = ns[b * S..(b + 1) * S].to_vec();
        x.extend(&an);
        let y = r[b] as f64 + p.gamma * (1.0 - d[b] as f64) * f(ag.critic_target(), &x)[0] as f64;
        let mut sa = s[b * S..(b + 1) * S].to_vec();
        sa.extend_from_slice(&a[b * A..(b + 1) * A]);
        lq += 0.5 * (f(ag.critic(), &sa)[0] as f64 - y).powi(2) / B as f64;
        let mu: Vec<f32> = f(ag.actor(), &o[b * O..(b + 1) * O])
            .iter()
            .map(|x| x.tanh())
            .collect();
        let mut sm = s[b * S..(b + 1) * S].to_vec();
        sm.extend(&mu);
        lpi -= f(ag.critic(), &sm)[0] as f64 / B as f64;
    }
    let at_before = ag.actor_target().param_values().unwrap();
    let ct_before = ag.critic_target().param_values().unwrap();
    let l = ag
        .update(&ContinuousBatch::from_slices(B, &s, &o, &a, &r, &ns, &no, &d).unwrap())
        .unwrap();
    assert!(
        (l.loss_q - lq).abs() < 1e-5 * lq.abs().max(1.0),
        "{} vs {lq}",
        l.loss_q
    );
    assert!(
        (l.loss_actor - lpi).abs() < 1e-5 * lpi.abs().max(1.0),
        "{} vs {lpi}",
        l.loss_actor
    );
    for (before, target, online) in [
        (at_before, ag.actor_target(), ag.actor()),
        (ct_before, ag.critic_target(), ag.critic()),
    ] {
        let after = target.param_values().unwrap();
        let on = online.param_values().unwrap();
        for ((b0, b1), o1) in before.iter().zip(&after).zip(&on) {
            for i in 0..b0.1.len() {
                let want = p.tau * b0.1[i] as f64 + (1.0 - p.tau) * o1.1[i] as f64;
                assert!((b1.1[i] as f64 - want).abs() < 1e-7);
            }
        }
    }
}

#[test]
fn actor_step_leaves_critic_untouched_and_update_equals_parts() {
    let b = batch(2);
    let mut ag = DdpgAgent::new(params(), 9).unwrap();
    let critics = params_of(&[ag.critic(), ag.critic_target(), ag.actor_target()]);
    let actor0 = params_of(&[ag.actor()]);
    ag.actor_step(&b).unwrap();
    assert_eq!(
        critics,
        params_of(&[ag.critic(), ag.critic_target(), ag.actor_target()])
    );
    assert_ne!(actor0, params_of(&[ag.actor()]));

    let mut full = DdpgAgent::new(params(), 9).unwrap();
    let mut c_only = DdpgAgent::new(params(), 9).unwrap();
    full.update(&b).unwrap();
    c_only.critic_step(&b).unwrap();
    assert_eq!(params_of(&[full.critic()]), params_of(&[c_only.critic()]));
    assert_eq!(params_of(&[full.actor()]), params_of(&[ag.actor()]));
}

#[test]
fn exploration_noise_is_gaussian_and_clipped() {
    let mut ag = DdpgAgent::new(params(), 4).unwrap();
    let obs = [0.2f32, -0.1];
    let det = ag.act(&obs, false).unwrap();
    let mu: Vec<f32> = ag
        .actor()
        .forward_vec(&obs)
        .unwrap()
        .iter()
        .map(|x| x.tanh())
        .collect();
    assert_eq!(det, mu);
    let n = 4000;
    let (mut sum, mut sq) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let a = ag.act(&obs, true).unwrap();
        assert!(a.iter().all(|x| (-1.0..=1.0).contains(x)));
        let e = (a[0] - det[0]) as f64;
        sum += e;
        sq += e * e;
    }
    let mean = sum / n as f64;
    let sd = (sq / n as f64 - mean * mean).sqrt();
    assert!(mean.abs() < 0.01, "noise mean {mean}");
    assert!((sd - 0.1).abs() < 0.01, "noise sd {sd}");
    // a saturated actor is clipped at the bound
    let mut bias = ag.actor().param_values().unwrap()[3].1.clone();
    bias[0] = 50.0;
    ag.actor().set_param("l1.bias", &bias).unwrap();
    let hits = (0..200)
        .filter(|_| ag.act(&obs, true).unwrap()[0] == 1.0)
        .count();
    assert!(hits > 50, "{hits}");
}

#[test]
fn learns_a_one_step_continuous_bandit() {
    let p = DdpgParams {
        obs_dim: 1,
        state_dim: 1,
        act_dim: 1,
        hidden: vec![32, 32],
        lr: 1e-3,
        gamma: 0.99,
        tau: 0.99,
        batch: 64,
        noise_std: 0.1,
    };
    let mut ag = DdpgAgent::new(p, 5).unwrap();
    let mut r = ChaCha8Rng::seed_from_u64(9);
    let n = 64;
    for _ in 0..800 {
        let act: Vec<f32> = (0..n).map(|_| r.random_range(-1.0..1.0)).collect();
        let rew: Vec<f32> = act.iter().map(|a| -4.0 * (a + 0.4) * (a + 0.4)).collect();
        let ones = vec![1.0f32; n];
        let b =
            ContinuousBatch::from_slices(n, &ones, &ones, &act, &rew, &ones, &ones, &ones).unwrap();
        ag.update(&b).unwrap();
    }
    let a = ag.act(&[1.0], false).unwrap()[0];
    assert!((a + 0.4).abs() < 0.12, "greedy action {a}");
}

#[test]
fn checkpoint_round_trip_resumes_exactly() {
    let mut a = DdpgAgent::new(params(), 1).unwrap();
    for s in 0..3 {
        a.update(&batch(s)).unwrap();
    }
    a.act(&[0.0, 0.0], true).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ddpg.safetensors");
    a.save(&path).unwrap();
    let mut c = DdpgAgent::new(params(), 77).unwrap();
    c.load(&path).unwrap();
    let all =
        |x: &DdpgAgent| params_of(&[x.actor(), x.critic(), x.actor_target(), x.critic_target()]);
    assert_eq!(all(&a), all(&c));
    assert_eq!(a.updates(), c.updates());
    assert_eq!(
        a.act(&[0.3, 0.1], true).unwrap(),
        c.act(&[0.3, 0.1], true).unwrap()
    );
    for s in 10..13 {
        assert_eq!(a.update(&batch(s)).unwrap(), c.update(&batch(s)).unwrap());
    }
    assert_eq!(all(&a), all(&c));
}
