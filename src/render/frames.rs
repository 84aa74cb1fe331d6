//! The render loop: frames drawn on one or more GL contexts, handed in order to every
//! [`FrameSink`] (PNG, GIF, MP4), each on its own thread.

use std::io::IsTerminal;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use super::contexts::{Contexts, Drawing};
use super::{overlay_text, pose, RenderJob, RenderTimes};
use crate::kin::EndEffector;
use crate::mj::{Data, Decorations, GlBackend, Renderer};
use crate::output::sink::{FrameSink, Preview};
use crate::sim::FrameState;
use crate::Error;

/// One rendered frame on its way to the sinks.
type Frame = Arc<Vec<u8>>;

/// Renders every frame on the job's GL contexts (this thread's and `job.threads − 1` more)
/// while each of `sinks` takes them on its own thread; their timings are keyed by name.
///
/// Interrupted, it drops the sinks unfinished (the PNG frames written so far stay).
pub fn render_frames(
    job: &RenderJob<'_>,
    mut renderer: Renderer<'_>,
    ees: &[EndEffector],
    frames: &[FrameState],
    mut sinks: Vec<Box<dyn FrameSink>>,
) -> Result<(GlBackend, RenderTimes), Error> {
    let model = renderer.model();
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));
    let film = Film {
        ees,
        frames,
        mocap,
        paths: end_effector_paths(&renderer, ees, frames, mocap),
        trail: trail_frames(job.fps),
        overlay: job.overlay,
    };
    let mut times = RenderTimes::default();
    let mut prepared = Vec::with_capacity(sinks.len());
    {
        let mut scene = Scene {
            renderer: &mut renderer,
            data: None,
            film: &film,
        };
        for sink in sinks.iter_mut() {
            let started = Instant::now();
            sink.prepare(&mut scene)?;
            prepared.push(started.elapsed());
        }
    }
    let stoppers: Vec<_> = sinks.iter().filter_map(|s| s.stopper()).collect();
    let names: Vec<&'static str> = sinks.iter().map(|s| s.name()).collect();
    let mut progress = Progress::new(
        frames.len(),
        job.progress && std::io::stderr().is_terminal(),
    );

    std::thread::scope(|scope| {
        // Bounded queues: rendering never runs far ahead of a sink, so memory stays flat. The
        // threads hand their sinks back unfinished: they are completed (moved under their
        // names) only once every frame made it, so a failed run never leaves a short
        // animation that looks whole.
        let mut queues = Vec::with_capacity(sinks.len());
        let mut threads = Vec::with_capacity(sinks.len());
        for sink in sinks {
            let (tx, rx) = sync_channel::<(usize, Frame)>(8);
            queues.push(tx);
            threads.push(scope.spawn(move || feed(rx, sink)));
        }
        let drawn = draw_frames(job, &mut renderer, &film, &queues, &mut progress);
        let (render_busy, mut interrupted, rendered) = match &drawn {
            Ok(d) => (d.busy, d.interrupted, d.delivered),
            Err(_) => (Duration::ZERO, false, 0),
        };
        progress.finish();
        // A sink that failed because of the same interrupt (a signal sent to the whole
        // process group) must not turn the interrupt into an output error.
        interrupted |= job.stop.requested();
        drop(queues);
        if rendered < frames.len() {
            // Cut short: stop what may block first (ffmpeg), so that a thread blocked
            // feeding an encoder that no longer reads is released and the joins below return.
            stoppers.into_iter().for_each(|stop| stop());
        }
        let fed: Vec<_> = (threads.into_iter())
            .map(|t| t.join().expect("a sink's thread panicked"))
            .collect();
        times.render_s = render_busy.as_secs_f64();
        drawn?;
        if interrupted {
            // The unfinished sinks are dropped here, which deletes their temporary files.
            return Err(Error::Interrupted(format!(
                "interrupted while rendering: {} finished frames kept in {}",
                std::fs::read_dir(job.dir.join("frames")).map_or(0, |d| d.count()),
                job.dir.display()
            )));
        }
        let mut finished = Vec::with_capacity(fed.len());
        for result in fed {
            finished.push(result?);
        }
        for ((sink, busy), (name, prepare)) in finished.into_iter().zip(names.iter().zip(&prepared))
        {
            let t = Instant::now();
            sink.finish()?;
            let spent = *prepare + busy + t.elapsed();
            times.sinks.push((name, spent.as_secs_f64()));
        }
        Ok((renderer.backend(), times))
    })
}

/// A sink's thread: every frame into the sink; hands it back unfinished, with the time it
/// was busy.
fn feed(
    frames: Receiver<(usize, Frame)>,
    mut sink: Box<dyn FrameSink>,
) -> Result<(Box<dyn FrameSink>, Duration), Error> {
    let mut busy = Duration::ZERO;
    for (index, rgb) in frames {
        let t = Instant::now();
        sink.add(index, &rgb)?;
        busy += t.elapsed();
    }
    Ok((sink, busy))
}

/// Each end effector's position in every frame, for the trails: any context can draw any
/// frame.
fn end_effector_paths(
    renderer: &Renderer<'_>,
    ees: &[EndEffector],
    frames: &[FrameState],
    mocap: Option<usize>,
) -> Vec<Vec<Vector3<f64>>> {
    let mut data = Data::new(renderer.model());
    let mut paths: Vec<Vec<Vector3<f64>>> = vec![Vec::with_capacity(frames.len()); ees.len()];
    let mut at = Vec::new();
    for f in frames {
        pose(&mut data, ees, f, mocap, &mut at);
        for (path, p) in paths.iter_mut().zip(&at) {
            path.push(*p);
        }
    }
    paths
}

