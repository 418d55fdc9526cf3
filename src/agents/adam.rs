//! Adam (Kingma & Ba) without weight decay, as one fused in-place pass per parameter
//! tensor: for every element the first and second moments and the parameter are updated
//! together, reading the gradient once. Moments live in plain `Vec<f32>` owned by the
//! optimiser (exposed for checkpointing).
//!
//! Update (PyTorch's `torch.optim.Adam`, `weight_decay = 0`, `amsgrad = false`), at step t:
//! `m ← β1·m + (1−β1)·g`, `v ← β2·v + (1−β2)·g²`,
//! `p ← p − (lr/(1−β1ᵗ)) · m / (sqrt(v)/sqrt(1−β2ᵗ) + ε)`.
//!
//! Written once for both backends: the kernel [`adam_update`], its per-step scalars
//! [`AdamCoeffs`] and the checkpoint keys of an optimiser's state; [`Adam`] is the candle
//! backend's optimiser over `Var`s, `crate::agents::fused::FusedAdam` the fused one.

use anyhow::{anyhow, bail};
use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};

use super::ckpt::{OptState, TensorFile};
use super::mlp::zip_inplace;
use super::Result;

/// Adam hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl AdamConfig {
    /// β1 = 0.9, β2 = 0.999, ε = 1e−8.
    pub fn new(lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// The per-step scalars of the update, computed in `f64` and rounded to `f32` (both backends).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamCoeffs {
    pub b1: f32,
    pub one_m_b1: f32,
    pub b2: f32,
    pub one_m_b2: f32,
    pub step_size: f32,
    pub inv_sqrt_bc2: f32,
    pub eps: f32,
}

impl AdamCoeffs {
    /// Scalars of step `t` (1-based) under `cfg`.
    pub fn new(cfg: &AdamConfig, t: u64) -> Self {
        let t = t as i32;
        let bc1 = 1.0 - cfg.beta1.powi(t);
        let bc2 = 1.0 - cfg.beta2.powi(t);
        Self {
            b1: cfg.beta1 as f32,
            one_m_b1: (1.0 - cfg.beta1) as f32,
            b2: cfg.beta2 as f32,
            one_m_b2: (1.0 - cfg.beta2) as f32,
            step_size: (cfg.lr / bc1) as f32,
            inv_sqrt_bc2: (1.0 / bc2.sqrt()) as f32,
            eps: cfg.eps as f32,
        }
    }
}

crate::agents::simd_fn! {
/// One fused Adam pass over equal-length slices (parameters, gradients, moments): the
/// update of the module docs, element by element (both backends).
pub fn adam_update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: AdamCoeffs) {
    assert!(p.len() == g.len() && p.len() == m.len() && p.len() == v.len());
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let mi = c.b1 * *m + c.one_m_b1 * g;
        let vi = c.b2 * *v + c.one_m_b2 * g * g;
        *m = mi;
        *v = vi;
        *p -= c.step_size * mi / (vi.sqrt() * c.inv_sqrt_bc2 + c.eps);
    }
}
}

/// Adam over a fixed list of named `Var`s.
#[derive(Debug)]
pub struct Adam {
    cfg: AdamConfig,
    names: Vec<String>,
    vars: Vec<Var>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    step: u64,
}

impl Adam {
    /// Optimiser for `vars` (`(name, var)`; names are used in checkpoints), default betas.
    pub fn new(vars: Vec<(String, Var)>, lr: f64) -> Self {
        Self::with_config(vars, AdamConfig::new(lr))
    }

    pub fn with_config(vars: Vec<(String, Var)>, cfg: AdamConfig) -> Self {
        let (names, vars): (Vec<String>, Vec<Var>) = vars.into_iter().unzip();
        let m = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        let v = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        Self {
            cfg,
            names,
            vars,
            m,
            v,
            step: 0,
        }
    }

    pub fn config(&self) -> AdamConfig {
        self.cfg
    }

    pub fn lr(&self) -> f64 {
        self.cfg.lr
    }

