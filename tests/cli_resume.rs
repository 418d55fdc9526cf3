//! End-to-end tests of what keeps a training run safe: `--resume` falling back to the newest
//! intact checkpoint, SIGINT/SIGTERM/SIGUSR1 saving a checkpoint and exiting with status
//! 130 (131 for a second signal), signals stopping `simulate`/`eval` with only `.partial`
//! files, and the SHA-256 checksums of state.json refusing damaged checkpoints.

use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod common;
use common::{bytes, col, csv, mahdrl, ok, p, read, stderr};

/// common::TINY without the T̄ grid.
const TINY: &[&str] = common::TINY.split_at(9).0;

/// Long enough episodes (200 slots) for a run to be caught in the middle: common::SLOW
/// without its checkpoint period and T̄ grid.
const SLOW: &[&str] = common::SLOW.split_at(8).0;

/// SLOW followed by `extra`.
fn slow_with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    SLOW.iter().copied().chain(extra.iter().copied()).collect()
}

// ---------------------------------------------------------------- helpers

/// `--threads 1 CMD --config example.toml --set <sets>… <extra>…`
fn args(cmd: &str, sets: &[&str], extra: &[&str]) -> Vec<String> {
    common::args(Some(1), cmd, sets, extra)
}

/// `train` of `scheme` mahdrl into `out` for `episodes` with `sets` and `extra`.
fn train(sets: &[&str], episodes: usize, out: &Path, extra: &[&str]) -> Vec<String> {
    let (n, o) = (episodes.to_string(), p(out));
    let mut x = vec!["--episodes", n.as_str(), "--out", o.as_str()];
    x.extend(extra);
    args("train", sets, &x)
}

/// Runs and asserts failure with exactly one `error:` line on stderr; returns that line.
fn fails(args: &[String]) -> String {
    let o = mahdrl(args);
    let e = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{args:?} should fail; stderr: {e}"
    );
    let errors: Vec<&str> = e.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "one error line expected: {e}");
    errors[0].to_string()
}

/// train.csv without its last column (elapsed_s, the only wall-clock quantity).
/// train.csv's lines without the `elapsed_s` column (the 12th), the only one that differs
/// between an interrupted and an uninterrupted run.
fn without_elapsed(path: &Path) -> Vec<String> {
    read(path)
        .lines()
        .map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            if fields.len() > 11 {
                fields.remove(11);
            }
            fields.join(",")
        })
        .collect()
}

fn data_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().skip(1).filter(|l| !l.is_empty()).count())
        .unwrap_or(0)
}

fn state(ckpt: &Path) -> serde_json::Value {
    serde_json::from_str(&read(&ckpt.join("state.json"))).expect("state.json is JSON")
}

/// The folder names under `run/checkpoints/`, sorted.
fn checkpoint_folders(run: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// Every file of two checkpoint folders is byte-identical, except state.json's elapsed_s.
fn assert_same_checkpoint(a: &Path, b: &Path) {
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        v.sort();
        v
    };
    let files = names(a);
    assert_eq!(files, names(b), "checkpoint files differ");
    for f in &files {
        if f == "state.json" {
            let (mut sa, mut sb) = (state(a), state(b));
            for s in [&mut sa, &mut sb] {
                s.as_object_mut().unwrap().remove("elapsed_s");
            }
            assert_eq!(sa, sb, "state.json differs (besides elapsed_s)");
        } else {
            assert!(bytes(&a.join(f)) == bytes(&b.join(f)), "{f} differs");
        }
    }
}

