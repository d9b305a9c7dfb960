//! Progress of a long run on stderr: indicatif's bar on a terminal and,
//! where stderr is not one (a log file, `nohup`, a batch job), a plain line
//! at most every `PORELAB_PROGRESS_INTERVAL_S` seconds (60 by default), so
//! that the log of a run of hours shows how far it is.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Seconds between two plain progress lines when stderr is not a terminal.
pub const INTERVAL_VAR: &str = "PORELAB_PROGRESS_INTERVAL_S";

/// A progress bar or spinner, or its plain lines in a log; hidden with `--quiet`.
pub struct Progress {
    bar: ProgressBar,
    log: Option<Mutex<LogLines>>,
}

/// The plain lines' label, unit and clock.
struct LogLines {
    label: &'static str,
    /// Unit of position and length; `None` for a spinner (no position).
    unit: Option<&'static str>,
    every: Duration,
    started: Instant,
    last: Instant,
}

impl Progress {
    /// A bar of `len` in `unit`, drawn with `template` on a terminal; the log
    /// lines read `label: position/length unit · message (elapsed)`.
    pub fn bar(
        quiet: bool,
        len: u64,
        template: &str,
        label: &'static str,
        unit: &'static str,
    ) -> Self {
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(template)
                .unwrap()
                .progress_chars("=> "),
        );
        Self::with(quiet, bar, label, Some(unit))
    }

    /// A spinner with `template` on a terminal; the log lines read
    /// `label: message (elapsed)`.
    pub fn spinner(quiet: bool, template: &str, label: &'static str) -> Self {
        let bar = ProgressBar::new_spinner();
        bar.set_style(ProgressStyle::with_template(template).unwrap());
        Self::with(quiet, bar, label, None)
    }

    fn with(
        quiet: bool,
        bar: ProgressBar,
        label: &'static str,
        unit: Option<&'static str>,
    ) -> Self {
        if quiet {
            return Progress {
                bar: ProgressBar::hidden(),
                log: None,
            };
        }
        let log = (!std::io::stderr().is_terminal()).then(|| {
            let now = Instant::now();
            Mutex::new(LogLines {
                label,
                unit,
                every: log_interval(),
                started: now,
                last: now,
            })
        });
        Progress { bar, log }
    }

    /// Sets the position (in the bar's unit).
    pub fn set_position(&self, pos: u64) {
        self.bar.set_position(pos);
        self.log_line();
    }

    /// Sets the length (it may grow while the run goes on).
    pub fn set_length(&self, len: u64) {
        self.bar.set_length(len);
    }

    /// The length.
    pub fn length(&self) -> Option<u64> {
        self.bar.length()
    }

    /// Sets the message beside the bar.
    pub fn set_message(&self, message: String) {
        self.bar.set_message(message);
        self.log_line();
    }

    /// Advances a spinner.
    pub fn tick(&self) {
        self.bar.tick();
    }

    /// Prints `line` above the bar (or as it is, without a terminal), unless quiet.
    pub fn println(&self, line: String) {
        if self.log.is_some() {
            eprintln!("{line}");
        } else if !self.bar.is_hidden() {
            self.bar.println(line);
        }
    }

    /// Leaves the finished bar on the terminal.
    pub fn finish(&self) {
        self.bar.finish();
    }

    /// Removes the bar from the terminal.
    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
    }

    /// Prints a plain line if stderr is not a terminal and the interval has passed.
    fn log_line(&self) {
        let Some(log) = &self.log else { return };
        let mut l = log.lock().unwrap_or_else(|e| e.into_inner());
        if l.last.elapsed() < l.every {
            return;
        }
        l.last = Instant::now();
        let elapsed = porelab::numerics::human_time(l.started.elapsed().as_secs_f64());
        let message = self.bar.message();
        let sep = if message.is_empty() { "" } else { " · " };
        match l.unit {
            Some(unit) => eprintln!(
                "  {}: {}/{}{}{unit}{sep}{message} ({elapsed})",
                l.label,
                self.bar.position(),
                self.bar.length().unwrap_or(0),
                if unit.is_empty() { "" } else { " " }
            ),
            None => eprintln!("  {}: {message} ({elapsed})", l.label),
        }
    }
}

/// The interval of the plain lines: `PORELAB_PROGRESS_INTERVAL_S`, or 60 s.
fn log_interval() -> Duration {
    let default = Duration::from_secs(60);
    let Ok(text) = std::env::var(INTERVAL_VAR) else {
        return default;
    };
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s >= 0.0 => Duration::from_secs_f64(s),
        _ => {
            eprintln!(
                "warning: {INTERVAL_VAR} = {text:?} is not a number of seconds ≥ 0; using 60"
            );
            default
        }
    }
}
