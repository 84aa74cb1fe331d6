//! The one worker pool: a sweep's cells and `simrun solve --targets`' blocks of targets run
//! on it. Jobs start in their order (rayon's FIFO spawns, so a results file fills in about
//! grid order and printed output can stream), and each result reaches the calling thread as
//! soon as it is done.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Mutex};

use crate::Error;

/// A fixed number of worker threads.
pub struct Pool {
    threads: rayon::ThreadPool,
}

impl Pool {
    /// A pool of `threads` workers (at least one).
    pub fn new(threads: usize) -> Result<Pool, Error> {
        let threads = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|k| format!("simrun-worker-{k}"))
            .build()
            .map_err(|e| Error::Setup(format!("cannot start worker threads: {e}")))?;
        Ok(Pool { threads })
    }

    /// Its number of workers.
    pub fn threads(&self) -> usize {
        self.threads.current_num_threads()
    }

    /// Runs `work(state, job)` for every job in `0..jobs`, started in order, each worker with
    /// its own `state` made once by `init`; hands each result to `take` on the calling thread,
    /// in the order they finish. When `take` returns `false`, no job starts after it (those
    /// already running finish and are handed over too).
    pub fn run<S, R>(
        &self,
        jobs: usize,
        init: impl Fn() -> S,
        work: impl Fn(&mut S, usize) -> R + Sync,
        mut take: impl FnMut(usize, R) -> bool,
    ) where
        S: Send,
        R: Send,
    {
        let states: Vec<Mutex<S>> = (0..self.threads()).map(|_| Mutex::new(init())).collect();
        let halt = AtomicBool::new(false);
        let (tx, rx) = mpsc::channel::<(usize, R)>();
        std::thread::scope(|scope| {
            let (states, halt, work) = (&states, &halt, &work);
            scope.spawn(move || {
                self.threads.scope_fifo(|jobs_scope| {
                    for job in 0..jobs {
                        let tx = tx.clone();
                        jobs_scope.spawn_fifo(move |_| {
                            if halt.load(Ordering::Relaxed) {
                                return;
                            }
                            // Each worker locks only its own state: never contended.
                            let worker = rayon::current_thread_index().unwrap_or(0);
                            let mut state = states[worker].lock().expect("worker state poisoned");
                            let result = work(&mut state, job);
                            drop(state);
                            let _ = tx.send((job, result));
                        });
                    }
                });
                // Every job has run (or been skipped): the receiver below ends here.
                drop(tx);
            });
            for (job, result) in rx {
                if !take(job, result) {
                    halt.store(true, Ordering::Relaxed);
                }
            }
        });
    }

    /// As [`Pool::run`], but results reach `take` in job order: each as soon as every one
    /// before it has. `take` returning `false` stops the handing over too.
    pub fn run_ordered<S, R>(
        &self,
        jobs: usize,
        init: impl Fn() -> S,
        work: impl Fn(&mut S, usize) -> R + Sync,
        mut take: impl FnMut(usize, R) -> bool,
    ) where
        S: Send,
        R: Send,
    {
        let mut waiting = std::collections::BTreeMap::new();
        let (mut next, mut taking) = (0, true);
        self.run(jobs, init, work, |job, result| {
            waiting.insert(job, result);
            while taking {
                let Some(result) = waiting.remove(&next) else {
                    break;
                };
                taking = take(next, result);
                next += 1;
            }
            taking
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_job_runs_once_with_its_own_worker_state() {
        let pool = Pool::new(3).unwrap();
        let mut seen = vec![0; 200];
        pool.run(
            200,
            || 0usize,
            |count, job| {
                *count += 1;
                (job, *count)
            },
            |job, (echo, _)| {
                assert_eq!(job, echo);
                seen[job] += 1;
                true
            },
        );
        assert!(seen.iter().all(|&n| n == 1), "{seen:?}");
    }

    #[test]
    fn ordered_results_come_in_job_order_and_stop_when_asked() {
        let pool = Pool::new(2).unwrap();
        let mut order = Vec::new();
        pool.run_ordered(
            100,
            || (),
            |(), job| {
                // Later jobs finish first now and then.
                if job % 7 == 0 {
                    std::thread::sleep(std::time::Duration::from_millis(2));
                }
                job
            },
            |job, echo| {
                assert_eq!(job, echo);
                order.push(job);
                job < 40
            },
        );
        assert_eq!(order, (0..=40).collect::<Vec<_>>());
    }

    #[test]
    fn no_job_starts_after_take_says_stop() {
        let pool = Pool::new(1).unwrap();
        let ran = std::sync::atomic::AtomicUsize::new(0);
        pool.run(
            1000,
            || (),
            |(), _| {
                ran.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(std::time::Duration::from_micros(200));
            },
            |_, ()| false,
        );
        // One worker: the first job, and at most the one it had started by then.
        assert!(
            ran.load(Ordering::Relaxed) < 10,
            "{}",
            ran.load(Ordering::Relaxed)
        );
    }
}
