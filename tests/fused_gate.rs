//! Correctness gate of the fused backend (`mahdrl::agents::fused`) against the candle
//! reference: initial weights, losses, gradients (through the Adam moments every
//! checkpoint carries), post-update parameters and targets over consecutive updates for
//! SAC, DQN and DDPG at a small and a mid size; checkpoint cross-loading both ways; batch-1
//! inference; tensor vs slice updates. Differences are reported per case (`--nocapture`).
//!
//! Criterion: every compared value agrees within 1e-5 relative, or 1e-6 absolute for
//! values near 0. The reported figure is the largest `|a−b| / max(|a|, |b|)` over all
//! values with `|a−b| > 1e-9` (pure relative difference, printed for information) and
//! the number of values that differ at all; `FUSED_GATE_EXACT=1` additionally requires
//! bit-identical results (what the fused backend gives today on x86-64), and
//! `FUSED_GATE_VERBOSE=1` prints the first differing values.
//!
//! Gradients are compared through the first Adam moments after the first update
//! (`m = 0.1·g`, written by both backends into their checkpoints) and against the fused
//! backend's own `last_grads()`; later moments, parameters, targets, counters and RNG
//! states through the full checkpoint contents after every update.

#![allow(clippy::needless_range_loop)]

use std::collections::BTreeSet;

use mahdrl::agents::ckpt::{Array, Checkpoint, TensorFile};
use mahdrl::agents::ddpg::{DdpgAgent, DdpgLosses, DdpgParams};
use mahdrl::agents::dqn::{DqnAgent, DqnParams};
use mahdrl::agents::fused::{ContinuousSlices, FusedDdpg, FusedDqn, FusedMlp, FusedSac, MlpCache};
use mahdrl::agents::mlp::Mlp;
use mahdrl::agents::replay::{ContinuousBatch, DqnBatch};
use mahdrl::agents::sac::{SacAgent, SacLosses, SacParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TOL: f64 = 1e-5;
const FLOOR: f64 = 1e-6;

fn init() {
    // production setting: candle's matmuls single-threaded
    mahdrl::parallel::init(None);
}

/// Summary of a comparison.
#[derive(Debug, Default, Clone)]
struct Diff {
    max_rel: f64,
    worst: String,
    differing: usize,
    total: usize,
    failures: Vec<String>,
}

impl Diff {
    fn value(&mut self, what: &str, a: f64, b: f64) {
        self.total += 1;
        if a == b || (a.is_nan() && b.is_nan()) {
            return;
        }
        self.differing += 1;
        if std::env::var("FUSED_GATE_VERBOSE").is_ok() && self.differing <= 8 {
            println!("  differs: {what}: {a:e} vs {b:e}");
        }
        let d = (a - b).abs();
        let scale = a.abs().max(b.abs());
        if d > FLOOR * 1e-3 {
            let rel = d / scale;
            if rel > self.max_rel {
                self.max_rel = rel;
                self.worst = format!("{what}: {a:e} vs {b:e}");
            }
        }
        if !(d <= TOL * scale || d <= FLOOR) && self.failures.len() < 10 {
            self.failures.push(format!("{what}: {a:e} vs {b:e}"));
        }
    }

    fn slices(&mut self, what: &str, a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len(), "{what}: lengths differ");
        for i in 0..a.len() {
            self.value(&format!("{what}[{i}]"), a[i] as f64, b[i] as f64);
        }
    }

    fn merge(&mut self, o: &Diff) {
        if o.max_rel > self.max_rel {
            self.max_rel = o.max_rel;
            self.worst = o.worst.clone();
        }
        self.differing += o.differing;
        self.total += o.total;
        for f in &o.failures {
            if self.failures.len() < 10 {
                self.failures.push(f.clone());
            }
        }
    }

    fn assert_ok(&self, label: &str) {
        println!(
            "{label:<44} max rel diff {:9.2e}  ({} of {} values differ){}",
            self.max_rel,
            self.differing,
            self.total,
            if self.worst.is_empty() {
                String::new()
            } else {
                format!("  worst {}", self.worst)
            }
        );
        assert!(
            self.failures.is_empty(),
            "{label}: values out of tolerance: {:#?}",
            self.failures
        );
        if std::env::var("FUSED_GATE_EXACT").is_ok() {
            assert_eq!(
                self.differing, 0,
                "{label}: not bit-identical ({})",
                self.worst
            );
        }
    }
}

/// Compares two checkpoints: same array names and shapes, same metadata (RNG state and
/// counters included), f32 values within tolerance.
fn diff_files(a: &TensorFile, b: &TensorFile) -> Diff {
    let ka: BTreeSet<_> = a.arrays.keys().collect();
    let kb: BTreeSet<_> = b.arrays.keys().collect();
    assert_eq!(ka, kb, "checkpoint array names differ");
    assert_eq!(a.metadata, b.metadata, "checkpoint metadata differs");
    let mut d = Diff::default();
    for (name, x) in &a.arrays {
        match (x, &b.arrays[name]) {
            (
                Array::F32 {
                    shape: s1,
                    data: d1,
                },
                Array::F32 {
                    shape: s2,
                    data: d2,
                },
            ) => {
                assert_eq!(s1, s2, "{name}: shapes differ");
                d.slices(name, d1, d2);
            }
            (x, y) => assert_eq!(x, y, "{name}"),
        }
    }
    d
}

