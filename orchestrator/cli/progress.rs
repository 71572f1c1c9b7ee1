//! Progress on stderr: a bar for the sweep and a line per running run on a terminal, plain lines
//! otherwise (logs, CI).

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::HashMap;
use std::io::IsTerminal;
use std::time::{Duration, Instant};
use tactile_runner::{Observer, SweepEvent};

struct RunLine {
    label: String,
    bar: Option<ProgressBar>,
    last_plain: Instant,
}

/// Draws the sweep's progress.
pub struct Progress {
    multi: Option<MultiProgress>,
    overall: Option<ProgressBar>,
    lines: HashMap<String, RunLine>,
    labels: HashMap<String, String>,
    total: usize,
    done: usize,
    failed: usize,
    remaining_epochs: HashMap<String, u64>,
    /// Per running run: when its first epoch of this invocation ended and how many it has ended
    /// since (its own rate, free of the worker's start-up).
    rates: HashMap<String, (Instant, u64)>,
    /// The ETA before any run has a measured rate.
    estimate: EtaEstimate,
    plain_every: Duration,
}

/// What the ETA assumes before it has measured anything: the plan's estimated seconds per epoch of
/// one worker, and how many workers run at once.
#[derive(Debug, Clone, Copy)]
pub struct EtaEstimate {
    /// Seconds per epoch per worker (the plan's env steps per epoch over its estimated rate).
    pub epoch_s: f64,
    /// Runs at once.
    pub workers: usize,
}

