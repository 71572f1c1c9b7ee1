//! One worker process: how it is started, how its lines are read, how it is stopped.

use crate::{RunnerError, sys};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

/// The command that trains one run; `--run-dir DIR` is appended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkerCommand {
    /// Program.
    pub program: String,
    /// Arguments before `--run-dir`.
    pub args: Vec<String>,
    /// Extra environment.
    pub env: Vec<(String, String)>,
}

impl WorkerCommand {
    /// The command as one line, for messages.
    pub fn display(&self) -> String {
        std::iter::once(self.program.as_str()).chain(self.args.iter().map(String::as_str)).collect::<Vec<_>>().join(" ")
    }
}

/// What a worker's thread sends.
#[derive(Debug)]
pub enum Pipe {
    /// A stdout line.
    Line(String),
    /// The process exited (after its stdout closed): its exit code, `None` if killed by a signal.
    Exited(Option<i32>),
}

/// A running worker. Its thread owns the child process: it forwards stdout lines, then waits for
/// the exit and reports it, so the runner wakes up the moment a worker speaks or ends.
pub struct Worker {
    /// Its pid (also its process group id).
    pub pid: u32,
    /// When it last said something.
    pub last_heard: Instant,
    /// When it was asked to stop, if it was.
    pub stop_sent: Option<Instant>,
    /// Killed for silence.
    pub timed_out: bool,
    /// Sent SIGKILL (its exit is on the way).
    pub killed: bool,
}

impl Worker {
    /// Start `cmd --run-dir run_dir` in its own process group with stderr going to `stderr_file`,
    /// and a thread that hands its stdout lines, then its exit, to `send`.
    pub fn spawn(
        cmd: &WorkerCommand,
        run_dir: &Path,
        stderr_file: &Path,
        send: impl Fn(Pipe) + Send + 'static,
    ) -> Result<Worker, RunnerError> {
        if let Some(dir) = stderr_file.parent() {
            std::fs::create_dir_all(dir)
                .map_err(|e| RunnerError::Io { context: format!("creating {}", dir.display()), source: e })?;
        }
        let stderr = std::fs::File::create(stderr_file)
            .map_err(|e| RunnerError::Io { context: format!("creating {}", stderr_file.display()), source: e })?;
        let mut command = Command::new(&cmd.program);
        command.args(&cmd.args).arg("--run-dir").arg(run_dir);
        command.envs(cmd.env.iter().map(|(k, v)| (k, v)));
        command.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::from(stderr));
        {
            use std::os::unix::process::CommandExt;
            // Own process group: a terminal's Ctrl-C reaches the orchestrator only, which then
            // stops the workers in order.
            command.process_group(0);
        }
        sys::set_parent_death_signal(&mut command);
        let mut child = command.spawn().map_err(|e| RunnerError::Spawn { program: cmd.display(), source: e })?;
        let pid = child.id();
        let stdout = child.stdout.take();
        std::thread::spawn(move || forward(child, stdout, &send));
        Ok(Worker { pid, last_heard: Instant::now(), stop_sent: None, timed_out: false, killed: false })
    }

    /// Ask the worker to checkpoint and stop (SIGTERM to its group), once.
    pub fn request_stop(&mut self) {
        if self.stop_sent.is_none() {
            sys::signal_group(self.pid, sys::SIGTERM);
            self.stop_sent = Some(Instant::now());
        }
    }

    /// Kill the worker's group.
    pub fn kill(&mut self) {
        sys::signal_group(self.pid, sys::SIGKILL);
        self.killed = true;
    }
}

fn forward(mut child: Child, stdout: Option<std::process::ChildStdout>, send: &impl Fn(Pipe)) {
    if let Some(out) = stdout {
        let mut reader = BufReader::new(out);
        let mut buf = Vec::new();
        loop {
            buf.clear();
            match reader.read_until(b'\n', &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
            while buf.last().is_some_and(|b| *b == b'\n' || *b == b'\r') {
                buf.pop();
            }
            // A line that is not UTF-8 is no protocol event: it goes on, bytes escaped, to be
            // logged as a warning; the worker is not cut off for it.
            let line = String::from_utf8(buf.clone()).unwrap_or_else(|_| buf.escape_ascii().to_string());
            // If the runner is gone, `send` goes nowhere; keep reading so the worker never blocks.
            send(Pipe::Line(line));
        }
    }
    let code = child.wait().ok().and_then(|s| s.code());
    send(Pipe::Exited(code));
}

/// The last `max` bytes of a file, as text (for keeping a crashed worker's stderr in the index).
pub fn tail(path: &Path, max: u64) -> String {
    let Ok(mut f) = std::fs::File::open(path) else { return String::new() };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(max)));
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).into_owned()
}
