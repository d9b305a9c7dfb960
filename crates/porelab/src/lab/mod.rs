//! Lab procedures.