fn sha256_hex(data: &[u8]) -> String {
    Sha256::digest(data)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Flips the lowest bit of the file's last byte (tensor payload in a safetensors file).
fn flip_last_byte(path: &Path) {
    let mut b = bytes(path);
    *b.last_mut().unwrap() ^= 1;
    std::fs::write(path, b).unwrap();
}

fn spawn(args: &[String]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn mahdrl")
}

/// Waits (polling, at most two minutes) until `cond` holds; panics if `child` ends first.
fn wait_for(child: &mut Child, what: &str, cond: impl Fn() -> bool) {
    let start = Instant::now();
    while !cond() {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("run ended ({st}) before {what}; slow the config down");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{what}: too slow"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn send(signal: &str, child: &Child) {
    let st = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(st.success(), "kill -{signal} failed");
}

/// Stderr of `child` line by line, read on a thread.
fn stderr_lines(child: &mut Child) -> mpsc::Receiver<String> {
    let pipe = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits for the child to exit; returns its exit code and the rest of its stderr.
fn finish(mut child: Child, lines: mpsc::Receiver<String>) -> (Option<i32>, String) {
    let st = child.wait().unwrap();
    let rest: Vec<String> = lines.iter().collect();
    (st.code(), rest.join("\n"))
}

/// Starts `cmd` (a run of `n` episodes into `run`), sends `signal` once train.csv holds
/// `rows` rows, and returns the episodes it stopped after (status 130, fewer than `n`).
fn stop_after_rows(cmd: &[String], run: &Path, rows: usize, signal: &str, n: usize) -> usize {
    let mut child = spawn(cmd);
    let lines = stderr_lines(&mut child);
    wait_for(&mut child, &format!("{rows} rows"), || {
        data_rows(&run.join("train.csv")) >= rows
    });
    send(signal, &child);
    let (code, e) = finish(child, lines);
    assert_eq!(code, Some(130), "{e}");
    let k = data_rows(&run.join("train.csv"));
    assert!((rows..n).contains(&k), "stopped after {k} episodes");
    k
}

// ---------------------------------------------------------------- resume fallback

/// `LATEST` missing, `LATEST` naming a folder that is not there, and `LATEST` naming a
/// damaged folder beside an older intact one: `--resume` continues from the newest intact
/// checkpoint (and says so), giving the uninterrupted run's train.csv; with none intact it
/// refuses and leaves train.csv alone.
#[test]
fn resume_falls_back_to_the_newest_intact_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let sets = slow_with(&["train.checkpoint_every=1"]);
    let n = 12;
    ok(&train(&sets, n, &a, &[]));
    let want = without_elapsed(&a.join("train.csv"));
    let final_a = a.join("checkpoints/ep000012");

    // An unfinished run: SIGKILL once train.csv has 3 rows (a checkpoint per episode).
    let mut child = spawn(&train(&sets, n, &b, &[]));
    wait_for(&mut child, "3 rows", || {
        data_rows(&b.join("train.csv")) >= 3
    });
    child.kill().unwrap();
    child.wait().unwrap();
    // (The kill may have left a half-written `epNNNNNN.tmp/` beside it: never used.)
    let name = read(&b.join("checkpoints/LATEST"));
    let folders = checkpoint_folders(&b);
    assert_eq!(folders[0], name, "{folders:?}");
    assert!(
        folders[1..].iter().all(|f| f.ends_with(".tmp")),
        "{folders:?}"
    );
    let k: usize = name[2..].parse().unwrap();
    assert!((2..n).contains(&k), "killed at episode {k}");
    let older = tmp.path().join("older");
    copy_dir(&b.join("checkpoints").join(&name), &older);

    // 1. LATEST deleted.
    std::fs::remove_file(b.join("checkpoints/LATEST")).unwrap();
    let e = ok(&train(&sets, n, &b, &["--resume"]));
    let ck = b.join("checkpoints").join(&name);
    assert!(
        e.contains(&format!(
            "mahdrl: note: {}: missing",
            p(&b.join("checkpoints/LATEST"))
        )),
        "{e}"
    );
    assert!(
        e.contains(&format!(
            "mahdrl: using the newest intact checkpoint, {}",
            p(&ck)
        )),
        "{e}"
    );
    assert!(
        e.contains(&format!("resuming after episode {k} of {n}")),
        "{e}"
    );
    assert_eq!(without_elapsed(&b.join("train.csv")), want);
    assert_eq!(read(&b.join("checkpoints/LATEST")), "ep000012");
    assert_same_checkpoint(&final_a, &b.join("checkpoints/ep000012"));

    // 2. The older checkpoint back beside a damaged newest one that LATEST names.
    copy_dir(&older, &ck);
    flip_last_byte(&b.join("checkpoints/ep000012/uav1_tier1.safetensors"));
    let e = ok(&train(&sets, n, &b, &["--resume"]));
    assert!(
        e.contains(&format!(
            "{}: damaged",
            p(&b.join("checkpoints/ep000012/uav1_tier1.safetensors"))
        )),
        "{e}"
    );
    assert!(
        e.contains(&format!("using the newest intact checkpoint, {}", p(&ck))),
        "{e}"
    );
    assert!(
        e.contains(&format!("resuming after episode {k} of {n}")),
        "{e}"
    );
    assert_eq!(without_elapsed(&b.join("train.csv")), want);
    assert_eq!(checkpoint_folders(&b), ["ep000012"]);
    assert_same_checkpoint(&final_a, &b.join("checkpoints/ep000012"));

    // 3. LATEST naming a folder that is not there: the complete run stays as it is.
    std::fs::write(b.join("checkpoints/LATEST"), "ep000099").unwrap();
    let before = bytes(&b.join("train.csv"));
    let e = ok(&train(&sets, n, &b, &["--resume"]));
    assert!(
        e.contains("LATEST names ep000099, which is not there"),
        "{e}"
    );
    assert!(e.contains("already complete (12 episodes)"), "{e}");
    assert_eq!(bytes(&b.join("train.csv")), before);
    assert_eq!(read(&b.join("checkpoints/LATEST")), "ep000012");

    // 4. No intact checkpoint: refused, naming the damaged file; nothing touched.
    std::fs::remove_file(b.join("checkpoints/LATEST")).unwrap();
    let damaged = b.join("checkpoints/ep000012/uav2_dqn_replay.safetensors");
    flip_last_byte(&damaged);
    let err = fails(&train(&sets, n, &b, &["--resume"]));
    assert!(
        err.starts_with(&format!(
            "error: {}: no intact checkpoint to resume from",
            p(&b.join("checkpoints"))
        )),
        "{err}"
    );
    assert!(err.contains(&format!("{}: damaged", p(&damaged))), "{err}");
    assert_eq!(bytes(&b.join("train.csv")), before);
    assert!(!b.join("checkpoints/LATEST").exists());

    // Training afresh into it without --resume is refused too (a checkpoint folder is there).
    let err = fails(&train(&sets, n, &b, &[]));
    assert!(
        err.contains("already holds the files of another run") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(bytes(&b.join("train.csv")), before);
}

/// Copies the plain files of `from` into `to` (not recursive).
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

// ---------------------------------------------------------------- signals

/// SIGINT, SIGTERM and SIGUSR1 in the middle of a run: the episode under way is finished,
/// a checkpoint of it is written (even off the `checkpoint_every` grid), the message names
/// it and the resume command, the exit status is 130, and `--resume` then gives the
/// uninterrupted run's train.csv and final checkpoint.
#[test]
fn a_signal_saves_a_checkpoint_and_resume_is_exact() {
    let tmp = tempfile::tempdir().unwrap();
    // No periodic checkpoint before the end: the only one of an interrupted run is the
    // one the signal made.
    let sets = slow_with(&["train.checkpoint_every=1000"]);
    let n = 30;
    let a = tmp.path().join("a");
    ok(&train(&sets, n, &a, &[]));
    let want = without_elapsed(&a.join("train.csv"));
    for signal in ["INT", "TERM", "USR1"] {
        let b = tmp.path().join(format!("b-{signal}"));
        let cmd = train(&sets, n, &b, &[]);
        let mut child = spawn(&cmd);
        let lines = stderr_lines(&mut child);
        wait_for(&mut child, "2 rows", || {
            data_rows(&b.join("train.csv")) >= 2
        });
        send(signal, &child);
        let (code, e) = finish(child, lines);
        assert_eq!(code, Some(130), "SIG{signal}: {e}");
        let k = data_rows(&b.join("train.csv"));
        assert!(
            (2..n).contains(&k),
            "SIG{signal}: stopped after {k} episodes"
        );
        let name = format!("ep{k:06}");
        let ck = b.join("checkpoints").join(&name);
        assert!(
            e.contains(&format!(
                "interrupted by SIG{signal}: mahdrl: checkpoint after episode {k} of {n} saved in {}",
                p(&ck)
            )),
            "SIG{signal}: {e}"
        );
        let resume_line = e
            .lines()
            .find(|l| l.starts_with("resume with: "))
            .unwrap_or_else(|| panic!("SIG{signal}: no resume line: {e}"));
        assert!(
            resume_line.ends_with(&format!("--episodes {n} --out {} --resume", p(&b))),
            "{resume_line}"
        );
        assert!(!e.contains("error:"), "SIG{signal}: {e}");
        assert_eq!(checkpoint_folders(&b), [name.as_str()]);
        assert_eq!(read(&b.join("checkpoints/LATEST")), name);
        assert_eq!(state(&ck)["episodes_done"], k);
        // train.csv so far is the uninterrupted run's first k episodes.
        assert_eq!(without_elapsed(&b.join("train.csv")), want[..=k]);

        if signal == "USR1" {
            // --resume may switch train.backend: the candle backend loads the fused one's
            // checkpoint and finishes the run (its numbers are not compared: the two
            // backends need not round alike on every CPU).
            let c = tmp.path().join("c-candle");
            copy_dir(&b, &c);
            copy_dir(&b.join("checkpoints"), &c.join("checkpoints"));
            copy_dir(&ck, &c.join("checkpoints").join(&name));
            let candle: Vec<&str> = sets
                .iter()
                .copied()
                .chain(["train.backend=candle"])
                .collect();
            let e = ok(&train(&candle, n, &c, &["--resume"]));
            assert!(
                e.contains(&format!("resuming after episode {k} of {n}")),
                "{e}"
            );
            assert_eq!(data_rows(&c.join("train.csv")), n);
            assert_eq!(state(&c.join("checkpoints/ep000030"))["episodes_done"], n);
        }
        let e = ok(&train(&sets, n, &b, &["--resume"]));
        assert!(
            e.contains(&format!("resuming after episode {k} of {n}")),
            "{e}"
        );
        assert_eq!(
            without_elapsed(&b.join("train.csv")),
            want,
            "SIG{signal}: train.csv after resume"
        );
        assert_same_checkpoint(
            &a.join("checkpoints/ep000030"),
            &b.join("checkpoints/ep000030"),
        );
    }
}

/// With validations (`train.validate_every`), a run stopped by a signal and resumed writes
/// the uninterrupted run's `validate.csv` and `best/` byte for byte: the checkpoint carries
/// the best record, and the resumed validations replay the same policies.
#[test]
fn a_resumed_run_validates_as_the_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = slow_with(&[
        "train.checkpoint_every=1000",
        "train.validate_every=2",
        "train.validate_episodes=1",
        "train.validate_score=\"c_total\"",
    ]);
    let n = 12;
    let a = tmp.path().join("a");
    ok(&train(&sets, n, &a, &[]));
    let b = tmp.path().join("b");
    let k = stop_after_rows(&train(&sets, n, &b, &[]), &b, 3, "USR1", n);
    assert_eq!(data_rows(&b.join("validate.csv")), k / 2);
    let best = state(&b.join("checkpoints").join(format!("ep{k:06}")))["best"].clone();
    assert!(best["episode"].as_u64().is_some_and(|e| e >= 2), "{best}");
    ok(&train(&sets, n, &b, &["--resume"]));
    assert_eq!(read(&b.join("validate.csv")), read(&a.join("validate.csv")));
    // Validations after episodes 2, 4, …, 12.
    assert_eq!(data_rows(&a.join("validate.csv")), n / 2);
    for f in [
        "best.json",
        "uav1_tier1.safetensors",
        "uav2_dqn.safetensors",
    ] {
        assert!(
            bytes(&a.join("best").join(f)) == bytes(&b.join("best").join(f)),
            "best/{f} differs"
        );
    }
    assert_same_checkpoint(
        &a.join("checkpoints/ep000012"),
        &b.join("checkpoints/ep000012"),
    );
}

/// A second SIGINT while the run finishes its episode exits at once with status 131,
/// writing nothing more: the periodic checkpoint before it stays, and `--resume` from it is
/// exact.
#[test]
fn a_second_sigint_exits_at_once_keeping_the_previous_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    // Episodes of 3000 slots, a checkpoint after each.
    let sets: Vec<&str> = SLOW[1..]
        .iter()
        .copied()
        .chain(["scenario.slots=3000", "train.checkpoint_every=1"])
        .collect();
    let a = tmp.path().join("a");
    // Tries again only when the first SIGINT lands before episode 2 has begun (the process
    // descheduled between its checkpoint and the next episode): then it stops at once,
    // correctly, with 130 and the checkpoint of episode 1, and there is nothing to finish.
    let mut attempt = 0;
    let (b, child, lines) = loop {
        attempt += 1;
        let b = tmp.path().join(format!("b{attempt}"));
        let mut child = spawn(&train(&sets, 2, &b, &[]));
        let lines = stderr_lines(&mut child);
        // Episode 1 written and checkpointed: episode 2 has begun.
        wait_for(&mut child, "the first checkpoint", || {
            std::fs::read_to_string(b.join("checkpoints/LATEST")).is_ok_and(|l| l == "ep000001")
        });
        send("INT", &child);
        // The run says it is finishing episode 2.
        let mut seen = Vec::new();
        let notice = loop {
            match lines.recv_timeout(Duration::from_secs(120)) {
                Ok(line) if line.starts_with("mahdrl: SIGINT received: finishing episode ") => {
                    break Some(line)
                }
                Ok(line) => seen.push(line),
                Err(mpsc::RecvTimeoutError::Disconnected) => break None,
                Err(mpsc::RecvTimeoutError::Timeout) => panic!("no notice in 120 s: {seen:?}"),
            }
        };
        match notice {
            Some(line) => {
                assert!(
                    line.starts_with("mahdrl: SIGINT received: finishing episode 2 (slot ")
                        && line.ends_with(
                            " of 3000), then saving a checkpoint; Ctrl-C again exits at once"
                        ),
                    "{line}"
                );
                break (b, child, lines);
            }
            None => {
                let (code, e) = finish(child, lines);
                assert_eq!(code, Some(130), "no notice after SIGINT: {seen:?} {e}");
                assert!(attempt < 5, "SIGINT never caught episode 2: {seen:?}");
            }
        }
    };
    send("INT", &child);
    let (code, e) = finish(child, lines);
    assert_eq!(code, Some(131), "{e}");
    assert!(!e.contains("interrupted by"), "{e}");
    assert_eq!(data_rows(&b.join("train.csv")), 1);
    assert_eq!(read(&b.join("checkpoints/LATEST")), "ep000001");
    assert_eq!(state(&b.join("checkpoints/ep000001"))["episodes_done"], 1);

    let e = ok(&train(&sets, 2, &b, &["--resume"]));
    assert!(e.contains("resuming after episode 1 of 2"), "{e}");
    ok(&train(&sets, 2, &a, &[]));
    assert_eq!(
        without_elapsed(&b.join("train.csv")),
        without_elapsed(&a.join("train.csv"))
    );
    assert_same_checkpoint(
        &a.join("checkpoints/ep000002"),
        &b.join("checkpoints/ep000002"),
    );
}

/// `simulate` and `eval` stop on a signal with status 130 and a message, leaving no output
/// file under its final name.
#[test]
fn a_signal_stops_simulate_and_eval_leaving_only_partial_files() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("no-runs");
    std::fs::create_dir_all(&empty).unwrap();
    let sets = ["scenario.slots=50"];
    for (cmd, signal) in [("simulate", "TERM"), ("eval", "INT"), ("simulate", "USR1")] {
        let out = tmp.path().join(format!("{cmd}-{signal}"));
        let (o, c) = (p(&out), p(&empty));
        let extra: Vec<&str> = match cmd {
            "simulate" => vec!["--policy", "random", "--episodes", "100000", "--out", &o],
            _ => vec![
                "--checkpoint",
                &c,
                "--schemes",
                "greedy,random",
                "--episodes",
                "100000",
                "--out",
                &o,
            ],
        };
        let mut child = spawn(&args(cmd, &sets, &extra));
        let lines = stderr_lines(&mut child);
        wait_for(&mut child, "episodes.csv.partial", || {
            out.join("episodes.csv.partial").exists()
        });
        send(signal, &child);
        let (code, e) = finish(child, lines);
        assert_eq!(code, Some(130), "{cmd}: {e}");
        assert_eq!(
            e.trim_end(),
            format!(
                "interrupted by SIG{signal}: stopped; {o} holds only .partial files of this run; run the command again"
            ),
            "{cmd}"
        );
        let mut finals: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|f| !f.ends_with(".partial") && f != "config.toml")
            .collect();
        finals.sort();
        assert!(finals.is_empty(), "{cmd}: final files left: {finals:?}");
    }
}

