//! Rayon thread pools, one per requested size.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// A thread pool that could not be started.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PoolError {
    pub threads: usize,
    pub reason: String,
}

impl std::fmt::Display for PoolError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot start {} threads: {}", self.threads, self.reason)
    }
}

impl std::error::Error for PoolError {}

/// Runs `f` on a rayon pool of `threads` threads (`None` or 0: the global pool, which has one
/// thread per core unless RAYON_NUM_THREADS says otherwise). Pools are built once per size.
pub fn install<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> Result<R, PoolError> {
    match threads {
        // The current pool (the global one, outside any pool) when it has that many threads:
        // handing `f` to another pool's thread and waiting for it costs about 30 µs, as much
        // as a 1000-sample batch (measured from Python: 74 against 43 µs a call).
        None | Some(0) => Ok(f()),
        Some(t) if t == rayon::current_num_threads() => Ok(f()),
        Some(t) => Ok(pool(t)?.install(f)),
    }
}

fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, PoolError> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let mut pools = POOLS.get_or_init(Default::default).lock().unwrap_or_else(|p| p.into_inner());
    if let Some(p) = pools.get(&threads) {
        return Ok(p.clone());
    }
    let p = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("crashmc-{i}"))
            .build()
            .map_err(|e| PoolError { threads, reason: e.to_string() })?,
    );
    pools.insert(threads, p.clone());
    Ok(p)
}

/// Number of threads `install(threads, ..)` would use.
pub fn current_threads(threads: Option<usize>) -> usize {
    match threads {
        None | Some(0) => rayon::current_num_threads(),
        Some(t) => t,
    }
}
