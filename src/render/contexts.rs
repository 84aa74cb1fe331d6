//! Drawing on several GL contexts at once, each on its own thread, with the results handed on
//! in order.
//!
//! A GL context is current on one thread only, so this is not the job pool of
//! [`crate::pool`]: each context lives and dies on a thread of its own, made there with its own
//! MuJoCo scene and rendering context. The jobs (frames) are claimed in order from a window of
//! at most [`Contexts::window`] jobs past the last one handed on, so memory is bounded however
//! long the run, and one thread puts the results back in order for the encoders.

use std::collections::BTreeMap;
use std::sync::mpsc;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crate::mj::{Camera, Data, GlBackend, GlRequest, Model, Renderer};
use crate::{Error, Stop};

/// How the extra contexts are made: like the first one (same model, backend, size, camera).
pub struct Contexts<'a, 'm> {
    /// The first context, made (and kept) by the caller on this thread.
    pub first: &'a mut Renderer<'m>,
    /// Where every context looks from.
    pub camera: &'a Camera,
    /// Contexts in all, the first included (at least one).
    pub threads: usize,
}

/// How a drawing ended.
#[derive(Debug, Default)]
pub struct Drawing {
    /// Jobs handed on, in order: `0..delivered`.
    pub delivered: usize,
    /// Wall time of the busiest context's drawing.
    pub busy: Duration,
    /// A stop was requested before every job was handed on.
    pub interrupted: bool,
}

impl<'m> Contexts<'_, 'm> {
    /// Jobs a context may run ahead of the last one handed on, per context.
    const AHEAD: usize = 2;

    /// Jobs claimed but not yet handed on, at most.
    pub fn window(&self) -> usize {
        Self::AHEAD * self.threads.max(1) + 1
    }

    /// Runs `draw(renderer, data, job)` for every job in `0..jobs`, on this thread's context
    /// and on `threads − 1` more made on threads of their own, and hands each result to
    /// `sink` in job order (on a thread of its own). Stops at the first failure (returned), a
    /// stop request, or `sink` returning `false` (an encoder that ended; the caller knows
    /// why).
    pub fn draw_in_order<T, D, S>(
        self,
        jobs: usize,
        stop: &Stop,
        draw: D,
        mut sink: S,
    ) -> Result<Drawing, Error>
    where
        T: Send,
        D: Fn(&mut Renderer<'m>, &mut Data<'m>, usize) -> Result<T, Error> + Sync,
        S: FnMut(usize, T) -> bool + Send,
    {
        let window = Window::new(jobs, self.window());
        let failure: Mutex<Option<(usize, Error)>> = Mutex::new(None);
        let model: &'m Model = self.first.model();
        let backend = self.first.backend();
        let (width, height) = self.first.size();
        let extra = self.threads.clamp(1, jobs.max(1)) - 1;
        let (camera, first) = (self.camera, self.first);
        first.set_camera(camera);
        let (tx, rx) = mpsc::channel::<(usize, T)>();
        let (window, failure, draw) = (&window, &failure, &draw);
        let fail = move |job: usize, e: Error| {
            let mut slot = failure.lock().unwrap_or_else(|p| p.into_inner());
            // The earliest job's failure is the one reported.
            if slot.as_ref().is_none_or(|(k, _)| job < *k) {
                *slot = Some((job, e));
            }
            window.close();
        };
        let (delivered, busy) = std::thread::scope(|scope| {
            let sequencer = scope.spawn(move || {
                let mut pending = BTreeMap::new();
                let mut next = 0;
                for (job, result) in rx {
                    pending.insert(job, result);
                    while let Some(result) = pending.remove(&next) {
                        if !sink(next, result) {
                            window.close();
                            return next;
                        }
                        next += 1;
                        window.handed_on(next);
                    }
                }
                next
            });
            let workers: Vec<_> = (0..extra)
                .map(|k| {
                    let tx = tx.clone();
                    std::thread::Builder::new()
                        .name(format!("simrun-render-{}", k + 1))
                        .spawn_scoped(scope, move || {
                            let mut renderer =
                                match Renderer::new(model, request(backend), width, height, camera)
                                {
                                    Ok(r) => r,
                                    Err(e) => {
                                        fail(0, e.into());
                                        return Duration::ZERO;
                                    }
                                };
                            work(&mut renderer, window, stop, draw, &tx, fail)
                        })
                })
                .collect();
            let mut busy = work(first, window, stop, draw, &tx, fail);
            drop(tx);
            for worker in workers {
                match worker {
                    Ok(handle) => busy = busy.max(handle.join().expect("render thread panicked")),
                    Err(e) => fail(0, Error::Gl(format!("cannot start a render thread: {e}"))),
                }
            }
            (sequencer.join().expect("sequencer panicked"), busy)
        });
        if let Some((_, e)) = failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(e);
        }
        Ok(Drawing {
            delivered,
            busy,
            interrupted: delivered < jobs && stop.requested(),
        })
    }
}

