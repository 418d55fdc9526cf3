//! `mahdrl sweep plan|run|status|merge|slurm` (README, "Sweeps" and "Slurm").

use crate::cli::interrupt::Interrupted;
use crate::output::write_atomic;
use crate::stats::{self, Bootstrap};
use crate::sweep::experiment::{Experiment, EVAL_SEED};
use crate::sweep::manifest::{self, SweepMeta, TaskRow};
use crate::sweep::say;
use crate::sweep::{cost, local, merge, slurm, status, task};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Debug, clap::Subcommand)]
pub enum SweepCommand {
    /// Resolve an experiment file into tasks: DIR/manifest.csv, DIR/sweep.json and
    /// DIR/tasks/<id>/config.toml; prints the task count and the estimated cost.
    Plan {
        /// Experiment file (experiments/fig4.toml …).
        experiment: PathBuf,
        /// The experiment's budget to plan.
        #[arg(long, default_value = "quick")]
        budget: String,
        /// Sweep folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Run the unfinished tasks locally, N at a time, each with cores/N threads (cores: the
    /// global --threads, default every core); finished
    /// tasks are skipped, interrupted ones resume. SIGINT/SIGTERM: the running tasks
    /// checkpoint and stop.
    Run {
        dir: PathBuf,
        /// Tasks at once.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Delete the results of tasks run with another configuration than the manifest's
        /// (the plan changed) and run them again.
        #[arg(long)]
        force: bool,
    },
    /// Done / running / failed / interrupted / not started, from the task folders and
    /// squeue.
    Status { dir: PathBuf },
    /// DIR/summary.csv (one row per task and metric), DIR/stats.csv and
    /// DIR/improvement.csv (per scheme and sweep point over seeds), and the plot.
    Merge {
        dir: PathBuf,
        /// Bootstrap resamples.
        #[arg(long, value_name = "N", default_value_t = stats::DEFAULT_RESAMPLES)]
        bootstrap: usize,
        /// Seed of the bootstrap.
        #[arg(long, value_name = "N", default_value_t = stats::DEFAULT_SEED)]
        seed: u64,
    },
    /// Write a Slurm job array of the unfinished tasks and a merge job after it
    /// (DIR/slurm/array.sh, merge.sh); --submit submits both.
    Slurm {
        dir: PathBuf,
        #[arg(long)]
        partition: Option<String>,
        /// Time limit of each array task (e.g. 2:00:00).
        #[arg(long)]
        time: Option<String>,
        /// CPUs of each array task (its --threads).
        #[arg(long, default_value_t = 1)]
        cpus_per_task: usize,
        /// Memory of each array task (e.g. 4G).
        #[arg(long)]
        mem: Option<String>,
        /// At most this many array tasks at once.
        #[arg(long, value_name = "M")]
        max_running: Option<usize>,
        #[arg(long)]
        account: Option<String>,
        /// Requeues of one array task after a signal.
        #[arg(long, default_value_t = 3)]
        max_restarts: u32,
        /// Seconds before the time limit at which Slurm sends SIGUSR1 (checkpoint, requeue).
        #[arg(long, value_name = "S", default_value_t = 120)]
        signal_seconds: u32,
        /// Submit both jobs with sbatch and record their ids in DIR/slurm/jobs.txt.
        #[arg(long)]
        submit: bool,
    },
    /// Run one manifest task (what sweep run and a Slurm array task start).
    #[command(hide = true)]
    Task {
        dir: PathBuf,
        index: usize,
        #[arg(long)]
        force: bool,
        /// Under Slurm: requeue after a signal while SLURM_RESTART_COUNT is below this.
        #[arg(long)]
        max_restarts: Option<u32>,
    },
}

/// Runs a `sweep` command; `threads` is the worker-thread count in effect.
pub fn run(cmd: SweepCommand, threads: usize) -> Result<()> {
    match cmd {
        SweepCommand::Plan {
            experiment,
            budget,
            out,
        } => plan(&experiment, &budget, &out),
        SweepCommand::Run { dir, jobs, force } => run_local(&dir, jobs, threads, force),
        SweepCommand::Status { dir } => status::run(&dir),
        SweepCommand::Merge {
            dir,
            bootstrap,
            seed,
        } => {
            if bootstrap == 0 {
                bail!("--bootstrap must be at least 1");
            }
            let m = merge::run(
                &dir,
                Bootstrap {
                    resamples: bootstrap,
                    seed,
                },
            )?;
            if !m.missing.is_empty() {
                eprintln!(
                    "warning: {} unfinished task(s) left out: {}",
                    m.missing.len(),
                    status::list(&m.missing)
                );
            }
            for note in &m.notes {
                eprintln!("note: {note}");
            }
            eprintln!(
                "merged {} tasks: {}, {}, {}{}",
                m.tasks,
                m.summary.display(),
                m.stats.display(),
                m.improvement.display(),
                m.plot
                    .map_or(String::new(), |p| format!(", {}", p.display()))
            );
            Ok(())
        }
        SweepCommand::Slurm {
            dir,
            partition,
            time,
            cpus_per_task,
            mem,
            max_running,
            account,
            max_restarts,
            signal_seconds,
            submit,
        } => {
            let opts = slurm::Options {
                partition,
                time,
                cpus_per_task,
                mem,
                max_running,
                account,
                max_restarts,
                signal_s: signal_seconds,
                submit,
            };
            let w = slurm::run(&dir, &opts)?;
            say!(
                "wrote {} ({} unfinished task(s): --array={}) and {}",
                w.array.display(),
                w.indices.len(),
                slurm::ranges(&w.indices),
                w.merge.display()
            );
            if let (Some(a), Some(m)) = (&w.array_job, &w.merge_job) {
                say!("submitted array job {a} and merge job {m} (afterany:{a})");
            }
            Ok(())
        }
        SweepCommand::Task {
            dir,
            index,
            force,
            max_restarts,
        } => {
            let opts = task::Options {
                threads,
                force,
                max_restarts,
            };
            match task::run(&dir, index, opts)? {
                0 => Ok(()),
                c if c == task::EXIT_INTERRUPTED => Err(Interrupted(format!(
                    "task {index} interrupted; its checkpoint is kept"
                ))
                .into()),
                _ => bail!(
                    "task {index} failed; see {}",
                    manifest::task_dir(&dir, &manifest::task_id(index))
                        .join("log.txt")
                        .display()
                ),
            }
        }
    }
}

fn run_local(dir: &Path, jobs: usize, cores: usize, force: bool) -> Result<()> {
    let r = local::run(dir, jobs, cores, force)?;
    let logs = |rows: &[TaskRow]| {
        rows.iter()
            .map(|r| {
                format!(
                    "{} ({})",
                    r.id,
                    manifest::task_dir(dir, &r.id).join("log.txt").display()
                )
            })
            .collect::<Vec<_>>()
    };
    eprintln!(
        "sweep: {} done now, {} skipped (done before), {} failed, {} interrupted, {} not started",
        r.done,
        r.skipped,
        r.failed.len(),
        r.interrupted.len(),
        r.not_started
    );
    if !r.failed.is_empty() {
        bail!(
            "{} task(s) failed: {}",
            r.failed.len(),
            status::list(&logs(&r.failed))
        );
    }
    if !r.interrupted.is_empty() || r.not_started > 0 {
        return Err(Interrupted(format!(
            "interrupted: {} task(s) stopped at a checkpoint ({}); `mahdrl sweep run {}` continues",
            r.interrupted.len(),
            status::list(&logs(&r.interrupted)),
            dir.display()
        ))
        .into());
    }
    Ok(())
}

/// `sweep plan`.
fn plan(experiment: &Path, budget_name: &str, out: &Path) -> Result<()> {
    let exp = Experiment::load(experiment)?;
    let budget = exp.budget(budget_name)?.clone();
    let tasks = exp.plan(budget_name)?;
    let keys = exp.keys(&budget);
    crate::output::create_out_dir(out)?;
    let mut manifest_csv = csv::Writer::from_writer(Vec::new());
    manifest_csv.write_record(manifest::header(&keys))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rate = cost::calibrate(Duration::from_millis(300));
    let (mut total_s, mut longest_s) = (0.0f64, 0.0f64);
    for (index, t) in tasks.iter().enumerate() {
        let id = manifest::task_id(index);
        let row = TaskRow {
            index,
            id: id.clone(),
            scheme: t.scheme.clone(),
            seed: t.seed,
            point: t.point.clone(),
            hash: t.hash.clone(),
        };
        manifest_csv.write_record(row.fields())?;
        let tdir = manifest::task_dir(out, &id);
        std::fs::create_dir_all(&tdir)
            .with_context(|| format!("{}: cannot create", tdir.display()))?;
        let cfg_path = tdir.join("config.toml");
        if std::fs::read_to_string(&cfg_path).ok().as_deref() != Some(t.config_toml.as_str()) {
            write_atomic(&cfg_path, t.config_toml.as_bytes())?;
        }
        let s = cost::task_seconds(&t.config, &t.scheme, budget.train_episodes, 1, rate);
        total_s += s;
        longest_s = longest_s.max(s);
    }
    let bytes = manifest_csv
        .into_inner()
        .map_err(|e| anyhow::anyhow!("{}", e.error()))?;
    let meta = SweepMeta {
        experiment: std::fs::canonicalize(experiment)
            .unwrap_or_else(|_| experiment.to_path_buf())
            .display()
            .to_string(),
        budget: budget_name.to_string(),
        train_episodes: budget.train_episodes,
        eval_episodes: budget.eval_episodes,
        eval_seed: EVAL_SEED,
        keys: keys.clone(),
        plot: exp.plot.clone(),
        plot_sweep: exp.plot_sweep.clone(),
        tasks: tasks.len(),
    };
    write_atomic(&manifest::manifest_path(out), &bytes)?;
    write_atomic(
        &manifest::meta_path(out),
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )?;
    let seeds = exp.seeds(&budget).len();
    let points = tasks.len() / (exp.schemes.len() * seeds);
    say!(
        "{}: {} tasks ({points} sweep point(s) × {} scheme(s) × {} seed(s)), budget {budget_name}: {} training and {} evaluation episodes each",
        experiment.display(),
        tasks.len(),
        exp.schemes.len(),
        seeds,
        budget.train_episodes,
        budget.eval_episodes
    );
    say!(
        "estimated training cost: {} of one core in all, the longest task {} (FLOP model of agents::flops at {:.1} GFLOP/s, the single-thread gemm rate measured now; environment, inference, evaluation and start-up are not counted, so small networks take longer); ≈ {} with `sweep run --jobs {cores}` here",
        cost::human(total_s),
        cost::human(longest_s),
        rate / 1e9,
        cost::human((total_s / cores as f64).max(longest_s))
    );
    say!(
        "wrote {}, {} and {}/<id>/config.toml",
        manifest::manifest_path(out).display(),
        manifest::meta_path(out).display(),
        out.join("tasks").display()
    );
    Ok(())
}
