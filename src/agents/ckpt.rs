//! A small safetensors container: named `f32`/`u32` arrays plus string metadata
//! (counters, RNG states as JSON, hyper-parameters). Every checkpoint of this module
//! tree (networks, optimiser moments, replay buffers) is one such file.
//!
//! Writes go to `<path>.tmp` first and are renamed into place, so a crash mid-write never
//! leaves a truncated checkpoint behind.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{anyhow, bail, Context};
use safetensors::tensor::{Dtype, SafeTensors};

use super::Result;

/// One stored array.
#[derive(Debug, Clone, PartialEq)]
pub enum Array {
    F32 { shape: Vec<usize>, data: Vec<f32> },
    U32 { shape: Vec<usize>, data: Vec<u32> },
}

impl Array {
    pub fn shape(&self) -> &[usize] {
        match self {
            Array::F32 { shape, .. } | Array::U32 { shape, .. } => shape,
        }
    }
}

/// Named arrays plus string metadata, saved as one safetensors file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TensorFile {
    pub arrays: BTreeMap<String, Array>,
    pub metadata: BTreeMap<String, String>,
}

fn check_len(name: &str, shape: &[usize], len: usize) -> Result<()> {
    let n: usize = shape.iter().product();
    if n != len {
        bail!("array {name}: shape {shape:?} holds {n} values, got {len}");
    }
    Ok(())
}

impl TensorFile {
    pub fn new() -> Self {
        Self::default()
    }

    /// Stores an `f32` array (`data.len()` must equal the product of `shape`).
    pub fn put_f32(
        &mut self,
        name: impl Into<String>,
        shape: &[usize],
        data: Vec<f32>,
    ) -> Result<()> {
        let name = name.into();
        check_len(&name, shape, data.len())?;
        self.arrays.insert(
            name,
            Array::F32 {
                shape: shape.to_vec(),
                data,
            },
        );
        Ok(())
    }

    /// Stores a `u32` array.
    pub fn put_u32(
        &mut self,
        name: impl Into<String>,
        shape: &[usize],
        data: Vec<u32>,
    ) -> Result<()> {
        let name = name.into();
        check_len(&name, shape, data.len())?;
        self.arrays.insert(
            name,
            Array::U32 {
                shape: shape.to_vec(),
                data,
            },
        );
        Ok(())
    }

    /// Stores a metadata string.
    pub fn set_meta(&mut self, key: impl Into<String>, value: impl Into<String>) {
        self.metadata.insert(key.into(), value.into());
    }

