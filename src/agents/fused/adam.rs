//! [`FusedAdam`]: the candle backend's [`crate::agents::adam::Adam`] over plain slices.
//! Same hyper-parameters ([`AdamConfig`]: β1 0.9, β2 0.999, ε 1e−8, no weight decay), and
//! the same kernel ([`adam_update`] with the per-step scalars of [`AdamCoeffs`]), so both
//! give bit-identical updates:
//! `m ← β1·m + (1−β1)·g`, `v ← β2·v + (1−β2)·g·g`,
//! `p ← p − (lr/(1−β1ᵗ))·m / (sqrt(v)·(1/sqrt(1−β2ᵗ)) + ε)`.
//!
//! The moments of all parameters live in two flat vectors; parameters are described by
//! `(name, shape)` for checkpoints (`{prefix}.m.{name}`, `{prefix}.v.{name}`, metadata
//! `{prefix}.step` and `{prefix}.lr`, exactly the candle optimiser's keys).

use anyhow::bail;

use crate::agents::adam::{
    adam_update, get_counters, get_moments, put_counters, put_moments, AdamCoeffs, AdamConfig,
};
use crate::agents::ckpt::{OptState, TensorFile};
use crate::agents::Result;

/// Adam over a fixed list of named parameters stored back to back.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedAdam {
    cfg: AdamConfig,
    names: Vec<String>,
    shapes: Vec<Vec<usize>>,
    offsets: Vec<usize>,
    m: Vec<f32>,
    v: Vec<f32>,
    step: u64,
}

impl FusedAdam {
    /// Optimiser for parameters `(name, shape)` laid out back to back in this order (one
    /// network's flat vector, or several networks' vectors passed as consecutive groups
    /// to [`FusedAdam::step_groups`]); default betas and ε.
    pub fn new(layout: Vec<(String, Vec<usize>)>, lr: f64) -> Self {
        Self::with_config(layout, AdamConfig::new(lr))
    }

