//! `mahdrl sweep`: the paper's experiments as sweeps of tasks (scheme × seed × sweep point),
//! planned from an experiment file, run locally or as a Slurm job array, and merged into one
//! tidy summary with the statistics of [`crate::stats`] (README, "Sweeps" and "Slurm").
//!
//! A task runs the `mahdrl` binary itself (`train`, then `eval`) as a subprocess, so a sweep
//! depends only on the command line of MODEL.md §14, not on the trainer's internals.

pub mod cost;
pub mod experiment;
pub mod local;
pub mod manifest;
pub mod merge;
pub mod slurm;
pub mod status;
pub mod task;

/// A line on stdout; a closed stdout (`… | head`) ends the output, not the command.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}
pub(crate) use say;

/// The schemes that train (`train --scheme`), MODEL.md §10.
pub const LEARNING_SCHEMES: [&str; 6] = [
    "mahdrl",
    "no-hoe",
    "phase-division",
    "team",
    "random-wdc",
    "ddpg-dqn",
];
/// The non-learning references, evaluated only.
pub const REFERENCE_SCHEMES: [&str; 2] = ["greedy", "random"];

/// Whether `scheme` trains.
pub fn is_learning(scheme: &str) -> bool {
    LEARNING_SCHEMES.contains(&scheme)
}