    /// A metadata string (error if missing).
    pub fn meta(&self, key: &str) -> Result<&str> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| anyhow!("checkpoint metadata key `{key}` missing"))
    }

    /// A metadata value parsed with `FromStr`.
    pub fn meta_parse<T: std::str::FromStr>(&self, key: &str) -> Result<T>
    where
        T::Err: std::fmt::Display,
    {
        let s = self.meta(key)?;
        s.parse::<T>()
            .map_err(|e| anyhow!("checkpoint metadata `{key}` = `{s}`: {e}"))
    }

    /// Whether the file holds an array called `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.arrays.contains_key(name)
    }

    /// An `f32` array: `(shape, data)`.
    pub fn f32(&self, name: &str) -> Result<(&[usize], &[f32])> {
        match self.arrays.get(name) {
            Some(Array::F32 { shape, data }) => Ok((shape, data)),
            Some(_) => bail!("checkpoint array `{name}` is not f32"),
            None => bail!("checkpoint array `{name}` missing"),
        }
    }

    /// An `f32` array whose shape must equal `shape`.
    pub fn f32_shaped(&self, name: &str, shape: &[usize]) -> Result<&[f32]> {
        let (s, d) = self.f32(name)?;
        if s != shape {
            bail!("checkpoint array `{name}` has shape {s:?}, expected {shape:?}");
        }
        Ok(d)
    }

    /// A `u32` array: `(shape, data)`.
    pub fn u32(&self, name: &str) -> Result<(&[usize], &[u32])> {
        match self.arrays.get(name) {
            Some(Array::U32 { shape, data }) => Ok((shape, data)),
            Some(_) => bail!("checkpoint array `{name}` is not u32"),
            None => bail!("checkpoint array `{name}` missing"),
        }
    }

    /// The first f32 array holding a NaN or an infinity, if any.
    pub fn first_non_finite(&self) -> Option<&str> {
        self.arrays.iter().find_map(|(name, a)| match a {
            Array::F32 { data, .. } if data.iter().any(|v| !v.is_finite()) => Some(name.as_str()),
            _ => None,
        })
    }

    /// Serialises to safetensors bytes, deterministically: the header is written by hand
    /// with the metadata and the arrays in name order (`safetensors::serialize` takes the
    /// metadata as a `HashMap`, whose order changes from process to process, so identical
    /// checkpoints would differ byte for byte).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut header = serde_json::Map::new();
        let meta: serde_json::Map<String, serde_json::Value> = self
            .metadata
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone())))
            .collect();
        if !meta.is_empty() {
            header.insert("__metadata__".into(), serde_json::Value::Object(meta));
        }
        let mut data: Vec<u8> = Vec::new();
        for (name, a) in &self.arrays {
            let (dtype, shape, start) = match a {
                Array::F32 { shape, data: d } => {
                    let start = data.len();
                    data.extend(d.iter().flat_map(|x| x.to_le_bytes()));
                    ("F32", shape, start)
                }
                Array::U32 { shape, data: d } => {
                    let start = data.len();
                    data.extend(d.iter().flat_map(|x| x.to_le_bytes()));
                    ("U32", shape, start)
                }
            };
            header.insert(
                name.clone(),
                serde_json::json!({"dtype": dtype, "shape": shape, "data_offsets": [start, data.len()]}),
            );
        }
        // serde_json's default map is ordered by key, so the header is reproducible.
        let mut head = serde_json::to_vec(&serde_json::Value::Object(header))?;
        while head.len() % 8 != 0 {
            head.push(b' ');
        }
        let mut out = Vec::with_capacity(8 + head.len() + data.len());
        out.extend_from_slice(&(head.len() as u64).to_le_bytes());
        out.extend_from_slice(&head);
        out.extend_from_slice(&data);
        // Round-trip through the safetensors parser so a malformed header never reaches disk.
        SafeTensors::deserialize(&out)?;
        Ok(out)
    }

    /// Parses safetensors bytes (only `F32` and `U32` arrays are accepted).
    pub fn from_bytes(buf: &[u8]) -> Result<Self> {
        let (_, header) = SafeTensors::read_metadata(buf)?;
        let st = SafeTensors::deserialize(buf)?;
        let mut out = TensorFile::new();
        if let Some(m) = header.metadata() {
            out.metadata = m.clone().into_iter().collect();
        }
        for (name, view) in st.iter() {
            let shape = view.shape().to_vec();
            let raw = view.data();
            let arr = match view.dtype() {
                Dtype::F32 => Array::F32 {
                    shape,
                    data: raw
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect(),
                },
                Dtype::U32 => Array::U32 {
                    shape,
                    data: raw
                        .chunks_exact(4)
                        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect(),
                },
                other => bail!("checkpoint array `{name}` has unsupported dtype {other:?}"),
            };
            out.arrays.insert(name.to_string(), arr);
        }
        Ok(out)
    }

    /// Writes the file atomically (`path.tmp` then rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = self.to_bytes()?;
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = std::path::PathBuf::from(tmp);
        std::fs::write(&tmp, &bytes).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
        Ok(())
    }

    /// Reads a file written by [`TensorFile::save`] (or any F32/U32 safetensors file).
    pub fn load(path: &Path) -> Result<Self> {
        let buf = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        Self::from_bytes(&buf).with_context(|| format!("parsing {}", path.display()))
    }
}

/// Anything stored in a [`TensorFile`]: agents (weights, optimiser moments, RNG, counters)
/// and replay memories. Both backends write the same keys, so a file written by one loads
/// in the other.
pub trait Checkpoint {
    /// Stores everything needed to resume exactly.
    fn export(&self, file: &mut TensorFile) -> Result<()>;

    /// Restores what [`Checkpoint::export`] stored (shapes must match).
    fn import(&mut self, file: &TensorFile) -> Result<()>;