fn export_sac(a: &SacAgent) -> TensorFile {
    let mut f = TensorFile::new();
    a.export(&mut f).unwrap();
    f
}
fn export_fsac(a: &FusedSac) -> TensorFile {
    let mut f = TensorFile::new();
    a.export(&mut f).unwrap();
    f
}
fn export_dqn(a: &DqnAgent) -> TensorFile {
    let mut f = TensorFile::new();
    a.export(&mut f).unwrap();
    f
}
fn export_fdqn(a: &FusedDqn) -> TensorFile {
    let mut f = TensorFile::new();
    a.export(&mut f).unwrap();
    f
}
fn export_ddpg(a: &DdpgAgent) -> TensorFile {
    let mut f = TensorFile::new();
    a.export(&mut f).unwrap();
    f
}
fn export_fddpg(a: &FusedDdpg) -> TensorFile {
    let mut f = TensorFile::new();
    a.export(&mut f).unwrap();
    f
}

fn uniform(r: &mut ChaCha8Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| r.random_range(lo..hi)).collect()
}

// ---------------------------------------------------------------------------------------
// batches
// ---------------------------------------------------------------------------------------

struct ContData {
    b: usize,
    state: Vec<f32>,
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    next_state: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
    /// Every third row (from row 1) a demonstration's.
    demo: Vec<f32>,
}

impl ContData {
    fn random(seed: u64, b: usize, s: usize, o: usize, a: usize) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        Self {
            b,
            state: uniform(&mut r, b * s, -1.5, 1.5),
            obs: uniform(&mut r, b * o, -1.5, 1.5),
            action: uniform(&mut r, b * a, -1.0, 1.0),
            reward: uniform(&mut r, b, -2.0, 2.0),
            next_state: uniform(&mut r, b * s, -1.5, 1.5),
            next_obs: uniform(&mut r, b * o, -1.5, 1.5),
            done: (0..b).map(|i| if i % 5 == 3 { 1.0 } else { 0.0 }).collect(),
            demo: (0..b).map(|i| if i % 3 == 1 { 1.0 } else { 0.0 }).collect(),
        }
    }

    fn batch(&self) -> ContinuousBatch {
        ContinuousBatch::from_slices(
            self.b,
            &self.state,
            &self.obs,
            &self.action,
            &self.reward,
            &self.next_state,
            &self.next_obs,
            &self.done,
        )
        .unwrap()
        .with_demo(&self.demo)
        .unwrap()
    }

    fn slices(&self) -> ContinuousSlices<'_> {
        ContinuousSlices {
            state: &self.state,
            obs: &self.obs,
            action: &self.action,
            reward: &self.reward,
            next_state: &self.next_state,
            next_obs: &self.next_obs,
            done: &self.done,
            demo: &self.demo,
        }
    }
}

struct DqnData {
    b: usize,
    obs: Vec<f32>,
    action: Vec<u32>,
    reward: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
}

impl DqnData {
    fn random(seed: u64, b: usize, o: usize, na: usize) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        Self {
            b,
            obs: uniform(&mut r, b * o, -1.5, 1.5),
            action: (0..b).map(|_| r.random_range(0..na as u32)).collect(),
            reward: uniform(&mut r, b, -2.0, 2.0),
            next_obs: uniform(&mut r, b * o, -1.5, 1.5),
            done: (0..b).map(|i| if i % 4 == 2 { 1.0 } else { 0.0 }).collect(),
        }
    }

    fn batch(&self) -> DqnBatch {
        DqnBatch::from_slices(
            self.b,
            &self.obs,
            &self.action,
            &self.reward,
            &self.next_obs,
            &self.done,
        )
        .unwrap()
    }
}

// ---------------------------------------------------------------------------------------
// sizes
// ---------------------------------------------------------------------------------------

struct Size {
    label: &'static str,
    /// DQN observation size (10 actions when above 10, else 5).
    dqn_obs: usize,
    obs: usize,
    state: usize,
    hidden: Vec<usize>,
    batch: usize,
}

fn sizes() -> Vec<Size> {
    vec![
        Size {
            label: "small (obs 7, state 21, [16,16])",
            dqn_obs: 7,
            obs: 7,
            state: 21,
            hidden: vec![16, 16],
            batch: 32,
        },
        Size {
            label: "mid (obs 33, state 132, [64,64,64])",
            dqn_obs: 33,
            obs: 33,
            state: 132,
            hidden: vec![64, 64, 64],
            batch: 32,
        },
    ]
}

/// The paper's networks and batch (MODEL.md §9); DQN 13 → 10 actions.
fn paper_size() -> Size {
    Size {
        label: "paper (obs 33 / DQN 13, state 132, [256,256,256], batch 128)",
        dqn_obs: 13,
        obs: 33,
        state: 132,
        hidden: vec![256, 256, 256],
        batch: 128,
    }
}

fn all_sizes() -> Vec<Size> {
    let mut v = sizes();
    v.push(paper_size());
    v
}

