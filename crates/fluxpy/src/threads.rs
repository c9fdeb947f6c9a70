//! The thread pools the bindings run in; the library itself never sets rayon's global pool.
//!
//! `set_num_threads(n)` with `n > 0` gives every Python thread that calls fluxpy its own
//! pool of `n` workers (made on first use), so that two Python threads running two
//! trackers run in parallel instead of queueing for one shared pool.

use pyo3::prelude::*;
use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Workers per pool asked for by `set_num_threads` (0: rayon's global pool).
static THREADS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static LOCAL: RefCell<Option<(usize, Arc<rayon::ThreadPool>)>> = const { RefCell::new(None) };
}

fn local_pool(n: usize) -> Option<Arc<rayon::ThreadPool>> {
    LOCAL.with(|cell| {
        let mut slot = cell.borrow_mut();
        if let Some((size, pool)) = slot.as_ref() {
            if *size == n {
                return Some(pool.clone());
            }
        }
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .ok()?,
        );
        *slot = Some((n, pool.clone()));
        Some(pool)
    })
}

/// Runs `f` in the calling thread's pool of the size chosen by `set_num_threads` (rayon's
/// default pool otherwise).
pub fn run<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match THREADS.load(Ordering::Relaxed) {
        0 => f(),
        n => match local_pool(n) {
            Some(p) => p.install(f),
            None => f(),
        },
    }
}

/// Sets the number of worker threads used by every fluxpy call (per calling Python
/// thread); 0 restores the default (rayon's global pool: one per core, or
/// RAYON_NUM_THREADS).
#[pyfunction]
pub fn set_num_threads(py: Python<'_>, n: usize) -> PyResult<()> {
    if n > 0 {
        // Fail here, not on the next call, if the threads cannot be started.
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| {
                crate::errors::raise(py, "FluxError", format!("cannot start {n} threads: {e}"))
            })?;
    }
    THREADS.store(n, Ordering::Relaxed);
    Ok(())
}

/// Number of worker threads fluxpy calls use now.
#[pyfunction]
pub fn get_num_threads() -> usize {
    run(rayon::current_num_threads)
}
