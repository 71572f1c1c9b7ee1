//! A real single-node Slurm for the tests, started once per test binary by
//! `tests/slurm/cluster.sh serve`. The script holds the daemons' pids and stops them when its
//! stdin closes; its stdin is a pipe whose only writer is this process, so the daemons go
//! whenever the test binary ends, however it ends (normal exit, panic, `kill -9`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::{Mutex, OnceLock};

/// A started cluster.
pub struct Cluster {
    /// Its `slurm.conf`; clients find the cluster through `SLURM_CONF`.
    pub conf: PathBuf,
    /// The folder of its state and logs.
    pub dir: PathBuf,
    // Held open for the life of the process; dropping it (at exit) stops the daemons.
    _serve: Mutex<(Child, ChildStdin)>,
}

impl Cluster {
    /// A Slurm client command (`squeue`, `scancel`, ...) pointed at this cluster.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

static CLUSTER: OnceLock<Result<Cluster, String>> = OnceLock::new();

fn installed() -> Result<(), String> {
    for p in ["/usr/sbin/slurmctld", "/usr/sbin/slurmd", "/usr/sbin/munged"] {
        if !Path::new(p).exists() {
            return Err(format!(
                "{p} is missing; install Slurm with `tests/slurm/cluster.sh install` (as root: apt-get install slurmctld slurmd slurm-client munge)"
            ));
        }
    }
    if Command::new("sbatch").arg("--version").output().is_err() {
        return Err("`sbatch` is not on the PATH; install Slurm with `tests/slurm/cluster.sh install`".into());
    }
    let uid = Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    if uid != "0" {
        return Err("the test cluster runs its daemons as root, and these tests do not run as root".into());
    }
    Ok(())
}

fn start() -> Result<Cluster, String> {
    installed()?;
    let dir = std::env::temp_dir().join(format!("tactile-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let script = super::root().join("tests/slurm/cluster.sh");
    let mut child = Command::new("bash")
        .arg(&script)
        .arg("serve")
        .arg(&dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("starting {}: {e}", script.display()))?;
    let stdin = child.stdin.take().ok_or("no stdin")?;
    let stdout = child.stdout.take().ok_or("no stdout")?;
    let mut conf = None;
    for line in BufReader::new(stdout).lines() {
        let Ok(line) = line else { break };
        if let Some(c) = line.strip_prefix("export SLURM_CONF=") {
            conf = Some(PathBuf::from(c));
        }
        if line == "ready" {
            break;
        }
    }
    match conf {
        Some(conf) => Ok(Cluster { conf, dir, _serve: Mutex::new((child, stdin)) }),
        None => {
            let out = child.wait_with_output().map_err(|e| e.to_string())?;
            Err(format!("the test cluster did not start:\n{}", String::from_utf8_lossy(&out.stderr)))
        }
    }
}

/// The cluster, started on first use; `None` (after printing why) when Slurm is not installed
/// or does not start here. With `TACTILE_REQUIRE_SLURM=1` that is a failure instead. The
/// message goes straight to stderr, past the test harness's capture, so a skip is never silent.
pub fn cluster(test: &str) -> Option<&'static Cluster> {
    match CLUSTER.get_or_init(start) {
        Ok(c) => Some(c),
        Err(why) => {
            assert!(
                std::env::var("TACTILE_REQUIRE_SLURM").as_deref() != Ok("1"),
                "TACTILE_REQUIRE_SLURM=1 but there is no Slurm to test against: {why}"
            );
            super::skipped(&format!("{test}: no Slurm to test against: {why}"));
            None
        }
    }
}