fn sac_params(z: &Size) -> SacParams {
    SacParams {
        obs_dim: z.obs,
        state_dim: z.state,
        act_dim: 3,
        hidden: z.hidden.clone(),
        lr: 3e-3,
        alpha_lr: 2e-3,
        alpha0: 0.7,
        target_entropy: -3.0,
        gamma: 0.99,
        tau: 0.95,
        batch: z.batch,
        alpha_min: 0.0,
        bc_weight: 0.0,
    }
}

fn dqn_params(z: &Size) -> DqnParams {
    DqnParams {
        obs_dim: z.dqn_obs,
        n_actions: if z.dqn_obs > 10 { 10 } else { 5 },
        hidden: z.hidden.clone(),
        gamma: 0.99,
        target_sync: 2,
        batch: z.batch,
        lr: 0.01,
        stability: Default::default(),
    }
}

fn ddpg_params(z: &Size) -> DdpgParams {
    DdpgParams {
        obs_dim: z.obs,
        state_dim: z.state,
        act_dim: 3,
        hidden: z.hidden.clone(),
        lr: 3e-3,
        gamma: 0.99,
        tau: 0.95,
        batch: z.batch,
        noise_std: 0.1,
    }
}

fn sac_loss_diff(a: &SacLosses, b: &SacLosses) -> Diff {
    let mut d = Diff::default();
    d.value("loss_q", a.loss_q, b.loss_q);
    d.value("loss_q1", a.loss_q1, b.loss_q1);
    d.value("loss_q2", a.loss_q2, b.loss_q2);
    d.value("loss_v", a.loss_v, b.loss_v);
    d.value("loss_actor", a.loss_actor, b.loss_actor);
    d.value("loss_alpha", a.loss_alpha, b.loss_alpha);
    d.value("alpha", a.alpha, b.alpha);
    d.value("log_prob", a.log_prob, b.log_prob);
    d.value("q_abs_mean", a.q_abs_mean, b.q_abs_mean);
    d.value("q_abs_max", a.q_abs_max, b.q_abs_max);
    d.value("grad_norm_q", a.grad_norm_q, b.grad_norm_q);
    d.value("grad_norm_v", a.grad_norm_v, b.grad_norm_v);
    d.value("grad_norm_actor", a.grad_norm_actor, b.grad_norm_actor);
    d.value("loss_bc", a.loss_bc, b.loss_bc);
    d
}

fn ddpg_loss_diff(a: &DdpgLosses, b: &DdpgLosses) -> Diff {
    let mut d = Diff::default();
    d.value("loss_q", a.loss_q, b.loss_q);
    d.value("loss_actor", a.loss_actor, b.loss_actor);
    d.value("q_abs_mean", a.q_abs_mean, b.q_abs_mean);
    d.value("q_abs_max", a.q_abs_max, b.q_abs_max);
    d.value("grad_norm_critic", a.grad_norm_critic, b.grad_norm_critic);
    d.value("grad_norm_actor", a.grad_norm_actor, b.grad_norm_actor);
    d
}

/// `m` after the first Adam step is `0.1·g`: the candle gradient, as the fused
/// backend's `last_grads` should reproduce it.
fn grads_vs_first_moments(
    grads: &[(String, &[f32])],
    file: &TensorFile,
    opt_of: &dyn Fn(&str) -> String,
) -> Diff {
    let mut d = Diff::default();
    for (name, g) in grads {
        let key = format!("{}.m.{name}", opt_of(name));
        let (_, m) = file.f32(&key).unwrap();
        let m_from_g: Vec<f32> = g.iter().map(|&g| 0.9f32 * 0.0 + 0.1f32 * g).collect();
        d.slices(&format!("grad {name}"), &m_from_g, m);
    }
    d
}

// ---------------------------------------------------------------------------------------
// networks
// ---------------------------------------------------------------------------------------

#[test]
fn mlp_init_forward_and_batch1_match_candle() {
    init();
    for (i, h) in [vec![16, 16], vec![64, 64, 64], vec![]].iter().enumerate() {
        let mut r1 = ChaCha8Rng::seed_from_u64(40 + i as u64);
        let mut r2 = r1.clone();
        let m = Mlp::new("net", 13, h, 7, &mut r1).unwrap();
        let f = FusedMlp::new("net", 13, h, 7, &mut r2).unwrap();
        assert_eq!(m.param_values().unwrap(), f.param_values(), "init");
        assert_eq!(r1.random::<u64>(), r2.random::<u64>(), "rng stream");
        let g = FusedMlp::from_mlp(&m).unwrap();
        assert_eq!(g, f);
        let b = 29;
        let x = uniform(&mut r1, b * 13, -2.0, 2.0);
        let xt = candle_core::Tensor::from_slice(&x, (b, 13), &candle_core::Device::Cpu).unwrap();
        let yc = mahdrl::agents::mlp::to_flat(&m.forward(&xt).unwrap()).unwrap();
        let mut cache = MlpCache::default();
        f.forward_batch(&x, b, &mut cache);
        let mut d = Diff::default();
        d.slices("forward", cache.output(), &yc);
        for r in 0..b {
            let row = &x[r * 13..(r + 1) * 13];
            assert_eq!(
                m.forward_vec(row).unwrap(),
                f.forward_vec(row).unwrap(),
                "batch-1"
            );
        }
        d.assert_ok(&format!("mlp hidden {h:?}: batch forward"));
    }
}

