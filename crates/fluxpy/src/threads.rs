//! The thread pools the bindings run in; the library itself never sets rayon's global pool.
//!
//! Every Python thread that calls fluxpy gets its own pool (made on first use) of the size
//! `set_num_threads` chose (0: rayon's default, one worker per core or RAYON_NUM_THREADS),
//! so that two Python threads running two trackers run in parallel instead of queueing
//! for one shared pool. Each call runs inside its pool, not beside it: the serial steps
//! between the parallel ones then run on a worker, where on the calling thread they would
//! compete for the cores with workers still spinning after the last parallel step (20% of
//! the detector's time at 320x240 on 2 cores).

use pyo3::prelude::*;
use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Workers per pool asked for by `set_num_threads` (0: rayon's default size).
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

/// Runs `f` in the calling thread's pool of the size chosen by `set_num_threads` (on the
/// calling thread with rayon's global pool if a pool cannot be made).
pub fn run<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match local_pool(THREADS.load(Ordering::Relaxed)) {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Sets the number of worker threads used by every fluxpy call (per calling Python
/// thread); 0 restores the default (one per core, or RAYON_NUM_THREADS).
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
