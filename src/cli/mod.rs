//! Command line (MODEL.md §14).

pub mod progress;
pub mod simulate;

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "mahdrl",
    version,
    about = "Multi-UAV WPCN simulator and two-tier DRL trainer (MAHDRL)"
)]
pub struct Cli {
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
    },
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Simulate {
            config,
            policy,
            trace,
            episodes,
            seed,
            out,
        } => simulate::run(&config, policy, trace.as_deref(), episodes, seed, &out),
    }
}
