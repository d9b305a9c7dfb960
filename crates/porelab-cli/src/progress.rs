//! Progress of a long run on stderr: indicatif's bar on a terminal and,
//! where stderr is not one (a log file, `nohup`, a batch job), a plain line
//! at most every `PORELAB_PROGRESS_INTERVAL_S` seconds (60 by default), so
//! that the log of a run of hours shows how far it is. A caller that shows
//! progress its own way (the Python package) sees every update as an
//! [`Event`], with or without `--quiet`, through [`observed`].

use indicatif::{ProgressBar, ProgressStyle};
use std::cell::RefCell;
use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Seconds between two plain progress lines when stderr is not a terminal.
pub const INTERVAL_VAR: &str = "PORELAB_PROGRESS_INTERVAL_S";

/// One update of a bar or spinner, or a line printed above it.
#[derive(Clone, Copy, Debug)]
pub struct Event<'a> {
    /// The bar's label ("deposition", "vibration", "flow", "streamlines",
    /// "consolidation", …), or a line's stage.
    pub stage: &'a str,
    /// A bar's position and length in `unit`; none for a spinner or a line.
    pub position: Option<(u64, u64)>,
    /// The unit of `position` ("" for a count).
    pub unit: &'a str,
    /// The message beside the bar, or the line.
    pub message: &'a str,
    /// Whether this is a line (a finished step, a stage begun) rather than an update.
    pub line: bool,
}

/// Where the events of the bars go, besides the terminal.
pub type Observer = Arc<dyn Fn(&Event) + Send + Sync>;

thread_local! {
    static OBSERVER: RefCell<Option<Observer>> = const { RefCell::new(None) };
}

/// Runs `f` with `observer` seeing every bar made on this thread while it
/// runs (and every [`line`] said on it, and those of the pools of
/// [`crate::thread_pool`] made meanwhile), quiet or not.
pub fn observed<T>(observer: Observer, f: impl FnOnce() -> T) -> T {
    /// Puts the previous observer back, also when `f` unwinds.
    struct Restore(Option<Observer>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let previous = self.0.take();
            OBSERVER.with(|o| *o.borrow_mut() = previous);
        }
    }
    let _restore = Restore(OBSERVER.with(|o| o.borrow_mut().replace(observer)));
    f()
}

/// This thread's observer, if any.
fn observer() -> Option<Observer> {
    OBSERVER.with(|o| o.borrow().clone())
}

/// `builder`, whose threads get this thread's observer (if any), so that a
/// pool made under [`observed`] reports to it too.
pub fn inherited(builder: rayon::ThreadPoolBuilder) -> rayon::ThreadPoolBuilder {
    match observer() {
        Some(o) => builder.start_handler(move |_| {
            OBSERVER.with(|slot| *slot.borrow_mut() = Some(Arc::clone(&o)))
        }),
        None => builder,
    }
}

/// Prints `text` on stderr unless `quiet`, and passes it to this thread's
/// observer as a line of `stage`.
pub fn line(quiet: bool, stage: &str, text: &str) {
    if !quiet {
        eprintln!("{text}");
    }
    if let Some(o) = observer() {
        observe_line(&o, stage, text);
    }
}

/// `text` as a line of `stage` to `o`, without its indentation.
fn observe_line(o: &Observer, stage: &str, text: &str) {
    o(&Event {
        stage,
        position: None,
        unit: "",
        message: text.trim_start(),
        line: true,
    });
}

/// A progress bar or spinner, or its plain lines in a log; hidden with
/// `--quiet`; its updates go to the observer of the thread that made it.
pub struct Progress {
    bar: ProgressBar,
    log: Option<Mutex<LogLines>>,
    label: &'static str,
    /// Unit of position and length; `None` for a spinner (no position).
    unit: Option<&'static str>,
    observer: Option<Observer>,
}

