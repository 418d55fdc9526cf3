//! `mahdrl simulate`: non-learning policies over the environment.

use super::progress::Progress;
use super::ConfigArgs;
use crate::config::Config;
use crate::output::{prepare_out_dir, RunWriter};
use crate::schemes::kind::{Inputs, Scheme};
use crate::schemes::trace::TracePolicy;
use crate::schemes::{play_episodes, EvalController};
use anyhow::{bail, Result};
use std::path::Path;

/// Loads the configuration named by `--config`/`--set`.
pub fn load_config(args: &ConfigArgs) -> Result<Config> {
    Ok(Config::load(args.config.as_deref(), &args.set)?)
}

pub fn run(
    cfg: &Config,
    policy: Scheme,
    trace: Option<&Path>,
    episodes: usize,
    seed: u64,
    out: &Path,
    force: bool,
) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let env_params = crate::env::Params::from_config(cfg);
    let trace = match (policy, trace) {
        (Scheme::Trace, Some(dir)) => Some(TracePolicy::load(dir, &env_params)?),
        (Scheme::Trace, None) => bail!("--policy trace needs --trace DIR (with actions.csv)"),
        (_, Some(_)) => bail!("--trace is only used with --policy trace"),
        (_, None) => None,
    };
    let inputs = Inputs { trace };
    let make = || -> Result<Box<dyn EvalController>> {
        match policy.controller(&inputs) {
            Some(made) => made,
            None => bail!("scheme `{policy}` needs a trained run: use `mahdrl eval`"),
        }
    };
    prepare_out_dir(out, force)?;
    let mut writer = RunWriter::create(out, &cfg.to_toml_string())?;
    let name = policy.name();
    let progress = Progress::new(episodes as u64, "episode");
    play_episodes(cfg, make, name, episodes, seed, true, |p| {
        progress.update(
            p.episode as u64,
            &format!("C_total {:.2}", p.summary.c_total),
        );
        writer.append(p.rows.expect("recorded"))
    })?;
    progress.finish();
    let _renaming = super::interrupt::commit_guard();
    writer.finish(&[])
}
