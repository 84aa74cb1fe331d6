//! The render loop: frames drawn on one or more GL contexts, handed in order to the PNG, GIF
//! and MP4 encoders on their own threads.

use std::io::IsTerminal;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use super::contexts::{Contexts, Drawing};
use super::{overlay_text, pose, RenderJob, RenderTimes};
use crate::kin::EndEffector;
use crate::mj::{Data, Decorations, GlBackend, Renderer};
use crate::output::{self, gif::GifWriter, gif::PaletteTraining, mp4::Mp4Feed, mp4::Mp4Writer};
use crate::sim::FrameState;
use crate::Error;

/// One rendered frame on its way to the encoders.
type Frame = Arc<Vec<u8>>;

/// Renders every frame on the job's GL contexts (this thread's and `job.threads − 1` more)
/// while PNG, GIF and MP4 encoding run on their own threads.
///
/// Interrupted, it keeps the finished frames and drops the unfinished GIF and MP4.
pub fn render_frames(
    job: &RenderJob<'_>,
    mut renderer: Renderer<'_>,
    ees: &[EndEffector],
    frames: &[FrameState],
    times: &mut RenderTimes,
) -> Result<GlBackend, Error> {
    let dir = job.dir;
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir)
        .map_err(|e| Error::Output(format!("cannot create {}: {e}", frames_dir.display())))?;
    remove_old_frames(&frames_dir)?;
    let (width, height) = renderer.size();
    let fps = job.fps;
    let gif_delays = gif_delays(frames.len(), fps, job.duration);
    let model = renderer.model();
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));
    let palette_started = Instant::now();
    let training = palette_training(&mut renderer, ees, frames, mocap, job.overlay, fps)?;
    let palette_s = palette_started.elapsed().as_secs_f64();
    let gif_writer = GifWriter::new(job.gif, width, height)?.with_palette_training(training);
    let (mut mp4_writer, mp4_feed) = match job.mp4 {
        Some(p) => {
            let (writer, feed) = Mp4Writer::new(p, width, height, fps)?;
            (Some(writer), Some(feed))
        }
        None => (None, None),
    };
    let mut progress = Progress::new(
        frames.len(),
        job.progress && std::io::stderr().is_terminal(),
    );

    std::thread::scope(|scope| {
        // Bounded queues: rendering never runs far ahead of encoding, so memory stays flat.
        let (png_tx, png_rx) = sync_channel::<(usize, Frame)>(8);
        let (gif_tx, gif_rx) = sync_channel::<(Frame, u16)>(8);
        let (mp4_tx, mp4_rx) = sync_channel::<Frame>(8);
        let png_thread = scope.spawn(move || write_pngs(png_rx, &frames_dir, width, height));
        // The GIF and MP4 threads hand their writers back unfinished: they are completed (moved
        // under their names) only once every frame made it, so a failed run never leaves a
        // short animation that looks whole.
        let gif_thread = scope.spawn(move || encode_gif(gif_rx, gif_writer));
        let mp4_thread = scope.spawn(move || feed_mp4(mp4_rx, mp4_feed));

        let queues = Queues {
            png: png_tx,
            gif: gif_tx,
            mp4: job.mp4.is_some().then_some(mp4_tx),
        };
        let drawn = draw_frames(
            job,
            &mut renderer,
            ees,
            frames,
            mocap,
            &gif_delays,
            &queues,
            &mut progress,
        );
        let (render_busy, mut interrupted, rendered) = match &drawn {
            Ok(d) => (d.busy, d.interrupted, d.delivered),
            Err(_) => (Duration::ZERO, false, 0),
        };
        progress.finish();
        // An encoder that failed because of the same interrupt (a signal sent to the whole
        // process group) must not turn the interrupt into an output error.
        interrupted |= job.stop.requested();
        drop(queues);
        if rendered < frames.len() {
            // Cut short: stop ffmpeg first, so that a thread blocked feeding an encoder that
            // no longer reads is released and the joins below return.
            if let Some(writer) = mp4_writer.as_mut() {
                writer.stop();
            }
        }
        let png = png_thread.join().expect("PNG thread panicked");
        let gif = gif_thread.join().expect("GIF thread panicked");
        let mp4 = mp4_thread.join().expect("MP4 thread panicked");
        times.render_s = render_busy.as_secs_f64();
        drawn?;
        times.png_s = png?.as_secs_f64();
        if interrupted {
            // The unfinished GIF and MP4 are dropped here, which deletes their temporary files.
            return Err(Error::Interrupted(format!(
                "interrupted while rendering: {} finished frames kept in {}",
                std::fs::read_dir(dir.join("frames")).map_or(0, |d| d.count()),
                dir.display()
            )));
        }
        let (gif_writer, gif_busy) = gif?;
        let (mp4_feed, mp4_busy) = mp4?;
        let t = Instant::now();
        gif_writer.finish()?;
        times.gif_s = (gif_busy + t.elapsed()).as_secs_f64() + palette_s;
        let t = Instant::now();
        if let (Some(writer), Some(feed)) = (mp4_writer, mp4_feed) {
            writer.finish(feed)?;
        }
        times.mp4_s = (mp4_busy + t.elapsed()).as_secs_f64();
        Ok(renderer.backend())
    })
}

