//! SIGINT, SIGTERM and SIGUSR1 (what batch schedulers send before a time limit).
//!
//! `train` finishes the episode under way, saves a checkpoint and exits with
//! [`EXIT_INTERRUPTED`]; a SIGINT or SIGTERM after any of the three exits at once with
//! [`EXIT_AT_ONCE`].
//! `simulate` and `eval` stop at once with [`EXIT_INTERRUPTED`], leaving only `.partial`
//! files, unless their final renames are under way ([`commit_guard`]).

use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Exit status after a signal: what was finished is saved (`train`: a checkpoint at the
/// last finished episode, continue with `--resume`; `simulate`/`eval`: only `.partial`
/// files are left, run the command again).
pub const EXIT_INTERRUPTED: u8 = 130;

/// Exit status of a second signal (SIGINT or SIGTERM) while `train` finishes its episode or
/// writes its checkpoint: it exits at once; the previous checkpoint stays intact.
pub const EXIT_AT_ONCE: i32 = 131;

/// Help text shared by the commands.
pub const HELP: &str = "SIGINT (Ctrl-C), SIGTERM or SIGUSR1: `train` finishes the current episode, \
saves a checkpoint, prints how to resume and exits with status 130; a SIGINT or SIGTERM after \
that exits at once with status 131 (the previous checkpoint stays intact). `simulate` and `eval` stop \
at once with status 130, leaving only .partial files.";

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicUsize = AtomicUsize::new(0);
static COMMIT: Mutex<bool> = Mutex::new(false);

fn name(sig: usize) -> &'static str {
    match sig as i32 {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGUSR1 => "SIGUSR1",
        _ => "a signal",
    }
}

/// For `train`: the signals only set a flag, read with [`requested`]; a SIGINT or SIGTERM
/// once it is set exits at once with [`EXIT_AT_ONCE`].
pub fn install_for_training() -> anyhow::Result<()> {
    use signal_hook::flag;
    for sig in [SIGINT, SIGTERM] {
        // Registered first, so it sees the flag as an earlier signal left it.
        flag::register_conditional_shutdown(sig, EXIT_AT_ONCE, &STOP)?;
    }
    for sig in [SIGINT, SIGTERM, SIGUSR1] {
        flag::register_usize(sig, &SIGNAL, sig as usize)?;
        flag::register(sig, &STOP)?;
    }
    Ok(())
}

/// The name of the signal that asked the run to stop, if one did.
pub fn requested() -> Option<&'static str> {
    STOP.load(Ordering::SeqCst)
        .then(|| name(SIGNAL.load(Ordering::SeqCst)))
}

/// For `simulate` and `eval` writing into `out`: the first signal prints a line and exits
/// with [`EXIT_INTERRUPTED`], leaving the `.partial` files.
pub fn install_for_output(out: PathBuf) -> anyhow::Result<()> {
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGUSR1])?;
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            let committed = COMMIT.lock().unwrap_or_else(|e| e.into_inner());
            if *committed {
                // The files are complete; the command ends on its own.
                return;
            }
            eprintln!(
                "interrupted by {}: stopped; {} holds only .partial files of this run; run the command again",
                name(sig as usize),
                out.display()
            );
            std::process::exit(EXIT_INTERRUPTED.into());
        }
    });
    Ok(())
}

/// Held while the `.partial` files are renamed to their final names: a signal then waits
/// for the renames and lets the command finish.
pub struct CommitGuard(std::sync::MutexGuard<'static, bool>);

/// Defers signals until the returned guard is dropped (see [`CommitGuard`]).
pub fn commit_guard() -> CommitGuard {
    CommitGuard(COMMIT.lock().unwrap_or_else(|e| e.into_inner()))
}

impl Drop for CommitGuard {
    fn drop(&mut self) {
        *self.0 = true;
    }
}

/// A run stopped by a signal after saving what it had finished (exit [`EXIT_INTERRUPTED`]).
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}

/// This process's command line as [`resume_args`] makes it, quoted for a POSIX shell.
pub fn resume_command() -> String {
    let quote = |a: &str| {
        let plain = !a.is_empty()
            && a.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-_./=,:+@%".contains(&b));
        if plain {
            a.to_string()
        } else {
            format!("'{}'", a.replace('\'', r"'\''"))
        }
    };
    resume_args(std::env::args().collect())
        .iter()
        .map(|a| quote(a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A `train` command line that continues the run: `--force` (which would delete the run, and
/// which `train` refuses beside `--resume`) dropped, `--resume` added once.
pub fn resume_args(mut args: Vec<String>) -> Vec<String> {
    args.retain(|a| a != "--force");
    if !args.iter().any(|a| a == "--resume") {
        args.push("--resume".to_string());
    }
    args
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(line: &str) -> Vec<String> {
        line.split(' ').map(String::from).collect()
    }

    #[test]
    fn the_resume_command_drops_force_and_adds_resume_once() {
        assert_eq!(
            resume_args(args("mahdrl train --seed 1 --out r --force")),
            args("mahdrl train --seed 1 --out r --resume")
        );
        assert_eq!(
            resume_args(args("mahdrl train --out r --resume")),
            args("mahdrl train --out r --resume")
        );
        // Only the flag itself goes: a value spelled like it stays.
        assert_eq!(
            resume_args(args("mahdrl train --set x=--force --force --out force")),
            args("mahdrl train --set x=--force --out force --resume")
        );
    }
}
