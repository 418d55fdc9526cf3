//! Replay buffers: ring wrap-around, batch shapes and contents, save/load round trip.

#![allow(clippy::needless_range_loop)] // index arithmetic mirrors the formulas

use mahdrl::agents::ckpt::Checkpoint;
use mahdrl::agents::replay::{ContinuousReplay, ContinuousTransition, DqnReplay};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const S: usize = 4;
const O: usize = 3;
const A: usize = 2;

/// Transition number `k`: every field encodes k so rows can be identified after sampling.
fn push_k(buf: &mut ContinuousReplay, k: usize) {
    let kf = k as f32;
    let state: Vec<f32> = (0..S).map(|i| kf + 0.01 * i as f32).collect();
    let obs: Vec<f32> = (0..O).map(|i| kf + 0.1 + 0.01 * i as f32).collect();
    let action: Vec<f32> = (0..A).map(|i| -kf - 0.01 * i as f32).collect();
    let next_state: Vec<f32> = state.iter().map(|x| x + 1000.0).collect();
    let next_obs: Vec<f32> = obs.iter().map(|x| x + 1000.0).collect();
    buf.push(ContinuousTransition {
        state: &state,
        obs: &obs,
        action: &action,
        reward: 10.0 * kf,
        next_state: &next_state,
        next_obs: &next_obs,
        done: k % 2 == 1,
        demo: k % 3 == 0,
    })
    .unwrap();
}

fn rows(t: &candle_core::Tensor) -> Vec<Vec<f32>> {
    t.to_vec2::<f32>().unwrap()
}

/// Checks that row r of every field of a batch belongs to transition `k`; returns k.
fn check_rows(b: &mahdrl::agents::replay::ContinuousBatch) -> Vec<usize> {
    let (st, ob, ac, re, ns, no, dn) = (
        rows(&b.state),
        rows(&b.obs),
        rows(&b.action),
        rows(&b.reward),
        rows(&b.next_state),
        rows(&b.next_obs),
        rows(&b.done),
    );
    let demo = rows(
        b.demo
            .as_ref()
            .expect("a replay batch carries its demonstration flags"),
    );
    let mut ks = Vec::new();
    for r in 0..st.len() {
        let k = st[r][0].round() as usize;
        let kf = k as f32;
        for i in 0..S {
            assert!((st[r][i] - (kf + 0.01 * i as f32)).abs() < 1e-4);
            assert!((ns[r][i] - (kf + 0.01 * i as f32 + 1000.0)).abs() < 1e-3);
        }
        for i in 0..O {
            assert!((ob[r][i] - (kf + 0.1 + 0.01 * i as f32)).abs() < 1e-4);
            assert!((no[r][i] - (kf + 0.1 + 0.01 * i as f32 + 1000.0)).abs() < 1e-3);
        }
        for i in 0..A {
            assert!((ac[r][i] + kf + 0.01 * i as f32).abs() < 1e-4);
        }
        assert_eq!(re[r][0], 10.0 * kf);
        assert_eq!(dn[r][0], if k % 2 == 1 { 1.0 } else { 0.0 });
        assert_eq!(demo[r][0], if k % 3 == 0 { 1.0 } else { 0.0 });
        ks.push(k);
    }
    ks
}

