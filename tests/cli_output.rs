//! End-to-end tests of the output folders of `simulate`, `eval` and `train`: nothing gets
//! its final name before every file is written and synced (a write error injected through
//! the output layer, and a full tmpfs where it can be mounted), occupied folders refused
//! unless `--force`, which deletes the old run's files, the same files for any `--threads`,
//! episodes handed out in order, the `--threads`/`--force` help of each command, and the
//! `sac.ddpg_noise_std` line of `train`'s config.toml.

use mahdrl::config::Config;
use mahdrl::env::Env;
use mahdrl::schemes::heuristics::RandomPolicy;
use mahdrl::schemes::{episode_seed, play_episodes, run_episode, EvalController};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// configs/example.toml (2 UAVs, 4 WNs) with 10 slots; small networks for `train`.
const TINY: [&str; 9] = [
    "scenario.slots=10",
    "sac.hidden=[16,16]",
    "dqn.hidden=[16,16]",
    "sac.batch=8",
    "dqn.batch=8",
    "sac.buffer=500",
    "dqn.buffer=500",
    "train.checkpoint_every=1",
    "schemes.phase_split_grid=[4,8]",
];
const SIM_FILES: [&str; 6] = [
    "config.toml",
    "episodes.csv",
    "slots.csv",
    "wn_trace.csv",
    "uav_trace.csv",
    "schedule.csv",
];
const BUDGET_VAR: &str = "MAHDRL_FAIL_WRITES_AFTER_BYTES";

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/example.toml")
}

fn p(path: &Path) -> String {
    path.to_str().unwrap().to_string()
}

/// `[--threads N before] CMD --config example.toml --set TINY… EXTRA…`, with `env` set.
fn run(cmd: &str, extra: &[&str], env: &[(&str, String)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mahdrl"));
    c.arg(cmd).arg("--config").arg(example());
    for s in TINY {
        c.args(["--set", s]);
    }
    c.args(extra).stdin(Stdio::null()).env_remove(BUDGET_VAR);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run mahdrl")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(cmd: &str, extra: &[&str]) -> String {
    let o = run(cmd, extra, &[]);
    assert!(o.status.success(), "{cmd} {extra:?}: {}", stderr(&o));
    stderr(&o)
}

/// Asserts failure with exactly one line on stderr, an `error:` line; returns it.
fn fails_with(cmd: &str, extra: &[&str], env: &[(&str, String)]) -> String {
    let o = run(cmd, extra, env);
    let e = stderr(&o);
    assert!(
        !o.status.success(),
        "{cmd} {extra:?} should fail; stderr: {e}"
    );
    assert!(!e.contains("panicked"), "panic: {e}");
    let lines: Vec<&str> = e.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected: {e:?}");
    assert!(lines[0].starts_with("error: "), "{e:?}");
    lines[0].to_string()
}

fn fails(cmd: &str, extra: &[&str]) -> String {
    fails_with(cmd, extra, &[])
}

/// Names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// (name, bytes) of every file in `dir`.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    names(dir)
        .into_iter()
        .filter(|n| dir.join(n).is_file())
        .map(|n| {
            let b = std::fs::read(dir.join(&n)).unwrap();
            (n, b)
        })
        .collect()
}

fn total_bytes(dir: &Path) -> u64 {
    contents(dir).iter().map(|(_, b)| b.len() as u64).sum()
}

fn data_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .count()
}

