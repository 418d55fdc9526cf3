//! Multi-layer perceptrons (Linear+ReLU stacks) with named candle `Var` parameters,
//! PyTorch-style seeded initialisation, batch-1 inference without tensors, and fused
//! in-place soft/hard target updates.

use std::cell::RefCell;

use anyhow::{anyhow, bail};
use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, InplaceOp2, Layout, Shape, Storage, Tensor, Var,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::ckpt::{NetState, TensorFile};
use super::{Result, DEVICE};

// ---------------------------------------------------------------------------------------
// In-place helpers on CPU f32 storage
// ---------------------------------------------------------------------------------------

struct ZipOp<F>(RefCell<F>);

impl<F: FnMut(&mut [f32], &[f32])> InplaceOp2 for ZipOp<F> {
    fn name(&self) -> &'static str {
        "mahdrl-zip-inplace"
    }

    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<()> {
        let (a0, a1) = l1
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::Msg("in-place target is not contiguous".into()))?;
        let (b0, b1) = l2
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::Msg("in-place source is not contiguous".into()))?;
        if a1 - a0 != b1 - b0 {
            return Err(candle_core::Error::Msg(format!(
                "in-place op on {} values with a source of {}",
                a1 - a0,
                b1 - b0
            )));
        }
        match (s1, s2) {
            (CpuStorage::F32(dst), CpuStorage::F32(src)) => {
                (self.0.borrow_mut())(&mut dst[a0..a1], &src[b0..b1]);
                Ok(())
            }
            _ => Err(candle_core::Error::Msg(
                "in-place op needs f32 storage".into(),
            )),
        }
    }
}

/// Runs `f(dst_values, src_values)` on the CPU `f32` storage of `dst` (mutably, in place)
/// and `src` in one pass, without allocating. Both must be contiguous with the same number
/// of elements and must not share storage. A non-contiguous `src` is made contiguous first.
pub fn zip_inplace(dst: &Tensor, src: &Tensor, f: impl FnMut(&mut [f32], &[f32])) -> Result<()> {
    if dst.elem_count() != src.elem_count() {
        bail!(
            "in-place op: {:?} vs {:?} (element counts differ)",
            dst.shape(),
            src.shape()
        );
    }
    let pd = storage_ptr(dst);
    if pd.is_some() && pd == storage_ptr(src) {
        // a write lock and a read lock on the same storage would deadlock
        bail!("in-place op: source and destination share storage");
    }
    let op = ZipOp(RefCell::new(f));
    if src.is_contiguous() {
        dst.inplace_op2(src, &op)?;
    } else {
        dst.inplace_op2(&src.contiguous()?, &op)?;
    }
    Ok(())
}

fn storage_ptr(t: &Tensor) -> Option<*const f32> {
    let (storage, _) = t.storage_and_layout();
    match &*storage {
        Storage::Cpu(CpuStorage::F32(v)) => Some(v.as_ptr()),
        _ => None,
    }
}

/// Runs `f` on a read-only view of the contiguous CPU `f32` data of `t` (no copy).
pub fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    let (storage, layout) = t.storage_and_layout();
    let (a, b) = layout
        .contiguous_offsets()
        .ok_or_else(|| anyhow!("tensor is not contiguous"))?;
    match &*storage {
        Storage::Cpu(CpuStorage::F32(v)) => Ok(f(&v[a..b])),
        _ => bail!("expected a CPU f32 tensor"),
    }
}

/// Copies the values of a tensor (any layout) into a flat `Vec<f32>`.
pub fn to_flat(t: &Tensor) -> Result<Vec<f32>> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

/// Overwrites the values of `var` with `data` (same element count), in place.
pub fn write_var(var: &Var, data: &[f32]) -> Result<()> {
    let src = Tensor::from_slice(data, var.shape(), &DEVICE)?;
    zip_inplace(var.as_tensor(), &src, |d, s| d.copy_from_slice(s))
}

// ---------------------------------------------------------------------------------------
// Mlp
// ---------------------------------------------------------------------------------------

/// ReLU whose backward is one pass, `g·[y > 0]` (candle's own ReLU backward makes a zero
/// tensor, a comparison mask, a dtype cast and a product: four passes and three buffers).
struct FusedRelu;

fn contiguous_f32<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        _ => Err(candle_core::Error::Msg(
            "fused relu: needs a contiguous f32 tensor".into(),
        )),
    }
}