// ---------------------------------------------------------------------------------------
// DQN
// ---------------------------------------------------------------------------------------

#[test]
fn dqn_matches_candle_over_three_updates() {
    init();
    for z in all_sizes() {
        let p = dqn_params(&z);
        let mut c = DqnAgent::new(p.clone(), 11).unwrap();
        let mut f = FusedDqn::new(p.clone(), 11).unwrap();
        let mut total = diff_files(&export_dqn(&c), &export_fdqn(&f));
        assert_eq!(total.differing, 0, "initial weights must be bit-identical");
        let mut losses = Diff::default();
        for step in 0..3 {
            let data = DqnData::random(100 + step, z.batch, p.obs_dim, p.n_actions);
            let lc = c.update(&data.batch()).unwrap();
            let lf = f.update(&data.batch()).unwrap();
            losses.value(&format!("loss step {step}"), lc, lf);
            let (ec, ef) = (export_dqn(&c), export_fdqn(&f));
            if step == 0 {
                let g = grads_vs_first_moments(&f.last_grads(), &ec, &|_| "opt.q".into());
                g.assert_ok(&format!("dqn {}: gradients", z.label));
            }
            total.merge(&diff_files(&ec, &ef));
        }
        losses.assert_ok(&format!("dqn {}: losses", z.label));
        total.assert_ok(&format!("dqn {}: params+targets+moments", z.label));
        // batch-1 inference
        let mut r = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let o = uniform(&mut r, p.obs_dim, -1.5, 1.5);
            assert_eq!(c.q_values(&o).unwrap(), f.q_values(&o).unwrap());
            assert_eq!(c.greedy(&o).unwrap(), f.greedy(&o).unwrap());
        }
    }
}

#[test]
fn dqn_stabilisers_match_candle() {
    use mahdrl::agents::dqn::DqnStability;
    init();
    let variants = [
        (
            "huber",
            DqnStability {
                huber_delta: Some(0.3),
                ..Default::default()
            },
        ),
        (
            "clip",
            DqnStability {
                grad_clip_norm: Some(0.05),
                ..Default::default()
            },
        ),
        (
            "double",
            DqnStability {
                double: true,
                ..Default::default()
            },
        ),
        (
            "all",
            DqnStability {
                huber_delta: Some(0.3),
                grad_clip_norm: Some(0.05),
                double: true,
            },
        ),
    ];
    for z in all_sizes() {
        for (name, stability) in variants {
            let p = DqnParams {
                stability,
                ..dqn_params(&z)
            };
            let mut c = DqnAgent::new(p.clone(), 11).unwrap();
            let mut f = FusedDqn::new(p.clone(), 11).unwrap();
            let mut plain = FusedDqn::new(dqn_params(&z), 11).unwrap();
            let mut total = Diff::default();
            let (mut losses, mut stats) = (Diff::default(), Diff::default());
            let mut changed = false;
            for step in 0..3 {
                let data = DqnData::random(100 + step, z.batch, p.obs_dim, p.n_actions);
                let lc = c.update(&data.batch()).unwrap();
                let lf = f.update(&data.batch()).unwrap();
                let lp = plain.update(&data.batch()).unwrap();
                changed |= lf != lp || export_fdqn(&f).arrays != export_fdqn(&plain).arrays;
                losses.value(&format!("loss step {step}"), lc, lf);
                let (sc, sf) = (c.last_stats(), f.last_stats());
                stats.value("grad_norm", sc.grad_norm, sf.grad_norm);
                stats.value("q_abs_mean", sc.q_abs_mean, sf.q_abs_mean);
                stats.value("q_abs_max", sc.q_abs_max, sf.q_abs_max);
                if stability.grad_clip_norm.is_some() {
                    assert!(sf.grad_norm > 0.05, "{name}: clipping must be active");
                }
                let (ec, ef) = (export_dqn(&c), export_fdqn(&f));
                if step == 0 {
                    let g = grads_vs_first_moments(&f.last_grads(), &ec, &|_| "opt.q".into());
                    g.assert_ok(&format!("dqn {name} {}: gradients", z.label));
                }
                total.merge(&diff_files(&ec, &ef));
            }
            assert!(changed, "{name}: the stabiliser changed nothing");
            losses.assert_ok(&format!("dqn {name} {}: losses", z.label));
            stats.assert_ok(&format!("dqn {name} {}: stats", z.label));
            total.assert_ok(&format!("dqn {name} {}: params+targets+moments", z.label));
        }
    }
}

/// A 0/1 mask `[B·A]` with every third row all zero (no valid action at `o'`).
fn random_mask(seed: u64, b: usize, na: usize) -> Vec<f32> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..b * na)
        .map(|k| match k / na % 3 {
            1 => 0.0,
            _ => (r.random::<f32>() < 0.5) as u8 as f32,
        })
        .collect()
}