#[test]
fn continuous_ring_wraps_and_batches_match_pushed_data() {
    let mut buf = ContinuousReplay::new(5, S, O, A).unwrap();
    assert!(buf.is_empty());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert!(buf.sample(4, &mut rng).is_err());
    for k in 0..3 {
        push_k(&mut buf, k);
    }
    assert_eq!((buf.len(), buf.position()), (3, 3));
    for k in 3..8 {
        push_k(&mut buf, k);
    }
    assert_eq!((buf.len(), buf.position(), buf.capacity()), (5, 3, 5));
    // slots 0..5 now hold transitions 5, 6, 7, 3, 4
    let b = buf.gather(&[0, 1, 2, 3, 4]).unwrap();
    assert_eq!(check_rows(&b), vec![5, 6, 7, 3, 4]);
    assert!(buf.gather(&[5]).is_err());

    let b = buf.sample(64, &mut rng).unwrap();
    assert_eq!(b.state.dims(), &[64, S]);
    assert_eq!(b.obs.dims(), &[64, O]);
    assert_eq!(b.action.dims(), &[64, A]);
    assert_eq!(b.reward.dims(), &[64, 1]);
    assert_eq!(b.next_state.dims(), &[64, S]);
    assert_eq!(b.next_obs.dims(), &[64, O]);
    assert_eq!(b.done.dims(), &[64, 1]);
    assert_eq!(b.len(), 64);
    let ks = check_rows(&b);
    assert!(ks.iter().all(|k| (3..8).contains(k)));
    for k in 3..8 {
        assert!(ks.contains(&k), "transition {k} never sampled in 64 draws");
    }
    // wrong lengths are refused
    let bad = [0.0f32; 1];
    assert!(buf
        .push(ContinuousTransition {
            state: &bad,
            obs: &[0.0; O],
            action: &[0.0; A],
            reward: 0.0,
            next_state: &[0.0; S],
            next_obs: &[0.0; O],
            done: false,
            demo: false,
        })
        .is_err());
}

/// `sample_slices_scaled` draws the same rows as `sample_slices` from the same RNG state and
/// multiplies only their rewards (transition k's reward is 10k; a factor of 0.5 gives 5k,
/// exactly, being a power of two); the stored rewards stay as they were.
#[test]
fn scaled_slices_multiply_only_the_rewards_of_the_same_rows() {
    let mut buf = ContinuousReplay::new(5, S, O, A).unwrap();
    for k in 0..7 {
        push_k(&mut buf, k);
    }
    let plain = {
        let s = buf
            .sample_slices(16, &mut ChaCha8Rng::seed_from_u64(9))
            .unwrap();
        (
            s.state.to_vec(),
            s.reward.to_vec(),
            s.done.to_vec(),
            s.demo.to_vec(),
        )
    };
    let s = (buf.sample_slices_scaled(16, &mut ChaCha8Rng::seed_from_u64(9), 0.5)).unwrap();
    assert_eq!(s.state, plain.0.as_slice());
    assert_eq!(s.done, plain.2.as_slice());
    assert_eq!(s.demo, plain.3.as_slice());
    for (i, (&r, &r0)) in s.reward.iter().zip(&plain.1).enumerate() {
        let k = (s.state[i * S]).round();
        assert_eq!(r0, 10.0 * k, "row {i}");
        assert_eq!(r, 5.0 * k, "row {i}");
        assert_eq!(s.demo[i], if k as usize % 3 == 0 { 1.0 } else { 0.0 });
    }
    let again = buf
        .sample_slices(16, &mut ChaCha8Rng::seed_from_u64(9))
        .unwrap();
    assert_eq!(again.reward, plain.1.as_slice(), "stored rewards unchanged");
}

#[test]
fn continuous_save_load_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    for n in [0usize, 3, 9] {
        let mut buf = ContinuousReplay::new(6, S, O, A).unwrap();
        for k in 0..n {
            push_k(&mut buf, k);
        }
        let path = dir.path().join(format!("r{n}.safetensors"));
        buf.save(&path).unwrap();
        let mut back = ContinuousReplay::new(6, S, O, A).unwrap();
        back.load(&path).unwrap();
        assert_eq!((back.len(), back.position()), (buf.len(), buf.position()));
        if n > 0 {
            let idx: Vec<usize> = (0..buf.len()).collect();
            let (a, b) = (buf.gather(&idx).unwrap(), back.gather(&idx).unwrap());
            assert_eq!(check_rows(&a), check_rows(&b));
            // identical sampling and identical continuation
            let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
            let (a, b) = (
                buf.sample(10, &mut r1).unwrap(),
                back.sample(10, &mut r2).unwrap(),
            );
            assert_eq!(check_rows(&a), check_rows(&b));
        }
        push_k(&mut buf, 100);
        push_k(&mut back, 100);
        assert_eq!(buf.position(), back.position());
        let idx: Vec<usize> = (0..buf.len()).collect();
        assert_eq!(
            check_rows(&buf.gather(&idx).unwrap()),
            check_rows(&back.gather(&idx).unwrap())
        );
    }
    let mut buf = ContinuousReplay::new(6, S, O, A).unwrap();
    push_k(&mut buf, 1);
    let path = dir.path().join("x.safetensors");
    buf.save(&path).unwrap();
    assert!(ContinuousReplay::new(7, S, O, A)
        .unwrap()
        .load(&path)
        .is_err());
    assert!(ContinuousReplay::new(6, S + 1, O, A)
        .unwrap()
        .load(&path)
        .is_err());
    assert!(DqnReplay::new(6, O).unwrap().load(&path).is_err());
}