impl CustomOp1 for FusedRelu {
    fn name(&self) -> &'static str {
        "fused-relu"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = contiguous_f32(s, l)?;
        Ok((
            CpuStorage::F32(x.iter().map(|v| v.max(0.0)).collect()),
            l.shape().clone(),
        ))
    }

    fn bwd(
        &self,
        _arg: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(
            grad_res.contiguous()?.apply_op2_no_bwd(res, &ReluGrad)?,
        ))
    }
}

/// `g·[y > 0]` for the fused ReLU's backward.
struct ReluGrad;

impl CustomOp2 for ReluGrad {
    fn name(&self) -> &'static str {
        "fused-relu-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (g, y) = (contiguous_f32(s1, l1)?, contiguous_f32(s2, l2)?);
        let out = g
            .iter()
            .zip(y)
            .map(|(&g, &y)| if y > 0.0 { g } else { 0.0 })
            .collect();
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// One affine layer `y = x·W + b` with `W: [in, out]`, `b: [out]`.
///
/// The weight is stored input-major (the transpose of PyTorch's `[out, in]`), so the batch
/// forward is a plain `x.matmul(W)` and candle's backward yields contiguous weight
/// gradients (a transposed weight makes candle accumulate a strided gradient, which costs
/// ~10 % of a SAC update).
#[derive(Debug)]
pub struct Layer {
    pub weight: Var,
    pub bias: Var,
    pub in_dim: usize,
    pub out_dim: usize,
}

/// `input → hidden[0] → … → output` with ReLU between layers and no activation on the
/// output. Parameter names are `"{prefix}.l{i}.weight"` and `"{prefix}.l{i}.bias"`.
#[derive(Debug)]
pub struct Mlp {
    prefix: String,
    layers: Vec<Layer>,
}

/// `[input, hidden…, output]`, refusing a zero-width layer (both backends' MLPs).
pub(crate) fn layer_sizes(
    prefix: &str,
    input: usize,
    hidden: &[usize],
    output: usize,
) -> Result<Vec<usize>> {
    if input == 0 || output == 0 || hidden.contains(&0) {
        bail!("mlp {prefix}: zero-width layer (input {input}, hidden {hidden:?}, output {output})");
    }
    let mut sizes = vec![input];
    sizes.extend_from_slice(hidden);
    sizes.push(output);
    Ok(sizes)
}

/// One layer's initial values (PyTorch's `nn.Linear` default): the weight in storage order,
/// then the bias, each uniform in `±1/sqrt(fan_in)`, from `rng` (both backends' MLPs, so
/// they draw the same weights).
pub(crate) fn draw_layer(
    rng: &mut ChaCha8Rng,
    fan_in: usize,
    weight: &mut [f32],
    bias: &mut [f32],
) {
    let k = 1.0 / (fan_in as f32).sqrt();
    for x in weight.iter_mut().chain(bias.iter_mut()) {
        *x = rng.random_range(-k..k);
    }
}

/// A Linear+ReLU stack the learners' constructors build (both backends' MLPs), so that
/// each learner's networks are drawn in one order written once ([`crate::agents::sac`],
/// [`crate::agents::dqn`], [`crate::agents::ddpg`]).
pub trait NetBuild: Sized {
    /// A stack `input → hidden… → output` with parameter names `{prefix}.l{i}.…`, its
    /// initial values drawn from `rng`.
    fn build(
        prefix: &str,
        input: usize,
        hidden: &[usize],
        output: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self>;
    /// Sets every parameter to `online`'s (a target net's hard copy).
    fn copy_params(&mut self, online: &Self) -> Result<()>;
}

impl NetBuild for Mlp {
    fn build(
        prefix: &str,
        input: usize,
        hidden: &[usize],
        output: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        Mlp::new(prefix, input, hidden, output, rng)
    }
    fn copy_params(&mut self, online: &Self) -> Result<()> {
        self.copy_from(online)
    }
}

impl Mlp {
    /// Builds the stack; weights and biases of layer `i` are drawn uniformly in
    /// `±1/sqrt(fan_in)` (PyTorch's `nn.Linear` default), layer by layer, the weight in
    /// storage order (`[in, out]` row-major) then the bias, from `rng`.
    pub fn new(
        prefix: &str,
        input: usize,
        hidden: &[usize],
        output: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let sizes = layer_sizes(prefix, input, hidden, output)?;
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let (mut wv, mut bv) = (vec![0.0; fan_in * fan_out], vec![0.0; fan_out]);
            draw_layer(rng, fan_in, &mut wv, &mut bv);
            layers.push(Layer {
                weight: Var::from_vec(wv, (fan_in, fan_out), &DEVICE)?,
                bias: Var::from_vec(bv, fan_out, &DEVICE)?,
                in_dim: fan_in,
                out_dim: fan_out,
            });
        }
        Ok(Self {
            prefix: prefix.to_string(),
            layers,
        })
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn input_dim(&self) -> usize {
        self.layers[0].in_dim
    }

