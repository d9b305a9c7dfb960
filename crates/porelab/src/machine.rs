//! Facts about the machine a run is on, for estimates before large work and
//! for the run's record: memory available, peak memory used (Linux /proc;
//! `None` elsewhere).

/// Bytes of memory available (MemAvailable), if known.
pub fn available_memory() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Peak resident memory of this process (VmHWM of /proc/self/status), if known.
pub fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses work that needs `bytes` of memory when more than 90 % of what is
/// available: the message says what (`what`, e.g. "a 512³ grid"), the
/// numbers, and how to lower them (`lower`). Returns the memory available,
/// if known.
pub fn fits_in_memory(bytes: f64, what: &str, lower: &str) -> crate::error::Result<Option<f64>> {
    let avail = available_memory();
    match avail {
        Some(a) if bytes > 0.9 * a => Err(crate::error::Error::OutOfMemory(format!(
            "{what}: about {} of memory needed, {} available: {lower}",
            crate::numerics::human_bytes(bytes),
            crate::numerics::human_bytes(a)
        ))),
        _ => Ok(avail),
    }
}
