//! Typed errors of the library. Every variant names the offending quantity,
//! its value and what would have been allowed, so that the command line can
//! add the file and key and show it to the user unchanged.

use thiserror::Error;

/// Errors returned by porelab's models and procedures.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// An input value outside its physical or numerical range.
    #[error("invalid {name} = {value}: {allowed}")]
    Invalid {
        /// Name of the quantity (a config key where one exists).
        name: String,
        /// The value that was given.
        value: String,
        /// What is allowed instead.
        allowed: String,
    },
    /// A time step larger than the stability limit of the contact model.
    #[error(
        "time step {dt_s:e} s is unstable: it must not exceed {limit_s:e} s \
         ({reason}); leave it unset to use the automatic step"
    )]
    UnstableTimeStep {
        /// The requested step (s).
        dt_s: f64,
        /// The largest stable step (s).
        limit_s: f64,
        /// Which criterion sets the limit.
        reason: String,
    },
    /// Malformed tabular input (packing CSV and the like).
    #[error("{source_name}, line {line}: {message}")]
    Parse {
        /// File or stream name.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A value of an experiment file's key outside what is allowed.
    #[error("{key} = {value}: {allowed}")]
    Config {
        /// The key as the user typed it, with its section: `[mould] diameter_mm`.
        key: String,
        /// The value in the key's unit.
        value: String,
        /// What is allowed instead.
        allowed: String,
    },
    /// Any other problem with an experiment file's key.
    #[error("{key}: {message}")]
    Key {
        /// The key as the user typed it.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A solver produced a non-finite or diverging quantity: no result.
    #[error("{solver}: {quantity} became {value} at iteration {iteration}; {cause}")]
    Numerical {
        /// The solver.
        solver: String,
        /// The iteration or time step.
        iteration: usize,
        /// What became invalid.
        quantity: String,
        /// Its value.
        value: String,
        /// The likely cause and what to do.
        cause: String,
    },
    /// A procedure could not reach its goal.
    #[error("{0}")]
    Procedure(String),
    /// The job would not fit in this machine's memory (checked before the
    /// allocation); the message says what to lower.
    #[error("{0}")]
    OutOfMemory(String),
    /// A stop was requested while it ran (see [`crate::interrupt`]).
    #[error(
        "interrupted: a stop was requested (Ctrl-C or SIGTERM) before the computation finished"
    )]
    Interrupted,
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(name: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Error::Invalid {
            name: name.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }
}

impl Error {
    /// Shorthand for [`Error::Config`].
    pub fn config(key: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Error::Config {
            key: key.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }
}

/// Result alias of the library.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "must be a finite number > 0"))
    }
}

/// Checks that `value` is finite and within `[lo, hi]`.
pub fn require_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            value,
            &format!("must lie in [{lo}, {hi}]"),
        ))
    }
}