    pub fn output_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].out_dim
    }

    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Total number of scalar parameters.
    pub fn num_params(&self) -> usize {
        self.layers.iter().map(|l| l.out_dim * (l.in_dim + 1)).sum()
    }

    /// `(local name, var)` pairs, local names `"l{i}.weight"` / `"l{i}.bias"`.
    pub fn local_vars(&self) -> Vec<(String, &Var)> {
        let mut out = Vec::with_capacity(2 * self.layers.len());
        for (i, l) in self.layers.iter().enumerate() {
            out.push((format!("l{i}.weight"), &l.weight));
            out.push((format!("l{i}.bias"), &l.bias));
        }
        out
    }

    /// `(full name, var)` pairs: `"{prefix}.l{i}.weight"`, `"{prefix}.l{i}.bias"`.
    pub fn named_vars(&self) -> Vec<(String, Var)> {
        self.local_vars()
            .into_iter()
            .map(|(n, v)| (format!("{}.{n}", self.prefix), v.clone()))
            .collect()
    }

    fn forward_impl(&self, x: &Tensor, frozen: bool) -> Result<Tensor> {
        let n = self.layers.len();
        let mut h = x.clone();
        // The bias enters as `ones[B,1]·b[1,out]`: candle then gets the bias gradient from a
        // gemm instead of a strided column reduction (≈ 15 % faster SAC updates than
        // `broadcast_add`); numerically it is the same sum.
        let ones = Tensor::ones((x.dims()[0], 1), candle_core::DType::F32, &DEVICE)?;
        for (i, l) in self.layers.iter().enumerate() {
            let (w, b) = if frozen {
                (l.weight.as_detached_tensor(), l.bias.as_detached_tensor())
            } else {
                (l.weight.as_tensor().clone(), l.bias.as_tensor().clone())
            };
            h = (h.matmul(&w)? + ones.matmul(&b.reshape((1, l.out_dim))?)?)?;
            if i + 1 < n {
                h = h.apply_op1(FusedRelu)?;
            }
        }
        Ok(h)
    }