/// The DQN stabilisers, the masked target (its replay stores next_valid), the tier-1 warm-up,
/// the temperature floor and the constraint weights' dual ascent resume exactly:
/// an interrupted run continued with --resume equals the uninterrupted one.
#[test]
fn a_run_with_every_dqn_stabiliser_resumes_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = slow_with(&[
        "train.checkpoint_every=1000",
        "dqn.huber_delta=1.0",
        "dqn.grad_clip_norm=10.0",
        "dqn.double=true",
        "dqn.target_actions=\"known_inodes\"",
        "dqn.next_obs=\"next_subslot\"",
        // warm-up over episodes 1, 2 and half of 3 (200-slot episodes): the resumed
        // run continues it from its own slot count
        "train.random_steps=500",
        "sac.alpha_min=0.5",
        "reward.cmin_penalty=1",
        "reward.cmin_dual_lr=2",
        "reward.reserve_penalty=3",
        "reward.reserve_dual_lr=0.5",
    ]);
    let n = 12;
    let a = tmp.path().join("a");
    ok(&train(&sets, n, &a, &[]));
    let want = without_elapsed(&a.join("train.csv"));
    // The weights move, so the resumed run must restore them, not restart from the config's.
    let (h, rows) = csv(&a.join("train.csv"));
    for name in ["xi_cmin", "xi_res"] {
        let xs: Vec<&str> = rows.iter().map(|r| r[col(&h, name)].as_str()).collect();
        assert!(xs.windows(2).any(|w| w[0] != w[1]), "{name} fixed: {xs:?}");
    }
    let b = tmp.path().join("b");
    stop_after_rows(&train(&sets, n, &b, &[]), &b, 2, "INT", n);
    ok(&train(&sets, n, &b, &["--resume"]));
    assert_eq!(without_elapsed(&b.join("train.csv")), want);
    let last = format!("checkpoints/ep{n:06}");
    assert_same_checkpoint(&a.join(&last), &b.join(&last));
}

