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
    /// Per running run: when its worker was launched, until its first epoch ends.
    launched: HashMap<String, Instant>,
    /// Per running run: when its last epoch ended (the rest, to its result, is the end of a run).
    last_epoch: HashMap<String, Instant>,
    /// Measured seconds from a worker's launch to its first epoch's end, less that epoch.
    startups: Vec<f64>,
    /// Measured seconds from a run's last epoch to its result (final evaluation, recording).
    endings: Vec<f64>,
    /// The ETA before any run has a measured rate.
    estimate: EtaEstimate,
    plain_every: Duration,
}

/// What the ETA assumes before it has measured anything: the plan's estimated seconds per epoch of
/// one worker, how many workers run at once, and what a run costs besides its epochs.
#[derive(Debug, Clone, Copy)]
pub struct EtaEstimate {
    /// Seconds per epoch per worker (the plan's env steps per epoch over its estimated rate).
    pub epoch_s: f64,
    /// Runs at once.
    pub workers: usize,
    /// Seconds from a worker's launch to its first epoch, besides the epoch (importing torch and
    /// rl_games, building the scene and the learner); [`STARTUP_S`] until one is measured.
    pub startup_s: f64,
    /// Seconds from a run's last epoch to its result (the final evaluation episodes and their
    /// recording); [`ENDING_S`] until one is measured.
    pub ending_s: f64,
}

/// A worker's start-up before its first epoch, as assumed until one is measured: what a CPU
/// worker of the quickstart took on the 2-core development machine (9.7 s from launch to the start
/// of its first epoch, 2026-12-18; the first run that reports an epoch replaces it with its own).
pub const STARTUP_S: f64 = 10.0;

/// A run's end after its last epoch, as assumed until one is measured: 1.5 s measured there
/// without evaluation episodes (the final checkpoint and `result.json`); recorded evaluation
/// episodes add their length.
pub const ENDING_S: f64 = 2.0;

impl EtaEstimate {
    /// The estimate for `workers` workers at `epoch_s` seconds per epoch, with the assumed
    /// start-up and ending.
    pub fn new(epoch_s: f64, workers: usize) -> EtaEstimate {
        EtaEstimate { epoch_s, workers, startup_s: STARTUP_S, ending_s: ENDING_S }
    }
}