/// The PNG encoder's thread: each frame as `frames/NNNNN.png`; the time it was busy.
fn write_pngs(
    frames: Receiver<(usize, Frame)>,
    dir: &Path,
    width: u32,
    height: u32,
) -> Result<Duration, Error> {
    let mut busy = Duration::ZERO;
    for (k, rgb) in frames {
        let t = Instant::now();
        output::write_png(&dir.join(format!("{k:05}.png")), &rgb, width, height)?;
        busy += t.elapsed();
    }
    Ok(busy)
}

/// The GIF encoder's thread: hands its writer back unfinished, with the time it was busy.
fn encode_gif(
    frames: Receiver<(Frame, u16)>,
    mut writer: GifWriter,
) -> Result<(GifWriter, Duration), Error> {
    let mut busy = Duration::ZERO;
    for (rgb, delay) in frames {
        let t = Instant::now();
        writer.add_frame(&rgb, delay)?;
        busy += t.elapsed();
    }
    Ok((writer, busy))
}

/// The MP4 feed's thread (when there is one): hands the feed back, with the time it took.
fn feed_mp4(
    frames: Receiver<Frame>,
    feed: Option<Mp4Feed>,
) -> Result<(Option<Mp4Feed>, Duration), Error> {
    let Some(mut feed) = feed else {
        return Ok((None, Duration::ZERO));
    };
    let t = Instant::now();
    for rgb in frames {
        feed.add_frame(&rgb)?;
    }
    Ok((Some(feed), t.elapsed()))
}

/// Each frame's GIF delay (cs), for the frames the GIF keeps.
fn gif_delays(frames: usize, fps: f64, duration: f64) -> Vec<Option<u16>> {
    let mut delays = vec![None; frames];
    for (k, delay) in output::gif::schedule(frames, fps, duration) {
        delays[k] = Some(delay);
    }
    delays
}

/// The encoders' queues: PNG frames by index, GIF frames with their delays, and MP4 frames
/// when an MP4 is written.
struct Queues {
    png: SyncSender<(usize, Frame)>,
    gif: SyncSender<(Frame, u16)>,
    mp4: Option<SyncSender<Frame>>,
}

#[allow(clippy::too_many_arguments)]
/// Draws `frames` on the job's contexts and hands each, in order, to the encoders; stops at a
/// stop request, a render failure or an encoder that ended.
fn draw_frames<'m>(
    job: &RenderJob<'_>,
    renderer: &mut Renderer<'m>,
    ees: &[EndEffector],
    frames: &[FrameState],
    mocap: Option<usize>,
    gif_delays: &[Option<u16>],
    queues: &Queues,
    progress: &mut Progress,
) -> Result<Drawing, Error> {
    // The trails of every frame, so that any context can draw any frame: each end
    // effector's path.
    let mut data = Data::new(renderer.model());
    let mut paths: Vec<Vec<Vector3<f64>>> = vec![Vec::with_capacity(frames.len()); ees.len()];
    let mut at = Vec::new();
    for f in frames {
        pose(&mut data, ees, f, mocap, &mut at);
        for (path, p) in paths.iter_mut().zip(&at) {
            path.push(*p);
        }
    }
    let trail = trail_frames(job.fps);
    let contexts = Contexts {
        first: renderer,
        camera: job.camera,
        threads: job.threads,
    };
    let draw = |renderer: &mut Renderer<'m>, data: &mut Data<'m>, k: usize| {
        let frame = &frames[k];
        let mut ee_pos = Vec::with_capacity(ees.len());
        pose(data, ees, frame, mocap, &mut ee_pos);
        let overlay = job.overlay.then(|| overlay_text(frame, &ee_pos));
        let trails: Vec<&[Vector3<f64>]> = (paths.iter())
            .map(|p| &p[(k + 1).saturating_sub(trail)..=k])
            .collect();
        let decor = Decorations {
            goal_markers: frame.goal_markers(mocap.is_some()),
            trails: &trails,
            overlay: overlay.as_deref(),
        };
        let mut rgb = Vec::new();
        renderer.render_decorated(data, &decor, &mut rgb)?;
        Ok(Arc::new(rgb))
    };
    // A closed queue means that encoder failed; its error is reported by the caller.
    let sink = |k: usize, rgb: Frame| {
        progress.tick();
        let index = frames[k].index;
        deliver(&queues.png, (index, rgb.clone()), job.stop)
            && gif_delays[index]
                .is_none_or(|delay| deliver(&queues.gif, (rgb.clone(), delay), job.stop))
            && queues
                .mp4
                .as_ref()
                .is_none_or(|mp4| deliver(mp4, rgb, job.stop))
    };
    contexts.draw_in_order(frames.len(), job.stop, draw, sink)
}