    /// Batch forward `[B, in] → [B, out]`; gradients flow to this network's parameters.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_impl(x, false)
    }

    /// Batch forward through *detached* parameters: gradients still flow to `x`, but this
    /// network's parameters never receive any (a frozen network inside another loss).
    pub fn forward_frozen(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_impl(x, true)
    }

    /// Batch-1 inference in plain Rust (no tensors, no graph); `x.len()` must equal
    /// `input_dim()`. Agrees with [`Mlp::forward`] up to float summation order.
    pub fn forward_vec(&self, x: &[f32]) -> Result<Vec<f32>> {
        let mut out = Vec::new();
        self.forward_into(x, &mut out)?;
        Ok(out)
    }

    /// Like [`Mlp::forward_vec`], writing into `out` (resized to `output_dim()`).
    pub fn forward_into(&self, x: &[f32], out: &mut Vec<f32>) -> Result<()> {
        if x.len() != self.input_dim() {
            bail!(
                "mlp {}: input of length {}, expected {}",
                self.prefix,
                x.len(),
                self.input_dim()
            );
        }
        let n = self.layers.len();
        let mut cur: Vec<f32> = x.to_vec();
        let mut next: Vec<f32> = Vec::new();
        for (i, l) in self.layers.iter().enumerate() {
            next.clear();
            with_f32(l.bias.as_tensor(), |b| next.extend_from_slice(b))?;
            with_f32(l.weight.as_tensor(), |w| {
                // y += x_i · W[i, :], row by row (contiguous, vectorisable)
                for (i, &xi) in cur.iter().enumerate() {
                    if xi != 0.0 {
                        let row = &w[i * l.out_dim..(i + 1) * l.out_dim];
                        for (y, &wv) in next.iter_mut().zip(row) {
                            *y += xi * wv;
                        }
                    }
                }
            })?;
            if i + 1 < n {
                for y in next.iter_mut() {
                    *y = y.max(0.0);
                }
            }
            std::mem::swap(&mut cur, &mut next);
        }
        out.clear();
        out.extend_from_slice(&cur);
        Ok(())
    }

    fn matched<'a>(&'a self, other: &'a Mlp) -> Result<Vec<(&'a Var, &'a Var)>> {
        let mine = self.local_vars();
        let theirs = other.local_vars();
        if mine.len() != theirs.len() {
            bail!(
                "mlp {} has {} parameters, {} has {}",
                self.prefix,
                mine.len(),
                other.prefix,
                theirs.len()
            );
        }
        let mut out = Vec::with_capacity(mine.len());
        for (name, v) in &mine {
            let o = theirs
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, o)| *o)
                .ok_or_else(|| anyhow!("mlp {} has no parameter {name}", other.prefix))?;
            if v.shape() != o.shape() {
                bail!(
                    "parameter {name}: {} has {:?}, {} has {:?}",
                    self.prefix,
                    v.shape(),
                    other.prefix,
                    o.shape()
                );
            }
            out.push((*v, o));
        }
        Ok(out)
    }

    /// Soft target update, `self ← keep·self + (1−keep)·online`, parameter by parameter
    /// (matched by local name, error if names or shapes differ), in place.
    /// `keep` is the paper's τ (keep-fraction, 0.999 by default).
    pub fn soft_update_from(&self, online: &Mlp, keep: f64) -> Result<()> {
        // f64 arithmetic, so the stored result is the correctly rounded f32 of the blend
        let c = 1.0 - keep;
        for (t, o) in self.matched(online)? {
            zip_inplace(t.as_tensor(), o.as_tensor(), |d, s| {
                for (x, y) in d.iter_mut().zip(s) {
                    *x = (keep * *x as f64 + c * *y as f64) as f32;
                }
            })?;
        }
        Ok(())
    }

    /// Hard copy `self ← online` (matched by local name; error if names or shapes differ).
    pub fn copy_from(&self, online: &Mlp) -> Result<()> {
        for (t, o) in self.matched(online)? {
            zip_inplace(t.as_tensor(), o.as_tensor(), |d, s| d.copy_from_slice(s))?;
        }
        Ok(())
    }

    /// Snapshot of every parameter: `(full name, values)`.
    pub fn param_values(&self) -> Result<Vec<(String, Vec<f32>)>> {
        self.named_vars()
            .into_iter()
            .map(|(n, v)| Ok((n, to_flat(v.as_tensor())?)))
            .collect()
    }

    /// Overwrites one parameter by its local name (`"l0.weight"`, …).
    pub fn set_param(&self, local_name: &str, data: &[f32]) -> Result<()> {
        let (_, v) = self
            .local_vars()
            .into_iter()
            .find(|(n, _)| n == local_name)
            .ok_or_else(|| anyhow!("mlp {} has no parameter {local_name}", self.prefix))?;
        if v.elem_count() != data.len() {
            bail!(
                "parameter {}.{local_name}: {} values, expected {}",
                self.prefix,
                data.len(),
                v.elem_count()
            );
        }
        write_var(v, data)
    }

    /// Stores every parameter under its full name.
    pub fn export(&self, file: &mut TensorFile) -> Result<()> {
        for (n, v) in self.named_vars() {
            file.put_f32(n, v.dims(), to_flat(v.as_tensor())?)?;
        }
        Ok(())
    }

    /// Loads every parameter from its full name (shapes must match).
    pub fn import(&self, file: &TensorFile) -> Result<()> {
        for (n, v) in self.named_vars() {
            let data = file.f32_shaped(&n, v.dims())?;
            write_var(&v, data)?;
        }
        Ok(())
    }
}