/// A replay file written before the demonstration flags existed loads with every row a
/// learner's own (flag 0); its other columns are kept.
#[test]
fn a_replay_file_without_demonstration_flags_loads_as_no_demonstrations() {
    let mut buf = ContinuousReplay::new(6, S, O, A).unwrap();
    for k in 0..4 {
        push_k(&mut buf, k);
    }
    let mut file = mahdrl::agents::ckpt::TensorFile::new();
    buf.export(&mut file).unwrap();
    assert!(file.arrays.remove("demo").is_some());
    let mut back = ContinuousReplay::new(6, S, O, A).unwrap();
    back.import(&file).unwrap();
    let idx: Vec<usize> = (0..4).collect();
    let b = back.gather(&idx).unwrap();
    assert_eq!(rows(b.demo.as_ref().unwrap()), vec![vec![0.0]; 4]);
    assert_eq!(rows(&b.state), rows(&buf.gather(&idx).unwrap().state));
}

#[test]
fn dqn_ring_batches_and_round_trip() {
    let mut buf = DqnReplay::new(4, 2).unwrap();
    for k in 0..6usize {
        let kf = k as f32;
        buf.push(&[kf, -kf], k % 3, kf * 0.5, &[kf + 100.0, 0.0], k == 5)
            .unwrap();
    }
    assert_eq!((buf.len(), buf.position()), (4, 2));
    let b = buf.gather(&[0, 1, 2, 3]).unwrap();
    assert_eq!(
        b.obs.to_vec2::<f32>().unwrap(),
        vec![
            vec![4.0, -4.0],
            vec![5.0, -5.0],
            vec![2.0, -2.0],
            vec![3.0, -3.0]
        ]
    );
    assert_eq!(b.action.dims(), &[4, 1]);
    assert_eq!(b.action.dtype(), candle_core::DType::U32);
    assert_eq!(
        b.action.to_vec2::<u32>().unwrap(),
        vec![vec![1], vec![2], vec![2], vec![0]]
    );
    assert_eq!(
        b.reward.to_vec2::<f32>().unwrap(),
        vec![vec![2.0], vec![2.5], vec![1.0], vec![1.5]]
    );
    assert_eq!(b.next_obs.to_vec2::<f32>().unwrap()[1], vec![105.0, 0.0]);
    assert_eq!(
        b.done.to_vec2::<f32>().unwrap(),
        vec![vec![0.0], vec![1.0], vec![0.0], vec![0.0]]
    );
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let s = buf.sample(16, &mut rng).unwrap();
    assert_eq!(s.obs.dims(), &[16, 2]);
    for (o, a) in s
        .obs
        .to_vec2::<f32>()
        .unwrap()
        .iter()
        .zip(s.action.to_vec2::<u32>().unwrap())
    {
        assert_eq!(a[0] as usize, (o[0] as usize) % 3);
    }
    assert!(buf.push(&[0.0], 0, 0.0, &[0.0, 0.0], false).is_err());

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dqn.safetensors");
    buf.save(&path).unwrap();
    let mut back = DqnReplay::new(4, 2).unwrap();
    back.load(&path).unwrap();
    assert_eq!((back.len(), back.position()), (4, 2));
    let b2 = back.gather(&[0, 1, 2, 3]).unwrap();
    assert_eq!(
        b.obs.to_vec2::<f32>().unwrap(),
        b2.obs.to_vec2::<f32>().unwrap()
    );
    assert_eq!(
        b.action.to_vec2::<u32>().unwrap(),
        b2.action.to_vec2::<u32>().unwrap()
    );
    assert_eq!(
        b.done.to_vec2::<f32>().unwrap(),
        b2.done.to_vec2::<f32>().unwrap()
    );
    assert!(DqnReplay::new(4, 3).unwrap().load(&path).is_err());
}

