//! `[slurm]`: resources and settings of the Slurm backend, validated.

use super::defaults;
use super::error::{Ctx, PlanError};
use super::positive;
use super::raw::RawSlurm;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// `[slurm]` after validation (used when `sweep.backend = "slurm"`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SlurmSettings {
    /// `--partition`; `None` uses the cluster's default.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--cpus-per-task`.
    pub cpus_per_task: u64,
    /// `--mem` (e.g. `4G`).
    pub mem: Option<String>,
    /// `--time` (Slurm's format, e.g. `2-00:00:00`).
    pub time: Option<String>,
    /// Array tasks running at once (`%N`); 0 is no limit.
    pub array_throttle: u64,
    /// `--gres` of each array task (e.g. `gpu:1`, `shard:1`).
    pub gres: Option<String>,
    /// More `#SBATCH` options, one per entry (e.g. `--qos=long`).
    pub extra_sbatch: Vec<String>,
    /// Shell lines run in the job before the worker (e.g. `module load python`).
    pub setup: Vec<String>,
    /// The Python on the shared filesystem that runs the worker; `None` uses the project's
    /// worker environment.
    pub python: Option<PathBuf>,
    /// Submit `tactile report` as a job that runs after the array.
    pub report_after: bool,
    /// Seconds before the time limit at which Slurm asks the worker to checkpoint (0: never).
    pub stop_before_limit_s: u64,
    /// Seconds between looks at the queue.
    pub poll_s: u64,
}

/// `sbatch` options that tactile sets itself and a plan may not repeat in `extra_sbatch`.
pub const SLURM_RESERVED_OPTIONS: &[&str] = &[
    "--array",
    "-a",
    "--output",
    "-o",
    "--error",
    "-e",
    "--job-name",
    "-J",
    "--comment",
    "--signal",
    "--parsable",
    "--dependency",
    "-d",
    "--open-mode",
];

/// Is `t` a time limit in one of Slurm's formats (`M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`)?
fn valid_slurm_time(t: &str) -> bool {
    if matches!(t, "UNLIMITED" | "INFINITE" | "unlimited" | "infinite") {
        return true;
    }
    let num = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    if days.is_some_and(|d| !num(d)) {
        return false;
    }
    let parts: Vec<&str> = rest.split(':').collect();
    parts.iter().all(|p| num(p)) && (1..=3).contains(&parts.len())
}

/// Is `g` a `--gres` list: comma-separated `name[:type][:count]`, names and types of letters,
/// digits, `_` and `-`, the count a positive number?
fn valid_gres(g: &str) -> bool {
    let word = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    !g.is_empty()
        && g.split(',').all(|item| {
            let parts: Vec<&str> = item.split(':').collect();
            let count_ok = |s: &str| s.parse::<u64>().is_ok_and(|n| n > 0);
            match parts.as_slice() {
                [name] => word(name),
                [name, x] if x.chars().all(|c| c.is_ascii_digit()) => word(name) && count_ok(x),
                [name, kind] => word(name) && word(kind),
                [name, kind, n] => word(name) && word(kind) && count_ok(n),
                _ => false,
            }
        })
}

/// Is `m` a memory size as `--mem` takes it (digits and an optional K, M, G or T)?
fn valid_slurm_mem(m: &str) -> bool {
    let digits = m.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) && m.len() - digits.len() <= 1
}

