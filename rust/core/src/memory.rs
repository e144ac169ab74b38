//! Buffers whose size a caller chose, allocated so that a request too large
//! for the machine is an [`Error::OutOfMemory`] instead of an abort.
//!
//! `vec![0; n]` aborts the process when the allocator fails ("memory
//! allocation of N bytes failed") and panics with "capacity overflow" when
//! `n * size_of::<T>()` overflows; from Python either kills the interpreter or
//! raises a `PanicException`. Every size that comes from a caller goes
//! through [`try_vec`] / [`try_resize`] instead, which check, in order:
//!
//! 1. the byte count in u128 (never overflows) against `isize::MAX`, the
//!    largest allocation Rust allows;
//! 2. for requests of [`CHECK_AVAILABLE_FROM`] bytes or more, against the
//!    memory the system reports available (Linux: `MemAvailable + SwapFree`
//!    of /proc/meminfo). Linux overcommits: an allocation far beyond the free
//!    memory can succeed and the process be killed later while filling it, so
//!    the allocator's answer alone does not protect the caller;
//! 3. `Vec::try_reserve_exact`, whose failure is an error, not an abort.

use crate::error::{Error, MemoryLimit, Result};

/// Requests below this are only checked by the allocator: reading
/// /proc/meminfo costs microseconds, more than small kernels take.
pub const CHECK_AVAILABLE_FROM: u128 = 64 << 20;

/// `n` bytes as "8.0 TiB" (binary units), for messages.
pub fn human_bytes(n: u128) -> String {
    const UNITS: [&str; 7] = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut value = n as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{n} bytes")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// Bytes of memory the system can give now, where it says (Linux).
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        let kib: u64 = line[name.len()..].trim().trim_end_matches("kB").trim().parse().ok()?;
        kib.checked_mul(1024)
    };
    let available = field("MemAvailable:")?;
    Some(available.saturating_add(field("SwapFree:").unwrap_or(0)))
}

/// Refuses a request of `count` values of `T`, unless it fits the limits
/// above; for buffers that something else allocates (a library call whose
/// working memory follows `count`).
pub fn check_request<T>(count: usize, what: impl FnOnce() -> String) -> Result<()> {
    let bytes = count as u128 * std::mem::size_of::<T>() as u128;
    match limit_exceeded(bytes) {
        Some(limit) => Err(Error::OutOfMemory { what: what(), bytes, limit }),
        None => Ok(()),
    }
}

/// The limit `bytes` exceeds, if any (steps 1 and 2 above).
fn limit_exceeded(bytes: u128) -> Option<MemoryLimit> {
    if bytes > isize::MAX as u128 {
        return Some(MemoryLimit::AddressSpace);
    }
    if bytes >= CHECK_AVAILABLE_FROM {
        if let Some(available) = available_bytes() {
            if bytes > u128::from(available) {
                return Some(MemoryLimit::Available(available));
            }
        }
    }
    None
}

/// Makes `buffer` hold `len` values, new ones `fill`, or says why it cannot.
/// Shrinking never fails.
pub fn try_resize<T: Clone>(buffer: &mut Vec<T>, len: usize, fill: T, what: impl FnOnce() -> String) -> Result<()> {
    if len > buffer.capacity() {
        // The whole buffer counts: its old contents stay alive while the
        // allocator moves them.
        let bytes = len as u128 * std::mem::size_of::<T>() as u128;
        let limit = limit_exceeded(bytes)
            .or_else(|| buffer.try_reserve_exact(len - buffer.len()).err().map(|_| MemoryLimit::Refused));
        if let Some(limit) = limit {
            return Err(Error::OutOfMemory { what: what(), bytes, limit });
        }
    }
    buffer.resize(len, fill);
    Ok(())
}

/// `vec![fill; len]`, or an [`Error::OutOfMemory`] saying why not.
pub fn try_vec<T: Clone>(len: usize, fill: T, what: impl FnOnce() -> String) -> Result<Vec<T>> {
    let mut buffer = Vec::new();
    try_resize(&mut buffer, len, fill, what)?;
    Ok(buffer)
}

/// An empty Vec with room for `capacity` values, or an error saying why not.
pub fn try_with_capacity<T>(capacity: usize, what: impl FnOnce() -> String) -> Result<Vec<T>> {
    let bytes = capacity as u128 * std::mem::size_of::<T>() as u128;
    let mut buffer = Vec::new();
    let limit = limit_exceeded(bytes).or_else(|| buffer.try_reserve_exact(capacity).err().map(|_| MemoryLimit::Refused));
    match limit {
        Some(limit) => Err(Error::OutOfMemory { what: what(), bytes, limit }),
        None => Ok(buffer),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overflowing_size_is_an_error_not_a_capacity_overflow_panic() {
        let err = try_vec(usize::MAX, 0i64, || "2^64 - 1 indices".into()).unwrap_err();
        let Error::OutOfMemory { bytes, limit, .. } = &err else { panic!("{err:?}") };
        assert_eq!(*bytes, u128::from(u64::MAX) * 8);
        assert_eq!(*limit, MemoryLimit::AddressSpace);
        let text = err.to_string();
        assert!(text.starts_with("2^64 - 1 indices need 128.0 EiB (147573952589676412920 bytes)"), "{text}");
        assert!(text.contains(&isize::MAX.to_string()), "{text}");
    }

    #[test]
    fn more_than_the_machine_has_is_refused_before_allocating() {
        let Some(available) = available_bytes() else { return };
        // Twice what is available, still well below the address-space limit.
        let count = usize::try_from(available / 4 + 1).unwrap();
        let err = try_vec(count, 0i64, || "the test's buffer".into()).unwrap_err();
        let Error::OutOfMemory { limit, .. } = err else { panic!("{err:?}") };
        assert!(matches!(limit, MemoryLimit::Available(a) if a > 0));
    }

    #[test]
    fn requests_that_fit_are_filled() {
        assert_eq!(try_vec(3, 7u8, || unreachable!()).unwrap(), vec![7, 7, 7]);
        let mut buffer = vec![1u32; 5];
        try_resize(&mut buffer, 2, 0, || unreachable!()).unwrap();
        assert_eq!(buffer, vec![1, 1]);
        try_resize(&mut buffer, 4, 9, || unreachable!()).unwrap();
        assert_eq!(buffer, vec![1, 1, 9, 9]);
        assert!(try_with_capacity::<u64>(10, || unreachable!()).unwrap().capacity() >= 10);
    }

    #[test]
    fn sizes_are_written_in_binary_units() {
        assert_eq!(human_bytes(512), "512 bytes");
        assert_eq!(human_bytes(8 << 40), "8.0 TiB");
        assert_eq!(human_bytes(1536), "1.5 KiB");
    }
}