#[test]
fn dqn_replay_stores_next_valid_with_its_rows_and_round_trips() {
    let mut buf = DqnReplay::with_action_mask(3, 1, 2).unwrap();
    assert_eq!(buf.mask_dim(), 2);
    // transition k: obs [k], next_valid [k % 2, 1 − k % 2]; 5 pushes into 3 slots leave
    // k = 3, 4, 2 in slots 0, 1, 2
    for k in 0..5usize {
        let m = (k % 2) as f32;
        buf.push_masked(&[k as f32], 0, 0.0, &[0.0], &[m, 1.0 - m], false)
            .unwrap();
    }
    let b = buf.gather(&[0, 1, 2]).unwrap();
    let want = vec![vec![1.0, 0.0], vec![0.0, 1.0], vec![0.0, 1.0]];
    assert_eq!(
        b.next_valid.as_ref().unwrap().to_vec2::<f32>().unwrap(),
        want
    );
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let s = buf.sample_slices(8, &mut rng).unwrap();
    let valid = s.next_valid.unwrap();
    for (i, &o) in s.obs.iter().enumerate() {
        let m = (o as usize % 2) as f32;
        assert_eq!(&valid[2 * i..2 * i + 2], &[m, 1.0 - m], "row {i} (obs {o})");
    }
    // the two kinds of push do not mix
    let e = buf.push(&[0.0], 0, 0.0, &[0.0], false).unwrap_err();
    assert!(e.to_string().contains("use push_masked"), "{e}");
    let mut plain = DqnReplay::new(3, 1).unwrap();
    assert!(plain
        .push_masked(&[0.0], 0, 0.0, &[0.0], &[1.0], false)
        .is_err());
    assert!(buf
        .push_masked(&[0.0], 0, 0.0, &[0.0], &[1.0], false)
        .is_err());

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dqn.safetensors");
    buf.save(&path).unwrap();
    let mut back = DqnReplay::with_action_mask(3, 1, 2).unwrap();
    back.load(&path).unwrap();
    let b2 = back.gather(&[0, 1, 2]).unwrap();
    assert_eq!(b2.next_valid.unwrap().to_vec2::<f32>().unwrap(), want);
    let e = DqnReplay::new(3, 1).unwrap().load(&path).unwrap_err();
    assert!(
        format!("{e:#}").contains("next_valid of width 2, expected 0"),
        "{e:#}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn ring_slot_holds_latest_push(cap in 1usize..12, n in 0usize..40) {
        let mut buf = DqnReplay::new(cap, 1).unwrap();
        for k in 0..n {
            buf.push(&[k as f32], 0, 0.0, &[0.0], false).unwrap();
        }
        prop_assert_eq!(buf.len(), n.min(cap));
        prop_assert_eq!(buf.position(), n % cap);
        if n > 0 {
            let idx: Vec<usize> = (0..buf.len()).collect();
            let got = buf.gather(&idx).unwrap().obs.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            for (slot, v) in got.iter().enumerate() {
                // the newest k < n with k ≡ slot (mod cap)
                let k = slot + cap * ((n - 1 - slot) / cap);
                prop_assert_eq!(*v as usize, k);
            }
        }
    }
}