/// The plain lines' clock.
struct LogLines {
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
        let observer = observer();
        if quiet {
            bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
            return Progress {
                bar,
                log: None,
                label,
                unit,
                observer,
            };
        }
        let log = (!std::io::stderr().is_terminal()).then(|| {
            let now = Instant::now();
            Mutex::new(LogLines {
                every: log_interval(),
                started: now,
                last: now,
            })
        });
        Progress {
            bar,
            log,
            label,
            unit,
            observer,
        }
    }

    /// Sets the position (in the bar's unit).
    pub fn set_position(&self, pos: u64) {
        self.bar.set_position(pos);
        self.log_line();
        self.observe();
    }

    /// Sets the position and the message together (one log line, one event).
    pub fn update(&self, pos: u64, message: String) {
        self.bar.set_message(message);
        self.set_position(pos);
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
        self.observe();
    }

    /// Advances a spinner.
    pub fn tick(&self) {
        self.bar.tick();
    }

    /// Prints `line` above the bar (or as it is, without a terminal), unless
    /// quiet, and passes it to the observer.
    pub fn println(&self, line: String) {
        if let Some(o) = &self.observer {
            observe_line(o, self.label, &line);
        }
        if self.log.is_some() {
            eprintln!("{line}");
        } else if !self.bar.is_hidden() {
            self.bar.println(line);
        }
    }

    /// Passes the bar's state to the observer.
    fn observe(&self) {
        let Some(o) = &self.observer else { return };
        let message = self.bar.message();
        o(&Event {
            stage: self.label,
            position: self
                .unit
                .map(|_| (self.bar.position(), self.bar.length().unwrap_or(0))),
            unit: self.unit.unwrap_or(""),
            message: &message,
            line: false,
        });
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
        match self.unit {
            Some(unit) => eprintln!(
                "  {}: {}/{}{}{unit}{sep}{message} ({elapsed})",
                self.label,
                self.bar.position(),
                self.bar.length().unwrap_or(0),
                if unit.is_empty() { "" } else { " " }
            ),
            None => eprintln!("  {}: {message} ({elapsed})", self.label),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// What an observer saw, as (stage, position, message, line).
    type Seen = Arc<Mutex<Vec<(String, Option<(u64, u64)>, String, bool)>>>;

    fn recorder() -> (Observer, Seen) {
        let seen: Seen = Arc::default();
        let s = Arc::clone(&seen);
        let o: Observer = Arc::new(move |e: &Event| {
            s.lock()
                .unwrap()
                .push((e.stage.into(), e.position, e.message.into(), e.line))
        });
        (o, seen)
    }

    #[test]
    fn a_quiet_bar_reports_its_updates_and_lines_to_the_observer_of_its_thread() {
        let (o, seen) = recorder();
        observed(o, || {
            let bar = Progress::bar(true, 10, "{bar}", "deposition", "µm");
            bar.set_position(4);
            bar.set_message("layer 1".into());
            bar.println("  step 1 done".into());
            let spinner = Progress::spinner(true, "{msg}", "flow");
            spinner.set_message("iteration 3".into());
            line(true, "run", "[1/2] pack");
        });
        let seen = seen.lock().unwrap().clone();
        let s = |stage: &str, pos, msg: &str, line| (stage.to_string(), pos, msg.to_string(), line);
        assert_eq!(
            seen,
            vec![
                s("deposition", Some((4, 10)), "", false),
                s("deposition", Some((4, 10)), "layer 1", false),
                s("deposition", None, "step 1 done", true),
                s("flow", None, "iteration 3", false),
                s("run", None, "[1/2] pack", true),
            ]
        );
        // Outside `observed` nothing is reported, and the observer is gone.
        Progress::bar(true, 10, "{bar}", "deposition", "µm").set_position(1);
        assert_eq!(seen.len(), 5);
        assert!(observer().is_none());
    }

    #[test]
    fn a_pool_made_under_an_observer_reports_to_it() {
        let (o, seen) = recorder();
        observed(o, || {
            let pool = crate::thread_pool(2).unwrap();
            pool.install(|| line(true, "rev", "cube 2 d50"));
        });
        // A pool made outside has no observer.
        crate::thread_pool(2)
            .unwrap()
            .install(|| line(true, "rev", "unseen"));
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 1);
        assert_eq!(seen[0].2, "cube 2 d50");
    }
}