// ---------------------------------------------------------------- checksums

/// state.json records the SHA-256 of every other file of the checkpoint; a flipped bit in
/// a weight file is refused by `eval` and `--resume`, one in a replay memory by `--resume`;
/// an edited `episodes_done` and a train.csv missing rows are refused, naming the file.
#[test]
fn checkpoint_files_are_checksummed_and_damage_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    ok(&train(TINY, 2, &run, &[]));
    let ck = run.join("checkpoints/ep000002");
    let st = state(&ck);
    let sums: BTreeMap<String, String> = st["sha256"]
        .as_object()
        .expect("sha256 object")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap().to_string()))
        .collect();
    let mut files: Vec<String> = std::fs::read_dir(&ck)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|f| f != "state.json")
        .collect();
    files.sort();
    // 2 UAVs × (tier-1, DQN) × (weights, replay) + config.toml.
    assert_eq!(files.len(), 9, "{files:?}");
    assert_eq!(sums.keys().cloned().collect::<Vec<_>>(), files);
    for (f, sum) in &sums {
        assert_eq!(sum, &sha256_hex(&bytes(&ck.join(f))), "{f}");
    }
    // The SHA-256 of the empty string, as a check of the hex encoding used here.
    assert_eq!(
        sha256_hex(b""),
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    );

    let eval_out = tmp.path().join("e");
    let eval = || {
        let (c, o) = (p(&run), p(&eval_out));
        args(
            "eval",
            TINY,
            &["--checkpoint", &c, "--episodes", "1", "--out", &o],
        )
    };
    let resume = || train(TINY, 2, &run, &["--resume"]);
    ok(&eval());

    // A flipped bit in a weight file.
    let weights = ck.join("uav2_tier1.safetensors");
    let good = bytes(&weights);
    flip_last_byte(&weights);
    let damaged = format!(
        "error: {}: damaged: its SHA-256 is {}, state.json records {}",
        p(&weights),
        sha256_hex(&bytes(&weights)),
        sums["uav2_tier1.safetensors"]
    );
    let _ = std::fs::remove_dir_all(&eval_out);
    assert_eq!(fails(&eval()), damaged);
    assert!(!eval_out.join("eval.csv").exists());
    let err = fails(&resume());
    assert!(err.contains(&damaged["error: ".len()..]), "{err}");
    std::fs::write(&weights, &good).unwrap();

    // A flipped bit in a replay memory: eval does not read it, --resume does.
    let replay = ck.join("uav1_dqn_replay.safetensors");
    let good = bytes(&replay);
    flip_last_byte(&replay);
    let err = fails(&resume());
    assert!(err.contains(&format!("{}: damaged", p(&replay))), "{err}");
    ok(&eval());
    std::fs::write(&replay, &good).unwrap();

    // Hand-edited episodes_done.
    let state_path = ck.join("state.json");
    let good_state = read(&state_path);
    for (done, why) in [
        (99, "episodes_done 99 exceeds the run's 2 episodes"),
        (1, "episodes_done 1 does not match the folder name ep000002"),
    ] {
        let edited = good_state.replace(
            "\"episodes_done\": 2",
            &format!("\"episodes_done\": {done}"),
        );
        assert_ne!(edited, good_state);
        std::fs::write(&state_path, edited).unwrap();
        let want = format!("{}: {why}", p(&state_path));
        let err = fails(&eval());
        assert_eq!(err, format!("error: {want}"));
        let err = fails(&resume());
        assert!(err.contains(&want), "{err}");
    }
    std::fs::write(&state_path, &good_state).unwrap();

    // train.csv without the row of episode 2, which the checkpoint covers.
    let csv_path = run.join("train.csv");
    let good_csv = read(&csv_path);
    let cut: String = good_csv.lines().take(2).map(|l| format!("{l}\n")).collect();
    std::fs::write(&csv_path, &cut).unwrap();
    let err = fails(&resume());
    assert_eq!(
        err,
        format!(
            "error: {}: holds the rows of episodes 1..1 only, but checkpoint {} is after episode 2; refusing to resume",
            p(&csv_path),
            p(&ck)
        )
    );
    assert_eq!(read(&csv_path), cut);
    std::fs::write(&csv_path, &good_csv).unwrap();
    let e = ok(&resume());
    assert!(e.contains("already complete (2 episodes)"), "{e}");

    // A checkpoint of an older mahdrl (no checksums) is used with a note, not refused.
    let mut old: serde_json::Value = serde_json::from_str(&read(&state_path)).unwrap();
    old.as_object_mut().unwrap().remove("sha256");
    std::fs::write(&state_path, serde_json::to_string_pretty(&old).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&eval_out);
    let e = ok(&eval());
    let note = format!(
        "note: {}: no `sha256` checksums (written by an older mahdrl); the checkpoint files are not verified",
        p(&state_path)
    );
    assert!(e.contains(&note), "{e}");
    assert!(eval_out.join("eval.csv").exists());
}

