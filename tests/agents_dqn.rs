//! DQN: loss against a hand computation, target synchronisation, learning a two-armed
//! bandit, learning-rate changes and the checkpoint round trip.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the formulas

use mahdrl::agents::ckpt::Checkpoint;
use mahdrl::agents::dqn::{DqnAgent, DqnParams};
use mahdrl::agents::replay::{DqnBatch, DqnReplay};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn tiny(target_sync: u64) -> DqnParams {
    DqnParams {
        obs_dim: 3,
        n_actions: 4,
        hidden: vec![6],
        gamma: 0.9,
        target_sync,
        batch: 5,
        lr: 1e-3,
    }
}

type Raw = (Vec<f32>, Vec<u32>, Vec<f32>, Vec<f32>, Vec<f32>);

fn random_batch(seed: u64, b: usize, od: usize, na: usize) -> Raw {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let obs: Vec<f32> = (0..b * od).map(|_| r.random_range(-1.0..1.0)).collect();
    let act: Vec<u32> = (0..b).map(|_| r.random_range(0..na as u32)).collect();
    let rew: Vec<f32> = (0..b).map(|_| r.random_range(-1.0..1.0)).collect();
    let next: Vec<f32> = (0..b * od).map(|_| r.random_range(-1.0..1.0)).collect();
    let done: Vec<f32> = (0..b).map(|i| if i % 3 == 1 { 1.0 } else { 0.0 }).collect();
    (obs, act, rew, next, done)
}

fn all_params(a: &DqnAgent) -> Vec<(String, Vec<f32>)> {
    let mut v = a.eval_net().param_values().unwrap();
    v.extend(a.target_net().param_values().unwrap());
    v
}

#[test]
fn loss_matches_hand_computation() {
    let p = tiny(100);
    let mut agent = DqnAgent::new(p.clone(), 4).unwrap();
    // make the target differ from the evaluate net first
    let (o, a, r, n, d) = random_batch(1, 5, 3, 4);
    let b = DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap();
    agent.update(&b).unwrap();
    assert_ne!(
        agent.eval_net().param_values().unwrap()[0].1,
        agent.target_net().param_values().unwrap()[0].1
    );
    let (o, a, r, n, d) = random_batch(2, 5, 3, 4);
    let mut want = 0.0;
    for i in 0..5 {
        let q = agent.q_values(&o[i * 3..i * 3 + 3]).unwrap()[a[i] as usize] as f64;
        let qn = agent
            .target_net()
            .forward_vec(&n[i * 3..i * 3 + 3])
            .unwrap()
            .iter()
            .fold(f32::NEG_INFINITY, |m, &x| m.max(x)) as f64;
        let y = r[i] as f64 + p.gamma * (1.0 - d[i] as f64) * qn;
        want += 0.5 * (q - y).powi(2) / 5.0;
    }
    let b = DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap();
    let got = agent.update(&b).unwrap();
    assert!((got - want).abs() < 1e-6 * want.max(1.0), "{got} vs {want}");
}

#[test]
fn target_is_hard_copied_every_sync_steps() {
    let mut agent = DqnAgent::new(tiny(3), 8).unwrap();
    let target0 = agent.target_net().param_values().unwrap();
    let eval0: Vec<_> = agent
        .eval_net()
        .param_values()
        .unwrap()
        .into_iter()
        .map(|p| p.1)
        .collect();
    let t0: Vec<_> = target0.iter().map(|p| p.1.clone()).collect();
    assert_eq!(eval0, t0, "target starts as a copy");
    for step in 1..=7u64 {
        let (o, a, r, n, d) = random_batch(step, 5, 3, 4);
        agent
            .update(&DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap())
            .unwrap();
        let e: Vec<_> = agent
            .eval_net()
            .param_values()
            .unwrap()
            .into_iter()
            .map(|p| p.1)
            .collect();
        let t: Vec<_> = agent
            .target_net()
            .param_values()
            .unwrap()
            .into_iter()
            .map(|p| p.1)
            .collect();
        assert_eq!(agent.grad_steps(), step);
        if step % 3 == 0 {
            assert_eq!(e, t, "step {step}: target should equal eval");
        } else {
            assert_ne!(e, t, "step {step}: target should lag");
        }
        if step < 3 {
            assert_eq!(t, t0);
        }
    }
}