#[test]
fn dqn_masked_target_matches_candle_on_tensors_and_slices() {
    use mahdrl::agents::dqn::DqnStability;
    use mahdrl::agents::replay::DqnSlices;
    init();
    for z in all_sizes() {
        for double in [false, true] {
            let p = DqnParams {
                stability: DqnStability {
                    double,
                    ..Default::default()
                },
                ..dqn_params(&z)
            };
            let mut c = DqnAgent::new(p.clone(), 11).unwrap();
            let mut f = FusedDqn::new(p.clone(), 11).unwrap();
            let mut fs = FusedDqn::new(p.clone(), 11).unwrap();
            let mut unmasked = FusedDqn::new(p.clone(), 11).unwrap();
            let (mut total, mut losses) = (Diff::default(), Diff::default());
            let mut changed = false;
            for step in 0..3 {
                let data = DqnData::random(100 + step, z.batch, p.obs_dim, p.n_actions);
                let mask = random_mask(7 + step, z.batch, p.n_actions);
                let batch = || data.batch().with_next_valid(&mask).unwrap();
                let lc = c.update(&batch()).unwrap();
                let lf = f.update(&batch()).unwrap();
                let ls = fs
                    .update_batch(&DqnSlices {
                        obs: &data.obs,
                        action: &data.action,
                        reward: &data.reward,
                        next_obs: &data.next_obs,
                        done: &data.done,
                        next_valid: Some(&mask),
                    })
                    .unwrap();
                assert_eq!(lf, ls, "tensor and slice paths");
                changed |= lf != unmasked.update(&data.batch()).unwrap();
                losses.value(&format!("loss step {step}"), lc, lf);
                total.merge(&diff_files(&export_dqn(&c), &export_fdqn(&f)));
                assert_eq!(diff_files(&export_fdqn(&f), &export_fdqn(&fs)).differing, 0);
            }
            assert!(changed, "the mask changed nothing");
            let label = format!(
                "dqn masked{} {}",
                if double { " double" } else { "" },
                z.label
            );
            losses.assert_ok(&format!("{label}: losses"));
            total.assert_ok(&format!("{label}: params+targets+moments"));
        }
    }
}

#[test]
fn dqn_checkpoints_cross_load_both_ways() {
    init();
    let z = &sizes()[1];
    let p = dqn_params(z);
    let d1 = DqnData::random(7, z.batch, p.obs_dim, p.n_actions);
    let d2 = DqnData::random(8, z.batch, p.obs_dim, p.n_actions);
    let dir = tempfile::tempdir().unwrap();
    // candle → fused (through a file)
    let mut c = DqnAgent::new(p.clone(), 3).unwrap();
    c.update(&d1.batch()).unwrap();
    c.set_lr(0.004);
    let path = dir.path().join("c.safetensors");
    c.save(&path).unwrap();
    let mut f = FusedDqn::new(p.clone(), 99).unwrap();
    f.load(&path).unwrap();
    assert_eq!(f.lr(), 0.004);
    assert_eq!(f.grad_steps(), 1);
    let mut d = diff_files(&export_dqn(&c), &export_fdqn(&f));
    assert_eq!(d.differing, 0);
    let (lc, lf) = (
        c.update(&d2.batch()).unwrap(),
        f.update(&d2.batch()).unwrap(),
    );
    d.value("loss", lc, lf);
    d.merge(&diff_files(&export_dqn(&c), &export_fdqn(&f)));
    // fused → candle
    let mut f2 = FusedDqn::new(p.clone(), 4).unwrap();
    f2.update(&d1.batch()).unwrap();
    let mut c2 = DqnAgent::new(p.clone(), 77).unwrap();
    c2.import(&export_fdqn(&f2)).unwrap();
    assert_eq!(diff_files(&export_dqn(&c2), &export_fdqn(&f2)).differing, 0);
    let (lc, lf) = (
        c2.update(&d2.batch()).unwrap(),
        f2.update(&d2.batch()).unwrap(),
    );
    d.value("loss", lc, lf);
    d.merge(&diff_files(&export_dqn(&c2), &export_fdqn(&f2)));
    d.assert_ok("dqn checkpoint cross-load, next update");
    // wrong kind / shapes refused
    let mut wrong = DqnParams { ..p.clone() };
    wrong.hidden = vec![8];
    assert!(FusedDqn::new(wrong, 1)
        .unwrap()
        .import(&export_dqn(&c))
        .is_err());
}

#[test]
fn dqn_slices_equal_tensors() {
    init();
    let z = &sizes()[0];
    let p = dqn_params(z);
    let mut a = FusedDqn::new(p.clone(), 2).unwrap();
    let mut b = FusedDqn::new(p.clone(), 2).unwrap();
    for s in 0..3 {
        let d = DqnData::random(20 + s, z.batch, p.obs_dim, p.n_actions);
        let la = a.update(&d.batch()).unwrap();
        let lb = b
            .update_slices(&d.obs, &d.action, &d.reward, &d.next_obs, &d.done)
            .unwrap();
        assert_eq!(la, lb);
    }
    assert_eq!(export_fdqn(&a), export_fdqn(&b));
    // a batch of another size works too (buffers are resized)
    let d = DqnData::random(30, 9, p.obs_dim, p.n_actions);
    let mut c = DqnAgent::new(p.clone(), 2).unwrap();
    c.import(&export_fdqn(&a)).unwrap();
    let mut diff = Diff::default();
    diff.value(
        "loss",
        c.update(&d.batch()).unwrap(),
        a.update(&d.batch()).unwrap(),
    );
    diff.merge(&diff_files(&export_dqn(&c), &export_fdqn(&a)));
    diff.assert_ok("dqn batch of 9 rows after batches of 32");
    // out-of-range action refused
    let mut bad = DqnData::random(31, 4, p.obs_dim, p.n_actions);
    bad.action[2] = p.n_actions as u32;
    assert!(a
        .update_slices(&bad.obs, &bad.action, &bad.reward, &bad.next_obs, &bad.done)
        .is_err());
}

