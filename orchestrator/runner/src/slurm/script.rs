//! The files of the Slurm backend under `<store>/slurm/` ([`SlurmPaths`] owns their names) and
//! the batch scripts: one array script per submission, reading its run from a task index
//! file, and the dependent report job.

use crate::worker::WorkerCommand;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tactile_core::plan::SlurmSettings;
use tactile_store::RunPaths;

/// Every file name of the Slurm backend, in one place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmPaths {
    root: PathBuf,
}

impl SlurmPaths {
    /// The Slurm folder of the store at `store_root` (an absolute path: the compute nodes read it).
    pub fn new(store_root: &Path) -> Self {
        SlurmPaths { root: store_root.join("slurm") }
    }

    /// `<store>/slurm`.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Folder of submission `n`.
    pub fn submission(&self, n: i64) -> PathBuf {
        self.root.join(format!("sub-{n:04}"))
    }

    /// The batch script of submission `n`.
    pub fn script(&self, n: i64) -> PathBuf {
        self.submission(n).join("job.sbatch")
    }

    /// The task index of submission `n`: line `k` (from 0) is task `k`: attempt, run folder,
    /// protocol-lines file and stderr file, separated by tabs.
    pub fn tasks(&self, n: i64) -> PathBuf {
        self.submission(n).join("tasks.tsv")
    }

    /// The worker's exit status of task `task`, written by the batch script when it ends.
    pub fn exit_status(&self, n: i64, task: i64) -> PathBuf {
        self.submission(n).join(format!("task-{task}.exit"))
    }

    /// Slurm's own output of the batch shell (`--output`, with Slurm's `%A_%a` / `%j` patterns).
    pub fn slurm_output(&self, n: i64, array: bool) -> PathBuf {
        self.submission(n).join(if array { "slurm-%A_%a.out" } else { "slurm-%j.out" })
    }
}

/// Quote for a POSIX shell: `'...'` with embedded quotes escaped.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// What one array script needs.
pub struct ArrayScript<'a> {
    /// Sweep name (for the header).
    pub sweep: &'a str,
    /// `--job-name`.
    pub job_name: &'a str,
    /// `--comment` (unique to the submission).
    pub comment: &'a str,
    /// Submission number.
    pub submission: i64,
    /// Array tasks.
    pub tasks: usize,
    /// Throttle (`%K`), 0 for none.
    pub throttle: u64,
    /// Resources and extras.
    pub settings: &'a SlurmSettings,
    /// The worker command (`--run-dir DIR` is appended).
    pub command: &'a WorkerCommand,
    /// File names.
    pub paths: &'a SlurmPaths,
}

fn resource_lines(out: &mut String, s: &SlurmSettings) {
    if let Some(p) = &s.partition {
        let _ = writeln!(out, "#SBATCH --partition={p}");
    }
    if let Some(a) = &s.account {
        let _ = writeln!(out, "#SBATCH --account={a}");
    }
    if let Some(t) = &s.time {
        let _ = writeln!(out, "#SBATCH --time={t}");
    }
}

impl ArrayScript<'_> {
    /// The script text.
    pub fn render(&self) -> String {
        let s = self.settings;
        let mut out = String::from("#!/bin/bash\n");
        let _ = writeln!(
            out,
            "# tactile: sweep `{}`, submission {}: one array task per run (task id -> run in tasks.tsv).",
            self.sweep, self.submission
        );
        let _ = writeln!(out, "#SBATCH --job-name={}", self.job_name);
        let _ = writeln!(out, "#SBATCH --comment={}", self.comment);
        let last = self.tasks.saturating_sub(1);
        let throttle = if self.throttle > 0 { format!("%{}", self.throttle) } else { String::new() };
        let _ = writeln!(out, "#SBATCH --array=0-{last}{throttle}");
        let _ = writeln!(out, "#SBATCH --output={}", self.paths.slurm_output(self.submission, true).display());
        let _ = writeln!(out, "#SBATCH --open-mode=append");
        let _ = writeln!(out, "#SBATCH --cpus-per-task={}", s.cpus_per_task);
        if let Some(m) = &s.mem {
            let _ = writeln!(out, "#SBATCH --mem={m}");
        }
        if let Some(g) = &s.gres {
            let _ = writeln!(out, "#SBATCH --gres={g}");
        }
        resource_lines(&mut out, s);
        if s.stop_before_limit_s > 0 {
            // Only the batch shell gets it (B:); the script passes it on to the worker.
            let _ = writeln!(out, "#SBATCH --signal=B:TERM@{}", s.stop_before_limit_s);
        }
        for line in &s.extra_sbatch {
            let _ = writeln!(out, "#SBATCH {line}");
        }
        let sub = self.paths.submission(self.submission);
        let _ = writeln!(out, "\nset -u");
        let _ = writeln!(out, "sub={}", shell_quote(&sub.display().to_string()));
        out.push_str(
            "IFS=$'\\t' read -r attempt run_dir events stderr < <(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" \"$sub/tasks.tsv\")\n\
             exit_file=\"$sub/task-$SLURM_ARRAY_TASK_ID.exit\"\n\
             rm -f \"$exit_file\"\n\
             mkdir -p \"$(dirname \"$events\")\" \"$(dirname \"$stderr\")\"\n\
             echo \"tactile: task $SLURM_ARRAY_TASK_ID: attempt $attempt of $run_dir on $(hostname)\"\n",
        );
        for line in &s.setup {
            let _ = writeln!(out, "{line}");
        }
        for (k, v) in &self.command.env {
            let _ = writeln!(out, "export {k}={}", shell_quote(v));
        }
        let mut cmd = shell_quote(&self.command.program);
        for a in &self.command.args {
            cmd.push(' ');
            cmd.push_str(&shell_quote(a));
        }
        out.push_str(
            "# Slurm signals this shell before the time limit and on preemption: pass it on, so the\n\
             # worker writes a checkpoint and exits 3 (a later submission resumes from it).\n\
             worker=\n\
             trap '[ -n \"$worker\" ] && kill -TERM \"$worker\" 2>/dev/null' TERM INT\n",
        );
        let _ = writeln!(out, "{cmd} --run-dir \"$run_dir\" >>\"$events\" 2>>\"$stderr\" </dev/null &");
        out.push_str(
            "worker=$!\n\
             while :; do\n  wait \"$worker\"; code=$?\n  kill -0 \"$worker\" 2>/dev/null || break\ndone\n\
             echo \"$code\" > \"$exit_file.tmp\" && mv -f \"$exit_file.tmp\" \"$exit_file\"\n\
             exit \"$code\"\n",
        );
        out
    }
}

