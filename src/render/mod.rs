//! Rendering a run's frames: a camera that frames the whole motion, the render loop that
//! draws on several GL contexts and hands the frames to each output format's sink on its own thread
//! ([`render_frames`]), and still figures of poses.

mod contexts;
mod frames;

pub use contexts::{Contexts, Drawing};
pub use frames::render_frames;

use std::path::Path;

use nalgebra::Vector3;

use crate::kin::EndEffector;
use crate::mj::{Camera, Data, Decorations, Model, Renderer};
use crate::output;
use crate::sim::FrameState;
use crate::Error;

/// GL contexts that draw a run's frames at once unless told otherwise: one per core (measured
/// fastest on 2 cores; see docs/benchmarks.md).
pub(crate) fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// How the free camera is placed; `None` fields are chosen to frame the whole motion.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraSpec {
    /// A camera of the model, by name.
    pub name: Option<String>,
    /// Free camera azimuth (deg).
    pub azimuth: Option<f64>,
    /// Free camera elevation (deg).
    pub elevation: Option<f64>,
    /// Free camera distance (m).
    pub distance: Option<f64>,
    /// Free camera target (m).
    pub lookat: Option<[f64; 3]>,
}

/// How the render loop draws a run's frames.
#[derive(Debug, Clone)]
pub struct RenderJob<'a> {
    /// The run folder (where the PNG frames are, for an interrupted run's message).
    pub dir: &'a Path,
    /// Frame rate of the frames (Hz of simulated time).
    pub fps: f64,
    /// Draw time and error on the frames.
    pub overlay: bool,
    /// Draw the progress bar (on a terminal, when not quiet).
    pub progress: bool,
    /// Ends the render early, keeping the finished frames.
    pub stop: &'a crate::Stop,
    /// Where the frames are taken from.
    pub camera: &'a Camera,
    /// GL contexts drawing at once (at least one).
    pub threads: usize,
}

/// Wall time of the render loop's stages (s): rendering on this thread, each sink on its own.
#[derive(Debug, Clone, Default)]
pub struct RenderTimes {
    /// Rendering and read-back: the busiest GL context's time drawing.
    pub render_s: f64,
    /// Each sink's, by its name: preparing, taking the frames and finishing.
    pub sinks: Vec<(&'static str, f64)>,
}

/// A free camera that keeps every body and the goal in view for the whole run, at the model's
/// azimuth and elevation; flags replace any part of it.
pub fn frame_the_motion(model: &Model, frames: &[FrameState], spec: &CameraSpec) -> Camera {
    let mut data = Data::new(model);
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    let mut include = |p: Vector3<f64>| {
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    };
    // Every 6th frame is plenty to bound the motion.
    for frame in frames.iter().step_by(6) {
        data.qpos_mut().copy_from_slice(&frame.qpos);
        data.kinematics();
        for body in model.bodies().skip(1) {
            include(data.body_pos(body));
        }
        include(frame.goal);
        frame.goals.iter().copied().for_each(&mut include);
    }
    include(Vector3::zeros());
    let centre = (lo + hi) / 2.0;
    let radius = ((hi - lo).norm() / 2.0).max(0.1);
    let (fovy, azimuth, elevation) = model.free_camera_angles();
    let distance = 1.1 * radius / (fovy.to_radians() / 2.0).sin();
    Camera::Free {
        lookat: spec.lookat.map_or(centre, Vector3::from),
        distance: spec.distance.unwrap_or(distance),
        azimuth: spec.azimuth.unwrap_or(azimuth),
        elevation: spec.elevation.unwrap_or(elevation),
    }
}

/// Side of one panel of [`pose_figure`] (pixels).
const PANEL: (u32, u32) = (640, 480);

/// Draws `poses` (full configurations, each with its caption) as panels, `columns` to a row,
/// into the PNG `path`, seen by one camera that frames them all, with the goal marked in each
/// panel. Returns what GL rendered with (`GL_RENDERER`, `GL_VERSION`).
pub fn pose_figure(
    model: &mut Model,
    gl: crate::mj::GlRequest,
    poses: &[(&[f64], &str)],
    goal: &Vector3<f64>,
    columns: usize,
    path: &Path,
) -> Result<String, Error> {
    model.ensure_offscreen_size(PANEL.0, PANEL.1);
    let model = &*model;
    let states: Vec<FrameState> = poses
        .iter()
        .enumerate()
        .map(|(index, (qpos, _))| FrameState {
            index,
            t: 0.0,
            qpos: qpos.to_vec(),
            goal: *goal,
            goals: Vec::new(),
        })
        .collect();
    let camera = frame_the_motion(model, &states, &CameraSpec::default());
    let mut renderer = Renderer::new(model, gl, PANEL.0, PANEL.1, &camera)?;
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));
    let mut data = Data::new(model);
    let columns = columns.clamp(1, poses.len().max(1));
    let rows = poses.len().div_ceil(columns);
    let (width, height) = (PANEL.0 as usize * columns, PANEL.1 as usize * rows);
    let mut figure = vec![0u8; 3 * width * height];
    let mut panel = Vec::new();
    for (k, (state, (_, caption))) in states.iter().zip(poses).enumerate() {
        place(&mut data, state, mocap);
        let decor = Decorations {
            goal_markers: state.goal_markers(mocap.is_some()),
            trails: &[],
            overlay: Some(caption),
        };
        renderer.render_decorated(&mut data, &decor, &mut panel)?;
        let row = 3 * PANEL.0 as usize;
        let (x0, y0) = (
            (k % columns) * PANEL.0 as usize,
            (k / columns) * PANEL.1 as usize,
        );
        for (y, src) in panel.chunks_exact(row).enumerate() {
            let at = 3 * ((y0 + y) * width + x0);
            figure[at..at + row].copy_from_slice(src);
        }
    }
    // Panels left over in the last row stay white.
    for k in poses.len()..rows * columns {
        let (x0, y0) = (
            (k % columns) * PANEL.0 as usize,
            (k / columns) * PANEL.1 as usize,
        );
        for y in y0..y0 + PANEL.1 as usize {
            figure[3 * (y * width + x0)..3 * (y * width + x0 + PANEL.0 as usize)].fill(255);
        }
    }
    output::write_png(path, &figure, width as u32, height as u32)?;
    Ok(renderer.gl_renderer().to_string())
}

/// Puts `data` in `frame`'s state (the goal body too, when the model has one).
fn place(data: &mut Data<'_>, frame: &FrameState, mocap: Option<usize>) {
    data.qpos_mut().copy_from_slice(&frame.qpos);
    if let Some(i) = mocap {
        data.set_mocap_pos(i, &frame.goal);
    }
    data.kinematics_for_render();
}

/// Puts `data` in `frame`'s state and writes each end effector's position into `out`.
fn pose(
    data: &mut Data<'_>,
    ees: &[EndEffector],
    frame: &FrameState,
    mocap: Option<usize>,
    out: &mut Vec<Vector3<f64>>,
) {
    place(data, frame, mocap);
    out.clear();
    out.extend(ees.iter().map(|ee| ee.pose(data).position));
}

/// The overlay: the time and the error (the worst task's, with several).
fn overlay_text(frame: &FrameState, ee_pos: &[Vector3<f64>]) -> String {
    let error = frame
        .goal_markers(false)
        .iter()
        .zip(ee_pos)
        .map(|(g, e)| (g - e).norm())
        .fold(0.0, f64::max);
    format!("t = {:.2} s\nerror = {:.1} mm", frame.t, error * 1e3)
}