// ---------------------------------------------------------------------------------------
// SAC
// ---------------------------------------------------------------------------------------

fn sac_opt_of(name: &str) -> String {
    if name.starts_with("actor.") {
        "opt.actor".into()
    } else if name.starts_with("v.") {
        "opt.v".into()
    } else if name == "log_alpha" {
        "opt.alpha".into()
    } else {
        "opt.q".into()
    }
}

fn run_sac_case(label: &str, p: &SacParams, seed: u64, tweak: Option<&dyn Fn(&SacAgent)>) {
    let mut c = SacAgent::new(p.clone(), seed).unwrap();
    if let Some(t) = tweak {
        t(&c);
    }
    let mut f = FusedSac::new(p.clone(), 0).unwrap();
    f.import(&export_sac(&c)).unwrap();
    if tweak.is_none() {
        let f0 = FusedSac::new(p.clone(), seed).unwrap();
        assert_eq!(
            diff_files(&export_sac(&c), &export_fsac(&f0)).differing,
            0,
            "initial weights must be bit-identical"
        );
    }
    let mut total = Diff::default();
    let mut losses = Diff::default();
    for step in 0..3 {
        let data = ContData::random(200 + step, p.batch, p.state_dim, p.obs_dim, p.act_dim);
        let lc = c.update(&data.batch()).unwrap();
        let lf = f.update(&data.batch()).unwrap();
        losses.merge(&sac_loss_diff(&lc, &lf));
        let (ec, ef) = (export_sac(&c), export_fsac(&f));
        if step == 0 {
            grads_vs_first_moments(&f.last_grads(), &ec, &sac_opt_of)
                .assert_ok(&format!("sac {label}: gradients"));
        }
        total.merge(&diff_files(&ec, &ef));
        let mut al = Diff::default();
        al.value("alpha", c.alpha(), f.alpha());
        total.merge(&al);
    }
    losses.assert_ok(&format!("sac {label}: losses"));
    total.assert_ok(&format!("sac {label}: params+targets+moments"));
    // batch-1 inference, deterministic and sampled (same RNG draws)
    let mut r = ChaCha8Rng::seed_from_u64(6);
    let mut d = Diff::default();
    for _ in 0..20 {
        let o = uniform(&mut r, p.obs_dim, -1.5, 1.5);
        d.slices(
            "act det",
            &c.act(&o, true).unwrap(),
            &f.act(&o, true).unwrap(),
        );
        d.slices(
            "act",
            &c.act(&o, false).unwrap(),
            &f.act(&o, false).unwrap(),
        );
        let (pc, pf) = (c.policy(&o).unwrap(), f.policy(&o).unwrap());
        d.slices("mean", &pc.0, &pf.0);
        d.slices("log_std", &pc.1, &pf.1);
    }
    d.assert_ok(&format!("sac {label}: batch-1 act"));
    assert_eq!(
        export_sac(&c).metadata["rng"],
        export_fsac(&f).metadata["rng"]
    );
}

#[test]
fn sac_matches_candle_over_three_updates() {
    init();
    for z in all_sizes() {
        run_sac_case(z.label, &sac_params(&z), 21, None);
    }
}

#[test]
fn sac_matches_candle_with_clamped_log_std() {
    init();
    let z = &sizes()[0];
    let p = sac_params(z);
    // log-std heads pushed past both clamps, and one exactly on the upper bound
    let tweak = |c: &SacAgent| {
        let vals = c.actor().param_values().unwrap();
        let (name, mut bias) = vals.last().unwrap().clone();
        assert!(name.ends_with(".bias") && bias.len() == 6);
        bias[3] = 6.0;
        bias[4] = -30.0;
        let last = format!("l{}.bias", p.hidden.len());
        c.actor().set_param(&last, &bias).unwrap();
    };
    run_sac_case("small, clamped log-std", &p, 5, Some(&tweak));
}

#[test]
fn sac_matches_candle_with_the_temperature_at_its_floor() {
    init();
    let z = &sizes()[0];
    // H̃ = −100 makes every α step lower log α; the floor ln 0.65 binds from the first one
    // (log α0 = ln 0.7 minus Adam's first step of ≈ alpha_lr = 0.1).
    let p = SacParams {
        target_entropy: -100.0,
        alpha_lr: 0.1,
        alpha_min: 0.65,
        ..sac_params(z)
    };
    run_sac_case("small, α at its floor", &p, 5, None);
    let mut f = FusedSac::new(p.clone(), 5).unwrap();
    let d = ContData::random(3, z.batch, p.state_dim, p.obs_dim, p.act_dim);
    f.update(&d.batch()).unwrap();
    assert_eq!(f.log_alpha_value(), (0.65f64.ln() as f32) as f64);
}

