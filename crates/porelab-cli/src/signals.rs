//! Ctrl-C (SIGINT) and SIGTERM as a request to stop. The library's long
//! loops end at their next check ([`porelab::interrupt`]); a pack writes its
//! checkpoint there; every file on disk stays whole; the process exits with
//! 128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM). The handler
//! is reset when it runs, so a second signal ends the process at once. A
//! signal the process was started with ignored (a shell's background job)
//! stays ignored.

use std::sync::atomic::{AtomicI32, Ordering};

/// The number of the signal that asked for the stop; 0 while none has.
static RECEIVED: AtomicI32 = AtomicI32::new(0);

/// Only async-signal-safe work: two atomic stores.
#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    RECEIVED.store(sig, Ordering::SeqCst);
    porelab::interrupt::request();
}

/// Makes SIGINT and SIGTERM a request to stop for the rest of the process.
pub fn stop_on_signals() {
    #[cfg(unix)]
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `sigaction` with a zeroed, then filled, struct and a handler
        // that only stores to atomics; the old action is read to keep an
        // ignored signal ignored.
        unsafe {
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(sig, std::ptr::null(), &mut old) != 0
                || old.sa_sigaction == libc::SIG_IGN
            {
                continue;
            }
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            action.sa_flags = libc::SA_RESETHAND | libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// The exit status of a run stopped by a signal (128 + its number), if one was.
pub fn stopped_status() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        sig => Some(128 + sig),
    }
}