pub(super) fn parse_slurm(ctx: &Ctx, raw: Option<RawSlurm>) -> Result<SlurmSettings, PlanError> {
    let Some(raw) = raw else {
        return Ok(SlurmSettings {
            cpus_per_task: defaults::CPUS_PER_TASK as u64,
            array_throttle: defaults::ARRAY_THROTTLE as u64,
            report_after: defaults::REPORT_AFTER,
            stop_before_limit_s: defaults::STOP_BEFORE_LIMIT_S as u64,
            poll_s: defaults::POLL_S as u64,
            ..SlurmSettings::default()
        });
    };
    let word =
        |v: &Option<Spanned<String>>, what: &str| -> Result<Option<String>, PlanError> {
            match v {
                None => Ok(None),
                Some(s)
                    if !s.get_ref().is_empty()
                        && !s.get_ref().chars().any(|c| c.is_whitespace() || c == '\'' || c == '"') =>
                {
                    Ok(Some(s.get_ref().clone()))
                }
                Some(s) => Err(ctx
                    .at(s, format!("slurm.{what} must be one word without spaces or quotes, found `{}`", s.get_ref()))),
            }
        };
    let partition = word(&raw.partition, "partition")?;
    let gres = match &raw.gres {
        Some(g) if !valid_gres(g.get_ref()) => {
            return Err(ctx.at(g, format!("slurm.gres `{}` is not a generic resource list; write e.g. \"gpu:1\", \"gpu:a100:2\" or \"shard:1\" (as `sbatch --gres` takes it)", g.get_ref())))
        }
        g => g.as_ref().map(|g| g.get_ref().clone()),
    };
    let account = word(&raw.account, "account")?;
    let mem =
        match &raw.mem {
            Some(m) if !valid_slurm_mem(m.get_ref()) => return Err(ctx.at(
                m,
                format!(
                    "slurm.mem `{}` is not a memory size; write e.g. \"4G\" or \"500M\" (as `sbatch --mem` takes it)",
                    m.get_ref()
                ),
            )),
            m => m.as_ref().map(|m| m.get_ref().clone()),
        };
    let time =
        match &raw.time {
            Some(t) if !valid_slurm_time(t.get_ref()) => return Err(ctx.at(
                t,
                format!(
                    "slurm.time `{}` is not a Slurm time limit; write minutes (\"90\"), \"HH:MM:SS\" or \"D-HH:MM:SS\"",
                    t.get_ref()
                ),
            )),
            t => t.as_ref().map(|t| t.get_ref().clone()),
        };
    let mut extra_sbatch = Vec::new();
    for line in raw.extra_sbatch.unwrap_or_default() {
        let text = line.get_ref().trim();
        let text = text.strip_prefix("#SBATCH").map_or(text, str::trim);
        if !text.starts_with('-') || text.contains('\n') {
            return Err(ctx.at(
                &line,
                format!(
                    "slurm.extra_sbatch entries are sbatch options such as \"--qos=long\", found `{}`",
                    line.get_ref()
                ),
            ));
        }
        let option = text.split(['=', ' ']).next().unwrap_or("");
        if SLURM_RESERVED_OPTIONS.contains(&option) {
            return Err(
                ctx.at(&line, format!("slurm.extra_sbatch: `{option}` is set by tactile itself; remove this entry"))
            );
        }
        extra_sbatch.push(text.to_string());
    }
    let mut setup = Vec::new();
    for line in raw.setup.unwrap_or_default() {
        if line.get_ref().contains('\n') {
            return Err(ctx.at(&line, "slurm.setup entries are single shell lines; write one entry per line"));
        }
        setup.push(line.get_ref().clone());
    }
    let python = match &raw.python {
        Some(p) if !Path::new(p.get_ref()).is_absolute() => {
            return Err(ctx.at(
                p,
                format!(
                    "slurm.python `{}` must be an absolute path, on a filesystem the compute nodes share",
                    p.get_ref()
                ),
            ));
        }
        p => p.as_ref().map(|p| PathBuf::from(p.get_ref())),
    };
    Ok(SlurmSettings {
        partition,
        account,
        cpus_per_task: positive(ctx, &raw.cpus_per_task, defaults::CPUS_PER_TASK, "slurm.cpus_per_task", 1)?,
        mem,
        time,
        array_throttle: positive(ctx, &raw.array_throttle, defaults::ARRAY_THROTTLE, "slurm.array_throttle", 0)?,
        gres,
        extra_sbatch,
        setup,
        python,
        report_after: raw.report_after.unwrap_or(defaults::REPORT_AFTER),
        stop_before_limit_s: positive(
            ctx,
            &raw.stop_before_limit_s,
            defaults::STOP_BEFORE_LIMIT_S,
            "slurm.stop_before_limit_s",
            0,
        )?,
        poll_s: positive(ctx, &raw.poll_s, defaults::POLL_S, "slurm.poll_s", 1)?,
    })
}

#[cfg(test)]
mod tests {
    use super::valid_gres;

    #[test]
    fn gres_lists_as_sbatch_takes_them() {
        for ok in ["gpu:1", "gpu", "gpu:a100:2", "shard:1", "gpu:1,shard:2", "gpu:h100_80g:1"] {
            assert!(valid_gres(ok), "{ok}");
        }
        for bad in ["", "gpu:0", "gpu 1", "gpu:a100:x", "gpu:1:2:3", "gpu:'1'", ",gpu:1"] {
            assert!(!valid_gres(bad), "{bad}");
        }
    }
}
