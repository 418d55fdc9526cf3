//! End-to-end tests of `mahdrl sweep` on tiny networks: plan → run (one task stopped by a
//! signal mid-way, then resumed; finished tasks skipped) → status → merge (summary.csv,
//! stats.csv and improvement.csv checked against hand-computed values) → plot; refusals of
//! bad experiment files and of tasks whose configuration changed; the Slurm scripts; merge
//! over thousands of task folders.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mahdrl"))
}

fn example() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs/example.toml")
        .display()
        .to_string()
}

fn p(path: &Path) -> String {
    path.to_str().unwrap().to_string()
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run mahdrl")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(o),
        stderr(o)
    );
}

/// configs/example.toml (2 UAVs, 4 WNs) shrunk: 200-slot episodes with 32-unit networks
/// (≈ 0.03 s an episode), a checkpoint every episode.
const TINY_SETS: &str = r#"set = ["scenario.slots=200", "scenario.area_m=[30.0,30.0]", "sac.hidden=[32,32]", "dqn.hidden=[32,32]", "sac.batch=16", "dqn.batch=16", "sac.buffer=500", "dqn.buffer=500", "train.checkpoint_every=1"]"#;

/// 2 schemes × 2 seeds × 2 points (U = 1, W = 3 and U = 2, W = 4, zipped).
fn tiny_experiment(dir: &Path, episodes: usize) -> PathBuf {
    let path = dir.join("tiny.toml");
    let text = format!(
        r#"description = "tiny"
config = "{}"
schemes = ["mahdrl", "random-wdc"]
seeds = [1, 2]
{TINY_SETS}
plot = "curves"

[[sweep]]
zip = [{{ key = "scenario.uavs", values = [1, 2] }}, {{ key = "scenario.wns", values = [3, 4] }}]

[budget.quick]
train_episodes = {episodes}
eval_episodes = 2
"#,
        example()
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(String::from)
        .collect()
}

/// The episode column of a train.csv.
fn episodes_of(train_csv: &Path) -> Vec<usize> {
    lines(train_csv)
        .iter()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

fn close(got: f64, want: f64) -> bool {
    (got - want).abs() <= 1e-9 * want.abs().max(1.0)
}

/// Rows of a CSV as maps from column to value.
fn table(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            h.iter()
                .cloned()
                .zip(rec.iter().map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn tiny_sweep_plan_run_interrupt_resume_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let episodes = 40;
    let exp = tiny_experiment(tmp.path(), episodes);
    let dir = tmp.path().join("sweep");

    // plan: 8 tasks, the manifest's columns and rows, a config per task.
    let o = run(&["sweep", "plan", &p(&exp), "--out", &p(&dir)]);
    ok(&o);
    let out = stdout(&o);
    assert!(
        out.contains("8 tasks (2 sweep point(s) × 2 scheme(s) × 2 seed(s)), budget quick: 40 training and 2 evaluation episodes each"),
        "{out}"
    );
    assert!(out.contains("estimated training cost:"), "{out}");
    assert!(out.contains("FLOP model of agents::flops"), "{out}");
    let manifest = lines(&dir.join("manifest.csv"));
    assert_eq!(
        manifest[0],
        "index,id,scheme,seed,scenario.uavs,scenario.wns,hash"
    );
    assert_eq!(manifest.len(), 9);
    let expected = [
        "0,00000,mahdrl,1,1,3,",
        "1,00001,mahdrl,2,1,3,",
        "2,00002,random-wdc,1,1,3,",
        "3,00003,random-wdc,2,1,3,",
        "4,00004,mahdrl,1,2,4,",
        "5,00005,mahdrl,2,2,4,",
        "6,00006,random-wdc,1,2,4,",
        "7,00007,random-wdc,2,2,4,",
    ];
    for (row, want) in manifest[1..].iter().zip(expected) {
        assert!(row.starts_with(want), "{row} vs {want}");
        assert_eq!(row.len(), want.len() + 64, "{row}: a sha256 hash");
    }
    let cfg = std::fs::read_to_string(dir.join("tasks/00004/config.toml")).unwrap();
    assert!(cfg.contains("uavs = 2") && cfg.contains("wns = 4"), "{cfg}");
    assert!(cfg.contains("slots = 200"), "{cfg}");

    // run, stopped by SIGTERM while task 00000 trains.
    let child = bin()
        .args(["sweep", "run", &p(&dir), "--jobs", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let train_csv = dir.join("tasks/00000/train/train.csv");
    let t0 = Instant::now();
    while std::fs::read_to_string(&train_csv).map_or(0, |s| s.lines().count()) < 3 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "task 00000 never trained"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let kill = Command::new("kill")
        .args(["-s", "TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("sweep: SIGTERM: stopping; 1 running task(s) checkpoint and stop"),
        "{err}"
    );
    assert!(err.contains("00000 interrupted"), "{err}");
    assert!(err.contains("`mahdrl sweep run"), "{err}");
    let stopped_at = episodes_of(&train_csv);
    assert!(
        !stopped_at.is_empty() && stopped_at.len() < episodes,
        "stopped after {} episodes",
        stopped_at.len()
    );
    assert!(!dir.join("tasks/00000/done.json").exists());
    let o = run(&["sweep", "status", &p(&dir)]);
    ok(&o);
    let st = stdout(&o);
    assert!(
        st.contains("8 tasks: 0 done, 0 running, 0 failed, 1 interrupted, 7 not started"),
        "{st}"
    );
    assert!(st.contains("interrupted: 00000\n"), "{st}");

    // run again: 00000 resumes from its checkpoint, every episode appears once; the global
    // --threads is the number of cores the jobs share.
    let o = run(&["--threads", "2", "sweep", "run", &p(&dir), "--jobs", "2"]);
    ok(&o);
    let err = stderr(&o);
    assert!(err.contains("2 at a time with --threads 1"), "{err}");
    let log = std::fs::read_to_string(dir.join("tasks/00000/log.txt")).unwrap();
    let ckpt = format!("resuming from checkpoint ep{:06}", stopped_at.len());
    assert!(log.contains(&ckpt), "{ckpt} not in\n{log}");
    assert!(log.contains("task 00000 interrupted by SIGTERM"), "{log}");
    assert_eq!(episodes_of(&train_csv), (1..=episodes).collect::<Vec<_>>());
    for id in ["00001", "00005", "00006"] {
        let t = dir.join("tasks").join(id);
        assert!(t.join("done.json").is_file(), "{id}");
        assert_eq!(
            episodes_of(&t.join("train/train.csv")),
            (1..=episodes).collect::<Vec<_>>()
        );
        let l = std::fs::read_to_string(t.join("log.txt")).unwrap();
        assert!(l.contains("training from scratch"), "{l}");
    }

    // a third run skips every task and starts nothing.
    let log_len = std::fs::metadata(dir.join("tasks/00003/log.txt"))
        .unwrap()
        .len();
    let o = run(&["sweep", "run", &p(&dir)]);
    ok(&o);
    assert!(
        stderr(&o).contains("sweep: 8 tasks, 8 done already (skipped), 0 to run"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::metadata(dir.join("tasks/00003/log.txt"))
            .unwrap()
            .len(),
        log_len
    );
    let o = run(&["sweep", "status", &p(&dir)]);
    assert!(stdout(&o)
        .starts_with("8 tasks: 8 done, 0 running, 0 failed, 0 interrupted, 0 not started\n"));

    // merge: summary.csv, one row per task and metric.
    let o = run(&["sweep", "merge", &p(&dir)]);
    ok(&o);
    let summary = table(&dir.join("summary.csv"));
    assert_eq!(
        lines(&dir.join("summary.csv"))[0],
        "id,scheme,seed,scenario.uavs,scenario.wns,metric,value"
    );
    assert_eq!(summary.len(), 8 * 6);
    let metrics: Vec<&str> = summary[..6].iter().map(|r| r["metric"].as_str()).collect();
    assert_eq!(
        metrics,
        [
            "c_total_mean",
            "wn_cmin_met_mean",
            "uav_battery_ok_rate",
            "safety_violations_mean",
            "train_s",
            "eval_s"
        ]
    );
    // Each task's c_total_mean is its eval.csv's.
    for r in summary.iter().filter(|r| r["metric"] == "c_total_mean") {
        let eval = table(&dir.join("tasks").join(&r["id"]).join("eval/eval.csv"));
        assert_eq!(eval.len(), 1);
        assert_eq!(eval[0]["scheme"], r["scheme"]);
        assert_eq!(eval[0]["c_total_mean"], r["value"]);
    }
    let value = |id: &str, metric: &str| -> f64 {
        summary
            .iter()
            .find(|r| r["id"] == id && r["metric"] == metric)
            .unwrap()["value"]
            .parse()
            .unwrap()
    };
    // stats.csv: mahdrl at U = 2 over seeds 1, 2 (tasks 00004, 00005): mean (a + b)/2,
    // std |a − b|/√2, t interval t₀.₉₇₅(1)·std/√2 = 12.706204736174707·|a − b|/2
    // (t₀.₉₇₅(1) = tan(0.475π)); IQM of 2 values = their mean (⌊2/4⌋ = 0 cut).
    let stats = table(&dir.join("stats.csv"));
    assert_eq!(
        lines(&dir.join("stats.csv"))[0],
        "scenario.uavs,scenario.wns,scheme,metric,n,mean,std,ci95_t,iqm,iqm_lo,iqm_hi,mean_lo,mean_hi,min,max"
    );
    assert_eq!(stats.len(), 2 * 2 * 6);
    let (a, b) = (
        value("00004", "c_total_mean"),
        value("00005", "c_total_mean"),
    );
    let row = stats
        .iter()
        .find(|r| {
            r["scenario.uavs"] == "2" && r["scheme"] == "mahdrl" && r["metric"] == "c_total_mean"
        })
        .unwrap();
    let f = |k: &str| -> f64 { row[k].parse().unwrap() };
    assert_eq!(row["n"], "2");
    assert!(close(f("mean"), (a + b) / 2.0), "{row:?}");
    assert!(close(f("std"), (a - b).abs() / 2f64.sqrt()), "{row:?}");
    assert!(
        close(f("ci95_t"), 12.706204736174707 * (a - b).abs() / 2.0),
        "{row:?}"
    );
    assert!(close(f("iqm"), (a + b) / 2.0));
    assert!(close(f("min"), a.min(b)) && close(f("max"), a.max(b)));
    assert!(f("mean_lo") >= a.min(b) && f("mean_hi") <= a.max(b));
    // improvement.csv: P(mahdrl > random-wdc) at U = 1 counted over the 2 × 2 pairs
    // (½ per tie), and P(X > Y) + P(Y > X) = 1.
    let imp = table(&dir.join("improvement.csv"));
    assert_eq!(
        lines(&dir.join("improvement.csv"))[0],
        "scenario.uavs,scenario.wns,metric,scheme_x,scheme_y,p_improve,lo,hi"
    );
    assert_eq!(imp.len(), 2 * 6 * 2);
    let xs = [
        value("00000", "c_total_mean"),
        value("00001", "c_total_mean"),
    ];
    let ys = [
        value("00002", "c_total_mean"),
        value("00003", "c_total_mean"),
    ];
    let mut pairs = 0.0;
    for x in xs {
        for y in ys {
            pairs += if x > y {
                1.0
            } else if x == y {
                0.5
            } else {
                0.0
            };
        }
    }
    let pick = |x: &str, y: &str| -> f64 {
        imp.iter()
            .find(|r| {
                r["scenario.uavs"] == "1"
                    && r["metric"] == "c_total_mean"
                    && r["scheme_x"] == x
                    && r["scheme_y"] == y
            })
            .unwrap()["p_improve"]
            .parse()
            .unwrap()
    };
    assert_eq!(pick("mahdrl", "random-wdc"), pairs / 4.0);
    assert_eq!(pick("random-wdc", "mahdrl"), 1.0 - pairs / 4.0);
    // train_s is train.csv's last elapsed_s.
    let last = lines(&train_csv)
        .last()
        .unwrap()
        .split(',')
        .nth(11)
        .unwrap()
        .to_string();
    assert_eq!(value("00000", "train_s"), last.parse::<f64>().unwrap());

    // the experiment's plot (learning curves of every task) is a 1200×800 PNG.
    let png = std::fs::read(dir.join("plot.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1200);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 800);
}

fn write(path: &Path, text: &str) -> String {
    std::fs::write(path, text).unwrap();
    p(path)
}

fn fails_with(args: &[&str], want: &str) {
    let o = run(args);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(want), "`{want}` not in {err}");
}

#[test]
fn bad_experiment_files_are_refused_naming_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let out = p(&tmp.path().join("out"));
    let budget = "[budget.quick]\ntrain_episodes = 2\neval_episodes = 1\n";
    let base = format!(
        "config = \"{}\"\nschemes = [\"greedy\"]\nseeds = [1]\n",
        example()
    );

    let f = write(
        &tmp.path().join("unknown_key.toml"),
        &format!("{base}[[sweep]]\nkey = \"wn.cmin\"\nvalues = [1.0]\n{budget}"),
    );
    fails_with(
        &["sweep", "plan", &f, "--out", &out],
        &format!(
            "{f}: task (greedy, seed 1, wn.cmin = 1.0): --set `wn.cmin=1.0`: unknown key wn.cmin"
        ),
    );

    let f = write(
        &tmp.path().join("zip.toml"),
        &format!("{base}[[sweep]]\nzip = [{{ key = \"scenario.uavs\", values = [1, 2] }}, {{ key = \"scenario.wns\", values = [2, 4, 6] }}]\n{budget}"),
    );
    fails_with(
        &["sweep", "plan", &f, "--out", &out],
        &format!("{f}: sweep[1].zip: zipped axes must have the same number of values: scenario.uavs has 2, scenario.wns has 3"),
    );

    let f = write(
        &tmp.path().join("bad_value.toml"),
        &format!("{base}[[sweep]]\nkey = \"scenario.uavs\"\nvalues = [0]\n{budget}"),
    );
    fails_with(
        &["sweep", "plan", &f, "--out", &out],
        &format!("{f}: task (greedy, seed 1, scenario.uavs = 0): "),
    );

    let f = write(
        &tmp.path().join("scheme.toml"),
        &format!(
            "config = \"{}\"\nschemes = [\"mahdrl\", \"sac\"]\nseeds = [1]\n{budget}",
            example()
        ),
    );
    fails_with(
        &["sweep", "plan", &f, "--out", &out],
        &format!("{f}: schemes: unknown scheme `sac`; valid: mahdrl, no-hoe, phase-division, team, random-wdc, ddpg-dqn, greedy, random"),
    );

    let f = write(
        &tmp.path().join("field.toml"),
        &format!("{base}plots = \"curves\"\n{budget}"),
    );
    fails_with(&["sweep", "plan", &f, "--out", &out], &format!("{f}: "));
    fails_with(
        &["sweep", "plan", &f, "--out", &out],
        "unknown field `plots`",
    );

    let swept = "[[sweep]]\nkey = \"wn.c_min\"\nvalues = [50.0]\n";
    for (name, plot, want) in [
        (
            "plot_x_missing",
            "plot = \"sweep\"\n",
            "plot_x: plot = \"sweep\" needs the swept key of its x axis",
        ),
        (
            "plot_x_not_swept",
            "plot = \"sweep\"\nplot_x = \"scenario.uavs\"\n",
            "plot_x: `scenario.uavs` is not a swept key of budget quick (swept: wn.c_min)",
        ),
        (
            "plot_metric",
            "plot = \"sweep\"\nplot_x = \"wn.c_min\"\nplot_metric = \"c_total\"\n",
            "plot_metric: unknown metric `c_total`; valid: c_total_mean, wn_cmin_met_mean, uav_battery_ok_rate, safety_violations_mean, train_s, eval_s",
        ),
        (
            "plot_x_for_bars",
            "plot = \"bars\"\nplot_x = \"wn.c_min\"\n",
            "plot_x: only for plot = \"sweep\" (plot is `bars`)",
        ),
    ] {
        let f = write(
            &tmp.path().join(format!("{name}.toml")),
            &format!("{base}{plot}{swept}{budget}"),
        );
        fails_with(
            &["sweep", "plan", &f, "--out", &out],
            &format!("{f}: {want}"),
        );
    }

    let f = write(&tmp.path().join("no_budget.toml"), &base);
    fails_with(
        &["sweep", "plan", &f, "--out", &out, "--budget", "full"],
        &format!("{f}: missing field `budget`"),
    );
    let f = write(
        &tmp.path().join("quick_only.toml"),
        &format!("{base}{budget}"),
    );
    fails_with(
        &["sweep", "plan", &f, "--out", &out, "--budget", "full"],
        &format!("{f}: no [budget.full]; it has quick"),
    );

    let f = write(
        &tmp.path().join("team.toml"),
        &format!("config = \"{}\"\nschemes = [\"team\"]\nseeds = [1]\nset = [\"scenario.uavs=1\"]\n{budget}", example()),
    );
    fails_with(
        &["sweep", "plan", &f, "--out", &out],
        &format!(
            "{f}: task (team, seed 1): scheme `team` needs at least 2 UAVs (scenario.uavs = 1)"
        ),
    );
    assert!(!tmp.path().join("out/manifest.csv").exists());
}

/// A greedy-only sweep (no training): a changed plan is refused, then redone with --force;
/// the Slurm scripts hold the unfinished indices only.
#[test]
fn changed_plan_is_refused_and_slurm_scripts_list_unfinished_tasks() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sweep");
    let exp = |eval: usize| {
        let text = format!(
            "config = \"{}\"\nschemes = [\"greedy\", \"random\"]\nseeds = [1, 2, 3]\nset = [\"scenario.slots=20\"]\nplot = \"slots\"\n[budget.quick]\ntrain_episodes = 1\neval_episodes = {eval}\n",
            example()
        );
        write(&tmp.path().join("g.toml"), &text)
    };
    ok(&run(&["sweep", "plan", &exp(2), "--out", &p(&dir)]));
    ok(&run(&["sweep", "run", &p(&dir), "--jobs", "2"]));
    let eval = table(&dir.join("tasks/00000/eval/eval.csv"));
    assert_eq!(eval[0]["episodes"], "2");

    // Another evaluation budget changes every hash.
    ok(&run(&["sweep", "plan", &exp(3), "--out", &p(&dir)]));
    let o = run(&["sweep", "run", &p(&dir)]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        "error: 6 task(s) were run with another configuration than the manifest's (the plan changed): 00000, 00001, 00002, 00003, 00004, 00005; pass --force to delete their results and run them again\n"
    );
    let o = run(&["sweep", "status", &p(&dir)]);
    assert!(stdout(&o).contains("6 stale"), "{}", stdout(&o));
    ok(&run(&["sweep", "run", &p(&dir), "--force"]));
    assert_eq!(
        table(&dir.join("tasks/00004/eval/eval.csv"))[0]["episodes"],
        "3"
    );
    // --force redoes only the tasks whose configuration changed.
    let o = run(&["sweep", "run", &p(&dir), "--force"]);
    ok(&o);
    assert!(
        stderr(&o).contains("sweep: 6 tasks, 6 done already (skipped), 0 to run"),
        "{}",
        stderr(&o)
    );
    // Merge: greedy's and random's seeds repeat one value each (same evaluation episodes),
    // and merge says so; plot = "slots" pools the 6 tasks' eval folders into a PNG.
    let o = run(&["sweep", "merge", &p(&dir)]);
    ok(&o);
    for scheme in ["greedy", "random"] {
        let note = format!("note: {scheme}: at 1 of 1 sweep point(s) its seeds (up to 3) give identical c_total_mean: {scheme} does not train and every task is evaluated on the same episodes (eval seed 1000001), so its seed changes nothing; stats.csv's std there is 0 and its intervals have zero width; the spread over episodes is eval.csv's c_total_ci95\n");
        assert!(stderr(&o).contains(&note), "{}", stderr(&o));
    }
    let stats = table(&dir.join("stats.csv"));
    let greedy = stats
        .iter()
        .find(|r| r["scheme"] == "greedy" && r["metric"] == "c_total_mean")
        .unwrap();
    assert_eq!((greedy["n"].as_str(), greedy["std"].as_str()), ("3", "0"));
    let png = std::fs::read(dir.join("plot.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1200);

    // Tasks 00001 and 00004 unfinished: the array lists 1 and 4.
    for id in ["00001", "00004"] {
        std::fs::remove_file(dir.join("tasks").join(id).join("done.json")).unwrap();
    }
    let o = run(&[
        "sweep",
        "slurm",
        &p(&dir),
        "--partition",
        "short",
        "--time",
        "0:10:00",
        "--cpus-per-task",
        "2",
        "--mem",
        "2G",
        "--max-running",
        "4",
        "--account",
        "lab",
        "--max-restarts",
        "5",
        "--signal-seconds",
        "90",
    ]);
    ok(&o);
    let abs = std::fs::canonicalize(&dir).unwrap();
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_mahdrl")).unwrap();
    let array = std::fs::read_to_string(dir.join("slurm/array.sh")).unwrap();
    let want = format!(
        "#!/bin/bash
#SBATCH --job-name=mahdrl-sweep
#SBATCH --array=1,4%4
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --signal=B:USR1@90
#SBATCH --output={d}/slurm/logs/task-%a.out
#SBATCH --cpus-per-task=2
#SBATCH --partition=short
#SBATCH --account=lab
#SBATCH --time=0:10:00
#SBATCH --mem=2G
# One manifest task per array index, resumed from its checkpoint; `exec` so that
# Slurm's signals (--signal=B:USR1, scancel --signal --batch) reach mahdrl, which
# checkpoints and requeues this array task (scontrol requeue) up to --max-restarts.
exec '{e}' --threads 2 sweep task '{d}' \"$SLURM_ARRAY_TASK_ID\" --max-restarts 5
",
        d = abs.display(),
        e = exe.display()
    );
    assert_eq!(array, want);
    let merge = std::fs::read_to_string(dir.join("slurm/merge.sh")).unwrap();
    assert!(
        merge.ends_with(&format!(
            "exec '{}' sweep merge '{}'\n",
            exe.display(),
            abs.display()
        )),
        "{merge}"
    );
    assert!(
        stdout(&o).contains("(2 unfinished task(s): --array=1,4)"),
        "{}",
        stdout(&o)
    );

    // The hidden task command runs one of them (as an array task would).
    ok(&run(&["--threads", "1", "sweep", "task", &p(&dir), "4"]));
    assert!(dir.join("tasks/00004/done.json").is_file());
    let o = run(&["sweep", "task", &p(&dir), "6"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no task 6 (the sweep has 6 tasks, 0..5)"),
        "{}",
        stderr(&o)
    );
}

/// Merge streams: 3000 synthetic finished tasks (done.json and eval.csv written by hand).
#[test]
fn merge_of_thousands_of_synthetic_tasks() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let n = 3000;
    let meta = format!(
        r#"{{"experiment":"x","budget":"quick","train_episodes":1,"eval_episodes":1,"eval_seed":1000001,"keys":["wn.c_min"],"plot":"sweep","plot_sweep":{{"x":"wn.c_min","metric":"c_total_mean"}},"tasks":{n}}}"#
    );
    std::fs::write(dir.join("sweep.json"), meta).unwrap();
    let mut manifest = String::from("index,id,scheme,seed,wn.c_min,hash\n");
    for i in 0..n {
        let id = format!("{i:05}");
        let scheme = if i % 2 == 0 { "greedy" } else { "random" };
        let seed = i / 2 % 500;
        let c_min = i / 1000;
        let hash = format!("{i:064}");
        manifest.push_str(&format!("{i},{id},{scheme},{seed},{c_min},{hash}\n"));
        let t = dir.join("tasks").join(&id);
        std::fs::create_dir_all(t.join("eval")).unwrap();
        std::fs::write(
            t.join("done.json"),
            format!(r#"{{"hash":"{hash}","train_s":0.0,"eval_s":1.5}}"#),
        )
        .unwrap();
        // c_total_mean = seed (greedy) or seed + 0.5 (random).
        let c = seed as f64 + if scheme == "random" { 0.5 } else { 0.0 };
        std::fs::write(
            t.join("eval/eval.csv"),
            format!("scheme,episodes,c_total_mean,c_total_std,c_total_ci95,wn_cmin_met_mean,uav_battery_ok_rate,safety_violations_mean,phase_split,run,episodes_trained,episodes_planned\n{scheme},1,{c},NaN,NaN,1,1,0,,,,\n"),
        )
        .unwrap();
    }
    std::fs::write(dir.join("manifest.csv"), manifest).unwrap();
    let o = run(&["sweep", "merge", &p(dir), "--bootstrap", "100"]);
    ok(&o);
    assert_eq!(lines(&dir.join("summary.csv")).len(), 1 + n * 6);
    let stats = table(&dir.join("stats.csv"));
    assert_eq!(stats.len(), 3 * 2 * 6);
    // greedy at c_min 0: tasks 0, 2, …, 998, seeds 0..499: mean 249.5, n 500.
    let r = &stats[0];
    assert_eq!(
        (
            r["wn.c_min"].as_str(),
            r["scheme"].as_str(),
            r["metric"].as_str()
        ),
        ("0", "greedy", "c_total_mean")
    );
    assert_eq!(r["n"], "500");
    assert_eq!(r["mean"], "249.5");
    // P(random > greedy): random's seed s + 0.5 beats greedy's seeds 0..=s: Σ(s+1)/500²
    // = (500·501/2)/250000 = 0.501.
    let imp = table(&dir.join("improvement.csv"));
    let r = imp
        .iter()
        .find(|r| {
            r["wn.c_min"] == "0" && r["metric"] == "c_total_mean" && r["scheme_x"] == "random"
        })
        .unwrap();
    assert_eq!(r["p_improve"], "0.501");
    // plot = "sweep": c_total_mean vs wn.c_min from stats.csv, a 1200×800 PNG.
    let png = std::fs::read(dir.join("plot.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1200);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 800);
}

/// The children of process `pid` (from /proc/*/stat).
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // `pid (comm) state ppid …`: the fields after the last `)`.
        let rest = &stat[stat.rfind(')').unwrap() + 1..];
        if rest.split_whitespace().nth(1) == Some(pid.to_string().as_str()) {
            out.push(child);
        }
    }
    out
}

/// Under Slurm (`SLURM_JOB_ID` set) a SIGTERM that reaches both the task and its train, as
/// proctrack/cgroup delivers a cancellation or preemption to every process of the job:
/// train gets no second signal from the task, so it checkpoints (130) instead of exiting at
/// once (131), and the task resumes from that checkpoint.
#[test]
fn sigterm_to_task_and_train_together_under_slurm_checkpoints() {
    let tmp = tempfile::tempdir().unwrap();
    let episodes = 6;
    let exp = write(
        &tmp.path().join("long.toml"),
        &format!(
            "config = \"{}\"\n{TINY_SETS}\nschemes = [\"mahdrl\"]\nseeds = [1]\n[budget.quick]\ntrain_episodes = {episodes}\neval_episodes = 1\nset = [\"scenario.slots=20000\"]\n",
            example()
        ),
    );
    let dir = tmp.path().join("sweep");
    ok(&run(&["sweep", "plan", &exp, "--out", &p(&dir)]));
    let task = bin()
        .args(["sweep", "task", &p(&dir), "0"])
        .env("SLURM_JOB_ID", "4242")
        .env_remove("SLURM_RESTART_COUNT")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let train_csv = dir.join("tasks/00000/train/train.csv");
    let t0 = Instant::now();
    while std::fs::read_to_string(&train_csv).map_or(0, |s| s.lines().count()) < 3 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "task 00000 never trained"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let train = children_of(task.id());
    assert_eq!(train.len(), 1, "{train:?}");
    // The task first, train 50 ms later, in the middle of its ≈ 1 s episode: a SIGTERM the
    // task forwarded at once would be train's first, Slurm's its second (two signals that
    // arrive together may merge into one, so they are sent apart).
    for pid in [task.id(), train[0]] {
        let kill = Command::new("kill")
            .args(["-s", "TERM", &pid.to_string()])
            .status()
            .unwrap();
        assert!(
            kill.success(),
            "pid {pid} is gone: train stopped on a forwarded signal"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = task.wait_with_output().unwrap();
    let log = std::fs::read_to_string(dir.join("tasks/00000/log.txt")).unwrap();
    assert_eq!(o.status.code(), Some(130), "{log}");
    assert!(log.contains("task 00000 interrupted by SIGTERM"), "{log}");
    assert!(!log.contains("after the signal, not 130"), "{log}");
    // train finished its episode and saved a checkpoint there (it says so).
    let stopped_at = episodes_of(&train_csv).len();
    assert!(stopped_at < episodes, "stopped after {stopped_at} episodes");
    let saved = format!("checkpoint after episode {stopped_at} of {episodes} saved");
    assert!(log.contains(&saved), "{saved}: {log}");
    // Run again: it resumes, every episode appears once.
    ok(&run(&["sweep", "task", &p(&dir), "0"]));
    let log = std::fs::read_to_string(dir.join("tasks/00000/log.txt")).unwrap();
    assert!(log.contains("resuming from checkpoint ep"), "{log}");
    assert_eq!(episodes_of(&train_csv), (1..=episodes).collect::<Vec<_>>());
    assert!(dir.join("tasks/00000/done.json").is_file());
}