fn simulate(out: &Path, extra: &[&str]) -> Vec<String> {
    let o = p(out);
    let mut a = vec!["--policy", "random", "--out", o.as_str()];
    a.extend(extra);
    a.iter().map(|s| s.to_string()).collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Asserts that every entry of `dir` is a `.partial` file and that `want` are all there.
fn only_partial_files(dir: &Path, want: &[&str]) {
    let got = names(dir);
    for n in &got {
        assert!(n.ends_with(".partial"), "{n} has its final name: {got:?}");
    }
    for w in want {
        assert!(
            got.contains(&format!("{w}.partial")),
            "{w}.partial missing: {got:?}"
        );
    }
}

// ------------------------------------------------------------------ write errors

/// The output layer writes S bytes in all for this run (the sum of the file sizes); with a
/// budget of S − 1 the very last write fails, after every other file is complete. Nothing
/// may have its final name then, `config.toml` included.
#[test]
fn a_write_error_at_the_end_leaves_only_partial_files() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good");
    ok("simulate", &strs(&simulate(&good, &["--episodes", "3"])));
    let s = total_bytes(&good);
    for (name, budget) in [("end", s - 1), ("middle", s / 2), ("start", 10)] {
        let out = tmp.path().join(name);
        let err = fails_with(
            "simulate",
            &strs(&simulate(&out, &["--episodes", "3"])),
            &[(BUDGET_VAR, budget.to_string())],
        );
        assert!(
            err.contains("no space left on device") && err.contains(".partial"),
            "{name}: {err}"
        );
        // The five CSV files are created before the first episode is written.
        let want: &[&str] = if name == "start" { &[] } else { &SIM_FILES };
        only_partial_files(&out, want);
    }
    // With exactly S bytes the run completes, with the same files.
    let exact = tmp.path().join("exact");
    let o = run(
        "simulate",
        &strs(&simulate(&exact, &["--episodes", "3"])),
        &[(BUDGET_VAR, s.to_string())],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(contents(&exact), contents(&good));

    // eval: eval.csv and config.toml are renamed with the rest, after all are synced.
    let good = tmp.path().join("eval_good");
    let ck = p(tmp.path());
    let eval = |out: &Path| {
        vec![
            "--checkpoint".to_string(),
            ck.clone(),
            "--schemes".into(),
            "greedy,random".into(),
            "--episodes".into(),
            "2".into(),
            "--out".into(),
            p(out),
        ]
    };
    ok("eval", &strs(&eval(&good)));
    let s = total_bytes(&good);
    let out = tmp.path().join("eval_end");
    let err = fails_with(
        "eval",
        &strs(&eval(&out)),
        &[(BUDGET_VAR, (s - 1).to_string())],
    );
    assert!(err.contains("no space left on device"), "{err}");
    let mut want = SIM_FILES.to_vec();
    want.push("eval.csv");
    only_partial_files(&out, &want);
}

/// Unmounts on drop.
struct Mount(PathBuf);

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// A real full disk: a 64 KiB tmpfs, where this user may mount one (skipped otherwise).
#[test]
fn a_full_tmpfs_leaves_only_partial_files() {
    let tmp = tempfile::tempdir().unwrap();
    let mnt = tmp.path().join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&mnt)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("skipped: cannot mount a tmpfs here (needs root)");
        return;
    }
    let _mount = Mount(mnt.clone());
    // ≈ 7 KB an episode: 30 episodes need ≈ 220 KB.
    let out = mnt.join("out");
    let err = fails("simulate", &strs(&simulate(&out, &["--episodes", "30"])));
    assert!(err.contains("No space left on device"), "{err}");
    only_partial_files(&out, &SIM_FILES);
}

// ------------------------------------------------------------------ occupied folders

#[test]
fn simulate_into_a_folder_holding_a_run_needs_force_which_deletes_its_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = p(&out);
    ok("simulate", &strs(&simulate(&out, &["--episodes", "3"])));
    let before = contents(&out);

    // A second run is refused and changes nothing.
    let err = fails("simulate", &strs(&simulate(&out, &["--episodes", "1"])));
    assert_eq!(
        err,
        format!("error: {o}: already holds the files of another run (config.toml, episodes.csv, slots.csv, wn_trace.csv and 2 more); pass --force to replace them or choose another --out")
    );
    assert_eq!(contents(&out), before);

    // Leftovers of other commands and of an interrupted run, and a file of the user's.
    for f in [
        "eval.csv",
        "phase_split.csv",
        "train.csv",
        "episodes.csv.partial",
    ] {
        std::fs::write(out.join(f), "old\n").unwrap();
    }
    std::fs::create_dir_all(out.join("checkpoints/ep000001")).unwrap();
    std::fs::write(out.join("notes.txt"), "mine\n").unwrap();
    ok(
        "simulate",
        &strs(&simulate(&out, &["--episodes", "1", "--force"])),
    );
    let mut want: Vec<String> = SIM_FILES.iter().map(|s| s.to_string()).collect();
    want.push("notes.txt".into());
    want.sort();
    assert_eq!(names(&out), want, "old files left beside the new run");
    assert_eq!(data_rows(&out.join("episodes.csv")), 1);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine\n"
    );

    // A folder with files of no run is fine without --force.
    let mine = tmp.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "mine\n").unwrap();
    ok("simulate", &strs(&simulate(&mine, &["--episodes", "1"])));
    assert_eq!(names(&mine).len(), 7);
}