    /// Changes the learning rate (moments and step counter are kept).
    pub fn set_lr(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// Number of steps taken (the `t` of the bias correction).
    pub fn step_count(&self) -> u64 {
        self.step
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// First moments, one `Vec` per parameter (same order as [`Adam::names`]).
    pub fn first_moments(&self) -> &[Vec<f32>] {
        &self.m
    }

    /// Second moments.
    pub fn second_moments(&self) -> &[Vec<f32>] {
        &self.v
    }

    /// One Adam step from the gradients in `grads`. Parameters without a gradient in the
    /// store (not reached by the loss) are left untouched, moments included; the step
    /// counter advances once per call.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step += 1;
        let c = AdamCoeffs::new(&self.cfg, self.step);
        for i in 0..self.vars.len() {
            let Some(g) = grads.get(self.vars[i].as_tensor()) else {
                continue;
            };
            let (m, v) = (&mut self.m[i], &mut self.v[i]);
            zip_inplace(self.vars[i].as_tensor(), g, |p, g| {
                adam_update(p, g, m, v, c)
            })?;
        }
        Ok(())
    }

    /// One Adam step from explicit gradients (one tensor per parameter, in order).
    pub fn step_with(&mut self, grads: &[Tensor]) -> Result<()> {
        if grads.len() != self.vars.len() {
            bail!(
                "adam: {} gradients for {} parameters",
                grads.len(),
                self.vars.len()
            );
        }
        self.step += 1;
        let c = AdamCoeffs::new(&self.cfg, self.step);
        for (i, g) in grads.iter().enumerate() {
            let (m, v) = (&mut self.m[i], &mut self.v[i]);
            zip_inplace(self.vars[i].as_tensor(), g, |p, g| {
                adam_update(p, g, m, v, c)
            })?;
        }
        Ok(())
    }

    /// Global norm of the gradients `grads` holds for this optimiser's parameters, summed
    /// in parameter order (as `agents::global_norm`).
    pub fn grad_norm(&self, grads: &GradStore) -> Result<f64> {
        let mut flat = Vec::with_capacity(self.vars.len());
        for v in &self.vars {
            if let Some(g) = grads.get(v.as_tensor()) {
                flat.push(g.flatten_all()?.to_vec1::<f32>()?);
            }
        }
        Ok(super::global_norm(flat.iter().map(Vec::as_slice)))
    }

    /// `loss.backward()` followed by [`Adam::step`].
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    /// Stores moments (`{prefix}.m.{name}`, `{prefix}.v.{name}`), the step counter and the
    /// learning rate (metadata `{prefix}.step`, `{prefix}.lr`). Parameters are not stored.
    pub fn export(&self, prefix: &str, file: &mut TensorFile) -> Result<()> {
        for (i, n) in self.names.iter().enumerate() {
            put_moments(file, prefix, n, self.vars[i].dims(), &self.m[i], &self.v[i])?;
        }
        put_counters(file, prefix, self.step, self.cfg.lr);
        Ok(())
    }

    /// Restores what [`Adam::export`] stored (shapes must match).
    pub fn import(&mut self, prefix: &str, file: &TensorFile) -> Result<()> {
        for (i, n) in self.names.iter().enumerate() {
            let (m, v) = get_moments(file, prefix, n, self.vars[i].dims())?;
            self.m[i].copy_from_slice(m);
            self.v[i].copy_from_slice(v);
        }
        (self.step, self.cfg.lr) = get_counters(file, prefix)?;
        Ok(())
    }
}

impl OptState for Adam {
    fn export(&self, prefix: &str, file: &mut TensorFile) -> Result<()> {
        Adam::export(self, prefix, file)
    }
    fn import(&mut self, prefix: &str, file: &TensorFile) -> Result<()> {
        Adam::import(self, prefix, file)
    }
}

/// Stores one parameter's moments as `{prefix}.m.{name}` and `{prefix}.v.{name}` of
/// shape `shape` (the optimiser checkpoint keys of both backends).
pub(crate) fn put_moments(
    file: &mut TensorFile,
    prefix: &str,
    name: &str,
    shape: &[usize],
    m: &[f32],
    v: &[f32],
) -> Result<()> {
    file.put_f32(format!("{prefix}.m.{name}"), shape, m.to_vec())?;
    file.put_f32(format!("{prefix}.v.{name}"), shape, v.to_vec())
}

/// The moments [`put_moments`] stored (the shape must be `shape`).
pub(crate) fn get_moments<'f>(
    file: &'f TensorFile,
    prefix: &str,
    name: &str,
    shape: &[usize],
) -> Result<(&'f [f32], &'f [f32])> {
    Ok((
        file.f32_shaped(&format!("{prefix}.m.{name}"), shape)?,
        file.f32_shaped(&format!("{prefix}.v.{name}"), shape)?,
    ))
}

/// Stores the step counter and learning rate as metadata `{prefix}.step`, `{prefix}.lr`.
pub(crate) fn put_counters(file: &mut TensorFile, prefix: &str, step: u64, lr: f64) {
    file.set_meta(format!("{prefix}.step"), step.to_string());
    file.set_meta(format!("{prefix}.lr"), format!("{lr:?}"));
}