/// The mean of `v`, or `default` when it is empty.
fn mean_or(v: &[f64], default: f64) -> f64 {
    if v.is_empty() { default } else { v.iter().sum::<f64>() / v.len() as f64 }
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
            launched: HashMap::new(),
            last_epoch: HashMap::new(),
            startups: Vec::new(),
            endings: Vec::new(),
            estimate,
            plain_every: Duration::from_secs(10),
        }
    }

    fn label(&self, run_id: &str) -> String {
        self.labels.get(run_id).cloned().unwrap_or_else(|| run_id.to_string())
    }

    /// The time left: every unfinished run's work (its epochs left at one worker's rate, its
    /// start-up if its first epoch has not ended, and its ending) shared by the workers busy, and
    /// never less than the longest single run's. One worker's rate is the mean of the running
    /// runs' own rates once one has two epochs 5 s apart (the first epoch also pays the worker's
    /// start-up); the plan's estimate until then. Start-up and ending are the means measured in
    /// this invocation, the estimate's until a run has shown one.
    fn eta(&self) -> String {
        let measured: Vec<f64> = self
            .rates
            .values()
            .filter_map(|(since, n)| {
                let dt = since.elapsed().as_secs_f64();
                (*n >= 1 && dt >= 5.0).then(|| *n as f64 / dt)
            })
            .collect();
        let epoch_s = if measured.is_empty() {
            self.estimate.epoch_s.max(1e-9)
        } else {
            measured.len() as f64 / measured.iter().sum::<f64>()
        };
        let startup = mean_or(&self.startups, self.estimate.startup_s);
        let ending = mean_or(&self.endings, self.estimate.ending_s);
        let per_run = self.remaining_epochs.iter().map(|(id, left)| {
            let to_start = match (self.rates.contains_key(id), self.launched.get(id)) {
                (true, _) => 0.0,
                (false, Some(at)) => (startup - at.elapsed().as_secs_f64()).max(0.0),
                (false, None) => startup,
            };
            *left as f64 * epoch_s + to_start + ending
        });
        let (total, longest) = per_run.fold((0.0_f64, 0.0_f64), |(t, m), x| (t + x, m.max(x)));
        let busy = self.remaining_epochs.len().min(self.estimate.workers.max(1)).max(1);
        format!("ETA {}", human_duration((total / busy as f64).max(longest)))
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
                        self.launched.insert(run_id.clone(), Instant::now());
                        self.lines.insert(run_id.clone(), RunLine { label, bar, last_plain: Instant::now() });
                    }
                    Some(e) if *e > 0 => self.say(&format!("resumed  {label} after epoch {e}")),
                    Some(_) => {}
                }
            }
            SweepEvent::Progress { run_id, epoch, epochs, steps_per_s, consecutive_successes } => {
                let now = Instant::now();
                if let Some(at) = self.launched.remove(run_id) {
                    // The first epoch of this worker: its start-up is the time since launch, less
                    // one epoch at the rate the plan assumes.
                    self.startups.push((now.duration_since(at).as_secs_f64() - self.estimate.epoch_s).max(0.0));
                }
                self.last_epoch.insert(run_id.clone(), now);
                self.rates.entry(run_id.clone()).and_modify(|(_, n)| *n += 1).or_insert((now, 0));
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
                self.launched.remove(run_id);
                if let Some(at) = self.last_epoch.remove(run_id) {
                    self.endings.push(at.elapsed().as_secs_f64());
                }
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
                // The next attempt starts a new worker (and measures its own rate).
                self.rates.remove(run_id);
                self.last_epoch.remove(run_id);
                self.say(&format!("retry    {}: {message}", self.label(run_id)));
            }
            SweepEvent::Failed { run_id, message } => {
                self.failed += 1;
                self.remaining_epochs.remove(run_id);
                self.rates.remove(run_id);
                self.launched.remove(run_id);
                self.last_epoch.remove(run_id);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn progress(runs: &[(&str, u64)], workers: usize) -> Progress {
        let remaining = runs.iter().map(|(id, n)| (id.to_string(), *n)).collect();
        Progress::new(runs.len(), 0, HashMap::new(), remaining, EtaEstimate::new(0.1, workers))
    }

    #[test]
    fn a_short_run_is_mostly_its_start_up_and_ending() {
        // 20 epochs of 0.1 s: 2 s of epochs, but the worker's start-up and the final evaluation
        // are most of the run.
        let p = progress(&[("a", 20)], 1);
        assert_eq!(p.eta(), format!("ETA {}", human_duration(2.0 + STARTUP_S + ENDING_S)));
    }

    #[test]
    fn measured_start_ups_and_endings_replace_the_assumed_ones() {
        let mut p = progress(&[("a", 10), ("b", 10)], 1);
        p.startups = vec![30.0, 50.0];
        p.endings = vec![6.0];
        // Neither has started: each pays 40 s of start-up, 1 s of epochs and 6 s of ending.
        assert_eq!(p.eta(), "ETA 1m 34s");
        // A run past its first epoch pays no start-up any more.
        p.rates.insert("a".into(), (Instant::now(), 0));
        assert_eq!(p.eta(), "ETA 54s");
    }

    #[test]
    fn with_more_workers_than_runs_the_longest_run_bounds_the_eta() {
        let p = progress(&[("a", 100), ("b", 10)], 4);
        // (26 + 17) / 2 would be 21.5 s; "a" alone takes 26 s.
        assert_eq!(p.eta(), format!("ETA {}", human_duration(10.0 + STARTUP_S + ENDING_S)));
    }
}