    /// Writes a safetensors file atomically; refuses (and writes nothing) if any stored
    /// value is NaN or infinite, so a diverged agent never replaces a good checkpoint.
    fn save(&self, path: &Path) -> Result<()> {
        let mut f = TensorFile::new();
        self.export(&mut f)?;
        if let Some(name) = f.first_non_finite() {
            bail!(
                "{}: not written: `{name}` holds non-finite values",
                path.display()
            );
        }
        f.save(path)
    }

    fn load(&mut self, path: &Path) -> Result<()> {
        self.import(&TensorFile::load(path)?)
    }
}

/// Checks an agent file's `kind` and that its stored hyper-parameters (`params`) give the
/// same network shapes as `mine` (both backends store the same header).
pub fn check_agent_header<P: serde::de::DeserializeOwned + std::fmt::Debug>(
    file: &TensorFile,
    kind: &str,
    mine: &P,
    same_shape: impl Fn(&P, &P) -> bool,
) -> Result<()> {
    let found = file.meta("kind")?;
    if found != kind {
        bail!("not a {kind} checkpoint (kind {found})");
    }
    let theirs: P =
        serde_json::from_str(file.meta("params")?).with_context(|| format!("{kind} params"))?;
    if !same_shape(&theirs, mine) {
        bail!("{kind} checkpoint shapes {theirs:?} differ from {mine:?}");
    }
    Ok(())
}

/// Stores a ChaCha8 RNG state as JSON metadata under `key`.
pub fn put_rng(file: &mut TensorFile, key: &str, rng: &rand_chacha::ChaCha8Rng) -> Result<()> {
    file.set_meta(key, serde_json::to_string(rng)?);
    Ok(())
}

/// Restores a ChaCha8 RNG state stored by [`put_rng`].
pub fn get_rng(file: &TensorFile, key: &str) -> Result<rand_chacha::ChaCha8Rng> {
    serde_json::from_str(file.meta(key)?).with_context(|| format!("parsing RNG state `{key}`"))
}

// ---------------------------------------------------------------------------------------
// The learners' checkpoint layout (both backends)
// ---------------------------------------------------------------------------------------

/// A network as a checkpoint holds it: every parameter under its full name
/// (`{prefix}.{layer}.weight`/`.bias`). Implemented by both backends' MLPs.
pub trait NetState {
    fn export(&self, file: &mut TensorFile) -> Result<()>;
    fn import(&mut self, file: &TensorFile) -> Result<()>;
}

/// An optimiser as a checkpoint holds it, under a key prefix (moments, step counter,
/// learning rate). Implemented by both backends' Adam.
pub trait OptState {
    fn export(&self, prefix: &str, file: &mut TensorFile) -> Result<()>;
    fn import(&mut self, prefix: &str, file: &TensorFile) -> Result<()>;
}

/// What a learner's checkpoint holds besides its networks (whose keys come from their
/// prefixes): metadata `kind` and `params` (the hyper-parameters as JSON), one Adam state
/// per prefix in `optimizers`, one-value `f32` arrays `scalars`, the RNG under `rng`, and
/// an update counter as metadata `counter`. Both backends read and write it through
/// [`AgentLayout::export`] and [`AgentLayout::import`], so a file written by one loads in
/// the other.
#[derive(Debug)]
pub struct AgentLayout {
    pub kind: &'static str,
    pub optimizers: &'static [&'static str],
    pub scalars: &'static [&'static str],
    pub counter: &'static str,
}

/// SAC (networks actor, v, v_target, q1, q2): Adam of the actor, V, Q1+Q2 and log α;
/// `log_alpha`; `updates`.
pub const SAC_LAYOUT: AgentLayout = AgentLayout {
    kind: "sac",
    optimizers: &["opt.actor", "opt.v", "opt.q", "opt.alpha"],
    scalars: &["log_alpha"],
    counter: "updates",
};

/// DQN (networks q_eval, q_target): Adam of the evaluate net; `grad_steps`.
pub const DQN_LAYOUT: AgentLayout = AgentLayout {
    kind: "dqn",
    optimizers: &["opt.q"],
    scalars: &[],
    counter: "grad_steps",
};

