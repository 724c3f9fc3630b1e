//! Threads for the work: one call on a rayon pool of a given size, or many
//! runs side by side, one per thread.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A rayon pool of `n` threads.
fn pool(n: usize) -> Result<rayon::ThreadPool, String> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| format!("cannot start {n} threads: {e}"))
}

/// The threads asked for, or all of the global pool's (all cores unless
/// `RAYON_NUM_THREADS` says otherwise); refuses 0.
pub fn threads_or_all(threads: Option<usize>) -> PyResult<usize> {
    match threads {
        Some(0) => Err(PyValueError::new_err("threads must be at least 1")),
        Some(n) => Ok(n),
        None => Ok(rayon::current_num_threads()),
    }
}

/// Runs `f` on a rayon pool of `threads` threads (the global pool when
/// None).
pub fn on_threads<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> PyResult<R> {
    match threads {
        None => Ok(f()),
        Some(n) => {
            let n = threads_or_all(Some(n))?;
            pool(n).map(|p| p.install(f)).map_err(PyValueError::new_err)
        }
    }
}

/// `f` of every item, in item order, on `threads` threads. With several
/// items, each thread takes the next item when it is free and runs it on a
/// pool of its own with a single thread: a run then never hands its steps'
/// passes over to another thread nor waits for one, which costs time at
/// every step and, when other processes share the cores, spins. A single
/// item runs on a pool of all `threads`. Results do not depend on the
/// split (the engine gives the same bits for any thread count).
pub fn map_runs<T: Sync, R: Send>(
    threads: usize,
    items: &[T],
    f: impl Fn(&T) -> R + Sync,
) -> Result<Vec<R>, String> {
    let workers = threads.min(items.len());
    if workers <= 1 {
        let p = pool(threads.max(1))?;
        return Ok(items.iter().map(|x| p.install(|| f(x))).collect());
    }
    let next = AtomicUsize::new(0);
    let worker = || -> Result<Vec<(usize, R)>, String> {
        let p = pool(1)?;
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(x) = items.get(i) else {
                return Ok(done);
            };
            done.push((i, p.install(|| f(x))));
        }
    };
    let parts: Vec<Result<Vec<(usize, R)>, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers).map(|_| s.spawn(worker)).collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a worker thread panicked".into()))
            })
            .collect()
    });
    let mut all = Vec::with_capacity(items.len());
    for part in parts {
        all.extend(part?);
    }
    all.sort_by_key(|(i, _)| *i);
    Ok(all.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_item_order_on_any_number_of_threads() {
        let items: Vec<u64> = (0..37).collect();
        let square = |x: &u64| (x * x, rayon::current_num_threads());
        for threads in [1, 2, 3, 8, 64] {
            let out = map_runs(threads, &items, square).unwrap();
            let values: Vec<u64> = out.iter().map(|r| r.0).collect();
            assert_eq!(values, items.iter().map(|x| x * x).collect::<Vec<_>>());
            assert!(
                out.iter().all(|r| r.1 == 1),
                "each run on a pool of one thread"
            );
        }
        let one = map_runs(3, &items[..1], square).unwrap();
        assert_eq!(one, vec![(0, 3)], "a single item gets every thread");
        assert!(map_runs(2, &[] as &[u64], square).unwrap().is_empty());
    }
}
