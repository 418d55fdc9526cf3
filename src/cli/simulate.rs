//! `mahdrl simulate`: non-learning policies over the environment.

use super::progress::Progress;
use super::{ConfigArgs, Policy};
use crate::config::Config;
use crate::env::Env;
use crate::output::{write_atomic, RunWriter};
use crate::schemes::greedy::GreedyPolicy;
use crate::schemes::heuristics::{HoverPolicy, RandomPolicy};
use crate::schemes::trace::TracePolicy;
use crate::schemes::{episode_seed, run_episode, Controller};
use anyhow::{bail, Result};
use std::path::Path;

/// Loads the configuration named by `--config`/`--set`.
pub fn load_config(args: &ConfigArgs) -> Result<Config> {
    Ok(Config::load(args.config.as_deref(), &args.set)?)
}

pub fn run(
    args: &ConfigArgs,
    policy: Policy,
    trace: Option<&Path>,
    episodes: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    let cfg = load_config(args)?;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let mut env = Env::new(&cfg);
    let mut ctl: Box<dyn Controller> = match (policy, trace) {
        (Policy::Trace, Some(dir)) => Box::new(TracePolicy::load(dir, &env.p)?),
        (Policy::Trace, None) => bail!("--policy trace needs --trace DIR (with actions.csv)"),
        (_, Some(_)) => bail!("--trace is only used with --policy trace"),
        (Policy::Random, None) => Box::new(RandomPolicy::new()),
        (Policy::Greedy, None) => Box::new(GreedyPolicy::new()),
        (Policy::Hover, None) => Box::new(HoverPolicy),
    };
    let mut writer = RunWriter::create(out)?;
    write_atomic(&out.join("config.toml"), cfg.to_toml_string().as_bytes())?;
    let name = policy.name();
    let mut progress = Progress::new(
        episodes as u64,
        "{bar:30} episode {pos}/{len} {msg} ETA {eta}",
    );
    for e in 1..=episodes {
        let s = episode_seed(seed, e);
        let mut io: Result<()> = Ok(());
        let summary = run_episode(&mut env, ctl.as_mut(), s, |_, rec| {
            if io.is_ok() {
                io = writer.write_slot(name, e, rec);
            }
        });
        io?;
        writer.write_episode(name, s, e, &summary)?;
        progress.set_message(format!("C_total {:.2}", summary.c_total));
        progress.set_position(e as u64);
    }
    progress.finish();
    writer.finish()
}
