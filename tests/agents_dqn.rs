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
        stability: Default::default(),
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

/// First Adam moments after an agent's first update (`m = 0.1·g`), by parameter name.
fn first_moments(a: &DqnAgent) -> Vec<(String, Vec<f32>)> {
    let mut f = mahdrl::agents::ckpt::TensorFile::new();
    a.export(&mut f).unwrap();
    f.arrays
        .iter()
        .filter(|(k, _)| k.starts_with("opt.q.m."))
        .map(|(k, v)| match v {
            mahdrl::agents::ckpt::Array::F32 { data, .. } => (k.clone(), data.clone()),
            _ => panic!("{k}: not f32"),
        })
        .collect()
}

/// `Q(o_i, a_i)` and the target `y_i` of row i, by hand; `double` picks a' with the
/// evaluate net and values it with the target net.
fn q_and_target(agent: &DqnAgent, raw: &Raw, i: usize, double: bool) -> (f64, f64) {
    let (o, a, r, n, d) = raw;
    let gamma = agent.params().gamma;
    let q = agent.q_values(&o[i * 3..i * 3 + 3]).unwrap()[a[i] as usize] as f64;
    let next_target = agent
        .target_net()
        .forward_vec(&n[i * 3..i * 3 + 3])
        .unwrap();
    let qn = if double {
        next_target[agent.greedy(&n[i * 3..i * 3 + 3]).unwrap()]
    } else {
        next_target.iter().fold(f32::NEG_INFINITY, |m, &x| m.max(x))
    } as f64;
    (q, r[i] as f64 + gamma * (1.0 - d[i] as f64) * qn)
}

#[test]
fn huber_loss_and_output_bias_gradient_match_hand_computation() {
    let delta = 0.1;
    let mut p = tiny(100);
    p.stability.huber_delta = Some(delta);
    let mut agent = DqnAgent::new(p, 4).unwrap();
    let raw = random_batch(2, 5, 3, 4);
    // huber_δ(e) = ½e² for |e| ≤ δ, δ(|e| − ½δ) beyond; loss = mean over the 5 rows.
    // ∂L/∂b_out[j] = Σ_{i: a_i = j} clamp(e_i, −δ, δ) / 5 (the output bias adds to every Q).
    let (mut want, mut bias_grad, mut clipped_rows) = (0.0, [0.0f64; 4], 0);
    for i in 0..5 {
        let (q, y) = q_and_target(&agent, &raw, i, false);
        let e = q - y;
        want += if e.abs() <= delta {
            0.5 * e * e
        } else {
            clipped_rows += 1;
            delta * (e.abs() - 0.5 * delta)
        } / 5.0;
        bias_grad[raw.1[i] as usize] += e.clamp(-delta, delta) / 5.0;
    }
    assert!(clipped_rows >= 2, "δ must clip some rows ({clipped_rows})");
    let (o, a, r, n, d) = &raw;
    let got = agent
        .update(&DqnBatch::from_slices(5, o, a, r, n, d).unwrap())
        .unwrap();
    assert!((got - want).abs() < 1e-6, "loss {got} vs {want}");
    let m = first_moments(&agent);
    let (_, m_bias) = m
        .iter()
        .find(|(k, v)| k.contains("bias") && v.len() == 4)
        .expect("output bias moment");
    for j in 0..4 {
        let g = m_bias[j] as f64 / 0.1;
        assert!(
            (g - bias_grad[j]).abs() < 1e-6,
            "bias {j}: {g} vs {}",
            bias_grad[j]
        );
    }
}

#[test]
fn double_dqn_target_matches_hand_computation() {
    let mut p = tiny(100);
    p.stability.double = true;
    p.lr = 0.05;
    let mut agent = DqnAgent::new(p.clone(), 4).unwrap();
    for s in 0..20 {
        let (o, a, r, n, d) = random_batch(1000 + s, 5, 3, 4);
        agent
            .update(&DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap())
            .unwrap();
    }
    // evaluate and target nets now differ; find a batch where they pick different a'
    let raw = (3..500)
        .map(|s| random_batch(s, 5, 3, 4))
        .find(|(_, _, _, n, d)| {
            (0..5).any(|i| {
                let x = &n[i * 3..i * 3 + 3];
                let t = agent.target_net().forward_vec(x).unwrap();
                let best_t = (0..4).fold(0, |b, j| if t[b] < t[j] { j } else { b });
                d[i] == 0.0 && agent.greedy(x).unwrap() != best_t
            })
        })
        .expect("a batch where double DQN differs");
    // loss = ½·mean((Q(o,a) − (r + γ(1−done)·Q̄(o', argmax Q(o', ·))))²)
    let (mut want, mut plain) = (0.0, 0.0);
    for i in 0..5 {
        let (q, y) = q_and_target(&agent, &raw, i, true);
        want += 0.5 * (q - y).powi(2) / 5.0;
        let (q, y) = q_and_target(&agent, &raw, i, false);
        plain += 0.5 * (q - y).powi(2) / 5.0;
    }
    assert!((want - plain).abs() > 1e-4, "{want} vs {plain}");
    let (o, a, r, n, d) = &raw;
    let got = agent
        .update(&DqnBatch::from_slices(5, o, a, r, n, d).unwrap())
        .unwrap();
    assert!((got - want).abs() < 1e-6 * want.max(1.0), "{got} vs {want}");
}

