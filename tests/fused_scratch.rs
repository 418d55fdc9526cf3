use mahdrl::agents::dqn::DqnParams;
use mahdrl::agents::fused::{ContinuousSlices, FusedDqn, FusedSac};
use mahdrl::agents::sac::SacParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
fn v(r: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| r.random_range(-1.0..1.0)).collect()
}
#[test]
#[ignore]
fn prof_sac() {
    let (o, s, b) = (33, 132, 128);
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let (st, ob, ac, rw, ns, no, dn) = (
        v(&mut r, b * s),
        v(&mut r, b * o),
        v(&mut r, b * 3),
        v(&mut r, b),
        v(&mut r, b * s),
        v(&mut r, b * o),
        vec![0.0; b],
    );
    let mut f = FusedSac::new(SacParams::paper(o, s), 1).unwrap();
    let sl = ContinuousSlices {
        state: &st,
        obs: &ob,
        action: &ac,
        reward: &rw,
        next_state: &ns,
        next_obs: &no,
        done: &dn,
    };
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|x| x.parse().ok())
        .unwrap_or(200);
    for _ in 0..10 {
        f.update_slices(&sl).unwrap();
    }
    let mut ts = vec![];
    for _ in 0..n {
        let t = Instant::now();
        f.update_slices(&sl).unwrap();
        ts.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("sac fused: median {:.3} ms min {:.3} ms", ts[n / 2], ts[0]);
}
#[test]
#[ignore]
fn prof_dqn() {
    let (o, na, b) = (13, 10, 128);
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let (ob, rw, no, dn) = (
        v(&mut r, b * o),
        v(&mut r, b),
        v(&mut r, b * o),
        vec![0.0; b],
    );
    let ac: Vec<u32> = (0..b).map(|_| r.random_range(0..na as u32)).collect();
    let mut f = FusedDqn::new(DqnParams::paper(o, na), 1).unwrap();
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|x| x.parse().ok())
        .unwrap_or(500);
    for _ in 0..10 {
        f.update_slices(&ob, &ac, &rw, &no, &dn).unwrap();
    }
    let mut ts = vec![];
    for _ in 0..n {
        let t = Instant::now();
        f.update_slices(&ob, &ac, &rw, &no, &dn).unwrap();
        ts.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("dqn fused: median {:.3} ms min {:.3} ms", ts[n / 2], ts[0]);
}