/// The behaviour-cloning term on the demonstration rows (every third): losses, gradients,
/// parameters over three updates at every size, and tensors against slices. Without
/// `bc_weight` the same flagged batches leave the update as it was (`loss_bc` = 0).
#[test]
fn sac_matches_candle_with_behaviour_cloning() {
    init();
    for z in all_sizes() {
        let p = SacParams {
            bc_weight: 0.4,
            ..sac_params(&z)
        };
        run_sac_case(&format!("{}, behaviour cloning", z.label), &p, 13, None);
    }
    let z = &sizes()[0];
    let p = SacParams {
        bc_weight: 0.4,
        ..sac_params(z)
    };
    let (mut a, mut b) = (
        FusedSac::new(p.clone(), 8).unwrap(),
        FusedSac::new(p.clone(), 8).unwrap(),
    );
    let mut plain = FusedSac::new(sac_params(z), 8).unwrap();
    let mut unflagged = FusedSac::new(p.clone(), 8).unwrap();
    for s in 0..3 {
        let d = ContData::random(40 + s, z.batch, p.state_dim, p.obs_dim, p.act_dim);
        let la = a.update(&d.batch()).unwrap();
        assert_eq!(la, b.update_slices(&d.slices()).unwrap());
        assert!(la.loss_bc > 0.0, "{la:?}");
        let lp = plain.update(&d.batch()).unwrap();
        assert_eq!(lp.loss_bc, 0.0);
        let mut none = d.slices();
        none.demo = &[];
        assert_eq!(unflagged.update_slices(&none).unwrap(), lp);
    }
    assert!(
        export_fsac(&a) == export_fsac(&b),
        "slices differ from tensors"
    );
    // the parameters' metadata differ by bc_weight, the arrays not at all
    assert!(export_fsac(&plain).arrays == export_fsac(&unflagged).arrays);
    assert!(export_fsac(&a).arrays != export_fsac(&plain).arrays);
}

#[test]
fn sac_checkpoints_cross_load_both_ways() {
    init();
    let z = &sizes()[1];
    let p = sac_params(z);
    let d1 = ContData::random(9, z.batch, p.state_dim, p.obs_dim, p.act_dim);
    let d2 = ContData::random(10, z.batch, p.state_dim, p.obs_dim, p.act_dim);
    let dir = tempfile::tempdir().unwrap();
    let mut d = Diff::default();
    // candle → fused through a file
    let mut c = SacAgent::new(p.clone(), 1).unwrap();
    c.update(&d1.batch()).unwrap();
    let path = dir.path().join("sac.safetensors");
    c.save(&path).unwrap();
    let mut f = FusedSac::new(p.clone(), 2).unwrap();
    f.load(&path).unwrap();
    assert_eq!(f.updates(), 1);
    assert_eq!(diff_files(&export_sac(&c), &export_fsac(&f)).differing, 0);
    d.merge(&sac_loss_diff(
        &c.update(&d2.batch()).unwrap(),
        &f.update(&d2.batch()).unwrap(),
    ));
    d.merge(&diff_files(&export_sac(&c), &export_fsac(&f)));
    // fused → candle
    let mut f2 = FusedSac::new(p.clone(), 3).unwrap();
    f2.update(&d1.batch()).unwrap();
    let path2 = dir.path().join("fsac.safetensors");
    f2.save(&path2).unwrap();
    let mut c2 = SacAgent::new(p.clone(), 4).unwrap();
    c2.load(&path2).unwrap();
    assert_eq!(diff_files(&export_sac(&c2), &export_fsac(&f2)).differing, 0);
    d.merge(&sac_loss_diff(
        &c2.update(&d2.batch()).unwrap(),
        &f2.update(&d2.batch()).unwrap(),
    ));
    d.merge(&diff_files(&export_sac(&c2), &export_fsac(&f2)));
    d.assert_ok("sac checkpoint cross-load, next update");
    assert!(FusedSac::new(p.clone(), 1)
        .unwrap()
        .import(&export_dqn(&DqnAgent::new(dqn_params(z), 1).unwrap()))
        .is_err());
}

#[test]
fn sac_slices_and_noise_variants_equal_tensors() {
    init();
    let z = &sizes()[0];
    let p = sac_params(z);
    let mut a = FusedSac::new(p.clone(), 8).unwrap();
    let mut b = FusedSac::new(p.clone(), 8).unwrap();
    let mut c = FusedSac::new(p.clone(), 8).unwrap();
    for s in 0..3 {
        let d = ContData::random(40 + s, z.batch, p.state_dim, p.obs_dim, p.act_dim);
        let la = a.update(&d.batch()).unwrap();
        let lb = b.update_slices(&d.slices()).unwrap();
        let eps = c.draw_noise(z.batch).unwrap();
        let lc = c.update_with_noise(&d.batch(), &eps).unwrap();
        assert_eq!(la, lb);
        assert_eq!(la, lc);
    }
    assert_eq!(export_fsac(&a), export_fsac(&b));
    assert_eq!(export_fsac(&a), export_fsac(&c));
    // caller-supplied noise agrees with candle's update_with_noise
    let mut cand = SacAgent::new(p.clone(), 0).unwrap();
    cand.import(&export_fsac(&a)).unwrap();
    let d = ContData::random(50, 17, p.state_dim, p.obs_dim, p.act_dim);
    let eps = candle_core::Tensor::from_vec(
        uniform(&mut ChaCha8Rng::seed_from_u64(1), 17 * 3, -2.5, 2.5),
        (17, 3),
        &candle_core::Device::Cpu,
    )
    .unwrap();
    let mut diff = sac_loss_diff(
        &cand.update_with_noise(&d.batch(), &eps).unwrap(),
        &a.update_with_noise(&d.batch(), &eps).unwrap(),
    );
    diff.merge(&diff_files(&export_sac(&cand), &export_fsac(&a)));
    diff.assert_ok("sac caller noise, batch of 17 rows");
}