#[test]
fn masked_target_maxes_over_valid_actions_only() {
    for double in [false, true] {
        let mut p = tiny(100);
        p.lr = 0.05;
        p.stability.double = double;
        let mut agent = DqnAgent::new(p.clone(), 4).unwrap();
        for s in 0..20 {
            let (o, a, r, n, d) = random_batch(1000 + s, 5, 3, 4);
            agent
                .update(&DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap())
                .unwrap();
        }
        let (o, a, r, n, d) = random_batch(2, 5, 3, 4);
        // row 0: actions 1, 3 valid; row 1: none (bootstraps 0); rows 2–4: only action 2
        let mut mask = vec![0.0f32; 20];
        mask[1] = 1.0;
        mask[3] = 1.0;
        for i in 2..5 {
            mask[i * 4 + 2] = 1.0;
        }
        let mut want = 0.0;
        for i in 0..5 {
            let x = &n[i * 3..i * 3 + 3];
            let t = agent.target_net().forward_vec(x).unwrap();
            let pick = if double {
                agent.q_values(x).unwrap()
            } else {
                t.clone()
            };
            let valid: Vec<usize> = (0..4).filter(|&j| mask[i * 4 + j] == 1.0).collect();
            let qn = match valid
                .iter()
                .copied()
                .reduce(|b, j| if pick[b] < pick[j] { j } else { b })
            {
                Some(j) => t[j] as f64,
                None => 0.0,
            };
            let q = agent.q_values(&o[i * 3..i * 3 + 3]).unwrap()[a[i] as usize] as f64;
            let y = r[i] as f64 + p.gamma * (1.0 - d[i] as f64) * qn;
            want += 0.5 * (q - y).powi(2) / 5.0;
        }
        let b = DqnBatch::from_slices(5, &o, &a, &r, &n, &d)
            .unwrap()
            .with_next_valid(&mask)
            .unwrap();
        let got = agent.update(&b).unwrap();
        assert!(
            (got - want).abs() < 1e-6 * want.max(1.0),
            "double {double}: {got} vs {want}"
        );
    }
}

#[test]
fn gradient_norm_clipping_scales_the_gradient_to_the_limit() {
    let limit = 1e-3;
    let (o, a, r, n, d) = random_batch(2, 5, 3, 4);
    let batch = DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap();
    let mut free = DqnAgent::new(tiny(100), 4).unwrap();
    free.update(&batch).unwrap();
    let mut p = tiny(100);
    p.stability.grad_clip_norm = Some(limit);
    let mut clipped = DqnAgent::new(p, 4).unwrap();
    clipped.update(&batch).unwrap();
    // ‖g‖ = sqrt(Σ g²) with g = m/0.1 after the first step
    let g_free = first_moments(&free);
    let norm: f64 = g_free
        .iter()
        .flat_map(|(_, v)| v.iter().map(|&m| (m as f64 / 0.1).powi(2)))
        .sum::<f64>()
        .sqrt();
    let stats = clipped.last_stats();
    assert!(
        (stats.grad_norm - norm).abs() < 1e-5 * norm,
        "{} vs {norm}",
        stats.grad_norm
    );
    assert!(norm > 10.0 * limit, "the limit must bind ({norm})");
    assert_eq!(free.last_stats().grad_norm, stats.grad_norm);
    // clipped g = g · limit/(‖g‖ + 1e−6): its norm is the limit
    let factor = limit / (norm + 1e-6);
    let mut clipped_norm = 0.0;
    for ((k, mf), (_, mc)) in g_free.iter().zip(first_moments(&clipped)) {
        for (x, y) in mf.iter().zip(&mc) {
            let want = *x as f64 * factor;
            assert!(
                (*y as f64 - want).abs() < 1e-6 * want.abs().max(1e-6),
                "{k}: {y} vs {want}"
            );
            clipped_norm += (*y as f64 / 0.1).powi(2);
        }
    }
    assert!((clipped_norm.sqrt() - limit).abs() < 1e-5 * limit);
}

#[test]
fn stats_report_the_taken_q_values() {
    let mut agent = DqnAgent::new(tiny(100), 4).unwrap();
    assert!(agent.last_stats().loss.is_nan());
    let (o, a, r, n, d) = random_batch(2, 5, 3, 4);
    let q: Vec<f64> = (0..5)
        .map(|i| agent.q_values(&o[i * 3..i * 3 + 3]).unwrap()[a[i] as usize].abs() as f64)
        .collect();
    let loss = agent
        .update(&DqnBatch::from_slices(5, &o, &a, &r, &n, &d).unwrap())
        .unwrap();
    let s = agent.last_stats();
    assert_eq!(s.loss, loss);
    assert!((s.q_abs_mean - q.iter().sum::<f64>() / 5.0).abs() < 1e-7);
    assert!((s.q_abs_max - q.iter().cloned().fold(0.0, f64::max)).abs() < 1e-7);
}

#[test]
fn bad_stabiliser_values_are_refused() {
    for (h, c) in [
        (Some(0.0), None),
        (Some(f64::NAN), None),
        (None, Some(-1.0)),
    ] {
        let mut p = tiny(100);
        p.stability.huber_delta = h;
        p.stability.grad_clip_norm = c;
        let e = DqnAgent::new(p, 1).unwrap_err().to_string();
        assert!(e.contains("must be positive and finite"), "{e}");
    }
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
        stability: Default::default(),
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
