//! The learners of one learned scheme (MODEL.md §9): their settings from the
//! configuration, the factory that picks the backend (`train.backend`) once, and their
//! per-UAV checkpoint files.

use crate::agents::ckpt::Checkpoint;
use crate::agents::ddpg::{DdpgAgent, DdpgParams};
use crate::agents::dqn::{DqnAgent, DqnParams};
use crate::agents::fused::{FusedDdpg, FusedDqn, FusedSac};
use crate::agents::learner::{Tier1Learner, Tier2Learner, ACTION_DIM};
use crate::agents::replay::NStep;
use crate::agents::sac::{SacAgent, SacParams};
use crate::config::{Backend, Config};
use crate::env::observe;
use crate::schemes::kind::{Scheme, Tier1Kind, Tier2Kind};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// SAC's settings (`[sac]`) for observations of `obs` and central states of `state` values.
pub fn sac_params(cfg: &Config, obs: usize, state: usize) -> SacParams {
    let s = &cfg.sac;
    SacParams {
        obs_dim: obs,
        state_dim: state,
        act_dim: ACTION_DIM,
        hidden: s.hidden.clone(),
        lr: s.lr,
        alpha_lr: s.alpha_lr,
        alpha0: s.alpha0,
        target_entropy: s.target_entropy,
        gamma: NStep::bootstrap_discount(s.n_step, s.gamma),
        tau: s.tau,
        batch: s.batch,
        alpha_min: s.alpha_min,
        bc_weight: s.bc_weight,
    }
}

/// DDPG's settings: the `[sac]` networks and optimiser, with Gaussian exploration noise
/// of σ = `sac.ddpg_noise_std`.
pub fn ddpg_params(cfg: &Config, obs: usize, state: usize) -> DdpgParams {
    let s = &cfg.sac;
    DdpgParams {
        obs_dim: obs,
        state_dim: state,
        act_dim: ACTION_DIM,
        hidden: s.hidden.clone(),
        lr: s.lr,
        gamma: NStep::bootstrap_discount(s.n_step, s.gamma),
        tau: s.tau,
        batch: s.batch,
        noise_std: s.ddpg_noise_std,
    }
}

/// The DQN's settings (`[dqn]`) for W WNs; the learning rate starts at `dqn.lr_start`.
pub fn dqn_params(cfg: &Config) -> DqnParams {
    let (d, w_n) = (&cfg.dqn, cfg.scenario.wns);
    DqnParams {
        obs_dim: observe::tier2_len(w_n),
        n_actions: w_n,
        hidden: d.hidden.clone(),
        gamma: d.gamma,
        target_sync: d.target_sync as u64,
        batch: d.batch,
        lr: d.lr_start,
        stability: d.stability(),
    }
}

/// A tier-1 learner of `kind` on the configured backend.
pub fn tier1_learner(cfg: &Config, kind: Tier1Kind, seed: u64) -> Result<Box<dyn Tier1Learner>> {
    let obs = observe::tier1_len_of(cfg);
    let state = cfg.scenario.uavs * obs;
    Ok(match (kind, cfg.train.backend) {
        (Tier1Kind::Sac, Backend::Fused) => {
            Box::new(FusedSac::new(sac_params(cfg, obs, state), seed)?)
        }
        (Tier1Kind::Sac, Backend::Candle) => {
            Box::new(SacAgent::new(sac_params(cfg, obs, state), seed)?)
        }
        (Tier1Kind::Ddpg, Backend::Fused) => {
            Box::new(FusedDdpg::new(ddpg_params(cfg, obs, state), seed)?)
        }
        (Tier1Kind::Ddpg, Backend::Candle) => {
            Box::new(DdpgAgent::new(ddpg_params(cfg, obs, state), seed)?)
        }
    })
}

/// A DQN on the configured backend.
pub fn tier2_learner(cfg: &Config, seed: u64) -> Result<Box<dyn Tier2Learner>> {
    Ok(match cfg.train.backend {
        Backend::Fused => Box::new(FusedDqn::new(dqn_params(cfg), seed)?),
        Backend::Candle => Box::new(DqnAgent::new(dqn_params(cfg), seed)?),
    })
}

/// The agents of one learned scheme: a tier-1 learner per UAV and, where the scheme's
/// tier 2 is learned, a DQN per UAV.
pub struct Learners {
    pub tier1: Vec<Box<dyn Tier1Learner>>,
    /// Empty where tier 2 is a fixed rule.
    pub tier2: Vec<Box<dyn Tier2Learner>>,
}

/// UAV u's (0-based) tier-1 weights file.
pub fn tier1_file(u: usize) -> String {
    format!("uav{}_tier1.safetensors", u + 1)
}

/// UAV u's (0-based) DQN weights file.
pub fn tier2_file(u: usize) -> String {
    format!("uav{}_dqn.safetensors", u + 1)
}

impl Learners {
    /// Fresh agents; UAV u's networks are initialised from `seed` with distinct streams.
    pub fn new(cfg: &Config, scheme: Scheme, seed: u64) -> Result<Self> {
        let Some((tier1_kind, tier2_kind)) = scheme.learners() else {
            bail!("scheme `{scheme}` has no learners");
        };
        let u_n = cfg.scenario.uavs;
        let mut tier1 = Vec::with_capacity(u_n);
        let mut tier2 = Vec::new();
        for u in 0..u_n as u64 {
            let agent_seed = seed.wrapping_mul(1_000_003).wrapping_add(2 * u);
            tier1.push(tier1_learner(cfg, tier1_kind, agent_seed)?);
            if tier2_kind == Tier2Kind::Dqn {
                tier2.push(tier2_learner(cfg, agent_seed + 1)?);
            }
        }
        Ok(Self { tier1, tier2 })
    }

