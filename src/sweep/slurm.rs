//! `mahdrl sweep slurm DIR`: a Slurm job array of the unfinished tasks
//! (`DIR/slurm/array.sh`, one `mahdrl sweep task DIR $SLURM_ARRAY_TASK_ID` per index) and a
//! merge job after it (`DIR/slurm/merge.sh`); `--submit` submits both with `sbatch` and
//! records the job ids in `DIR/slurm/jobs.txt`.

use super::manifest;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

/// `sweep slurm`'s options.
#[derive(Debug, Clone)]
pub struct Options {
    pub partition: Option<String>,
    /// `--time` of each array task (Slurm's formats, e.g. `2:00:00`).
    pub time: Option<String>,
    pub cpus_per_task: usize,
    pub mem: Option<String>,
    /// At most this many array tasks at once (`%M`).
    pub max_running: Option<usize>,
    pub account: Option<String>,
    /// Requeues of one array task after a signal (`SLURM_RESTART_COUNT` below it).
    pub max_restarts: u32,
    /// `--signal=B:USR1@<seconds>` before the time limit.
    pub signal_s: u32,
    pub submit: bool,
}

/// The recorded job ids (`array ID`, `merge ID` lines, newest last).
pub fn jobs_path(dir: &Path) -> PathBuf {
    dir.join("slurm").join("jobs.txt")
}

/// Indices as Slurm's array ranges: `0-3,5,7-9`.
pub fn ranges(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

fn common_lines(opts: &Options, out: &mut String) {
    for (name, v) in [
        ("partition", &opts.partition),
        ("account", &opts.account),
        ("time", &opts.time),
        ("mem", &opts.mem),
    ] {
        if let Some(v) = v {
            out.push_str(&format!("#SBATCH --{name}={v}\n"));
        }
    }
}

/// What `sweep slurm` wrote (and submitted).
#[derive(Debug)]
pub struct Written {
    pub array: PathBuf,
    pub merge: PathBuf,
    pub indices: Vec<usize>,
    pub array_job: Option<String>,
    pub merge_job: Option<String>,
}

/// Writes the scripts for the unfinished tasks of `dir` (and submits them).
pub fn run(dir: &Path, opts: &Options) -> Result<Written> {
    if opts.cpus_per_task == 0 {
        bail!("--cpus-per-task must be at least 1");
    }
    if opts.max_running == Some(0) {
        bail!("--max-running must be at least 1");
    }
    let dir =
        std::fs::canonicalize(dir).with_context(|| format!("{}: not found", dir.display()))?;
    manifest::read_meta(&dir)?;
    let indices: Vec<usize> = super::status::unfinished(&dir)?
        .iter()
        .map(|r| r.index)
        .collect();
    let exe = std::env::current_exe().context("cannot find the mahdrl binary")?;
    let sdir = dir.join("slurm");
    let logs = sdir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("{}: cannot create", logs.display()))?;
    let name = dir
        .file_name()
        .map_or("sweep".to_string(), |n| n.to_string_lossy().into_owned());
    let cpus = opts.cpus_per_task;
    let mut array = String::from("#!/bin/bash\n");
    array.push_str(&format!("#SBATCH --job-name=mahdrl-{name}\n"));
    let throttle = opts.max_running.map_or(String::new(), |m| format!("%{m}"));
    array.push_str(&format!("#SBATCH --array={}{throttle}\n", ranges(&indices)));
    array.push_str("#SBATCH --requeue\n#SBATCH --open-mode=append\n");
    array.push_str(&format!("#SBATCH --signal=B:USR1@{}\n", opts.signal_s));
    array.push_str(&format!(
        "#SBATCH --output={}\n",
        logs.join("task-%a.out").display()
    ));
    array.push_str(&format!("#SBATCH --cpus-per-task={cpus}\n"));
    common_lines(opts, &mut array);
    array.push_str(
        "# One manifest task per array index, resumed from its checkpoint; `exec` so that\n\
         # Slurm's signals (--signal=B:USR1, scancel --signal --batch) reach mahdrl, which\n\
         # checkpoints and requeues this array task (scontrol requeue) up to --max-restarts.\n",
    );
    array.push_str(&format!(
        "exec {} --threads {cpus} sweep task {} \"$SLURM_ARRAY_TASK_ID\" --max-restarts {}\n",
        quote(&exe),
        quote(&dir),
        opts.max_restarts
    ));
    let mut merge = String::from("#!/bin/bash\n");
    merge.push_str(&format!("#SBATCH --job-name=mahdrl-{name}-merge\n"));
    merge.push_str(&format!(
        "#SBATCH --output={}\n#SBATCH --open-mode=append\n#SBATCH --cpus-per-task=1\n",
        logs.join("merge.out").display()
    ));
    common_lines(opts, &mut merge);
    merge.push_str("# Submitted with --dependency=afterany:<the array job>.\n");
    merge.push_str(&format!(
        "exec {} sweep merge {}\n",
        quote(&exe),
        quote(&dir)
    ));
    let array_path = sdir.join("array.sh");
    let merge_path = sdir.join("merge.sh");
    crate::output::write_atomic(&array_path, array.as_bytes())?;
    crate::output::write_atomic(&merge_path, merge.as_bytes())?;
    let mut written = Written {
        array: array_path,
        merge: merge_path,
        indices,
        array_job: None,
        merge_job: None,
    };
    if opts.submit {
        if written.indices.is_empty() {
            bail!(
                "every task is done; nothing to submit (run `mahdrl sweep merge {}`)",
                dir.display()
            );
        }
        let array_job = sbatch(&[], &written.array)?;
        append_job(&dir, "array", &array_job)?;
        let dep = format!("--dependency=afterany:{array_job}");
        let merge_job = sbatch(&[&dep], &written.merge)?;
        append_job(&dir, "merge", &merge_job)?;
        written.array_job = Some(array_job);
        written.merge_job = Some(merge_job);
    }
    Ok(written)
}

fn append_job(dir: &Path, kind: &str, id: &str) -> Result<()> {
    use std::io::Write;
    let path = jobs_path(dir);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("{}: cannot open", path.display()))?;
    writeln!(f, "{kind} {id}").with_context(|| format!("{}: cannot write", path.display()))
}

/// `sbatch --parsable [args] script`; the job id.
fn sbatch(args: &[&str], script: &Path) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .context("cannot run sbatch (is Slurm installed and SLURM_CONF set?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!(
            "sbatch {}: unexpected answer `{}`",
            script.display(),
            text.trim()
        );
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::ranges;

    #[test]
    fn array_ranges() {
        assert_eq!(ranges(&[]), "");
        assert_eq!(ranges(&[4]), "4");
        assert_eq!(ranges(&[0, 1, 2, 3, 5, 7, 8, 9]), "0-3,5,7-9");
        assert_eq!(ranges(&[1, 4]), "1,4");
    }
}