/// One context's loop: claims jobs in order, draws them and sends them to the sequencer, until
/// none is left, the window closes or a stop is requested. Returns the time spent drawing.
fn work<'m, T, D>(
    renderer: &mut Renderer<'m>,
    window: &Window,
    stop: &Stop,
    draw: &D,
    tx: &mpsc::Sender<(usize, T)>,
    fail: impl Fn(usize, Error),
) -> Duration
where
    D: Fn(&mut Renderer<'m>, &mut Data<'m>, usize) -> Result<T, Error>,
{
    let mut data = Data::new(renderer.model());
    let mut busy = Duration::ZERO;
    while let Some(job) = window.claim() {
        if stop.requested() {
            window.close();
            break;
        }
        let t = Instant::now();
        let result = draw(renderer, &mut data, job);
        busy += t.elapsed();
        match result {
            Ok(value) => {
                if tx.send((job, value)).is_err() {
                    window.close();
                    break;
                }
            }
            Err(e) => {
                fail(job, e);
                break;
            }
        }
    }
    busy
}

/// The request that makes another context of the backend the first one got.
fn request(backend: GlBackend) -> GlRequest {
    match backend {
        GlBackend::Egl => GlRequest::Egl,
        GlBackend::OsMesa => GlRequest::OsMesa,
    }
}

/// The jobs that may be claimed: in order, at most `limit` past the last one handed on.
struct Window {
    state: Mutex<WindowState>,
    moved: Condvar,
    jobs: usize,
    limit: usize,
}

struct WindowState {
    next: usize,
    handed_on: usize,
    open: bool,
}

impl Window {
    fn new(jobs: usize, limit: usize) -> Window {
        Window {
            state: Mutex::new(WindowState {
                next: 0,
                handed_on: 0,
                open: true,
            }),
            moved: Condvar::new(),
            jobs,
            limit: limit.max(1),
        }
    }

    fn lock(&self) -> MutexGuard<'_, WindowState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The next job, waiting while the window is full; `None` when none is left or it closed.
    fn claim(&self) -> Option<usize> {
        let mut state = self.lock();
        loop {
            if !state.open || state.next >= self.jobs {
                return None;
            }
            if state.next < state.handed_on + self.limit {
                state.next += 1;
                return Some(state.next - 1);
            }
            state = self.moved.wait(state).unwrap_or_else(|p| p.into_inner());
        }
    }

    fn handed_on(&self, jobs: usize) {
        self.lock().handed_on = jobs;
        self.moved.notify_all();
    }

    fn close(&self) {
        self.lock().open = false;
        self.moved.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::Window;

    #[test]
    fn the_window_hands_out_jobs_in_order_and_no_further_than_its_limit() {
        let window = Window::new(10, 3);
        assert_eq!(
            (0..3).map(|_| window.claim()).collect::<Vec<_>>(),
            [Some(0), Some(1), Some(2)]
        );
        // Full: a claim would wait. Handing on job 0 frees one place.
        window.handed_on(1);
        assert_eq!(window.claim(), Some(3));
        window.close();
        assert_eq!(window.claim(), None);
    }
}