/// A run's config.toml that lacks a key (as one written before the key existed) is not
/// resumed with that key's default, which need not be what the run was trained with:
/// `--resume` is refused, naming the file and every missing key, and nothing is touched. So
/// is a stored configuration that differs from the one given. With the keys put back, the
/// run resumes and ends as the uninterrupted run.
#[test]
fn resume_refuses_a_config_toml_that_lacks_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = slow_with(&["train.checkpoint_every=1"]);
    let n = 12;
    let a = tmp.path().join("a");
    ok(&train(&sets, n, &a, &[]));
    let run = tmp.path().join("run");
    stop_after_rows(&train(&sets, n, &run, &[]), &run, 2, "USR1", n);
    // The checkpoint's config.toml is what --resume compares; its SHA-256 in state.json is
    // rewritten, as an older mahdrl would have written it.
    let ckpt = run
        .join("checkpoints")
        .join(read(&run.join("checkpoints/LATEST")));
    let stored = ckpt.join("config.toml");
    let full = read(&stored);
    let lacking: String = full
        .lines()
        .filter(|l| !l.starts_with("potential_form =") && !l.starts_with("shield_stages ="))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(lacking.lines().count() + 2, full.lines().count());
    let write_config = |text: &str| {
        std::fs::write(&stored, text).unwrap();
        let mut st = state(&ckpt);
        st["sha256"]["config.toml"] = sha256_hex(text.as_bytes()).into();
        std::fs::write(ckpt.join("state.json"), st.to_string()).unwrap();
    };
    write_config(&lacking);
    let before = bytes(&run.join("train.csv"));
    let err = fails(&train(&sets, n, &run, &["--resume"]));
    assert!(
        err.starts_with(&format!(
            "error: {}: lacks reward.potential_form, schemes.shield_stages (written by an older mahdrl",
            p(&stored)
        )),
        "{err}"
    );
    assert_eq!(bytes(&run.join("train.csv")), before);

    write_config(&full);
    let mut other = sets.clone();
    other.push("reward.potential_weight=7");
    let err = fails(&train(&other, n, &run, &["--resume"]));
    assert!(
        err.contains("the configuration differs from the one the run was started with (reward.potential_weight)"),
        "{err}"
    );
    assert_eq!(bytes(&run.join("train.csv")), before);
    ok(&train(&sets, n, &run, &["--resume"]));
    assert_eq!(
        without_elapsed(&run.join("train.csv")),
        without_elapsed(&a.join("train.csv"))
    );
}