/// Hands `item` to an encoder's queue, waiting while it is full, unless a stop is requested
/// meanwhile: an encoder that stopped reading must not keep Ctrl-C from working. False when
/// the item was not delivered (the encoder ended, or the stop).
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

/// The GIF palette's training set: frames a third, two thirds and all the way through the run,
/// each drawn with and without its decorations and the goal marker, so that the trail, the
/// marker and the text get colours of their own; and frame 0's decorations (the whole frame is added by the
/// writer), whose marker is lit from where the goal starts, unlike any later one.
fn palette_training(
    renderer: &mut Renderer<'_>,
    ees: &[EndEffector],
    frames: &[FrameState],
    mocap: Option<usize>,
    overlay: bool,
    fps: f64,
) -> Result<PaletteTraining, Error> {
    let mut training = PaletteTraining::default();
    let n = frames.len();
    let mut picks = vec![0, n / 3, 2 * n / 3, n.saturating_sub(1)];
    picks.retain(|&k| k < n);
    picks.dedup();
    let mut data = Data::new(renderer.model());
    let (mut decorated, mut plain) = (Vec::new(), Vec::new());
    let mut at = Vec::new();
    for k in picks {
        let first = (k + 1).saturating_sub(trail_frames(fps));
        let mut paths: Vec<Vec<Vector3<f64>>> = vec![Vec::new(); ees.len()];
        for f in &frames[first..=k] {
            pose(&mut data, ees, f, mocap, &mut at);
            for (path, p) in paths.iter_mut().zip(&at) {
                path.push(*p);
            }
        }
        let frame = &frames[k];
        let text = overlay.then(|| overlay_text(frame, &at));
        let trails: Vec<&[Vector3<f64>]> = paths.iter().map(Vec::as_slice).collect();
        let decor = Decorations {
            goal_markers: frame.goal_markers(mocap.is_some()),
            trails: &trails,
            overlay: text.as_deref(),
        };
        renderer.render_decorated(&mut data, &decor, &mut decorated)?;
        // The plain frame without the goal marker either (a body of the scene): its
        // translucent, lit colours are a feature too, which only the first frames may show.
        if let Some(i) = mocap {
            data.set_mocap_pos(i, &Vector3::new(0.0, 0.0, -1e3));
            data.kinematics_for_render();
        }
        renderer.render(&mut data, &mut plain)?;
        if k > 0 {
            training.add_frame(&decorated);
        }
        training.add_features(&decorated, &plain);
    }
    Ok(training)
}

/// With `--overwrite` the folder may hold an earlier run's frames; a shorter run must not
/// leave them mixed in with its own. Only files named like frames (`NNNNN.png`) are removed.
fn remove_old_frames(frames_dir: &Path) -> Result<(), Error> {
    let entries = std::fs::read_dir(frames_dir)
        .map_err(|e| Error::Output(format!("cannot read {}: {e}", frames_dir.display())))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let is_frame = name.len() == 9
            && name.ends_with(".png")
            && name[..5].bytes().all(|b| b.is_ascii_digit());
        if is_frame {
            std::fs::remove_file(entry.path()).map_err(|e| {
                Error::Output(format!("cannot replace {}: {e}", entry.path().display()))
            })?;
        }
    }
    Ok(())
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
