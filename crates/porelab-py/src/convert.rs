//! What crosses the boundary: errors into exceptions, JSON documents into
//! Python objects, and a long call on its own thread with Ctrl-C and progress
//! served from the calling one.

use pyo3::exceptions::{
    PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The exception of an error of the library or of a command-line stage, with
/// the message the command line prints: bad input is `ValueError`, a job too
/// large for this machine `MemoryError`, a file that cannot be read or
/// written `OSError`, a solver that failed numerically `ArithmeticError`, an
/// interrupted call `KeyboardInterrupt`.
pub fn to_py_err(e: anyhow::Error) -> PyErr {
    let message = format!("{e:#}");
    if let Some(err) = e.downcast_ref::<porelab::Error>() {
        use porelab::Error as E;
        return match err {
            E::OutOfMemory(_) => PyMemoryError::new_err(message),
            E::Io { .. } => PyOSError::new_err(message),
            E::Numerical { .. } | E::UnstableTimeStep { .. } => {
                pyo3::exceptions::PyArithmeticError::new_err(message)
            }
            E::Interrupted => PyKeyboardInterrupt::new_err(message),
            _ => PyValueError::new_err(message),
        };
    }
    if e.chain()
        .any(|c| c.downcast_ref::<std::io::Error>().is_some())
    {
        return PyOSError::new_err(message);
    }
    PyValueError::new_err(message)
}

/// A JSON document as Python objects (dicts, lists, floats; null as None).
pub fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The progress of a running job not yet shown by the calling thread: the
/// lines said since (every one is shown), and the newest update (only the
/// newest is).
#[derive(Default)]
pub struct Progress {
    pending: Mutex<Pending>,
}

#[derive(Default)]
struct Pending {
    lines: Vec<serde_json::Value>,
    latest: Option<serde_json::Value>,
}

impl Progress {
    /// Replaces the update not yet shown.
    pub fn report(&self, event: serde_json::Value) {
        self.pending().latest = Some(event);
    }

    /// Queues a line (a finished step, a stage begun) to be shown.
    fn report_line(&self, event: serde_json::Value) {
        self.pending().lines.push(event);
    }

    fn pending(&self) -> std::sync::MutexGuard<'_, Pending> {
        self.pending.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The lines, then the newest update.
    fn take(&self) -> Vec<serde_json::Value> {
        let mut p = self.pending();
        let mut events = std::mem::take(&mut p.lines);
        events.extend(p.latest.take());
        events
    }

    /// The command line's bars and lines as events of this job: a bar's
    /// update as `{stage, done, total, unit, message}` (a spinner's without
    /// `done`, `total`, `unit`), a line as `{stage, line}`.
    fn observer(self: &Arc<Self>) -> porelab_cli::progress::Observer {
        let me = Arc::clone(self);
        Arc::new(move |e: &porelab_cli::progress::Event| {
            if e.line {
                me.report_line(serde_json::json!({ "stage": e.stage, "line": e.message }));
                return;
            }
            let mut event = serde_json::json!({ "stage": e.stage, "message": e.message });
            if let Some((done, total)) = e.position {
                event["done"] = done.into();
                event["total"] = total.into();
                event["unit"] = e.unit.into();
            }
            me.report(event);
        })
    }
}

/// How often the calling thread looks for Ctrl-C and progress.
const POLL: Duration = Duration::from_millis(50);

/// Runs `job` on a worker thread in a pool of `threads` (0: every core) with
/// the GIL released. Meanwhile the calling thread checks for Ctrl-C (a
/// request stops the library's long loops at their next check; the call then
/// raises `KeyboardInterrupt`) and passes the progress events, as dicts, to
/// `callback`: every line, and of the updates the newest (see
/// [`Progress::observer`]); an exception in the callback stops the job the
/// same way and is raised.
pub fn run_job<T: Send>(
    py: Python<'_>,
    threads: usize,
    callback: Option<&Bound<'_, PyAny>>,
    job: impl FnOnce(&Progress) -> anyhow::Result<T> + Send,
) -> PyResult<T> {
    let progress = Arc::new(Progress::default());
    porelab::interrupt::clear();
    let mut stop: Option<PyErr> = None;
    let deliver = |stop: &mut Option<PyErr>| {
        // Drained also without a callback, so that lines do not pile up.
        let events = progress.take();
        let (Some(cb), None) = (callback, stop.as_ref()) else {
            return;
        };
        for event in events {
            let shown = serde_json::to_string(&event)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))
                .and_then(|t| json_to_py(py, &t))
                .and_then(|d| cb.call1((d,)));
            if let Err(e) = shown {
                porelab::interrupt::request();
                *stop = Some(e);
                return;
            }
        }
    };
    let joined = std::thread::scope(|s| {
        let worker = s.spawn(|| -> anyhow::Result<T> {
            let pool = porelab_cli::thread_pool(threads)?;
            let observer = progress.observer();
            pool.install(|| porelab_cli::progress::observed(observer, || job(&progress)))
        });
        loop {
            let finished = py.detach(|| {
                let t = Instant::now();
                while !worker.is_finished() && t.elapsed() < POLL {
                    std::thread::sleep(Duration::from_millis(2));
                }
                worker.is_finished()
            });
            if stop.is_none() {
                if let Err(e) = py.check_signals() {
                    porelab::interrupt::request();
                    stop = Some(e);
                }
            }
            deliver(&mut stop);
            if finished {
                break;
            }
        }
        worker.join()
    });
    porelab::interrupt::clear();
    if let Some(e) = stop {
        return Err(e);
    }
    match joined {
        Ok(result) => result.map_err(to_py_err),
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown cause".into());
            Err(PyRuntimeError::new_err(format!(
                "porelab failed internally (a bug; please report it): {what}"
            )))
        }
    }
}
