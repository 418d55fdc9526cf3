//! One task of a sweep (`mahdrl sweep task DIR INDEX`, what `sweep run` and a Slurm array task
//! start): `mahdrl train … --resume`, then `mahdrl eval`, as subprocesses of this binary,
//! their output appended to `tasks/<id>/log.txt`.
//!
//! The task folder's markers: `started` (the hash the task was started with), `running`
//! (`pid host` while it runs), `failed` (why it failed), `done.json` (its hash and times).

use super::experiment::EVAL_SEED;
use super::manifest::{self, SweepMeta, TaskRow};
use crate::output::write_atomic;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Exit status of a task stopped by a signal (its checkpoint kept), as `train`'s.
pub const EXIT_INTERRUPTED: u8 = crate::cli::interrupt::EXIT_INTERRUPTED;

/// `tasks/<id>/done.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Done {
    pub hash: String,
    /// Training wall time: the last `elapsed_s` of train.csv (cumulative across resumed
    /// sessions; summed over phase-division's T̄ runs); 0 for greedy and random.
    pub train_s: f64,
    /// Wall time of the `eval` command.
    pub eval_s: f64,
}

/// What a task folder says about a task.
#[derive(Debug, Clone, PartialEq)]
pub enum State {
    Done(Done),
    /// A live process on this host holds its `running` marker (pid), or (`None`) another
    /// host does.
    Running(Option<u32>),
    Failed(String),
    /// Started, not finished, nothing running: `--resume` continues it.
    Interrupted,
    NotStarted,
    /// Started or finished with another hash: the plan changed under it.
    Stale(String),
}

impl State {
    pub fn label(&self) -> &'static str {
        match self {
            State::Done(_) => "done",
            State::Running(_) => "running",
            State::Failed(_) => "failed",
            State::Interrupted => "interrupted",
            State::NotStarted => "not started",
            State::Stale(_) => "stale",
        }
    }
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_default()
}

/// The state of `row`'s task in `dir`.
pub fn state(dir: &Path, row: &TaskRow) -> State {
    let t = manifest::task_dir(dir, &row.id);
    if let Ok(text) = std::fs::read_to_string(t.join("done.json")) {
        return match serde_json::from_str::<Done>(&text) {
            Ok(d) if d.hash == row.hash => State::Done(d),
            Ok(d) => State::Stale(d.hash),
            Err(_) => State::Failed("done.json is damaged".to_string()),
        };
    }
    let started = std::fs::read_to_string(t.join("started")).ok();
    match &started {
        Some(h) if h.trim() != row.hash => return State::Stale(h.trim().to_string()),
        _ => {}
    }
    if let Ok(text) = std::fs::read_to_string(t.join("running")) {
        let mut parts = text.split_whitespace();
        let pid: Option<u32> = parts.next().and_then(|p| p.parse().ok());
        let on = parts.next().unwrap_or("");
        if on != host() {
            return State::Running(None);
        }
        if let Some(pid) = pid {
            if Path::new(&format!("/proc/{pid}")).exists() {
                return State::Running(Some(pid));
            }
        }
    }
    if let Ok(why) = std::fs::read_to_string(t.join("failed")) {
        return State::Failed(why.trim().to_string());
    }
    if started.is_some() {
        State::Interrupted
    } else {
        State::NotStarted
    }
}

/// Deletes a task's results and markers (not its config.toml), for `--force`.
pub fn reset(task_dir: &Path) -> Result<()> {
    for d in ["train", "eval"] {
        let p = task_dir.join(d);
        if p.exists() {
            std::fs::remove_dir_all(&p)
                .with_context(|| format!("{}: cannot delete", p.display()))?;
        }
    }
    for f in ["done.json", "started", "failed", "running"] {
        let p = task_dir.join(f);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("{}: cannot delete", p.display()))?;
        }
    }
    Ok(())
}