/// `(step, lr)` as [`put_counters`] stored them.
pub(crate) fn get_counters(file: &TensorFile, prefix: &str) -> Result<(u64, f64)> {
    let step = file.meta_parse(&format!("{prefix}.step"))?;
    let lr = file
        .meta(&format!("{prefix}.lr"))?
        .parse()
        .map_err(|e| anyhow!("adam {prefix}.lr: {e}"))?;
    Ok((step, lr))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::mlp::to_flat;
    use crate::agents::DEVICE;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Straightforward f64 reference Adam.
    struct RefAdam {
        m: Vec<f64>,
        v: Vec<f64>,
        t: i32,
    }

    impl RefAdam {
        fn step(&mut self, p: &mut [f64], g: &[f64], lr: f64) {
            self.t += 1;
            let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
            for i in 0..p.len() {
                self.m[i] = b1 * self.m[i] + (1.0 - b1) * g[i];
                self.v[i] = b2 * self.v[i] + (1.0 - b2) * g[i] * g[i];
                let mh = self.m[i] / (1.0 - b1.powi(self.t));
                let vh = self.v[i] / (1.0 - b2.powi(self.t));
                p[i] -= lr * mh / (vh.sqrt() + eps);
            }
        }
    }

    #[test]
    fn fused_adam_matches_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let shapes: [&[usize]; 3] = [&[7, 5], &[5], &[1]];
        let mut vars = Vec::new();
        let mut refp: Vec<Vec<f64>> = Vec::new();
        for (k, s) in shapes.iter().enumerate() {
            let n: usize = s.iter().product();
            let p: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            refp.push(p.iter().map(|&x| x as f64).collect());
            vars.push((format!("p{k}"), Var::from_vec(p, *s, &DEVICE).unwrap()));
        }
        let mut opt = Adam::new(vars.clone(), 1e-2);
        let mut refs: Vec<RefAdam> = refp
            .iter()
            .map(|p| RefAdam {
                m: vec![0.0; p.len()],
                v: vec![0.0; p.len()],
                t: 0,
            })
            .collect();
        for step in 0..8 {
            let lr = if step < 4 { 1e-2 } else { 3e-3 };
            opt.set_lr(lr);
            let mut gs = Vec::new();
            for (k, s) in shapes.iter().enumerate() {
                let n: usize = s.iter().product();
                // wide range of gradient magnitudes, including tiny ones
                let g: Vec<f32> = (0..n)
                    .map(|_| rng.random_range(-1.0f32..1.0) * 10f32.powi(rng.random_range(-4..2)))
                    .collect();
                let gd: Vec<f64> = g.iter().map(|&x| x as f64).collect();
                refs[k].step(&mut refp[k], &gd, lr);
                gs.push(Tensor::from_vec(g, *s, &DEVICE).unwrap());
            }
            opt.step_with(&gs).unwrap();
            for (k, (_, v)) in vars.iter().enumerate() {
                let got = to_flat(v.as_tensor()).unwrap();
                for (a, b) in got.iter().zip(&refp[k]) {
                    assert!((*a as f64 - b).abs() < 1e-6, "step {step}: {a} vs {b}");
                }
                for (a, b) in opt.first_moments()[k].iter().zip(&refs[k].m) {
                    assert!((*a as f64 - b).abs() < 1e-6 * b.abs().max(1e-3));
                }
            }
        }
        assert_eq!(opt.step_count(), 8);
    }

    #[test]
    fn step_from_gradstore_and_transposed_grad() {
        // loss = sum(x · Wᵀ) makes candle produce the gradient of W through a transpose.
        let w = Var::from_vec(vec![0.5f32, -0.25, 1.0, 2.0, 0.0, -1.0], (2, 3), &DEVICE).unwrap();
        let x = Tensor::from_vec(vec![1.0f32, 2.0, 3.0, -1.0, 0.5, 4.0], (2, 3), &DEVICE).unwrap();
        let loss = x
            .matmul(&w.as_tensor().t().unwrap())
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let g = to_flat(grads.get(w.as_tensor()).unwrap()).unwrap();
        // dL/dW[o, i] = Σ_b x[b, i]
        assert_eq!(g, vec![0.0, 2.5, 7.0, 0.0, 2.5, 7.0]);
        let before = to_flat(w.as_tensor()).unwrap();
        let mut opt = Adam::new(vec![("w".into(), w.clone())], 0.1);
        opt.step(&grads).unwrap();
        let after = to_flat(w.as_tensor()).unwrap();
        for i in 0..6 {
            // first step: Δ = −lr·g/(|g| + ε) ≈ −lr·sign(g)
            let want = if g[i] == 0.0 {
                0.0
            } else {
                -0.1 * g[i].signum()
            };
            assert!((after[i] - before[i] - want).abs() < 1e-6);
        }
        // an unrelated var has no gradient and is untouched
        let other = Var::from_vec(vec![3.0f32], 1, &DEVICE).unwrap();
        let mut opt2 = Adam::new(vec![("o".into(), other.clone())], 0.1);
        opt2.step(&grads).unwrap();
        assert_eq!(to_flat(other.as_tensor()).unwrap(), vec![3.0]);
    }

    #[test]
    fn export_import_moments() {
        let a = Var::from_vec(vec![1.0f32, 2.0], 2, &DEVICE).unwrap();
        let mut opt = Adam::new(vec![("a".into(), a.clone())], 0.01);
        let g = Tensor::from_vec(vec![0.3f32, -0.7], 2, &DEVICE).unwrap();
        opt.step_with(std::slice::from_ref(&g)).unwrap();
        opt.set_lr(0.005);
        let mut f = TensorFile::new();
        opt.export("opt", &mut f).unwrap();
        let b = Var::from_vec(vec![1.0f32, 2.0], 2, &DEVICE).unwrap();
        let mut opt_b = Adam::new(vec![("a".into(), b)], 0.5);
        opt_b.import("opt", &f).unwrap();
        assert_eq!(opt_b.step_count(), 1);
        assert_eq!(opt_b.lr(), 0.005);
        assert_eq!(opt_b.first_moments(), opt.first_moments());
        assert_eq!(opt_b.second_moments(), opt.second_moments());
    }
}