/// A forced re-run that fails leaves only its `.partial` files: the old complete-looking
/// CSVs are gone and no `config.toml` describes files that were not written.
#[test]
fn a_failed_forced_rerun_leaves_no_old_results_and_no_config() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    ok("simulate", &strs(&simulate(&out, &["--episodes", "3"])));
    let err = fails_with(
        "simulate",
        &strs(&simulate(&out, &["--episodes", "3", "--force"])),
        &[(BUDGET_VAR, "5000".into())],
    );
    assert!(err.contains("no space left on device"), "{err}");
    only_partial_files(&out, &SIM_FILES);
}

/// A forced re-run killed (SIGKILL) in the middle leaves only `.partial` files: no old
/// results and no `config.toml`.
#[test]
fn a_killed_forced_rerun_leaves_only_partial_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    ok("simulate", &strs(&simulate(&out, &["--episodes", "2"])));
    let o = p(&out);
    let mut child = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args(["simulate", "--config"])
        .arg(example())
        .args(["--set", "scenario.slots=300", "--policy", "greedy"])
        .args(["--episodes", "100000", "--force", "--out", &o])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .env_remove(BUDGET_VAR)
        .spawn()
        .unwrap();
    // Rows reach the files as episodes finish: wait for more than a buffer's worth
    // (the old uav_trace.csv is gone once the new .partial exists).
    let partial = out.join("uav_trace.csv.partial");
    while std::fs::metadata(&partial).map_or(0, |m| m.len()) < 64 * 1024 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "simulate ended before it was killed"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    only_partial_files(&out, &SIM_FILES);
}

#[test]
fn eval_into_an_occupied_folder_needs_force_and_never_deletes_its_own_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let train = tmp.path().join("train");
    let t = p(&train);
    ok("train", &["--episodes", "1", "--out", &t]);
    let sim = tmp.path().join("sim");
    let s = p(&sim);
    ok("simulate", &strs(&simulate(&sim, &["--episodes", "2"])));
    let eval = |out: &str, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["--checkpoint", &t, "--episodes", "2", "--out", out]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let err = fails("eval", &strs(&eval(&s, &[])));
    assert!(
        err.contains(&format!("{s}: already holds the files of another run"))
            && err.contains("--force"),
        "{err}"
    );
    // Into the training run itself: refused with and without --force.
    let err = fails("eval", &strs(&eval(&t, &[])));
    assert!(err.contains("already holds"), "{err}");
    let err = fails("eval", &strs(&eval(&t, &["--force"])));
    assert_eq!(
        err,
        format!("error: {t}: --out is the training run being evaluated; --force would delete it, choose another --out")
    );
    assert!(train.join("checkpoints/LATEST").is_file());
    // --force replaces the simulate run: its rows are gone, eval's are there.
    ok("eval", &strs(&eval(&s, &["--force"])));
    let mut want: Vec<String> = SIM_FILES.iter().map(|s| s.to_string()).collect();
    want.push("eval.csv".into());
    want.sort();
    assert_eq!(names(&sim), want);
    // 3 schemes (mahdrl, greedy, random) × 2 episodes, the learned scheme first.
    let text = std::fs::read_to_string(sim.join("episodes.csv")).unwrap();
    let schemes: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| &l[..l.find(',').unwrap()])
        .collect();
    assert_eq!(
        schemes,
        ["mahdrl", "mahdrl", "greedy", "greedy", "random", "random"]
    );
}