/// DDPG (networks actor, critic, actor_target, critic_target): Adam of the actor and the
/// critic; `updates`.
pub const DDPG_LAYOUT: AgentLayout = AgentLayout {
    kind: "ddpg",
    optimizers: &["opt.actor", "opt.critic"],
    scalars: &[],
    counter: "updates",
};

/// A learner's state to store: `optimizers` and `scalars` in the order of the layout's
/// keys.
pub struct SavedAgent<'a, P, N, O> {
    pub params: &'a P,
    pub nets: &'a [&'a N],
    pub optimizers: &'a [&'a O],
    pub scalars: &'a [f32],
    pub rng: &'a rand_chacha::ChaCha8Rng,
    pub counter: u64,
}

/// A learner's state to restore into (`params`: the learner's own, which the stored ones
/// must match in shape by `same_shape`).
pub struct RestoredAgent<'a, 'n, P, N, O> {
    pub params: &'a P,
    pub same_shape: fn(&P, &P) -> bool,
    pub nets: &'a mut [&'n mut N],
    pub optimizers: &'a mut [&'n mut O],
    pub scalars: &'a mut [f32],
}

impl AgentLayout {
    /// Stores `state` under this layout's keys.
    pub fn export<P: serde::Serialize, N: NetState, O: OptState>(
        &self,
        state: SavedAgent<'_, P, N, O>,
        file: &mut TensorFile,
    ) -> Result<()> {
        self.check_counts(state.optimizers.len(), state.scalars.len())?;
        file.set_meta("kind", self.kind);
        file.set_meta("params", serde_json::to_string(state.params)?);
        for net in state.nets {
            net.export(file)?;
        }
        for (key, &v) in self.scalars.iter().zip(state.scalars) {
            file.put_f32(*key, &[1], vec![v])?;
        }
        for (prefix, opt) in self.optimizers.iter().zip(state.optimizers) {
            opt.export(prefix, file)?;
        }
        put_rng(file, "rng", state.rng)?;
        file.set_meta(self.counter, state.counter.to_string());
        Ok(())
    }

    /// Checks the header ([`check_agent_header`]), restores the networks, scalars and
    /// optimisers in place, and returns the stored RNG and counter.
    pub fn import<P, N, O>(
        &self,
        state: RestoredAgent<'_, '_, P, N, O>,
        file: &TensorFile,
    ) -> Result<(rand_chacha::ChaCha8Rng, u64)>
    where
        P: serde::de::DeserializeOwned + std::fmt::Debug,
        N: NetState,
        O: OptState,
    {
        self.check_counts(state.optimizers.len(), state.scalars.len())?;
        check_agent_header(file, self.kind, state.params, state.same_shape)?;
        for net in state.nets.iter_mut() {
            net.import(file)?;
        }
        for (key, v) in self.scalars.iter().zip(state.scalars.iter_mut()) {
            *v = file.f32_shaped(key, &[1])?[0];
        }
        for (prefix, opt) in self.optimizers.iter().zip(state.optimizers.iter_mut()) {
            opt.import(prefix, file)?;
        }
        Ok((get_rng(file, "rng")?, file.meta_parse(self.counter)?))
    }

