//! [`Renderer`]: a MuJoCo scene and rendering context on a headless GL context.

use nalgebra::Vector3;

use super::data::Data;
use super::ffi;
use super::gl::{GlBackend, GlContext, GlRequest};
use super::model::{CameraId, Model};
use super::Error;

/// Where the picture is taken from.
#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    /// The model's own free camera: looks at `statistic.center` from 1.5 × `statistic.extent`,
    /// at `visual.global` azimuth and elevation. Frames any model that sets its statistic.
    ModelDefault,
    /// A free camera orbiting a point.
    Free {
        /// Point looked at (m).
        lookat: Vector3<f64>,
        /// Distance from it (m).
        distance: f64,
        /// Azimuth (deg).
        azimuth: f64,
        /// Elevation (deg, negative looks down).
        elevation: f64,
    },
    /// A camera defined in the model.
    Fixed(CameraId),
}

/// Maximum number of geoms a scene holds; the UR5e scene uses about 30, a trail up to 120.
const MAX_GEOM: i32 = 2000;

/// What is drawn on top of the model's own geoms in one frame.
#[derive(Debug, Clone, Default)]
pub struct Decorations<'a> {
    /// A translucent sphere at each goal the model's own `goal` mocap body does not show (m).
    pub goal_markers: &'a [Vector3<f64>],
    /// Each end effector's recent path, oldest first (m); drawn as a line that fades with age.
    pub trails: &'a [&'a [Vector3<f64>]],
    /// Text drawn in the top-left corner with MuJoCo's own font; lines separated by `\n`.
    pub overlay: Option<&'a str>,
}

const TRAIL_RGB: [f32; 3] = [0.15, 0.85, 1.0];
/// Trail line width (pixels). Lines, not capsules: 60 translucent capsules doubled the
/// render time of a frame on llvmpipe (12.5 s instead of 7.5 s for the circle run).
const TRAIL_WIDTH_PX: f64 = 3.0;
const MARKER_RGBA: [f32; 4] = [1.0, 0.35, 0.1, 0.35];

/// Renders frames of one model. Lives on the thread that made it: its GL context is current
/// there only, so the type is `!Send` (it holds raw pointers).
pub struct Renderer<'m> {
    model: &'m Model,
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    camera: ffi::mjvCamera,
    option: ffi::mjvOption,
    perturb: ffi::mjvPerturb,
    width: u32,
    height: u32,
    /// Bottom-up rows as OpenGL returns them.
    raw_rgb: Vec<u8>,
    // Dropped last: the rendering context is freed while GL is still current.
    gl: GlContext,
}

impl<'m> Renderer<'m> {
    /// Makes a GL context current on this thread and a MuJoCo rendering context for `model`.
    /// The frame size must fit the model's offscreen buffer (see
    /// [`Model::ensure_offscreen_size`]).
    pub fn new(
        model: &'m Model,
        gl: GlRequest,
        width: u32,
        height: u32,
        camera: &Camera,
    ) -> Result<Self, Error> {
        super::init()?;
        let (off_w, off_h) = model.offscreen_size();
        if width == 0 || height == 0 || width > off_w || height > off_h {
            return Err(Error::Invalid(format!(
                "frame size {width}x{height} exceeds the model's offscreen buffer {off_w}x{off_h}: add <visual><global offwidth=\"{width}\" offheight=\"{height}\"/></visual> to the model"
            )));
        }
        if let Camera::Fixed(id) = camera {
            assert!(
                id.0 < model.raw().ncam as usize,
                "camera id from another model"
            );
        }
        // Contexts are made one at a time, also from several threads: MuJoCo 2.2 loads GL's
        // entry points into process-wide globals in mjr_makeContext.
        static MAKING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _making = MAKING.lock().unwrap_or_else(|p| p.into_inner());
        let gl = GlContext::new(gl, width, height)?;
        // SAFETY: the structs are plain data, initialised by MuJoCo's default functions before
        // use; the GL context is current on this thread for mjr_makeContext; the model outlives
        // the renderer (borrow).
        let mut renderer = unsafe {
            let mut scene: Box<ffi::mjvScene> = Box::new_zeroed().assume_init();
            let mut context: Box<ffi::mjrContext> = Box::new_zeroed().assume_init();
            let mut cam: ffi::mjvCamera = std::mem::zeroed();
            let mut option: ffi::mjvOption = std::mem::zeroed();
            let mut perturb: ffi::mjvPerturb = std::mem::zeroed();
            ffi::mjv_defaultCamera(&mut cam);
            ffi::mjv_defaultOption(&mut option);
            ffi::mjv_defaultPerturb(&mut perturb);
            ffi::mjv_defaultScene(&mut *scene);
            ffi::mjr_defaultContext(&mut *context);
            ffi::mjv_makeScene(model.as_ptr(), &mut *scene, MAX_GEOM);
            ffi::mjr_makeContext(model.as_ptr(), &mut *context, ffi::mjFONTSCALE_100 as i32);
            // EGL surfaceless already selects the offscreen buffer; OSMesa selects the window.
            ffi::mjr_setBuffer(ffi::mjFB_OFFSCREEN as i32, &mut *context);
            Renderer {
                model,
                scene,
                context,
                camera: cam,
                option,
                perturb,
                width,
                height,
                raw_rgb: vec![0; 3 * width as usize * height as usize],
                gl,
            }
        };
        renderer.set_camera(camera);
        // A new context's first frame differs from every later one (measured: 23,494 pixels
        // of 640×480 by up to 30 levels, llvmpipe), so it is drawn here and thrown away: every
        // frame a renderer returns then depends on its state alone, whichever context drew it.
        let mut data = Data::new(model);
        data.kinematics_for_render();
        let mut scratch = Vec::new();
        renderer.render(&mut data, &mut scratch)?;
        Ok(renderer)
    }