impl NetState for Mlp {
    fn export(&self, file: &mut TensorFile) -> Result<()> {
        Mlp::export(self, file)
    }
    fn import(&mut self, file: &TensorFile) -> Result<()> {
        Mlp::import(self, file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn init_is_seeded_and_bounded() {
        let mut r1 = ChaCha8Rng::seed_from_u64(3);
        let mut r2 = ChaCha8Rng::seed_from_u64(3);
        let a = Mlp::new("a", 9, &[16, 4], 2, &mut r1).unwrap();
        let b = Mlp::new("b", 9, &[16, 4], 2, &mut r2).unwrap();
        let (pa, pb) = (a.param_values().unwrap(), b.param_values().unwrap());
        for ((na, va), (_, vb)) in pa.iter().zip(&pb) {
            assert_eq!(va, vb, "{na}");
        }
        assert_eq!(pa[0].0, "a.l0.weight");
        assert_eq!(pa[1].0, "a.l0.bias");
        assert_eq!(pa[5].0, "a.l2.bias");
        assert_eq!(a.num_params(), 16 * 10 + 4 * 17 + 2 * 5);
        let k0 = 1.0 / 3.0f32;
        assert!(pa[0].1.iter().all(|x| x.abs() <= k0));
        assert!(pa[0].1.iter().any(|x| x.abs() > 0.8 * k0));
        let k2 = 0.5f32;
        assert!(pa[4].1.iter().all(|x| x.abs() <= k2));
    }

    #[test]
    fn forward_matches_forward_vec_and_manual() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let m = Mlp::new("m", 3, &[5, 4], 2, &mut rng).unwrap();
        let xs: Vec<f32> = (0..12).map(|_| rng.random_range(-2.0..2.0)).collect();
        let x = Tensor::from_slice(&xs, (4, 3), &DEVICE).unwrap();
        let y = m.forward(&x).unwrap().to_vec2::<f32>().unwrap();
        let yf = m.forward_frozen(&x).unwrap().to_vec2::<f32>().unwrap();
        let params = m.param_values().unwrap();
        for r in 0..4 {
            let v = m.forward_vec(&xs[r * 3..r * 3 + 3]).unwrap();
            // manual f64 reference
            let mut h: Vec<f64> = xs[r * 3..r * 3 + 3].iter().map(|&x| x as f64).collect();
            for li in 0..3 {
                let w = &params[2 * li].1;
                let b = &params[2 * li + 1].1;
                let out = b.len();
                let mut nh = vec![0.0f64; out];
                for o in 0..out {
                    nh[o] = b[o] as f64
                        + (0..h.len())
                            .map(|i| w[i * out + o] as f64 * h[i])
                            .sum::<f64>();
                    if li < 2 {
                        nh[o] = nh[o].max(0.0);
                    }
                }
                h = nh;
            }
            for o in 0..2 {
                assert!((y[r][o] as f64 - h[o]).abs() < 1e-5);
                assert!((v[o] as f64 - h[o]).abs() < 1e-5);
                assert_eq!(y[r][o], yf[r][o]);
            }
        }
        assert!(m.forward_vec(&[1.0, 2.0]).is_err());
    }

    #[test]
    fn soft_update_and_hard_copy() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let online = Mlp::new("v", 2, &[3], 1, &mut rng).unwrap();
        let target = Mlp::new("v_target", 2, &[3], 1, &mut rng).unwrap();
        // known tensors
        let o0 = [1.0f32, 0.25, -0.75, 0.5, 0.125, 0.0];
        let t0 = [-1.0f32, 0.0, 0.5, 0.9, -0.3, 0.2];
        online.set_param("l0.weight", &o0).unwrap();
        target.set_param("l0.weight", &t0).unwrap();
        target.soft_update_from(&online, 0.999).unwrap();
        let got = &target.param_values().unwrap()[0].1;
        for i in 0..6 {
            let want = 0.999 * t0[i] as f64 + 0.001 * o0[i] as f64;
            assert!((got[i] as f64 - want).abs() < 1e-7, "{} vs {want}", got[i]);
        }
        target.copy_from(&online).unwrap();
        let (pt, po) = (
            target.param_values().unwrap(),
            online.param_values().unwrap(),
        );
        for ((_, a), (_, b)) in pt.iter().zip(&po) {
            assert_eq!(a, b);
        }
        // keep = 0 is a hard copy, keep = 1 leaves the target alone
        let other = Mlp::new("o", 2, &[3], 1, &mut rng).unwrap();
        let before = target.param_values().unwrap();
        target.soft_update_from(&other, 1.0).unwrap();
        assert_eq!(before, target.param_values().unwrap());
        // updating a network from itself is refused, not a deadlock
        assert!(target.copy_from(&target).is_err());
        assert!(target.soft_update_from(&target, 0.5).is_err());
        // mismatched shapes are an error
        let wrong = Mlp::new("w", 2, &[4], 1, &mut rng).unwrap();
        assert!(target.soft_update_from(&wrong, 0.9).is_err());
        assert!(target.copy_from(&wrong).is_err());
        let deeper = Mlp::new("d", 2, &[3, 3], 1, &mut rng).unwrap();
        assert!(target.copy_from(&deeper).is_err());
    }

    #[test]
    fn export_import_round_trip() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let a = Mlp::new("net", 4, &[6], 3, &mut rng).unwrap();
        let b = Mlp::new("net", 4, &[6], 3, &mut rng).unwrap();
        let mut f = TensorFile::new();
        a.export(&mut f).unwrap();
        b.import(&f).unwrap();
        assert_eq!(a.param_values().unwrap(), b.param_values().unwrap());
        let c = Mlp::new("net", 4, &[7], 3, &mut rng).unwrap();
        assert!(c.import(&f).is_err());
    }
}
