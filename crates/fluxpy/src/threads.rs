//! The thread pools the bindings run in; the library itself never sets rayon's global pool.
//!
//! Every Python thread that calls fluxpy gets its own pool (made on first use) of the size
//! `set_num_threads` chose (0: rayon's default, one worker per core or RAYON_NUM_THREADS),
//! so that two Python threads running two trackers run in parallel instead of queueing
//! for one shared pool. Each call runs inside its pool, not beside it: the serial steps
//! between the parallel ones run on a worker, where on a calling thread outside the pool they
//! would compete for the cores with workers still spinning after the last parallel step (20%
//! of the detector's time at 320x240 on 2 cores). The calling thread is itself that worker
//! (worker 0 of its first pool), so a call starts at once instead of waking a worker and
//! sleeping until it is done.

use pyo3::prelude::*;

use crate::errors::FluxError;
use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Workers per pool asked for by `set_num_threads` (0: rayon's default size).
static THREADS: AtomicUsize = AtomicUsize::new(0);

/// Threads that may become worker 0 of their pool (see `local_pool`), and how many did.
const MAX_ADOPTING: usize = 8;
static ADOPTING: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static LOCAL: RefCell<Option<(usize, Arc<rayon::ThreadPool>)>> = const { RefCell::new(None) };
    /// Whether this thread has tried to become worker 0 of a pool.
    static TRIED_ADOPTING: Cell<bool> = const { Cell::new(false) };
}

fn local_pool(n: usize) -> Option<Arc<rayon::ThreadPool>> {
    LOCAL.with(|cell| {
        let mut slot = cell.borrow_mut();
        if let Some((size, pool)) = slot.as_ref() {
            if *size == n {
                return Some(pool.clone());
            }
        }
        // The calling thread joins its first pool as worker 0, so that a call runs on it
        // directly instead of being handed to a worker and waited for (two thread
        // wake-ups: a push of a 16x64 frame took 13 us, now 5). A thread can belong to one
        // pool only, and rayon leaks that pool's registry (a few KiB) once it is dropped:
        // so a thread tries this once, only the first few threads do (a program that starts
        // a thread per task leaks no more), and a later pool of another size is ordinary.
        let builder = || rayon::ThreadPoolBuilder::new().num_threads(n);
        let adopt = !TRIED_ADOPTING.replace(true)
            && ADOPTING
                .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |k| {
                    (k < MAX_ADOPTING).then_some(k + 1)
                })
                .is_ok();
        let adopted = if adopt {
            builder().use_current_thread().build().ok()
        } else {
            None
        };
        let pool = match adopted {
            Some(pool) => pool,
            None => builder().build().ok()?,
        };
        let pool = Arc::new(pool);
        *slot = Some((n, pool.clone()));
        Some(pool)
    })
}

/// Runs `f` in the calling thread's pool of the size chosen by `set_num_threads` (on the
/// calling thread if a pool cannot be made).
pub fn run<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match local_pool(THREADS.load(Ordering::Relaxed)) {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Sets the number of worker threads used by every fluxpy call (per calling Python
/// thread); 0 restores the default (one per core, or RAYON_NUM_THREADS).
#[pyfunction]
pub fn set_num_threads(n: usize) -> PyResult<()> {
    if n > 0 {
        // Fail here, not on the next call, if the threads cannot be started.
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| FluxError::new_err(format!("cannot start {n} threads: {e}")))?;
    }
    THREADS.store(n, Ordering::Relaxed);
    Ok(())
}

/// Number of worker threads fluxpy calls use now.
#[pyfunction]
pub fn get_num_threads() -> usize {
    run(rayon::current_num_threads)
}