/// What every frame is drawn from: the poses, the end effectors, their paths for the
/// trails, and how the frames are decorated.
struct Film<'f> {
    ees: &'f [EndEffector],
    frames: &'f [FrameState],
    /// The model's goal marker, a mocap body, if it has one.
    mocap: Option<usize>,
    /// Each end effector's position in every frame.
    paths: Vec<Vec<Vector3<f64>>>,
    /// Frames of path in a trail.
    trail: usize,
    /// Whether frames carry the time and error.
    overlay: bool,
}

impl Film<'_> {
    /// Frame `k` drawn as the run shows it, into `rgb`: the scene posed, the goals marked,
    /// each end effector's trail, and the overlay.
    fn draw<'m>(
        &self,
        renderer: &mut Renderer<'m>,
        data: &mut Data<'m>,
        k: usize,
        rgb: &mut Vec<u8>,
    ) -> Result<(), Error> {
        let frame = &self.frames[k];
        let mut ee_pos = Vec::with_capacity(self.ees.len());
        pose(data, self.ees, frame, self.mocap, &mut ee_pos);
        let text = self.overlay.then(|| overlay_text(frame, &ee_pos));
        let trails: Vec<&[Vector3<f64>]> = (self.paths.iter())
            .map(|p| &p[(k + 1).saturating_sub(self.trail)..=k])
            .collect();
        let decor = Decorations {
            goal_markers: frame.goal_markers(self.mocap.is_some()),
            trails: &trails,
            overlay: text.as_deref(),
        };
        Ok(renderer.render_decorated(data, &decor, rgb)?)
    }
}

/// The run's frames as sinks preview them, on the render loop's first context.
struct Scene<'r, 'm, 'f> {
    renderer: &'r mut Renderer<'m>,
    data: Option<Data<'m>>,
    film: &'f Film<'f>,
}

impl Preview for Scene<'_, '_, '_> {
    fn count(&self) -> usize {
        self.film.frames.len()
    }

    fn draw(
        &mut self,
        k: usize,
        decorated: &mut Vec<u8>,
        plain: &mut Vec<u8>,
    ) -> Result<(), Error> {
        let data = self
            .data
            .get_or_insert_with(|| Data::new(self.renderer.model()));
        self.film.draw(self.renderer, data, k, decorated)?;
        // The plain frame without the goal marker either (a body of the scene).
        if let Some(i) = self.film.mocap {
            data.set_mocap_pos(i, &Vector3::new(0.0, 0.0, -1e3));
            data.kinematics_for_render();
        }
        Ok(self.renderer.render(data, plain)?)
    }
}

/// Draws `frames` on the job's contexts and hands each, in order, to every sink's queue;
/// stops at a stop request, a render failure or a sink that ended.
fn draw_frames<'m>(
    job: &RenderJob<'_>,
    renderer: &mut Renderer<'m>,
    film: &Film<'_>,
    queues: &[SyncSender<(usize, Frame)>],
    progress: &mut Progress,
) -> Result<Drawing, Error> {
    let frames = film.frames;
    let contexts = Contexts {
        first: renderer,
        camera: job.camera,
        threads: job.threads,
    };
    let draw = |renderer: &mut Renderer<'m>, data: &mut Data<'m>, k: usize| {
        let mut rgb = Vec::new();
        film.draw(renderer, data, k, &mut rgb)?;
        Ok(Arc::new(rgb))
    };
    // A closed queue means that sink failed; its error is reported by the caller.
    let sink = |k: usize, rgb: Frame| {
        progress.tick();
        let index = frames[k].index;
        queues
            .iter()
            .all(|queue| deliver(queue, (index, rgb.clone()), job.stop))
    };
    contexts.draw_in_order(frames.len(), job.stop, draw, sink)
}

/// Hands `item` to a sink's queue, waiting while it is full, unless a stop is requested
/// meanwhile: a sink that stopped reading must not keep Ctrl-C from working. False when
/// the item was not delivered (the sink ended, or the stop).
fn deliver<T>(queue: &SyncSender<T>, mut item: T, stop: &crate::Stop) -> bool {
    loop {
        match queue.try_send(item) {
            Ok(()) => return true,
            Err(TrySendError::Disconnected(_)) => return false,
            Err(TrySendError::Full(back)) => {
                if stop.requested() {
                    return false;
                }
                item = back;
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

/// Simulated time of end-effector path shown as the trail (s).
const TRAIL_SECONDS: f64 = 1.0;

/// Frames of path in the trail at `fps`: the last second's, the current frame included.
fn trail_frames(fps: f64) -> usize {
    ((TRAIL_SECONDS * fps).round() as usize).max(2)
}

/// A one-line progress bar on stderr, redrawn in place; silent when disabled.
struct Progress {
    total: usize,
    done: usize,
    started: Instant,
    enabled: bool,
}

impl Progress {
    fn new(total: usize, enabled: bool) -> Progress {
        Progress {
            total,
            done: 0,
            started: Instant::now(),
            enabled,
        }
    }

    fn tick(&mut self) {
        self.done += 1;
        if !self.enabled {
            return;
        }
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = self.done as f64 / elapsed.max(1e-9);
        let left = (self.total - self.done) as f64 / rate.max(1e-9);
        let filled = 30 * self.done / self.total.max(1);
        eprint!(
            "\r[{}{}] {}/{} frames, {:.1} fps, {:.0} s left ",
            "#".repeat(filled),
            ".".repeat(30 - filled),
            self.done,
            self.total,
            rate,
            left
        );
    }

    fn finish(&self) {
        if self.enabled {
            eprint!("\r\x1b[2K");
        }
    }
}