/// Sends `signal` (a name such as `USR1`) to `pid` with kill(1).
pub fn send_signal(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .args(["-s", signal, &pid.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "INT",
        SIGUSR1 => "USR1",
        _ => "TERM",
    }
}

/// How a signal the task received goes on to its child (`train`, `eval`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Forwarding {
    /// Sent on at once, as the same signal.
    Now(&'static str),
    /// Sent on as this signal after the delay, if the child still runs.
    Later(&'static str, std::time::Duration),
}

/// How long a SIGTERM/SIGINT under Slurm waits before it goes on as SIGUSR1.
pub const SLURM_FORWARD_DELAY: std::time::Duration = std::time::Duration::from_secs(1);

/// The forwarding rule (README, "Slurm"). Outside Slurm every signal goes on at once: the
/// child runs in its own process group, so only this process got it. Under Slurm
/// (`SLURM_JOB_ID` set) SIGUSR1 comes from `--signal=B:USR1` or `scancel --batch` and reaches
/// the batch shell (this process) only, so it goes on at once. SIGTERM and SIGINT (a
/// cancellation, time limit, preemption, `scancel --full`) may have reached `train` too:
/// proctrack/cgroup signals every process of the job, while proctrack/linuxproc signals the
/// job's process group, which `train` is not in. A second one would stop `train` at once
/// without a checkpoint, so they go on only as a SIGUSR1 a moment later, which `train`
/// counts as a stop request but never as a second signal: it stops a child that was not
/// signalled and changes nothing for one that was.
pub fn forwarding(sig: i32, under_slurm: bool) -> Forwarding {
    match (sig, under_slurm) {
        (SIGTERM | SIGINT, true) => Forwarding::Later("USR1", SLURM_FORWARD_DELAY),
        _ => Forwarding::Now(signal_name(sig)),
    }
}

/// The signal that stopped the task, and the child it goes to.
#[derive(Default)]
struct Forward {
    signal: Option<i32>,
    child: Option<u32>,
}

/// How `sweep task` was started.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    pub threads: usize,
    /// Delete the results of a task run with another configuration and run it again.
    pub force: bool,
    /// Under Slurm: requeue this array task after a signal while fewer than this many
    /// restarts (`SLURM_RESTART_COUNT`) were made.
    pub max_restarts: Option<u32>,
}

struct Log {
    path: PathBuf,
    file: std::fs::File,
}

impl Log {
    fn open(path: PathBuf) -> Result<Log> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        Ok(Log { path, file })
    }

    /// A line in the log and on stderr.
    fn line(&mut self, msg: &str) {
        let _ = writeln!(self.file, "sweep: {msg}");
        eprintln!("sweep: {msg}");
    }

    fn stdio(&self) -> Result<Stdio> {
        Ok(Stdio::from(self.file.try_clone().with_context(|| {
            format!("{}: cannot share", self.path.display())
        })?))
    }
}

/// Runs task `index` of the sweep in `dir`; returns the exit status (0 done, 130
/// interrupted, 1 failed).
pub fn run(dir: &Path, index: usize, opts: Options) -> Result<u8> {
    let meta = manifest::read_meta(dir)?;
    let row = manifest::row(dir, &meta, index)?;
    let tdir = manifest::task_dir(dir, &row.id);
    let config = tdir.join("config.toml");
    if !config.is_file() {
        bail!("{}: missing; plan the sweep again", config.display());
    }
    match state(dir, &row) {
        State::Done(_) => {
            eprintln!("sweep: task {} is done already", row.id);
            return Ok(0);
        }
        State::Stale(old) if !opts.force => bail!(
            "task {} ({}) was run with another configuration (hash {} ≠ the manifest's {}): the plan changed; pass --force to delete its results and run it again",
            row.id,
            tdir.display(),
            short(&old),
            short(&row.hash)
        ),
        State::Stale(_) => reset(&tdir)?,
        State::Running(Some(pid)) => bail!("task {} is running already (pid {pid})", row.id),
        // A Slurm array task owns its index: a marker of another host was left by an
        // earlier attempt that was killed (time limit, node failure).
        State::Running(None) if std::env::var_os("SLURM_JOB_ID").is_none() => bail!(
            "task {} is running on another host ({}); if it no longer does, delete that file",
            row.id,
            tdir.join("running").display()
        ),
        _ => {}
    }
    let mut log = Log::open(tdir.join("log.txt"))?;
    write_atomic(&tdir.join("started"), row.hash.as_bytes())?;
    let _ = std::fs::remove_file(tdir.join("failed"));
    write_atomic(
        &tdir.join("running"),
        format!("{} {}", std::process::id(), host()).as_bytes(),
    )?;
    let result = run_steps(&meta, &row, &tdir, &mut log, opts);
    let _ = std::fs::remove_file(tdir.join("running"));
    match result {
        Ok(code) => Ok(code),
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            log.line(&format!("task {} failed: {msg}", row.id));
            write_atomic(&tdir.join("failed"), msg.as_bytes())?;
            Ok(1)
        }
    }
}

fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}

fn run_steps(
    meta: &SweepMeta,
    row: &TaskRow,
    tdir: &Path,
    log: &mut Log,
    opts: Options,
) -> Result<u8> {
    let exe = std::env::current_exe().context("cannot find the mahdrl binary")?;
    let forward = Arc::new(Mutex::new(Forward::default()));
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGUSR1])?;
    let handle = signals.handle();
    let fwd = Arc::clone(&forward);
    let under_slurm = std::env::var_os("SLURM_JOB_ID").is_some();
    let watcher = std::thread::spawn(move || {
        for sig in signals.forever() {
            let mut f = fwd.lock().unwrap_or_else(|e| e.into_inner());
            f.signal.get_or_insert(sig);
            match forwarding(sig, under_slurm) {
                Forwarding::Now(name) => {
                    if let Some(pid) = f.child {
                        send_signal(pid, name);
                    }
                }
                Forwarding::Later(name, delay) => {
                    let later = Arc::clone(&fwd);
                    std::thread::spawn(move || {
                        std::thread::sleep(delay);
                        let f = later.lock().unwrap_or_else(|e| e.into_inner());
                        if let Some(pid) = f.child {
                            send_signal(pid, name);
                        }
                    });
                }
            }
        }
    });
    let restart = std::env::var("SLURM_JOB_ID").map_or(String::new(), |job| {
        let count = std::env::var("SLURM_RESTART_COUNT").unwrap_or_else(|_| "0".into());
        format!(", Slurm job {job}, restart count {count}")
    });
    log.line(&format!(
        "task {} ({}, seed {}{}) starting on {} (pid {}{restart})",
        row.id,
        row.scheme,
        row.seed,
        point_text(&meta.keys, &row.point),
        host(),
        std::process::id()
    ));
    let config = tdir.join("config.toml");
    let threads = opts.threads.to_string();
    let learning = super::is_learning(&row.scheme);
    let train_dir = tdir.join("train");
    let outcome = (|| -> Result<Option<Done>> {
        if learning {
            let latest = train_dir.join("checkpoints").join("LATEST");
            match std::fs::read_to_string(&latest) {
                Ok(name) => log.line(&format!("resuming from checkpoint {}", name.trim())),
                Err(_) => log.line("training from scratch"),
            }
            let mut cmd = Command::new(&exe);
            cmd.arg("--threads").arg(&threads).arg("train");
            cmd.arg("--config").arg(&config);
            cmd.args(["--scheme", &row.scheme, "--seed", &row.seed.to_string()]);
            cmd.args(["--episodes", &meta.train_episodes.to_string()]);
            cmd.arg("--out").arg(&train_dir).arg("--resume");
            let code = child(&mut cmd, log, &forward)?;
            if stopped(&forward).is_some() || code == Some(EXIT_INTERRUPTED as i32) {
                if code != Some(EXIT_INTERRUPTED as i32) && code != Some(0) {
                    log.line(&format!(
                        "train exited with {} after the signal, not 130: it stopped without a new checkpoint",
                        exit_text(code)
                    ));
                }
                return Ok(None);
            }
            if code != Some(0) {
                bail!("train exited with {}", exit_text(code));
            }
        }
        if stopped(&forward).is_some() {
            return Ok(None);
        }
        let checkpoint = if learning {
            train_dir.clone()
        } else {
            tdir.to_path_buf()
        };
        let mut cmd = Command::new(&exe);
        cmd.arg("--threads").arg(&threads).arg("eval");
        cmd.arg("--config").arg(&config);
        cmd.arg("--checkpoint").arg(&checkpoint);
        cmd.args(["--schemes", &row.scheme]);
        cmd.args(["--episodes", &meta.eval_episodes.to_string()]);
        cmd.args(["--seed", &EVAL_SEED.to_string()]);
        cmd.arg("--out").arg(tdir.join("eval")).arg("--force");
        let start = Instant::now();
        let code = child(&mut cmd, log, &forward)?;
        let eval_s = start.elapsed().as_secs_f64();
        if stopped(&forward).is_some() || code == Some(EXIT_INTERRUPTED as i32) {
            return Ok(None);
        }
        if code != Some(0) {
            bail!("eval exited with {}", exit_text(code));
        }
        let train_s = if learning {
            train_seconds(&train_dir)?
        } else {
            0.0
        };
        Ok(Some(Done {
            hash: row.hash.clone(),
            train_s,
            eval_s,
        }))
    })();
    handle.close();
    let _ = watcher.join();
    match outcome? {
        Some(done) => {
            let text = serde_json::to_string_pretty(&done)?;
            write_atomic(&tdir.join("done.json"), text.as_bytes())?;
            log.line(&format!(
                "task {} done (train {:.1} s, eval {:.1} s)",
                row.id, done.train_s, done.eval_s
            ));
            Ok(0)
        }
        None => {
            let sig = stopped(&forward)
                .map_or("a signal".to_string(), |s| format!("SIG{}", signal_name(s)));
            log.line(&format!(
                "task {} interrupted by {sig}: its checkpoint is kept, running it again resumes",
                row.id
            ));
            requeue(log, opts);
            Ok(EXIT_INTERRUPTED)
        }
    }
}