    pub fn with_config(layout: Vec<(String, Vec<usize>)>, cfg: AdamConfig) -> Self {
        let mut offsets = Vec::with_capacity(layout.len());
        let mut n = 0;
        let (names, shapes): (Vec<String>, Vec<Vec<usize>>) = layout.into_iter().unzip();
        for s in &shapes {
            offsets.push(n);
            n += s.iter().product::<usize>();
        }
        Self {
            cfg,
            names,
            shapes,
            offsets,
            m: vec![0.0; n],
            v: vec![0.0; n],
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

    /// Steps taken (the `t` of the bias correction).
    pub fn step_count(&self) -> u64 {
        self.step
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Total number of scalars optimised.
    pub fn len(&self) -> usize {
        self.m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// First moments, flat (parameter `i` at its offset).
    pub fn first_moments(&self) -> &[f32] {
        &self.m
    }

    /// Second moments, flat.
    pub fn second_moments(&self) -> &[f32] {
        &self.v
    }

    /// One step over one flat parameter vector and its gradient.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) -> Result<()> {
        self.step_groups([(params, grads)])
    }

    /// One step over consecutive parameter groups (e.g. Q1's and Q2's vectors for one
    /// optimiser over both); the group lengths must add up to [`FusedAdam::len`]. The step
    /// counter advances once.
    pub fn step_groups<const N: usize>(&mut self, groups: [(&mut [f32], &[f32]); N]) -> Result<()> {
        let total: usize = groups.iter().map(|(p, _)| p.len()).sum();
        if total != self.m.len() || groups.iter().any(|(p, g)| p.len() != g.len()) {
            bail!(
                "adam: parameter groups of {total} values for an optimiser of {}",
                self.m.len()
            );
        }
        self.step += 1;
        let c = AdamCoeffs::new(&self.cfg, self.step);
        let mut off = 0;
        for (p, g) in groups {
            let n = p.len();
            adam_update(
                p,
                g,
                &mut self.m[off..off + n],
                &mut self.v[off..off + n],
                c,
            );
            off += n;
        }
        Ok(())
    }

    fn span(&self, i: usize) -> std::ops::Range<usize> {
        let n: usize = self.shapes[i].iter().product();
        self.offsets[i]..self.offsets[i] + n
    }

    /// Stores moments, step counter and learning rate under the candle optimiser's keys.
    pub fn export(&self, prefix: &str, file: &mut TensorFile) -> Result<()> {
        for (i, n) in self.names.iter().enumerate() {
            let r = self.span(i);
            put_moments(
                file,
                prefix,
                n,
                &self.shapes[i],
                &self.m[r.clone()],
                &self.v[r],
            )?;
        }
        put_counters(file, prefix, self.step, self.cfg.lr);
        Ok(())
    }

    /// Restores what [`FusedAdam::export`] (or the candle `Adam::export`) stored.
    pub fn import(&mut self, prefix: &str, file: &TensorFile) -> Result<()> {
        for i in 0..self.names.len() {
            let r = self.span(i);
            let (m, v) = get_moments(file, prefix, &self.names[i], &self.shapes[i])?;
            self.m[r.clone()].copy_from_slice(m);
            self.v[r].copy_from_slice(v);
        }
        (self.step, self.cfg.lr) = get_counters(file, prefix)?;
        Ok(())
    }
}

impl OptState for FusedAdam {
    fn export(&self, prefix: &str, file: &mut TensorFile) -> Result<()> {
        FusedAdam::export(self, prefix, file)
    }
    fn import(&mut self, prefix: &str, file: &TensorFile) -> Result<()> {
        FusedAdam::import(self, prefix, file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::adam::Adam;
    use crate::agents::mlp::to_flat;
    use crate::agents::DEVICE;
    use candle_core::{Tensor, Var};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn bit_identical_to_candle_adam() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let shapes: [&[usize]; 3] = [&[7, 5], &[5], &[1]];
        let mut vars = Vec::new();
        let mut flat = Vec::new();
        for (k, s) in shapes.iter().enumerate() {
            let n: usize = s.iter().product();
            let p: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            flat.extend_from_slice(&p);
            vars.push((format!("p{k}"), Var::from_vec(p, *s, &DEVICE).unwrap()));
        }
        let layout = shapes
            .iter()
            .enumerate()
            .map(|(k, s)| (format!("p{k}"), s.to_vec()))
            .collect();
        let mut reference = Adam::new(vars.clone(), 1e-2);
        let mut fused = FusedAdam::new(layout, 1e-2);
        for step in 0..6 {
            let lr = if step < 3 { 1e-2 } else { 3e-4 };
            reference.set_lr(lr);
            fused.set_lr(lr);
            let g: Vec<f32> = (0..flat.len())
                .map(|_| rng.random_range(-1.0f32..1.0) * 10f32.powi(rng.random_range(-6..2)))
                .collect();
            let mut off = 0;
            let gt: Vec<Tensor> = shapes
                .iter()
                .map(|s| {
                    let n: usize = s.iter().product();
                    off += n;
                    Tensor::from_slice(&g[off - n..off], *s, &DEVICE).unwrap()
                })
                .collect();
            reference.step_with(&gt).unwrap();
            // two groups, split anywhere
            let (p1, p2) = flat.split_at_mut(10);
            let (g1, g2) = g.split_at(10);
            fused.step_groups([(p1, g1), (p2, g2)]).unwrap();
            let want: Vec<f32> = vars
                .iter()
                .flat_map(|(_, v)| to_flat(v.as_tensor()).unwrap())
                .collect();
            assert_eq!(flat, want, "step {step}");
            let m: Vec<f32> = reference.first_moments().concat();
            let v: Vec<f32> = reference.second_moments().concat();
            assert_eq!(fused.first_moments(), &m[..]);
            assert_eq!(fused.second_moments(), &v[..]);
        }
        assert_eq!(fused.step_count(), 6);
        let mut wrong = vec![0.0; 3];
        assert!(fused.step(&mut wrong, &[0.0; 3]).is_err());
        // checkpoints: same keys as the candle optimiser
        let (mut a, mut b) = (TensorFile::new(), TensorFile::new());
        reference.export("opt", &mut a).unwrap();
        fused.export("opt", &mut b).unwrap();
        assert_eq!(a, b);
    }
}