    /// Sets where the next frames are taken from.
    pub(crate) fn set_camera(&mut self, camera: &Camera) {
        match camera {
            Camera::ModelDefault => {
                // SAFETY: model valid; camera is a plain struct.
                unsafe { ffi::mjv_defaultFreeCamera(self.model.as_ptr(), &mut self.camera) }
            }
            Camera::Free {
                lookat,
                distance,
                azimuth,
                elevation,
            } => {
                self.camera.type_ = ffi::mjCAMERA_FREE as i32;
                self.camera.lookat = [lookat.x, lookat.y, lookat.z];
                self.camera.distance = *distance;
                self.camera.azimuth = *azimuth;
                self.camera.elevation = *elevation;
            }
            Camera::Fixed(id) => {
                self.camera.type_ = ffi::mjCAMERA_FIXED as i32;
                self.camera.fixedcamid = id.0 as i32;
            }
        }
    }

    /// The model this renderer draws.
    pub fn model(&self) -> &'m Model {
        self.model
    }

    /// The GL implementation in use.
    pub fn backend(&self) -> GlBackend {
        self.gl.backend()
    }

    /// Whether it draws on a hardware device (a GPU).
    pub fn hardware(&self) -> bool {
        self.gl.hardware()
    }

    /// What GL renders with (`GL_RENDERER`, `GL_VERSION`).
    pub fn gl_renderer(&self) -> &str {
        self.gl.renderer()
    }

    /// Frame size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Renders the state in `data` into `rgb` (top row first, 3 bytes per pixel).
    /// `data` needs current kinematics ([`Data::kinematics_for_render`], [`Data::forward`] or a step).
    pub fn render(&mut self, data: &mut Data<'m>, rgb: &mut Vec<u8>) -> Result<(), Error> {
        self.render_decorated(data, &Decorations::default(), rgb)
    }

    /// [`Renderer::render`] with a goal marker, a trail and a text overlay added.
    pub(crate) fn render_decorated(
        &mut self,
        data: &mut Data<'m>,
        decor: &Decorations,
        rgb: &mut Vec<u8>,
    ) -> Result<(), Error> {
        assert!(
            std::ptr::eq(data.model(), self.model),
            "data belongs to another model"
        );
        // Another renderer on this thread may have made its own context current since.
        self.gl.make_current()?;
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: self.width as i32,
            height: self.height as i32,
        };
        // SAFETY: scene and context were made for this model; data belongs to it (checked);
        // raw_rgb holds width×height×3 bytes, the viewport's size, which fits the offscreen
        // buffer (checked in new). This renderer's GL context was made current above.
        unsafe {
            ffi::mjv_updateScene(
                self.model.as_ptr(),
                data.as_mut_ptr(),
                &self.option,
                &self.perturb,
                &mut self.camera,
                ffi::mjCAT_ALL as i32,
                &mut *self.scene,
            );
            self.add_decorations(decor);
            ffi::mjr_render(viewport, &mut *self.scene, &*self.context);
            if let Some(text) = decor.overlay {
                // Interior NULs cannot come from our own formatting; drop them if they do.
                let text = std::ffi::CString::new(text.replace('\0', "")).unwrap_or_default();
                ffi::mjr_overlay(
                    ffi::mjFONT_NORMAL as i32,
                    ffi::mjGRID_TOPLEFT as i32,
                    viewport,
                    text.as_ptr(),
                    std::ptr::null(),
                    &*self.context,
                );
            }
            ffi::mjr_readPixels(
                self.raw_rgb.as_mut_ptr(),
                std::ptr::null_mut(),
                viewport,
                &*self.context,
            );
        }
        let row = 3 * self.width as usize;
        rgb.resize(self.raw_rgb.len(), 0);
        for (dst, src) in rgb
            .chunks_exact_mut(row)
            .zip(self.raw_rgb.chunks_exact(row).rev())
        {
            dst.copy_from_slice(src);
        }
        Ok(())
    }
}

