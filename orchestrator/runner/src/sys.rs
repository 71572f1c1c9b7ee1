//! The few Unix calls the runner needs, wrapped so the rest of the crate stays safe.
#![allow(unsafe_code)]

/// Send `signal` to the process group `pgid` (the worker and its children).
pub fn signal_group(pgid: u32, signal: i32) {
    // SAFETY: killpg has no memory-safety preconditions; a stale pgid only yields ESRCH.
    unsafe {
        libc::killpg(pgid as libc::pid_t, signal);
    }
}

/// Is process `pid` alive (and ours to signal)?
pub fn alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks for existence.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

/// CPU time (user + system) this process has used so far, in seconds (children excluded).
pub fn self_cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the zeroed struct we pass and nothing else.
    unsafe {
        let mut usage: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut usage) != 0 {
            return 0.0;
        }
        let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
        t(usage.ru_utime) + t(usage.ru_stime)
    }
}

/// Let a closed stdout end this process quietly, as a Unix filter does (`tactile plan check PLAN |
/// head -1`): SIGPIPE's default action instead of Rust's ignored SIGPIPE, under which `println!`
/// panics with a backtrace. Only for commands that print: `tactile run` keeps SIGPIPE ignored,
/// since it writes to its workers' pipes, where a closed pipe is a worker gone and must be handled,
/// not the orchestrator's death.
pub fn quiet_on_closed_stdout() {
    // SAFETY: signal() with SIG_DFL installs no handler; it is called once, before any thread.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// SIGTERM.
pub const SIGTERM: i32 = libc::SIGTERM;
/// SIGKILL.
pub const SIGKILL: i32 = libc::SIGKILL;

/// In the child, before exec: ask the kernel to send SIGTERM when the parent thread dies, so a
/// worker whose orchestrator is killed checkpoints and stops instead of running on unobserved.
pub fn set_parent_death_signal(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0);
            Ok(())
        });
    }
}
