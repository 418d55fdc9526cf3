//! Command line (MODEL.md §14).

pub mod eval;
pub mod interrupt;
pub mod progress;
pub mod simulate;
pub mod train;

use clap::{Parser, Subcommand, ValueEnum};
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Policy {
    Random,
    Greedy,
    Hover,
    Trace,
}

impl Policy {
    pub fn name(self) -> &'static str {
        match self {
            Policy::Random => "random",
            Policy::Greedy => "greedy",
            Policy::Hover => "hover",
            Policy::Trace => "trace",
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a non-learning policy and write the per-slot traces.
    #[command(after_help = interrupt::HELP)]
    Simulate {
        #[command(flatten)]
        config: ConfigArgs,
        /// Which policy decides both tiers.
        #[arg(long, value_enum)]
        policy: Policy,
        /// Folder with actions.csv (and optional requests.csv) for `--policy trace`.
        #[arg(long, value_name = "DIR")]
        trace: Option<PathBuf>,
        /// Number of episodes.
        #[arg(long, default_value_t = 1)]
        episodes: usize,
        /// Seed of the first episode; episode e uses seed + e − 1.
        #[arg(long, default_value_t = 1)]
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
        /// mahdrl, no-hoe, phase-division, team, random-wdc, ddpg-dqn, or all.
        #[arg(long, default_value = "mahdrl")]
        scheme: String,
        /// Training episodes (default: train.episodes).
        #[arg(long)]
        episodes: Option<usize>,
        /// Seed of the run (default: train.seed); episode e uses seed + e − 1.
        #[arg(long)]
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
        #[arg(long, default_value_t = 1_000_001)]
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
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    // `--threads` after the subcommand wins over one before it.
    let threads = match &cli.command {
        Command::Simulate { threads, .. }
        | Command::Train { threads, .. }
        | Command::Eval { threads, .. } => threads.or(cli.threads),
    };
    if threads == Some(0) {
        anyhow::bail!("--threads must be at least 1");
    }
    crate::parallel::init(threads);
    match cli.command {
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
            interrupt::install_for_output(out.clone())?;
            simulate::run(
                &config,
                policy,
                trace.as_deref(),
                episodes,
                seed,
                &out,
                force,
            )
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
            interrupt::install_for_training()?;
            train::run(
                &simulate::load_config(&config)?,
                &scheme,
                episodes,
                seed,
                &out,
                resume,
                force,
            )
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
            interrupt::install_for_output(out.clone())?;
            eval::run(
                &simulate::load_config(&config)?,
                &checkpoint,
                schemes.as_deref(),
                episodes,
                seed,
                validation_episodes,
                &out,
                force,
            )
        }
    }
}