#[test]
fn train_into_an_occupied_folder_needs_force_which_starts_afresh() {
    let tmp = tempfile::tempdir().unwrap();
    let run_dir = tmp.path().join("run");
    let r = p(&run_dir);
    ok("train", &["--episodes", "2", "--out", &r]);
    let err = fails("train", &["--episodes", "1", "--out", &r]);
    assert_eq!(
        err,
        format!("error: {r}: already holds a training run; pass --resume to continue it, --force to delete it and start again, or choose another --out")
    );
    let err = fails("train", &["--resume", "--force", "--out", &r]);
    assert_eq!(
        err,
        "error: --resume continues the run in --out and --force deletes it; pass one of them"
    );
    // --force: the old run (2 episodes) and a stale eval.csv are gone; 1 new episode.
    std::fs::write(run_dir.join("eval.csv"), "old\n").unwrap();
    ok("train", &["--episodes", "1", "--force", "--out", &r]);
    assert_eq!(data_rows(&run_dir.join("train.csv")), 1);
    // best/ and validate.csv: the validation after the last episode (train.validate_every)
    assert_eq!(
        names(&run_dir),
        [
            "best",
            "checkpoints",
            "config.toml",
            "train.csv",
            "validate.csv"
        ]
    );
    assert_eq!(
        names(&run_dir.join("checkpoints")),
        ["LATEST", "ep000001"],
        "only the new run's checkpoint"
    );

    // A simulate folder is refused too, naming its files.
    let sim = tmp.path().join("sim");
    let s = p(&sim);
    ok("simulate", &strs(&simulate(&sim, &["--episodes", "1"])));
    let err = fails("train", &["--episodes", "1", "--out", &s]);
    assert!(
        err.contains(&format!(
            "{s}: already holds the files of another run (config.toml, episodes.csv"
        )) && err.contains("--force"),
        "{err}"
    );

    // `--scheme all` refuses before training anything: team/ is occupied.
    let all = tmp.path().join("all");
    std::fs::create_dir_all(all.join("team")).unwrap();
    std::fs::write(all.join("team/episodes.csv"), "old\n").unwrap();
    let a = p(&all);
    let err = fails(
        "train",
        &["--scheme", "all", "--episodes", "1", "--out", &a],
    );
    assert!(err.contains(&format!("{a}/team: already holds")), "{err}");
    assert_eq!(names(&all), ["team"], "nothing trained before the refusal");
}

// ------------------------------------------------------------------ threads

#[test]
fn simulate_and_eval_files_are_the_same_for_1_2_and_3_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let mut sims = Vec::new();
    for n in ["1", "2", "3"] {
        let out = tmp.path().join(format!("sim{n}"));
        ok(
            "simulate",
            &strs(&simulate(&out, &["--episodes", "7", "--threads", n])),
        );
        sims.push(contents(&out));
    }
    assert_eq!(sims[0].len(), 6);
    assert!(sims[0] == sims[1] && sims[0] == sims[2], "simulate differs");

    let train = tmp.path().join("train");
    let t = p(&train);
    ok("train", &["--episodes", "1", "--out", &t]);
    let mut evals = Vec::new();
    for n in ["1", "3"] {
        let out = p(&tmp.path().join(format!("eval{n}")));
        ok(
            "eval",
            &[
                "--checkpoint",
                &t,
                "--episodes",
                "5",
                "--threads",
                n,
                "--out",
                &out,
            ],
        );
        evals.push(contents(Path::new(&out)));
    }
    assert_eq!(evals[0].len(), 7);
    assert!(evals[0] == evals[1], "eval differs between 1 and 3 threads");
}