/// The task index: one line per task.
pub fn render_tasks(tasks: &[(i64, RunPaths)]) -> String {
    let mut out = String::new();
    for (attempt, run) in tasks {
        let _ = writeln!(
            out,
            "{attempt}\t{}\t{}\t{}",
            run.root().display(),
            run.attempt_events(*attempt).display(),
            run.attempt_stderr(*attempt).display()
        );
    }
    out
}

/// The report job: `tactile report <store>` after every listed array has ended.
#[allow(clippy::too_many_arguments)]
pub fn render_report(
    sweep: &str,
    job_name: &str,
    comment: &str,
    submission: i64,
    after: &[String],
    settings: &SlurmSettings,
    tactile: &Path,
    store: &Path,
    paths: &SlurmPaths,
) -> String {
    let mut out = String::from("#!/bin/bash\n");
    let _ = writeln!(out, "# tactile: the report of sweep `{sweep}`, after its runs (submission {submission}).");
    let _ = writeln!(out, "#SBATCH --job-name={job_name}");
    let _ = writeln!(out, "#SBATCH --comment={comment}");
    let _ = writeln!(out, "#SBATCH --output={}", paths.slurm_output(submission, false).display());
    if !after.is_empty() {
        let _ = writeln!(out, "#SBATCH --dependency=afterany:{}", after.join(":"));
    }
    let _ = writeln!(out, "#SBATCH --cpus-per-task=1");
    resource_lines(&mut out, settings);
    for line in &settings.extra_sbatch {
        let _ = writeln!(out, "#SBATCH {line}");
    }
    let _ = writeln!(out);
    for line in &settings.setup {
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(
        out,
        "exec {} report {}",
        shell_quote(&tactile.display().to_string()),
        shell_quote(&store.display().to_string())
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting() {
        assert_eq!(shell_quote("/a/b-c.py"), "/a/b-c.py");
        assert_eq!(shell_quote("it's here"), "'it'\\''s here'");
        assert_eq!(shell_quote(""), "''");
    }

    #[test]
    fn array_script_carries_the_resources_and_the_throttle() {
        let settings = SlurmSettings {
            partition: Some("cpu".into()),
            cpus_per_task: 2,
            mem: Some("4G".into()),
            gres: Some("gpu:a100:1".into()),
            time: Some("01:00:00".into()),
            stop_before_limit_s: 90,
            extra_sbatch: vec!["--qos=long".into()],
            setup: vec!["module load python".into()],
            ..SlurmSettings::default()
        };
        let command = WorkerCommand {
            program: "/venv/bin/python".into(),
            args: vec!["-m".into(), "tactile".into(), "train".into()],
            env: vec![("OMP_NUM_THREADS".into(), "1".into())],
        };
        let paths = SlurmPaths::new(Path::new("/shared/results/s"));
        let text = ArrayScript {
            sweep: "s",
            job_name: "tactile-s",
            comment: "tactile:x:3",
            submission: 3,
            tasks: 5,
            throttle: 2,
            settings: &settings,
            command: &command,
            paths: &paths,
        }
        .render();
        for want in [
            "#SBATCH --array=0-4%2",
            "#SBATCH --partition=cpu",
            "#SBATCH --mem=4G",
            "#SBATCH --gres=gpu:a100:1",
            "#SBATCH --time=01:00:00",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --signal=B:TERM@90",
            "#SBATCH --qos=long",
            "#SBATCH --output=/shared/results/s/slurm/sub-0003/slurm-%A_%a.out",
            "module load python\n",
            "export OMP_NUM_THREADS=1\n",
            "/venv/bin/python -m tactile train --run-dir \"$run_dir\"",
        ] {
            assert!(text.contains(want), "{want} missing from\n{text}");
        }
    }
}