impl Renderer<'_> {
    /// Appends decoration geoms to the scene, never beyond its capacity.
    fn add_decorations(&mut self, decor: &Decorations) {
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        for goal in decor.goal_markers {
            let size = [0.045, 0.0, 0.0];
            self.push_geom(|g| {
                // SAFETY: g points to a scene geom slot; the arrays hold 3, 3, 9 and 4 values.
                unsafe {
                    ffi::mjv_initGeom(
                        g,
                        ffi::mjGEOM_SPHERE as i32,
                        size.as_ptr(),
                        goal.as_ptr(),
                        identity.as_ptr(),
                        MARKER_RGBA.as_ptr(),
                    )
                }
            });
        }
        for trail in decor.trails {
            self.add_trail(trail);
        }
    }

    /// One end effector's trail: a line from its oldest point to its newest, fading with age.
    fn add_trail(&mut self, trail: &[Vector3<f64>]) {
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let n = trail.len();
        for (i, pair) in trail.windows(2).enumerate() {
            // Newest segments opaque, the oldest nearly invisible.
            let age = 1.0 - (i + 1) as f32 / n as f32;
            let rgba = [
                TRAIL_RGB[0],
                TRAIL_RGB[1],
                TRAIL_RGB[2],
                0.9 * (1.0 - age).powf(1.5),
            ];
            let (a, b) = (pair[0], pair[1]);
            if (b - a).norm() < 1e-6 {
                continue;
            }
            self.push_geom(|g| {
                // SAFETY: as above; the connector only writes into g, which mjv_initGeom initialised.
                unsafe {
                    ffi::mjv_initGeom(
                        g,
                        ffi::mjGEOM_LINE as i32,
                        [TRAIL_WIDTH_PX, 0.0, 0.0].as_ptr(),
                        a.as_ptr(),
                        identity.as_ptr(),
                        rgba.as_ptr(),
                    );
                    super::compat::connector(g, TRAIL_WIDTH_PX, [a.x, a.y, a.z], [b.x, b.y, b.z]);
                }
            });
        }
    }

    fn push_geom(&mut self, init: impl FnOnce(*mut ffi::mjvGeom)) {
        let scene = &mut *self.scene;
        if scene.ngeom >= scene.maxgeom {
            return;
        }
        // SAFETY: ngeom < maxgeom, so the slot lies inside the array mjv_makeScene allocated.
        let geom = unsafe { scene.geoms.add(scene.ngeom as usize) };
        init(geom);
        // SAFETY: geom was just initialised by mjv_initGeom.
        unsafe {
            (*geom).category = ffi::mjCAT_DECOR as i32;
            (*geom).objtype = ffi::mjOBJ_UNKNOWN as i32;
            (*geom).objid = -1;
            (*geom).segid = -1;
        }
        scene.ngeom += 1;
    }

    /// Where a world point appears in the last rendered frame, in pixels from the top-left
    /// corner; `None` when it is behind the camera.
    pub fn project(&self, world: &Vector3<f64>) -> Option<(f64, f64)> {
        // Mono rendering uses the average of the scene's two (stereo) eye cameras.
        // SAFETY: both cameras are plain data filled by mjv_updateScene.
        let cam = unsafe { ffi::mjv_averageCamera(&self.scene.camera[0], &self.scene.camera[1]) };
        let v = |a: [f32; 3]| Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
        let (pos, forward, up) = (v(cam.pos), v(cam.forward), v(cam.up));
        let right = forward.cross(&up);
        let d = world - pos;
        let depth = d.dot(&forward);
        if depth <= 0.0 {
            return None;
        }
        let near = cam.frustum_near as f64;
        let (bottom, top) = (cam.frustum_bottom as f64, cam.frustum_top as f64);
        let half_height = (top - bottom) / 2.0;
        let half_width = half_height * self.width as f64 / self.height as f64;
        let x = (d.dot(&right) * near / depth - cam.frustum_center as f64) / half_width;
        let y = (d.dot(&up) * near / depth - (top + bottom) / 2.0) / half_height;
        Some((
            (x + 1.0) / 2.0 * self.width as f64,
            (1.0 - y) / 2.0 * self.height as f64,
        ))
    }
}

impl Drop for Renderer<'_> {
    fn drop(&mut self) {
        // mjr_freeContext deletes GL objects by id in the current context: this renderer's
        // must be current (self.gl drops after this), or another renderer's objects would go.
        // Should that fail, the GL objects are left to the context's own destruction.
        let current = self.gl.make_current().is_ok();
        // SAFETY: scene and context were made by new and are freed once; GL calls go to this
        // renderer's context (checked above).
        unsafe {
            if current {
                ffi::mjr_freeContext(&mut *self.context);
            }
            ffi::mjv_freeScene(&mut *self.scene);
        }
    }
}
