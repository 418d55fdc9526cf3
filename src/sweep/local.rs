//! `mahdrl sweep run DIR --jobs N`: the unfinished tasks, N at a time, each as a
//! `mahdrl --threads T sweep task DIR INDEX` subprocess with T = cores / N.

use super::manifest::{self, TaskRow};
use super::task::{self, State};
use anyhow::{bail, Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What `sweep run` did.
#[derive(Debug, Default)]
pub struct Report {
    pub done: usize,
    pub skipped: usize,
    pub failed: Vec<TaskRow>,
    pub interrupted: Vec<TaskRow>,
    /// Left unstarted by a signal.
    pub not_started: usize,
}

/// Runs the sweep in `dir`, `jobs` tasks at a time sharing `cores`; `Err` only for a sweep
/// that cannot start.
pub fn run(dir: &Path, jobs: usize, cores: usize, force: bool) -> Result<Report> {
    if jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let meta = manifest::read_meta(dir)?;
    let threads = (cores / jobs).max(1);
    // Which tasks to run; stale ones are refused before anything starts.
    let mut todo = Vec::new();
    let mut stale = Vec::new();
    let mut report = Report::default();
    let mut rows = manifest::Rows::open(dir, &meta)?;
    while let Some(row) = rows.next_row()? {
        match task::state(dir, &row) {
            State::Done(_) => report.skipped += 1,
            State::Stale(_) if !force => stale.push(row.id.clone()),
            State::Stale(_) => todo.push((row, true)),
            State::Running(Some(pid)) => bail!(
                "task {} is running already (pid {pid}); wait for it or stop it first",
                row.id
            ),
            State::Running(None) => bail!(
                "task {} is running on another host ({}); wait for it, or delete that file if it no longer runs",
                row.id,
                manifest::task_dir(dir, &row.id).join("running").display()
            ),
            _ => todo.push((row, false)),
        }
    }
    if !stale.is_empty() {
        bail!(
            "{} task(s) were run with another configuration than the manifest's (the plan changed): {}; pass --force to delete their results and run them again",
            stale.len(),
            super::status::list(&stale)
        );
    }
    let total = todo.len() + report.skipped;
    eprintln!(
        "sweep: {} tasks, {} done already (skipped), {} to run, {jobs} at a time with --threads {threads}",
        total,
        report.skipped,
        todo.len()
    );
    // The last signal and how many arrived: each is forwarded once to the running tasks (a
    // second one makes their train exit at once, as a second Ctrl-C does to `train`).
    let stop = Arc::new(AtomicI32::new(0));
    let received = Arc::new(AtomicUsize::new(0));
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    let handle = signals.handle();
    let (flag, count) = (Arc::clone(&stop), Arc::clone(&received));
    let watcher = std::thread::spawn(move || {
        for sig in signals.forever() {
            flag.store(sig, Ordering::SeqCst);
            count.fetch_add(1, Ordering::SeqCst);
        }
    });
    let exe = std::env::current_exe().context("cannot find the mahdrl binary")?;
    let mut queue = todo.into_iter();
    let mut running: Vec<(Child, TaskRow, Instant)> = Vec::new();
    let mut forwarded = 0usize;
    let started = Instant::now();
    loop {
        let sig = stop.load(Ordering::SeqCst);
        let arrived = received.load(Ordering::SeqCst);
        if arrived > forwarded {
            forwarded = arrived;
            let name = if sig == SIGINT { "INT" } else { "TERM" };
            if arrived == 1 {
                eprintln!(
                    "sweep: SIG{name}: stopping; {} running task(s) checkpoint and stop",
                    running.len()
                );
            } else {
                eprintln!(
                    "sweep: SIG{name} again: the running tasks stop at once (their previous checkpoints stay)"
                );
            }
            for (c, _, _) in &running {
                task::send_signal(c.id(), name);
            }
        }
        while sig == 0 && running.len() < jobs {
            let Some((row, changed)) = queue.next() else {
                break;
            };
            let tdir = manifest::task_dir(dir, &row.id);
            let mut cmd = Command::new(&exe);
            cmd.arg("--threads").arg(threads.to_string());
            cmd.arg("sweep")
                .arg("task")
                .arg(dir)
                .arg(row.index.to_string());
            if changed {
                cmd.arg("--force");
            }
            // Its own process group: a Ctrl-C reaches it once, forwarded from here.
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
            cmd.stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            let child = cmd
                .spawn()
                .with_context(|| format!("cannot start task {}", row.id))?;
            eprintln!(
                "sweep: started {} ({}, seed {}{}); log {}",
                row.id,
                row.scheme,
                row.seed,
                task::point_text(&meta.keys, &row.point),
                tdir.join("log.txt").display()
            );
            running.push((child, row, Instant::now()));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
        let mut i = 0;
        while i < running.len() {
            match running[i].0.try_wait()? {
                None => i += 1,
                Some(status) => {
                    let (_, row, t0) = running.swap_remove(i);
                    let secs = t0.elapsed().as_secs_f64();
                    let what = match status.code() {
                        Some(0) => {
                            report.done += 1;
                            "done"
                        }
                        Some(c) if c == task::EXIT_INTERRUPTED as i32 => {
                            report.interrupted.push(row.clone());
                            "interrupted"
                        }
                        _ => {
                            report.failed.push(row.clone());
                            "FAILED"
                        }
                    };
                    eprintln!(
                        "sweep: [{}/{total}] {} {what} in {secs:.1} s ({} failed, {} running, {:.0} s elapsed)",
                        report.done + report.skipped,
                        row.id,
                        report.failed.len(),
                        running.len(),
                        started.elapsed().as_secs_f64()
                    );
                }
            }
        }
    }
    handle.close();
    let _ = watcher.join();
    report.not_started = queue.count();
    Ok(report)
}