impl Progress {
    /// Progress for `total` runs (`done` already finished); `labels` names runs for people;
    /// `remaining` holds the epochs each unfinished run still has to go.
    pub fn new(
        total: usize,
        done: usize,
        labels: HashMap<String, String>,
        remaining: HashMap<String, u64>,
        estimate: EtaEstimate,
    ) -> Progress {
        let tty = std::io::stderr().is_terminal();
        let (multi, overall) = if tty {
            let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
            let bar = multi.add(ProgressBar::new(total as u64));
            bar.set_style(
                ProgressStyle::with_template("{prefix:.bold} [{bar:30.cyan/blue}] {pos}/{len} runs done {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            bar.set_prefix("sweep");
            bar.set_position(done as u64);
            (Some(multi), Some(bar))
        } else {
            (None, None)
        };
        Progress {
            multi,
            overall,
            lines: HashMap::new(),
            labels,
            total,
            done,
            failed: 0,
            remaining_epochs: remaining,
            rates: HashMap::new(),
            estimate,
            plain_every: Duration::from_secs(10),
        }
    }

    fn label(&self, run_id: &str) -> String {
        self.labels.get(run_id).cloned().unwrap_or_else(|| run_id.to_string())
    }

    /// Epochs left over (epochs per second of one worker × workers busy). One worker's rate is
    /// the mean of the running runs' own rates once one has two epochs 5 s apart (the first epoch
    /// also pays the worker's start-up); the plan's estimate until then.
    fn eta(&self) -> String {
        let left: u64 = self.remaining_epochs.values().sum();
        let measured: Vec<f64> = self
            .rates
            .values()
            .filter_map(|(since, n)| {
                let dt = since.elapsed().as_secs_f64();
                (*n >= 1 && dt >= 5.0).then(|| *n as f64 / dt)
            })
            .collect();
        let per_worker = if measured.is_empty() {
            1.0 / self.estimate.epoch_s.max(1e-9)
        } else {
            measured.iter().sum::<f64>() / measured.len() as f64
        };
        let busy = self.remaining_epochs.len().min(self.estimate.workers.max(1)).max(1);
        format!("ETA {}", human_duration(left as f64 / (per_worker * busy as f64)))
    }

    fn summary(&self, running: usize) -> String {
        format!("{} running, {} failed, {}", running, self.failed, self.eta())
    }

    /// The run's line is over: remove it (and its bar).
    fn end_line(&mut self, run_id: &str) {
        if let Some(b) = self.lines.remove(run_id).and_then(|line| line.bar) {
            b.finish_and_clear();
        }
    }

    fn say(&self, text: &str) {
        match &self.multi {
            Some(m) => {
                let _ = m.println(text);
            }
            None => eprintln!("{text}"),
        }
    }
}

impl Observer for Progress {
    fn event(&mut self, event: &SweepEvent) {
        match event {
            SweepEvent::Started { run_id, attempt, resumed_from_epoch } => {
                let label = self.label(run_id);
                match resumed_from_epoch {
                    None => {
                        let bar = self.multi.as_ref().map(|m| {
                            let b = m.add(ProgressBar::new_spinner());
                            b.set_style(
                                ProgressStyle::with_template("  {prefix} {msg}")
                                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                            );
                            b.set_prefix(label.clone());
                            b.set_message("starting");
                            b
                        });
                        if self.multi.is_none() {
                            eprintln!("started  {label} (attempt {attempt})");
                        }
                        self.lines.insert(run_id.clone(), RunLine { label, bar, last_plain: Instant::now() });
                    }
                    Some(e) if *e > 0 => self.say(&format!("resumed  {label} after epoch {e}")),
                    Some(_) => {}
                }
            }
            SweepEvent::Progress { run_id, epoch, epochs, steps_per_s, consecutive_successes } => {
                self.rates.entry(run_id.clone()).and_modify(|(_, n)| *n += 1).or_insert((Instant::now(), 0));
                if let Some(left) = self.remaining_epochs.get_mut(run_id) {
                    *left = epochs.saturating_sub(*epoch);
                }
                let text = format!(
                    "epoch {epoch}/{epochs}  {steps_per_s:.0} steps/s  consecutive successes {consecutive_successes:.2}"
                );
                let eta = self.eta();
                let summary = format!("[{}/{} done, {} failed, {eta}]", self.done, self.total, self.failed);
                if let Some(line) = self.lines.get_mut(run_id) {
                    match &line.bar {
                        Some(b) => b.set_message(text),
                        None if line.last_plain.elapsed() >= self.plain_every || epoch == epochs => {
                            eprintln!("progress {}  {text}  {summary}", line.label);
                            line.last_plain = Instant::now();
                        }
                        None => {}
                    }
                }
            }
            SweepEvent::Finished { run_id, score } => {
                self.done += 1;
                self.remaining_epochs.remove(run_id);
                self.rates.remove(run_id);
                self.end_line(run_id);
                if let Some(o) = &self.overall {
                    o.set_position(self.done as u64);
                }
                self.say(&format!(
                    "finished {}  score {score:.3}  [{}/{} done]",
                    self.label(run_id),
                    self.done,
                    self.total
                ));
            }
            SweepEvent::Retry { run_id, message } => {
                self.end_line(run_id);
                self.say(&format!("retry    {}: {message}", self.label(run_id)));
            }
            SweepEvent::Failed { run_id, message } => {
                self.failed += 1;
                self.remaining_epochs.remove(run_id);
                self.rates.remove(run_id);
                self.end_line(run_id);
                self.say(&format!("FAILED   {}: {message}", self.label(run_id)));
            }
            SweepEvent::Warning { run_id, message } => self.say(&format!("warning  {}: {message}", self.label(run_id))),
            SweepEvent::Stopping { forced } => {
                if *forced {
                    self.say("stopping: killing the workers (their runs resume from the last checkpoint)");
                } else {
                    self.say("stopping: workers are writing checkpoints; press Ctrl-C again to kill them");
                }
            }
        }
    }

    fn note(&mut self, text: &str) {
        self.say(&format!("tactile: {text}"));
    }

    fn tick(&mut self, running: usize, _queued: usize) {
        let s = self.summary(running);
        if let Some(o) = &self.overall {
            o.set_message(s);
        }
    }

    fn tick_every(&self) -> Option<Duration> {
        // Only a terminal's bar has a clock (the ETA) to redraw.
        self.overall.as_ref().map(|_| Duration::from_secs(1))
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(o) = &self.overall {
            o.finish_and_clear();
        }
        for line in self.lines.values() {
            if let Some(b) = &line.bar {
                b.finish_and_clear();
            }
        }
    }
}

/// `1h 05m`, `3m 20s`, `42s`.
pub fn human_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h {:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}
