//! The thread pool the bindings run in; the library itself never sets rayon's global pool.

use pyo3::prelude::*;
use std::sync::{Arc, RwLock};

static POOL: RwLock<Option<Arc<rayon::ThreadPool>>> = RwLock::new(None);

/// Runs `f` in the pool chosen by `set_num_threads` (rayon's default pool otherwise).
pub fn run<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let pool = POOL.read().ok().and_then(|g| g.clone());
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Sets the number of worker threads used by every fluxpy call; 0 restores the default
/// (one per core, or RAYON_NUM_THREADS).
#[pyfunction]
pub fn set_num_threads(py: Python<'_>, n: usize) -> PyResult<()> {
    let pool = if n == 0 {
        None
    } else {
        let p = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| {
                crate::errors::raise(py, "FluxError", format!("cannot start {n} threads: {e}"))
            })?;
        Some(Arc::new(p))
    };
    match POOL.write() {
        Ok(mut g) => *g = pool,
        Err(poisoned) => *poisoned.into_inner() = pool,
    }
    Ok(())
}

/// Number of worker threads fluxpy calls use now.
#[pyfunction]
pub fn get_num_threads() -> usize {
    run(rayon::current_num_threads)
}
