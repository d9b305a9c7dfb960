//! A request to stop a long computation, from another thread: a front end's
//! Ctrl-C (the Python package) sets it, and the long loops — the Stokes and
//! Navier–Stokes iterations, the DEM's settling and vibration, the coupled
//! suspension and the oedometer — end at their next check with
//! [`Error::Interrupted`]. Nothing is written half: files are written whole
//! or not at all (see [`crate::io::write_atomic`]).
//!
//! The flag is process-wide: one request stops every computation running.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Asks every running computation to stop at its next check.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Withdraws the request (before the next computation starts).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// Whether a stop has been requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// `Err(Error::Interrupted)` once a stop has been requested.
pub fn check() -> Result<()> {
    if requested() {
        Err(Error::Interrupted)
    } else {
        Ok(())
    }
}