/// `play_episodes` hands the episodes over in episode order, each with its own summary,
/// whatever order the workers finish in: what the progress bar and the files show.
#[test]
fn played_episodes_arrive_in_order_with_their_own_values() {
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build_global();
    let sets: Vec<String> = TINY.iter().map(|s| s.to_string()).collect();
    let cfg = Config::load(Some(example().as_path()), &sets).unwrap();
    let make = || -> anyhow::Result<Box<dyn EvalController>> { Ok(Box::new(RandomPolicy::new())) };
    let mut seen = Vec::new();
    let summaries = play_episodes(&cfg, make, "random", 12, 40, false, |p| {
        seen.push((p.episode, p.seed, p.summary.c_total));
        Ok(())
    })
    .unwrap();
    let mut want = Vec::new();
    let mut env = Env::new(&cfg);
    for e in 1..=12 {
        let s = episode_seed(40, e);
        let sum = run_episode(&mut env, &mut RandomPolicy::new(), s, |_, _| {}).unwrap();
        want.push((e, s, sum.c_total));
    }
    assert_eq!(seen, want);
    let totals: Vec<f64> = summaries.iter().map(|s| s.c_total).collect();
    assert_eq!(totals, want.iter().map(|w| w.2).collect::<Vec<_>>());
}

// ------------------------------------------------------------------ help

fn help(cmd: &str) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .args([cmd, "--help"])
        .output()
        .unwrap();
    assert!(o.status.success());
    // Help wraps at the terminal's width; compare without line breaks.
    String::from_utf8(o.stdout)
        .unwrap()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn threads_and_force_help_says_what_each_command_does() {
    let sim = help("simulate");
    assert!(
        sim.contains(
            "--threads <N> Worker threads playing episodes in parallel, one environment each"
        ),
        "{sim}"
    );
    assert!(!sim.contains("per-UAV"), "{sim}");
    let eval = help("eval");
    assert!(
        eval.contains("--threads <N> Worker threads playing evaluation episodes in parallel"),
        "{eval}"
    );
    assert!(!eval.contains("per-UAV"), "{eval}");
    let train = help("train");
    assert!(
        train.contains("--threads <N> Worker threads for the per-UAV agent updates of each slot"),
        "{train}"
    );
    for (cmd, text) in [("simulate", &sim), ("eval", &eval)] {
        assert!(
            text.contains("--force Replace the files of another run in --out"),
            "{cmd}: {text}"
        );
    }
    assert!(
        train.contains("--force Delete the run (or another run's files) in --out first"),
        "{train}"
    );
}

/// `train`'s config.toml records `sac.ddpg_noise_std`, and the σ is what ddpg-dqn explores
/// with: σ = 0.3 plays other episodes than the default 0.1 from the same seed; a negative
/// σ is refused before anything is written.
#[test]
fn ddpg_noise_std_is_written_to_config_toml_and_changes_ddpg_training() {
    let dir = tempfile::tempdir().unwrap();
    let train = |name: &str, extra: &[&str]| -> (String, Vec<String>) {
        let out = dir.path().join(name);
        let mut args = vec!["--scheme", "ddpg-dqn", "--episodes", "2", "--seed", "4"];
        args.extend_from_slice(extra);
        let out_s = p(&out);
        args.extend(["--out", out_s.as_str()]);
        ok("train", &args);
        let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
        let csv = std::fs::read_to_string(out.join("train.csv")).unwrap();
        // scheme,episode,c_total,return_sac: the tier-1 return of each episode
        let returns = (csv.lines().skip(1))
            .map(|l| l.split(',').nth(3).unwrap().to_string())
            .collect();
        (config, returns)
    };
    let (config, default_returns) = train("default", &[]);
    assert!(config.contains("\nddpg_noise_std = 0.1\n"), "{config}");
    let (config, wider_returns) = train("wider", &["--set", "sac.ddpg_noise_std=0.3"]);
    assert!(config.contains("\nddpg_noise_std = 0.3\n"), "{config}");
    assert_eq!(default_returns.len(), 2);
    assert_ne!(default_returns, wider_returns);
    let refused = dir.path().join("refused");
    let line = fails(
        "train",
        &[
            "--scheme",
            "ddpg-dqn",
            "--set",
            "sac.ddpg_noise_std=-1",
            "--out",
            &p(&refused),
        ],
    );
    assert!(
        line.contains("sac.ddpg_noise_std = -1 must be finite and >= 0 (0: no exploration noise)"),
        "{line}"
    );
    assert!(!refused.exists());
}