// ---------------------------------------------------------------------------------------
// DDPG
// ---------------------------------------------------------------------------------------

fn ddpg_opt_of(name: &str) -> String {
    if name.starts_with("actor.") {
        "opt.actor".into()
    } else {
        "opt.critic".into()
    }
}

#[test]
fn ddpg_matches_candle_over_three_updates() {
    init();
    for z in all_sizes() {
        let p = ddpg_params(&z);
        let mut c = DdpgAgent::new(p.clone(), 31).unwrap();
        let mut f = FusedDdpg::new(p.clone(), 31).unwrap();
        let mut total = diff_files(&export_ddpg(&c), &export_fddpg(&f));
        assert_eq!(total.differing, 0, "initial weights must be bit-identical");
        let mut losses = Diff::default();
        for step in 0..3 {
            let data = ContData::random(300 + step, z.batch, p.state_dim, p.obs_dim, p.act_dim);
            let lc = c.update(&data.batch()).unwrap();
            let lf = if step == 1 {
                f.update_slices(&data.slices()).unwrap()
            } else {
                f.update(&data.batch()).unwrap()
            };
            losses.merge(&ddpg_loss_diff(&lc, &lf));
            let (ec, ef) = (export_ddpg(&c), export_fddpg(&f));
            if step == 0 {
                grads_vs_first_moments(&f.last_grads(), &ec, &ddpg_opt_of)
                    .assert_ok(&format!("ddpg {}: gradients", z.label));
            }
            total.merge(&diff_files(&ec, &ef));
        }
        losses.assert_ok(&format!("ddpg {}: losses", z.label));
        total.assert_ok(&format!("ddpg {}: params+targets+moments", z.label));
        let mut r = ChaCha8Rng::seed_from_u64(7);
        let mut d = Diff::default();
        for _ in 0..20 {
            let o = uniform(&mut r, p.obs_dim, -1.5, 1.5);
            d.slices(
                "act",
                &c.act(&o, false).unwrap(),
                &f.act(&o, false).unwrap(),
            );
            d.slices(
                "act explore",
                &c.act(&o, true).unwrap(),
                &f.act(&o, true).unwrap(),
            );
        }
        d.assert_ok(&format!("ddpg {}: batch-1 act", z.label));
    }
}

#[test]
fn ddpg_checkpoints_cross_load_both_ways() {
    init();
    let z = &sizes()[1];
    let p = ddpg_params(z);
    let d1 = ContData::random(11, z.batch, p.state_dim, p.obs_dim, p.act_dim);
    let d2 = ContData::random(12, z.batch, p.state_dim, p.obs_dim, p.act_dim);
    let mut d = Diff::default();
    let mut c = DdpgAgent::new(p.clone(), 1).unwrap();
    c.update(&d1.batch()).unwrap();
    let mut f = FusedDdpg::new(p.clone(), 2).unwrap();
    f.import(&export_ddpg(&c)).unwrap();
    assert_eq!(diff_files(&export_ddpg(&c), &export_fddpg(&f)).differing, 0);
    d.merge(&ddpg_loss_diff(
        &c.update(&d2.batch()).unwrap(),
        &f.update(&d2.batch()).unwrap(),
    ));
    d.merge(&diff_files(&export_ddpg(&c), &export_fddpg(&f)));
    let mut f2 = FusedDdpg::new(p.clone(), 3).unwrap();
    f2.update(&d1.batch()).unwrap();
    let mut c2 = DdpgAgent::new(p.clone(), 4).unwrap();
    c2.import(&export_fddpg(&f2)).unwrap();
    assert_eq!(
        diff_files(&export_ddpg(&c2), &export_fddpg(&f2)).differing,
        0
    );
    d.merge(&ddpg_loss_diff(
        &c2.update(&d2.batch()).unwrap(),
        &f2.update(&d2.batch()).unwrap(),
    ));
    d.merge(&diff_files(&export_ddpg(&c2), &export_fddpg(&f2)));
    d.assert_ok("ddpg checkpoint cross-load, next update");
}

#[test]
fn agents_are_send_and_sync() {
    // the trainer runs the per-UAV agents on a thread pool
    fn check<T: Send + Sync>() {}
    check::<FusedSac>();
    check::<FusedDqn>();
    check::<FusedDdpg>();
    check::<FusedMlp>();
}
