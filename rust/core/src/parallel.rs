//! The thread pool every parallel kernel runs on.
//!
//! rayon's global pool can be sized only once per process, but users want to
//! change the size at run time (`contextnet3d.set_num_threads`), so we keep our
//! own pool behind a lock and rebuild it on request. Its initial size comes from
//! `CONTEXTNET3D_NUM_THREADS`, else from the number of available cores.
//!
//! Every way of choosing the size (`set_num_threads`, the environment
//! variable, the CLI's `--threads`) is bounded by [`max_threads`]: starting
//! threads is not free (10,000 took half a minute, 2^40 never returned), and
//! more threads than a few per core cannot make a CPU-bound kernel faster.

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, RwLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::error::{Error, Result};

/// Environment variable that sets the initial pool size.
pub const NUM_THREADS_VAR: &str = "CONTEXTNET3D_NUM_THREADS";

static POOL: RwLock<Option<Arc<ThreadPool>>> = RwLock::new(None);

/// Worker threads allowed per logical core.
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The bound never goes below this, so that a setting written on a larger
/// machine (say 16 threads on a 2-core CI box) still runs: 64 threads start
/// in milliseconds.
pub const MIN_MAX_THREADS: usize = 64;

/// The largest pool size accepted: 4 x the logical cores, at least 64.
pub fn max_threads() -> usize {
    default_threads().saturating_mul(MAX_THREADS_PER_CORE).max(MIN_MAX_THREADS)
}

/// Checks a requested pool size; `source` names where it came from
/// ("set_num_threads", "CONTEXTNET3D_NUM_THREADS=...", "--threads") for
/// the message. The CLI calls this for `--threads`.
pub fn check_num_threads(num_threads: usize, source: &str) -> Result<usize> {
    if num_threads == 0 {
        return Err(Error::invalid(format!("{source} needs at least 1 thread, got 0")));
    }
    let limit = max_threads();
    if num_threads > limit {
        return Err(Error::invalid(format!(
            "{source} asks for {num_threads} worker threads, more than the {limit} allowed on this \
             machine ({MAX_THREADS_PER_CORE} per logical core, {} cores, at least {MIN_MAX_THREADS}); \
             use at most {limit} (the default, one per core, is {})",
            default_threads(),
            default_threads()
        )));
    }
    Ok(num_threads)
}

/// The process that built `POOL`. A child forked after the pool started (a
/// torch DataLoader worker, multiprocessing's default on Linux) inherits the
/// pool but none of its threads: work sent to it would wait for ever, so the
/// child builds its own (see `pool`).
static POOL_PID: AtomicU32 = AtomicU32::new(0);

fn build_pool(num_threads: usize) -> Result<Arc<ThreadPool>> {
    ThreadPoolBuilder::new()
        .num_threads(num_threads)
        .thread_name(|i| format!("contextnet3d-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| Error::invalid(format!("cannot start {num_threads} worker threads: {e}")))
}

/// Pool size requested by `CONTEXTNET3D_NUM_THREADS`, if it is set.
fn threads_from_env() -> Result<Option<usize>> {
    match std::env::var(NUM_THREADS_VAR) {
        Err(_) => Ok(None),
        Ok(text) if text.trim().is_empty() => Ok(None),
        Ok(text) => match text.trim().parse::<u128>() {
            Ok(k) if k >= 1 => {
                let source = format!("{NUM_THREADS_VAR}={text:?}");
                // Beyond usize is beyond the bound too: check the largest usize,
                // whose message names the bound (the text shows what was set).
                check_num_threads(usize::try_from(k).unwrap_or(usize::MAX), &source).map(Some)
            }
            _ => Err(Error::invalid(format!(
                "{NUM_THREADS_VAR}={text:?} is not a positive whole number; \
                 set it to the number of worker threads (e.g. 4) or unset it"
            ))),
        },
    }
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn pool() -> Result<Arc<ThreadPool>> {
    let pid = std::process::id();
    let ours = || POOL_PID.load(Ordering::Acquire) == pid;
    if let Some(pool) = POOL.read().unwrap_or_else(|e| e.into_inner()).as_ref().filter(|_| ours()) {
        return Ok(Arc::clone(pool));
    }
    let mut slot = POOL.write().unwrap_or_else(|e| e.into_inner());
    let size = match slot.take() {
        Some(pool) if ours() => {
            *slot = Some(Arc::clone(&pool));
            return Ok(pool);
        }
        // The parent's pool, after a fork: the same size, new threads. The
        // old one is leaked, not dropped: its threads do not exist here.
        Some(inherited) => {
            let size = inherited.current_num_threads();
            std::mem::forget(inherited);
            size
        }
        None => threads_from_env()?.unwrap_or_else(default_threads),
    };
    let pool = build_pool(size)?;
    *slot = Some(Arc::clone(&pool));
    POOL_PID.store(pid, Ordering::Release);
    Ok(pool)
}

/// Resizes the pool. Work already running finishes on the old pool.
pub fn set_num_threads(num_threads: usize) -> Result<()> {
    check_num_threads(num_threads, "set_num_threads")?;
    let pool = build_pool(num_threads)?;
    let mut slot = POOL.write().unwrap_or_else(|e| e.into_inner());
    if POOL_PID.swap(std::process::id(), Ordering::AcqRel) != std::process::id() {
        // Inherited across a fork: its threads do not exist here (see `pool`).
        std::mem::forget(slot.take());
    }
    *slot = Some(pool);
    Ok(())
}

/// Number of worker threads the kernels use.
pub fn num_threads() -> Result<usize> {
    Ok(pool()?.current_num_threads())
}

/// Runs `work` inside the pool, so its rayon calls use our threads.
pub fn install<R: Send>(work: impl FnOnce() -> R + Send) -> Result<R> {
    Ok(pool()?.install(work))
}

/// Held by every test that resizes the process-wide pool: the tests run in
/// parallel, and one resizing it under another would let that one measure
/// the wrong thread count.
#[cfg(test)]
pub(crate) static RESIZING: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resizing_changes_the_pool_seen_by_install() {
        let _pool = RESIZING.lock().unwrap_or_else(|e| e.into_inner());
        set_num_threads(3).unwrap();
        assert_eq!(install(rayon::current_num_threads).unwrap(), 3);
        set_num_threads(1).unwrap();
        assert_eq!(num_threads().unwrap(), 1);
    }

    #[test]
    fn zero_threads_is_refused() {
        assert!(set_num_threads(0).is_err());
    }

    #[test]
    fn more_threads_than_the_bound_are_refused_at_once() {
        let limit = max_threads();
        assert!(limit >= MIN_MAX_THREADS && limit >= MAX_THREADS_PER_CORE * default_threads());
        for asked in [limit + 1, 10_000, 1 << 40, usize::MAX] {
            let err = set_num_threads(asked).unwrap_err().to_string();
            assert!(err.contains(&format!("asks for {asked} worker threads")), "{err}");
            assert!(err.contains(&format!("use at most {limit}")), "{err}");
        }
        assert_eq!(check_num_threads(limit, "--threads").unwrap(), limit);
        assert!(check_num_threads(0, "--threads").unwrap_err().to_string().starts_with("--threads needs at least 1"));
    }
}