#[test]
fn learns_two_armed_bandit() {
    let p = DqnParams {
        obs_dim: 2,
        n_actions: 2,
        hidden: vec![16, 16],
        gamma: 0.99,
        target_sync: 20,
        batch: 32,
        lr: 1e-2,
    };
    let mut agent = DqnAgent::new(p, 2).unwrap();
    let obs = [0.5f32, -0.25];
    let mut buf = DqnReplay::new(1000, 2).unwrap();
    let mut r = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..500 {
        let a = r.random_range(0..2usize);
        buf.push(&obs, a, a as f32, &obs, true).unwrap();
    }
    let q_start = agent.q_values(&obs).unwrap();
    for _ in 0..300 {
        let b = buf.sample(32, &mut r).unwrap();
        agent.update(&b).unwrap();
    }
    let q = agent.q_values(&obs).unwrap();
    assert!(q[1] > q[0] + 0.5, "Q = {q:?} (start {q_start:?})");
    assert!((q[1] - 1.0).abs() < 0.1 && q[0].abs() < 0.1, "Q = {q:?}");
    assert_eq!(agent.greedy(&obs).unwrap(), 1);
}

#[test]
fn set_lr_changes_step_size() {
    let (o, a, r, n, d) = random_batch(5, 5, 3, 4);
    let b = DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap();
    let mut slow = DqnAgent::new(tiny(100), 1).unwrap();
    let mut fast = DqnAgent::new(tiny(100), 1).unwrap();
    let p0 = slow.eval_net().param_values().unwrap()[0].1.clone();
    slow.set_lr(1e-4);
    fast.set_lr(1e-2);
    assert_eq!(fast.lr(), 1e-2);
    slow.update(&b).unwrap();
    fast.update(&b).unwrap();
    let ds: f32 = slow.eval_net().param_values().unwrap()[0]
        .1
        .iter()
        .zip(&p0)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    let df: f32 = fast.eval_net().param_values().unwrap()[0]
        .1
        .iter()
        .zip(&p0)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    // Adam's first step moves each touched weight by ≈ lr
    assert!((ds - 1e-4).abs() < 1e-5, "{ds}");
    assert!((df - 1e-2).abs() < 1e-3, "{df}");
}

#[test]
fn checkpoint_round_trip_resumes_exactly() {
    let mut a = DqnAgent::new(tiny(2), 6).unwrap();
    for s in 0..3 {
        let (o, ac, r, n, d) = random_batch(10 + s, 5, 3, 4);
        a.update(&DqnBatch::from_slices(5, &o, &ac, &r, &n, &d).unwrap())
            .unwrap();
    }
    a.set_lr(3e-3);
    let _ = a.rng_mut().random::<u64>();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dqn.safetensors");
    a.save(&path).unwrap();
    let mut c = DqnAgent::new(tiny(2), 12345).unwrap();
    c.load(&path).unwrap();
    assert_eq!(all_params(&a), all_params(&c));
    assert_eq!(a.grad_steps(), c.grad_steps());
    assert_eq!(a.lr(), c.lr());
    assert_eq!(a.rng_mut().random::<u64>(), c.rng_mut().random::<u64>());
    for s in 0..3 {
        let (o, ac, r, n, d) = random_batch(20 + s, 5, 3, 4);
        let b = DqnBatch::from_slices(5, &o, &ac, &r, &n, &d).unwrap();
        assert_eq!(a.update(&b).unwrap(), c.update(&b).unwrap());
    }
    assert_eq!(all_params(&a), all_params(&c));
    let mut other = tiny(2);
    other.n_actions = 5;
    assert!(DqnAgent::new(other, 1).unwrap().load(&path).is_err());
}