    /// The agents' file names, as [`Learners::save`] writes them: tier-1 learners first,
    /// then the DQNs.
    pub fn file_names(&self) -> Vec<String> {
        let tier1 = (0..self.tier1.len()).map(tier1_file);
        let tier2 = (0..self.tier2.len()).map(tier2_file);
        tier1.chain(tier2).collect()
    }

    /// Every agent with its file under `dir`, in [`Learners::file_names`]' order.
    fn files(&self, dir: &Path) -> Vec<(PathBuf, &dyn Checkpoint)> {
        let agents = (self.tier1.iter().map(|a| a.as_checkpoint()))
            .chain(self.tier2.iter().map(|a| a.as_checkpoint()));
        (self.file_names().into_iter().map(|f| dir.join(f)))
            .zip(agents)
            .collect()
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        for (path, agent) in self.files(dir) {
            agent
                .save(&path)
                .with_context(|| path.display().to_string())?;
        }
        Ok(())
    }

    pub fn load(&mut self, dir: &Path) -> Result<()> {
        let paths: Vec<PathBuf> = self.files(dir).into_iter().map(|(p, _)| p).collect();
        let agents = (self.tier1.iter_mut().map(|a| a.as_checkpoint_mut()))
            .chain(self.tier2.iter_mut().map(|a| a.as_checkpoint_mut()));
        for (path, agent) in paths.iter().zip(agents) {
            agent
                .load(path)
                .with_context(|| path.display().to_string())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::learner::Mode;

    fn cfg(sets: &[&str]) -> Result<Config> {
        let mut all = vec![
            "scenario.uavs=2".to_string(),
            "scenario.wns=4".to_string(),
            "sac.hidden=[8]".to_string(),
            "dqn.hidden=[8]".to_string(),
        ];
        all.extend(sets.iter().map(|s| s.to_string()));
        Ok(Config::load(None, &all)?)
    }

    #[test]
    fn ddpg_noise_comes_from_sac_ddpg_noise_std_on_both_backends() {
        assert_eq!(Config::default().sac.ddpg_noise_std, 0.1);
        let c = cfg(&["sac.ddpg_noise_std=0.25"]).unwrap();
        assert_eq!(ddpg_params(&c, 7, 14).noise_std, 0.25);
        // tier1_len(4) = 3·4 + 3 = 15 observation values, then t/T and 2·4 offsets
        let obs = vec![0.5f32; observe::tier1_len(4) + 1 + 2 * 4];
        for backend in ["fused", "candle"] {
            let set = format!("train.backend=\"{backend}\"");
            let act = |sigma: &str, mode: Mode| {
                let c = cfg(&[&set, &format!("sac.ddpg_noise_std={sigma}")]).unwrap();
                let mut agent = tier1_learner(&c, Tier1Kind::Ddpg, 5).unwrap();
                let mut a = [0.0; ACTION_DIM];
                agent.act(&obs, mode, &mut a).unwrap();
                a
            };
            // σ = 0: exploring is acting on μ(o) itself; σ > 0 moves the action.
            assert_eq!(
                act("0.0", Mode::Explore),
                act("0.0", Mode::Test),
                "{backend}"
            );
            assert_ne!(
                act("0.1", Mode::Explore),
                act("0.1", Mode::Test),
                "{backend}"
            );
        }
    }

    #[test]
    fn a_negative_ddpg_noise_std_is_refused_naming_the_key() {
        let msg = format!("{:#}", cfg(&["sac.ddpg_noise_std=-0.1"]).unwrap_err());
        assert!(
            msg.contains(
                "sac.ddpg_noise_std = -0.1 must be finite and >= 0 (0: no exploration noise)"
            ),
            "{msg}"
        );
    }

    #[test]
    fn random_wdc_has_no_dqn_and_files_follow_the_uav() {
        let c = cfg(&[]).unwrap();
        let l = Learners::new(&c, Scheme::RandomWdc, 1).unwrap();
        assert_eq!((l.tier1.len(), l.tier2.len()), (2, 0));
        let l = Learners::new(&c, Scheme::Mahdrl, 1).unwrap();
        assert_eq!((l.tier1.len(), l.tier2.len()), (2, 2));
        // α = exp(f32(ln alpha0)): within f32 rounding of alpha0 (0.2 by default).
        assert!(l.tier1[0].has_v() && (l.tier1[0].alpha() - c.sac.alpha0).abs() < 1e-7);
        let d = Learners::new(&c, Scheme::DdpgDqn, 1).unwrap();
        let refused = Learners::new(&c, Scheme::Greedy, 1).err().unwrap();
        assert_eq!(refused.to_string(), "scheme `greedy` has no learners");
        assert!(!d.tier1[0].has_v() && d.tier1[0].alpha().is_nan());
        let names: Vec<String> = (l.files(Path::new("ck")).into_iter())
            .map(|(p, _)| p.display().to_string())
            .collect();
        assert_eq!(
            names,
            [
                "ck/uav1_tier1.safetensors",
                "ck/uav2_tier1.safetensors",
                "ck/uav1_dqn.safetensors",
                "ck/uav2_dqn.safetensors"
            ]
        );
    }
}
