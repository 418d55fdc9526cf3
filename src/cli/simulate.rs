//! `mahdrl simulate`: non-learning policies over the environment.

use super::progress::Progress;
use super::{ConfigArgs, Policy};
use crate::config::Config;
use crate::output::{write_atomic, RunWriter};
use crate::schemes::greedy::GreedyPolicy;
use crate::schemes::heuristics::{HoverPolicy, RandomPolicy};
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
    policy: Policy,
    trace: Option<&Path>,
    episodes: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let env_params = crate::env::Params::from_config(cfg);
    let trace = match (policy, trace) {
        (Policy::Trace, Some(dir)) => Some(TracePolicy::load(dir, &env_params)?),
        (Policy::Trace, None) => bail!("--policy trace needs --trace DIR (with actions.csv)"),
        (_, Some(_)) => bail!("--trace is only used with --policy trace"),
        (_, None) => None,
    };
    let make = || -> Result<Box<dyn EvalController>> {
        Ok(match policy {
            Policy::Random => Box::new(RandomPolicy::new()),
            Policy::Greedy => Box::new(GreedyPolicy::new()),
            Policy::Hover => Box::new(HoverPolicy),
            Policy::Trace => Box::new(trace.clone().expect("trace loaded")),
        })
    };
    let mut writer = RunWriter::create(out)?;
    write_atomic(&out.join("config.toml"), cfg.to_toml_string().as_bytes())?;
    let name = policy.name();
    let progress = Progress::new(
        episodes as u64,
        "{bar:30} episode {pos}/{len} {msg} ETA {eta}",
    );
    let played = play_episodes(cfg, make, name, episodes, seed, true, |p| {
        progress.set_message(format!("C_total {:.2}", p.summary.c_total));
        progress.inc(1);
    })?;
    progress.finish();
    for p in played {
        writer.append(p.rows.expect("recorded"))?;
    }
    writer.finish()
}