/// Under Slurm, `scontrol requeue` of this array task unless the restart cap is reached.
fn requeue(log: &mut Log, opts: Options) {
    let (Some(max), Ok(job)) = (opts.max_restarts, std::env::var("SLURM_JOB_ID")) else {
        return;
    };
    let restarts: u32 = std::env::var("SLURM_RESTART_COUNT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    if restarts >= max {
        log.line(&format!(
            "not requeued: {restarts} restarts made, the cap is {max} (--max-restarts); `mahdrl sweep slurm DIR --submit` submits it again"
        ));
        return;
    }
    log.line(&format!(
        "requeueing Slurm job {job} (restart {} of at most {max})",
        restarts + 1
    ));
    match Command::new("scontrol").args(["requeue", &job]).output() {
        Ok(o) if o.status.success() => {}
        Ok(o) => log.line(&format!(
            "scontrol requeue {job} failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => log.line(&format!("scontrol requeue {job}: {e}")),
    }
}

fn stopped(forward: &Mutex<Forward>) -> Option<i32> {
    forward.lock().unwrap_or_else(|e| e.into_inner()).signal
}

/// Runs a child with its output in the log; a signal that arrived is forwarded to it.
fn child(cmd: &mut Command, log: &mut Log, forward: &Mutex<Forward>) -> Result<Option<i32>> {
    if stopped(forward).is_some() {
        return Ok(Some(EXIT_INTERRUPTED as i32));
    }
    let line = format!(
        "{} {}",
        cmd.get_program().to_string_lossy(),
        cmd.get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join(" ")
    );
    log.line(&format!("running {line}"));
    // Its own process group: a Ctrl-C at a terminal reaches it once, through this process.
    std::os::unix::process::CommandExt::process_group(cmd, 0);
    cmd.stdin(Stdio::null())
        .stdout(log.stdio()?)
        .stderr(log.stdio()?);
    let mut proc = cmd
        .spawn()
        .with_context(|| format!("cannot start {line}"))?;
    {
        let mut f = forward.lock().unwrap_or_else(|e| e.into_inner());
        f.child = Some(proc.id());
        // A signal that came while it started: this child was not there to get it.
        if let Some(sig) = f.signal {
            let under_slurm = std::env::var_os("SLURM_JOB_ID").is_some();
            let (Forwarding::Now(name) | Forwarding::Later(name, _)) = forwarding(sig, under_slurm);
            send_signal(proc.id(), name);
        }
    }
    let status = proc.wait()?;
    forward.lock().unwrap_or_else(|e| e.into_inner()).child = None;
    Ok(status.code())
}

fn exit_text(code: Option<i32>) -> String {
    code.map_or("a signal".to_string(), |c| format!("status {c}"))
}

/// `, key = value, …` of a task's point.
pub fn point_text(keys: &[String], point: &[String]) -> String {
    keys.iter()
        .zip(point)
        .map(|(k, v)| format!(", {k} = {v}"))
        .collect()
}

/// The last `elapsed_s` of every `train.csv` at or below `dir` (phase-division: one per T̄),
/// summed.
pub fn train_seconds(dir: &Path) -> Result<f64> {
    let mut total = 0.0;
    let mut found = false;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let csv = d.join("train.csv");
        if csv.is_file() {
            total += last_elapsed(&csv)?;
            found = true;
        }
        for e in std::fs::read_dir(&d).with_context(|| format!("{}: cannot list", d.display()))? {
            let p = e?.path();
            if p.is_dir() && p.file_name().is_some_and(|n| n != "checkpoints") {
                stack.push(p);
            }
        }
    }
    if !found {
        bail!("{}: no train.csv", dir.display());
    }
    Ok(total)
}

fn last_elapsed(path: &Path) -> Result<f64> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let col = reader
        .headers()?
        .iter()
        .position(|h| h == "elapsed_s")
        .with_context(|| format!("{}: no elapsed_s column", path.display()))?;
    let mut last = None;
    for r in reader.records() {
        let r = r.with_context(|| format!("{}: malformed row", path.display()))?;
        last = Some(r[col].to_string());
    }
    let text = last.with_context(|| format!("{}: no episodes", path.display()))?;
    text.parse()
        .with_context(|| format!("{}: elapsed_s `{text}` is not a number", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outside_slurm_every_signal_goes_on_at_once() {
        assert_eq!(forwarding(SIGTERM, false), Forwarding::Now("TERM"));
        assert_eq!(forwarding(SIGINT, false), Forwarding::Now("INT"));
        assert_eq!(forwarding(SIGUSR1, false), Forwarding::Now("USR1"));
    }

    #[test]
    fn under_slurm_term_and_int_go_on_later_as_usr1() {
        let later = Forwarding::Later("USR1", std::time::Duration::from_secs(1));
        assert_eq!(forwarding(SIGTERM, true), later);
        assert_eq!(forwarding(SIGINT, true), later);
        assert_eq!(forwarding(SIGUSR1, true), Forwarding::Now("USR1"));
    }

    #[test]
    fn done_json_reads_back_the_exact_train_time() {
        // 0.48712412000000005 is a value train.csv wrote; without serde_json's
        // float_roundtrip it parsed one ulp off, as 0.4871241200000001.
        let done = Done {
            hash: "h".into(),
            train_s: 0.48712412000000005,
            eval_s: 1.5,
        };
        let text = serde_json::to_string_pretty(&done).unwrap();
        let back: Done = serde_json::from_str(&text).unwrap();
        assert_eq!(back.train_s.to_bits(), done.train_s.to_bits());
        assert_eq!(back, done);
    }
}