    fn check_counts(&self, optimizers: usize, scalars: usize) -> Result<()> {
        if optimizers != self.optimizers.len() || scalars != self.scalars.len() {
            bail!(
                "{} checkpoint: {optimizers} optimisers and {scalars} scalars for a layout of {} and {}",
                self.kind,
                self.optimizers.len(),
                self.scalars.len()
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_metadata_and_empty_arrays() {
        let mut f = TensorFile::new();
        f.put_f32(
            "a",
            &[2, 3],
            vec![1.0, -2.5, 3.0, f32::MIN_POSITIVE, 0.0, 1e30],
        )
        .unwrap();
        f.put_u32("idx", &[3], vec![0, 7, u32::MAX]).unwrap();
        f.put_f32("empty", &[0, 5], vec![]).unwrap();
        f.set_meta("step", "42");
        f.set_meta("rng", "{\"x\":1}");
        assert!(f.put_f32("bad", &[2, 2], vec![1.0]).is_err());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.safetensors");
        f.save(&p).unwrap();
        let g = TensorFile::load(&p).unwrap();
        assert_eq!(f, g);
        assert_eq!(g.meta_parse::<u64>("step").unwrap(), 42);
        assert!(g.f32_shaped("a", &[3, 2]).is_err());
        assert!(g.u32("a").is_err());
        assert!(g.f32("nope").is_err());
    }

    /// `{net}.l{i}.weight`, `{net}.l{i}.bias` for `layers` layers.
    fn net_keys(net: &str, layers: usize) -> Vec<String> {
        (0..layers)
            .flat_map(|l| [format!("{net}.l{l}.weight"), format!("{net}.l{l}.bias")])
            .collect()
    }

    /// The array keys of a learner file: every net's parameters, then each optimiser's
    /// moments `{prefix}.m.{key}`, `{prefix}.v.{key}` over its nets, then the scalars.
    fn array_keys(nets: &[&str], opts: &[(&str, &[&str])], scalars: &[&str]) -> Vec<String> {
        let mut keys: Vec<String> = nets.iter().flat_map(|n| net_keys(n, 2)).collect();
        for (prefix, of) in opts {
            for k in of.iter().flat_map(|n| net_keys(n, 2)) {
                keys.push(format!("{prefix}.m.{k}"));
                keys.push(format!("{prefix}.v.{k}"));
            }
        }
        keys.extend(scalars.iter().map(|s| s.to_string()));
        keys.sort();
        keys
    }

    fn keys_of(f: &TensorFile) -> (Vec<String>, Vec<String>) {
        (
            f.arrays.keys().cloned().collect(),
            f.metadata.keys().cloned().collect(),
        )
    }

    fn sorted(v: &[&str]) -> Vec<String> {
        let mut v: Vec<String> = v.iter().map(|s| s.to_string()).collect();
        v.sort();
        v
    }

    fn exported(agent: &dyn Checkpoint) -> TensorFile {
        let mut f = TensorFile::new();
        agent.export(&mut f).unwrap();
        f
    }

    #[test]
    fn learner_files_hold_exactly_the_layout_keys_on_both_backends() {
        use crate::agents::ddpg::{DdpgAgent, DdpgParams};
        use crate::agents::dqn::{DqnAgent, DqnParams};
        use crate::agents::fused::{FusedDdpg, FusedDqn, FusedSac};
        use crate::agents::sac::{SacAgent, SacParams};
        // one hidden layer: two Linear layers per net
        let sac = SacParams {
            obs_dim: 1,
            state_dim: 1,
            act_dim: 3,
            hidden: vec![2],
            lr: 3e-4,
            alpha_lr: 2e-4,
            alpha0: 1.0,
            target_entropy: -3.0,
            gamma: 0.99,
            tau: 0.999,
            batch: 4,
            alpha_min: 0.0,
            bc_weight: 0.0,
        };
        let want = (
            array_keys(
                &["actor", "v", "v_target", "q1", "q2"],
                &[
                    ("opt.actor", &["actor"]),
                    ("opt.v", &["v"]),
                    ("opt.q", &["q1", "q2"]),
                ],
                &[
                    "log_alpha",
                    "opt.alpha.m.log_alpha",
                    "opt.alpha.v.log_alpha",
                ],
            ),
            sorted(&[
                "kind",
                "params",
                "rng",
                "updates",
                "opt.actor.step",
                "opt.actor.lr",
                "opt.v.step",
                "opt.v.lr",
                "opt.q.step",
                "opt.q.lr",
                "opt.alpha.step",
                "opt.alpha.lr",
            ]),
        );
        let candle = exported(&SacAgent::new(sac.clone(), 1).unwrap());
        assert_eq!(keys_of(&candle), want);
        assert_eq!(keys_of(&exported(&FusedSac::new(sac, 1).unwrap())), want);
        assert_eq!(candle.meta("kind").unwrap(), "sac");
        assert_eq!(candle.f32("log_alpha").unwrap().0, &[1]);

        let dqn = DqnParams {
            obs_dim: 1,
            n_actions: 2,
            hidden: vec![2],
            gamma: 0.99,
            target_sync: 100,
            batch: 4,
            lr: 0.01,
            stability: Default::default(),
        };
        let want = (
            array_keys(&["q_eval", "q_target"], &[("opt.q", &["q_eval"])], &[]),
            sorted(&[
                "kind",
                "params",
                "rng",
                "grad_steps",
                "opt.q.step",
                "opt.q.lr",
            ]),
        );
        assert_eq!(
            keys_of(&exported(&DqnAgent::new(dqn.clone(), 1).unwrap())),
            want
        );
        assert_eq!(keys_of(&exported(&FusedDqn::new(dqn, 1).unwrap())), want);

        let ddpg = DdpgParams {
            obs_dim: 1,
            state_dim: 1,
            act_dim: 3,
            hidden: vec![2],
            lr: 3e-4,
            gamma: 0.99,
            tau: 0.999,
            batch: 4,
            noise_std: 0.1,
        };
        let want = (
            array_keys(
                &["actor", "critic", "actor_target", "critic_target"],
                &[("opt.actor", &["actor"]), ("opt.critic", &["critic"])],
                &[],
            ),
            sorted(&[
                "kind",
                "params",
                "rng",
                "updates",
                "opt.actor.step",
                "opt.actor.lr",
                "opt.critic.step",
                "opt.critic.lr",
            ]),
        );
        assert_eq!(
            keys_of(&exported(&DdpgAgent::new(ddpg.clone(), 1).unwrap())),
            want
        );
        assert_eq!(keys_of(&exported(&FusedDdpg::new(ddpg, 1).unwrap())), want);
    }

    #[test]
    fn a_layout_refuses_states_of_another_shape() {
        let mut f = TensorFile::new();
        let err = DQN_LAYOUT
            .export(
                SavedAgent::<u8, crate::agents::mlp::Mlp, crate::agents::adam::Adam> {
                    params: &0,
                    nets: &[],
                    optimizers: &[],
                    scalars: &[],
                    rng: &rand::SeedableRng::seed_from_u64(0),
                    counter: 0,
                },
                &mut f,
            )
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "dqn checkpoint: 0 optimisers and 0 scalars for a layout of 1 and 0"
        );
        assert!(f.metadata.is_empty());
    }

    struct One(Vec<f32>);

    impl Checkpoint for One {
        fn export(&self, file: &mut TensorFile) -> Result<()> {
            file.put_f32("w", &[self.0.len()], self.0.clone())
        }
        fn import(&mut self, file: &TensorFile) -> Result<()> {
            self.0 = file.f32("w")?.1.to_vec();
            Ok(())
        }
    }

    #[test]
    fn identical_contents_give_identical_bytes() {
        let mut a = TensorFile::new();
        let mut b = TensorFile::new();
        // Inserted in different orders: the bytes must not depend on it.
        for (k, v) in [("z", "1"), ("a", "2"), ("m", "3")] {
            a.set_meta(k, v);
        }
        for (k, v) in [("m", "3"), ("z", "1"), ("a", "2")] {
            b.set_meta(k, v);
        }
        a.put_f32("x", &[2], vec![1.0, 2.0]).unwrap();
        a.put_f32("b", &[1], vec![3.0]).unwrap();
        b.put_f32("b", &[1], vec![3.0]).unwrap();
        b.put_f32("x", &[2], vec![1.0, 2.0]).unwrap();
        assert_eq!(a.to_bytes().unwrap(), b.to_bytes().unwrap());
        assert_eq!(TensorFile::from_bytes(&a.to_bytes().unwrap()).unwrap(), a);
    }

    #[test]
    fn non_finite_values_are_never_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("agent.safetensors");
        One(vec![1.0, 2.0]).save(&p).unwrap();
        let before = std::fs::read(&p).unwrap();
        for bad in [f32::NAN, f32::INFINITY] {
            let err = One(vec![1.0, bad]).save(&p).unwrap_err().to_string();
            assert!(err.contains("`w` holds non-finite values"), "{err}");
            assert_eq!(std::fs::read(&p).unwrap(), before, "the good file stays");
        }
        let mut back = One(vec![]);
        back.load(&p).unwrap();
        assert_eq!(back.0, vec![1.0, 2.0]);
    }
}
