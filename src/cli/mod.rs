//! Command line (MODEL.md §14).

pub mod eval;
pub mod interrupt;
pub mod plot;
pub mod progress;
pub mod simulate;
pub mod stats;
pub mod sweep;
pub mod train;

use crate::memory;
use crate::schemes::kind::{Scheme, Usage, TABLE};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "mahdrl",
    version,
    about = "Multi-UAV WPCN simulator and two-tier DRL trainer (MAHDRL)",
    after_help = interrupt::HELP
)]
pub struct Cli {
    /// Worker threads (default: every core); each command's --help says what runs on them.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by every command that reads a configuration.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// TOML configuration (default: the embedded configs/paper.toml).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override a key, e.g. `--set scenario.uavs=2` (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
}

/// `--policy`: a scheme of the table that needs no training (`greedy`, `random`, `hover`,
/// `trace`).
fn policy_parser() -> impl clap::builder::TypedValueParser<Value = Scheme> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(Scheme::policy_names())
        .try_map(|name| Scheme::from_policy_name(&name).ok_or("not a policy"))
}

/// `train --scheme`'s help: the learned schemes of the table (MODEL.md §10) in its order,
/// then `all`.
fn train_scheme_help() -> String {
    let names: Vec<&str> = TABLE
        .iter()
        .filter(|row| row.usage == Usage::Learned)
        .map(|row| row.name)
        .collect();
    format!("{}, or all", names.join(", "))
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a non-learning policy and write the per-slot traces.
    #[command(after_help = interrupt::HELP)]
    Simulate {
        #[command(flatten)]
        config: ConfigArgs,
        /// Which policy decides both tiers.
        #[arg(long, value_parser = policy_parser())]
        policy: Scheme,
        /// Folder with actions.csv (and optional requests.csv) for `--policy trace`.
        #[arg(long, value_name = "DIR")]
        trace: Option<PathBuf>,
        /// Number of episodes.
        #[arg(long, default_value_t = 1)]
        episodes: usize,
        /// Seed of the first episode; episode e uses seed + e − 1.
        #[arg(long, default_value_t = 1, value_parser = parse_seed)]
        seed: u64,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Replace the files of another run in --out (they are deleted first; other files
        /// stay).
        #[arg(long)]
        force: bool,
        /// Worker threads playing episodes in parallel, one environment each (default: every
        /// core); the files are the same for any count.
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
    },
    /// Train a learned scheme (or `all`) with the paper's Algorithm 1.
    #[command(after_help = interrupt::HELP)]
    Train {
        #[command(flatten)]
        config: ConfigArgs,
        // Help: the learned schemes of the table, then `all` (train_scheme_help).
        #[arg(long, default_value = "mahdrl", help = train_scheme_help())]
        scheme: String,
        /// Training episodes (default: train.episodes).
        #[arg(long)]
        episodes: Option<usize>,
        /// Seed of the run (default: train.seed); episode e uses seed + e − 1.
        #[arg(long, value_parser = parse_seed)]
        seed: Option<u64>,
        /// Output folder (train.csv, config.toml, checkpoints/).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Continue the run in --out from its newest intact checkpoint.
        #[arg(long)]
        resume: bool,
        /// Delete the run (or another run's files) in --out first and train from scratch;
        /// not with --resume.
        #[arg(long)]
        force: bool,
        /// Worker threads for the per-UAV agent updates of each slot (default: every core);
        /// the results are the same for any count.
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
    },
    /// Test stage of trained schemes, plus greedy and random, on the same seeds.
    #[command(after_help = interrupt::HELP)]
    Eval {
        #[command(flatten)]
        config: ConfigArgs,
        /// A training output folder (one scheme, or `train --scheme all`'s).
        #[arg(long, value_name = "DIR")]
        checkpoint: PathBuf,
        /// Comma-separated schemes (default: every trained one, greedy and random).
        #[arg(long)]
        schemes: Option<String>,
        /// Evaluation episodes per scheme.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Seed of the first evaluation episode (distinct from training seeds by default).
        #[arg(long, default_value_t = 1_000_001, value_parser = parse_seed)]
        seed: u64,
        /// Episodes phase-division's T̄ is chosen on, with the seeds after the evaluation
        /// ones (default: --episodes); 0 chooses it on the evaluation episodes themselves.
        #[arg(long, value_name = "N")]
        validation_episodes: Option<usize>,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Replace the files of another run in --out (they are deleted first; other files
        /// stay).
        #[arg(long)]
        force: bool,
        /// Worker threads playing evaluation episodes in parallel, one environment and
        /// controller each (default: every core); the files are the same for any count.
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
    },
    /// Mean, std, t interval, IQM with stratified-bootstrap intervals and the probability
    /// of improvement over seeds, from any tidy CSV.
    Stats(stats::StatsArgs),
    /// Draw a figure (PNG or SVG) from the files of train, simulate or eval.
    Plot {
        #[command(subcommand)]
        kind: plot::PlotCommand,
    },
    /// Sweeps of tasks (scheme × seed × sweep point) from an experiment file: plan, run
    /// locally or on Slurm, status, merge.
    Sweep {
        #[command(subcommand)]
        command: sweep::SweepCommand,
    },
}

/// A `--seed` value: an integer in `0..=MAX_SEED`, the range of the config's seed keys.
fn parse_seed(s: &str) -> Result<u64, String> {
    let max = crate::config::MAX_SEED;
    match s.trim().parse::<u64>() {
        Ok(v) if v <= max => Ok(v),
        _ => Err(format!("a seed must be an integer in 0..={max}")),
    }
}

/// Loads the configuration and prints its warnings (`training`: also those about training).
fn load_config(args: &ConfigArgs, training: bool) -> anyhow::Result<crate::config::Config> {
    let cfg = simulate::load_config(args)?;
    for w in cfg.warnings(training) {
        eprintln!("warning: {w}");
    }
    Ok(cfg)
}

/// Refuses a run whose episode seeds would pass [`crate::config::MAX_SEED`].
fn check_run_seeds(
    seed_key: &str,
    seed: u64,
    episodes_key: &str,
    episodes: usize,
) -> anyhow::Result<()> {
    crate::config::check_run_seeds(seed_key, seed, episodes_key, episodes)
        .map_err(anyhow::Error::msg)
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    // `--threads` after the subcommand wins over one before it.
    let threads = match &cli.command {
        Command::Simulate { threads, .. }
        | Command::Train { threads, .. }
        | Command::Eval { threads, .. } => threads.or(cli.threads),
        Command::Stats(_) => cli.threads,
        Command::Plot { .. } | Command::Sweep { .. } => cli.threads,
    };
    crate::parallel::check_threads(threads).map_err(anyhow::Error::msg)?;
    let threads = crate::parallel::init(threads);
    match cli.command {
        Command::Plot { kind } => plot::run(kind),
        Command::Sweep { command } => sweep::run(command, threads),
        Command::Simulate {
            config,
            policy,
            trace,
            episodes,
            seed,
            out,
            force,
            ..
        } => {
            let cfg = load_config(&config, false)?;
            check_run_seeds("--seed", seed, "--episodes", episodes)?;
            memory::check(&cfg, &memory::Workload::Simulate { episodes, threads })?;
            interrupt::install_for_output(out.clone())?;
            simulate::run(&cfg, policy, trace.as_deref(), episodes, seed, &out, force)
        }
        Command::Train {
            config,
            scheme,
            episodes,
            seed,
            out,
            resume,
            force,
            ..
        } => {
            let cfg = load_config(&config, true)?;
            check_run_seeds(
                if seed.is_some() {
                    "--seed"
                } else {
                    "train.seed"
                },
                seed.unwrap_or(cfg.train.seed),
                if episodes.is_some() {
                    "--episodes"
                } else {
                    "train.episodes"
                },
                episodes.unwrap_or(cfg.train.episodes),
            )?;
            let schemes = train::schemes_to_train(&scheme)?;
            memory::check(&cfg, &memory::Workload::Train { schemes })?;
            interrupt::install_for_training()?;
            train::run(&cfg, &scheme, episodes, seed, &out, resume, force)
        }
        Command::Eval {
            config,
            checkpoint,
            schemes,
            episodes,
            seed,
            validation_episodes,
            out,
            force,
            ..
        } => {
            let cfg = load_config(&config, false)?;
            check_run_seeds("--seed", seed, "--episodes", episodes)?;
            // Networks unless --schemes names only non-learning ones.
            let learned = schemes.as_deref().is_none_or(|list| {
                list.split(',')
                    .any(|n| n.trim().parse::<Scheme>().map_or(true, |s| s.is_learning()))
            });
            let work = memory::Workload::Eval {
                episodes,
                threads,
                learned,
            };
            memory::check(&cfg, &work)?;
            interrupt::install_for_output(out.clone())?;
            eval::run(
                &cfg,
                &checkpoint,
                schemes.as_deref(),
                episodes,
                seed,
                validation_episodes,
                &out,
                force,
            )
        }
        Command::Stats(args) => stats::run(&args),
    }
}
