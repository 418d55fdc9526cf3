//! `mahdrl sweep slurm --submit` against a real Slurm (the single-node cluster of
//! `.ci/slurm-up.sh`): a tiny sweep's summary.csv equals the local run's, and an array task
//! stopped by SIGUSR1 (`scancel --signal=USR1 --batch`), then by SIGTERM to every process
//! of the job (`scancel --signal=TERM --full`), checkpoints, requeues itself and resumes each
//! time. Without `sbatch` on PATH the test says so and passes, unless
//! `MAHDRL_REQUIRE_SLURM=1` (CI), where it fails.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mahdrl"))
}

fn p(path: &Path) -> String {
    path.to_str().unwrap().to_string()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn sweep(args: &[&str]) -> Output {
    bin().arg("sweep").args(args).output().expect("run mahdrl")
}

fn slurm_present() -> bool {
    Command::new("sbatch")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// An experiment over configs/example.toml with 200-slot episodes and 32-unit networks.
fn experiment(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/example.toml");
    let text = format!(
        r#"config = "{}"
set = ["scenario.slots=200", "scenario.area_m=[30.0,30.0]", "sac.hidden=[32,32]", "dqn.hidden=[32,32]", "sac.batch=16", "dqn.batch=16", "sac.buffer=500", "dqn.buffer=500", "train.checkpoint_every=1"]
{body}"#,
        example.display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The recorded `array`/`merge` job id of a sweep folder.
fn job(dir: &Path, kind: &str) -> String {
    let text = std::fs::read_to_string(dir.join("slurm/jobs.txt")).unwrap();
    text.lines()
        .rev()
        .find_map(|l| l.strip_prefix(&format!("{kind} ")))
        .unwrap_or_else(|| panic!("no {kind} job in {text}"))
        .to_string()
}

/// Every log of a sweep folder, for a failure message.
fn logs(dir: &Path) -> String {
    let mut out = String::new();
    for sub in ["slurm/logs", "tasks"] {
        let mut stack = vec![dir.join(sub)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let path = e.path();
                if path.is_dir() && !path.ends_with("checkpoints") {
                    stack.push(path);
                } else if path.extension().is_some_and(|x| x == "out" || x == "txt") {
                    out.push_str(&format!(
                        "--- {}\n{}\n",
                        path.display(),
                        std::fs::read_to_string(&path).unwrap_or_default()
                    ));
                }
            }
        }
    }
    out
}

/// Waits (at most `limit`) until squeue reports job `id` COMPLETED; panics on a failed end.
fn wait_completed(id: &str, dir: &Path, limit: Duration) {
    let t0 = Instant::now();
    loop {
        let o = Command::new("squeue")
            .args(["-h", "-t", "all", "-o", "%T", "-j", id])
            .output()
            .expect("squeue");
        let state = String::from_utf8_lossy(&o.stdout).trim().to_string();
        match state.as_str() {
            "COMPLETED" => return,
            "FAILED" | "CANCELLED" | "TIMEOUT" | "NODE_FAIL" | "OUT_OF_MEMORY" => {
                panic!("job {id} ended {state}\n{}", logs(dir))
            }
            _ => {}
        }
        assert!(
            t0.elapsed() < limit,
            "job {id} not COMPLETED after {limit:?} (state `{state}`)\n{}",
            logs(dir)
        );
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// summary.csv without the wall-time metrics, which differ between runs.
fn numbers(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("summary.csv"))
        .unwrap()
        .lines()
        .filter(|l| !l.contains(",train_s,") && !l.contains(",eval_s,"))
        .map(String::from)
        .collect()
}

fn episodes_of(train_csv: &Path) -> Vec<usize> {
    std::fs::read_to_string(train_csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn sweep_on_a_real_slurm_matches_local_and_requeues() {
    if !slurm_present() {
        if std::env::var("MAHDRL_REQUIRE_SLURM").as_deref() == Ok("1") {
            panic!("MAHDRL_REQUIRE_SLURM=1 but sbatch is not on PATH");
        }
        eprintln!("skipping the Slurm test: sbatch is not on PATH (.ci/slurm-up.sh starts a local cluster; MAHDRL_REQUIRE_SLURM=1 makes this a failure)");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();

    // 1. A tiny sweep, locally and through Slurm: the same numbers.
    let exp = experiment(
        tmp.path(),
        "tiny.toml",
        r#"schemes = ["mahdrl", "greedy"]
seeds = [1, 2]
plot = "curves"
[[sweep]]
key = "wn.c_min"
values = [50.0, 100.0]
[budget.quick]
train_episodes = 4
eval_episodes = 2
"#,
    );
    let local = tmp.path().join("local");
    let cluster = tmp.path().join("cluster");
    ok(&sweep(&["plan", &p(&exp), "--out", &p(&local)]));
    ok(&sweep(&["plan", &p(&exp), "--out", &p(&cluster)]));
    let o = sweep(&[
        "slurm",
        &p(&cluster),
        "--submit",
        "--max-running",
        "2",
        "--time",
        "0:10:00",
    ]);
    ok(&o);
    let out = String::from_utf8_lossy(&o.stdout);
    let (array, merge) = (job(&cluster, "array"), job(&cluster, "merge"));
    assert!(
        out.contains(&format!(
            "submitted array job {array} and merge job {merge} (afterany:{array})"
        )),
        "{out}"
    );
    ok(&sweep(&["run", &p(&local), "--jobs", "2"]));
    ok(&sweep(&["merge", &p(&local)]));
    wait_completed(&merge, &cluster, Duration::from_secs(300));
    let merged = std::fs::read_to_string(cluster.join("slurm/logs/merge.out")).unwrap();
    assert!(merged.contains("merged 8 tasks"), "{merged}");
    assert_eq!(numbers(&cluster), numbers(&local));
    assert_eq!(numbers(&local).len(), 1 + 8 * 4);
    assert!(cluster.join("plot.png").is_file());
    let o = sweep(&["status", &p(&cluster)]);
    ok(&o);
    let st = String::from_utf8_lossy(&o.stdout);
    assert!(st.starts_with("8 tasks: 8 done,"), "{st}");
    assert!(
        st.contains("slurm COMPLETED: 8 (00000, 00001, 00002, 00003, 00004, 00005, 00006, 00007)"),
        "{st}"
    );
    // Nothing left to submit.
    let o = sweep(&["slurm", &p(&cluster), "--submit"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("every task is done; nothing to submit"));

    // 2. One long task, signalled while it trains: it checkpoints, requeues and resumes.
    // 2000-slot episodes (≈ 0.3 s each), so that the signals come while train still trains.
    let episodes = 60;
    let exp = experiment(
        tmp.path(),
        "long.toml",
        &format!(
            "schemes = [\"mahdrl\"]\nseeds = [1]\n[budget.quick]\ntrain_episodes = {episodes}\neval_episodes = 2\nset = [\"scenario.slots=2000\"]\n"
        ),
    );
    let dir = tmp.path().join("requeue");
    ok(&sweep(&["plan", &p(&exp), "--out", &p(&dir)]));
    ok(&sweep(&[
        "slurm",
        &p(&dir),
        "--submit",
        "--max-restarts",
        "3",
    ]));
    let array = job(&dir, "array");
    let train_csv = dir.join("tasks/00000/train/train.csv");
    let t0 = Instant::now();
    while std::fs::read_to_string(&train_csv).map_or(0, |s| s.lines().count()) < 3 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the task never trained\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = Command::new("scancel")
        .args(["--signal=USR1", "--batch", &format!("{array}_0")])
        .output()
        .unwrap();
    ok(&o);
    // 3. Once it resumed and trained on: SIGTERM to the whole job (`--full`). Under
    // proctrack/linuxproc it reaches the job's process group, i.e. the task and not its
    // train (own group), which the task stops with a SIGUSR1.
    let log_path = dir.join("tasks/00000/log.txt");
    let t0 = Instant::now();
    let resumed_at = loop {
        let log = std::fs::read_to_string(&log_path).unwrap_or_default();
        if let Some(at) = log.find("restart count 1") {
            break at;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the task never restarted\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let episodes_before = episodes_of(&train_csv).len();
    while episodes_of(&train_csv).len() < episodes_before + 2 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the restarted task never trained\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = Command::new("scancel")
        .args(["--signal=TERM", "--full", &format!("{array}_0")])
        .output()
        .unwrap();
    ok(&o);
    wait_completed(&job(&dir, "merge"), &dir, Duration::from_secs(300));
    let log = std::fs::read_to_string(&log_path).unwrap();
    let (first, second) = log.split_at(resumed_at);
    assert!(first.contains("task 00000 interrupted by SIGUSR1"), "{log}");
    assert!(first.contains("(restart 1 of at most 3)"), "{log}");
    assert!(
        second.contains("task 00000 interrupted by SIGTERM"),
        "{log}"
    );
    assert!(second.contains("(restart 2 of at most 3)"), "{log}");
    assert!(second.contains("restart count 2"), "{log}");
    assert_eq!(
        log.matches("resuming from checkpoint ep").count(),
        2,
        "{log}"
    );
    assert!(!log.contains("train exited with status 131"), "{log}");
    assert!(log.contains("requeueing Slurm job "), "{log}");
    assert_eq!(episodes_of(&train_csv), (1..=episodes).collect::<Vec<_>>());
    assert!(dir.join("tasks/00000/done.json").is_file());
    assert!(dir.join("summary.csv").is_file());
}
