//! [`Renderer`]: a MuJoCo scene and rendering context on a headless GL context.

use nalgebra::Vector3;

use super::data::Data;
use super::ffi;
use super::gl::{GlBackend, GlContext, GlRequest};
use super::model::{CameraId, Model};
use crate::Error;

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

/// Maximum number of geoms a scene holds; the UR5e scene uses about 30.
const MAX_GEOM: i32 = 2000;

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
            return Err(Error::Config(format!(
                "frame size {width}x{height} exceeds the model's offscreen buffer {off_w}x{off_h}: add <visual><global offwidth=\"{width}\" offheight=\"{height}\"/></visual> to the model"
            )));
        }
        if let Camera::Fixed(id) = camera {
            assert!(
                id.0 < model.raw().ncam as usize,
                "camera id from another model"
            );
        }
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
        Ok(renderer)
    }

    fn set_camera(&mut self, camera: &Camera) {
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

    /// Frame size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Renders the state in `data` into `rgb` (top row first, 3 bytes per pixel).
    /// `data` needs current kinematics ([`Data::kinematics_for_render`], [`Data::forward`] or a step).
    pub fn render(&mut self, data: &mut Data<'m>, rgb: &mut Vec<u8>) {
        assert!(
            std::ptr::eq(data.model(), self.model),
            "data belongs to another model"
        );
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: self.width as i32,
            height: self.height as i32,
        };
        // SAFETY: scene and context were made for this model; data belongs to it (checked);
        // raw_rgb holds width×height×3 bytes, the viewport's size, which fits the offscreen
        // buffer (checked in new). The GL context is current on this thread (!Send).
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
            ffi::mjr_render(viewport, &mut *self.scene, &*self.context);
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
    }
}

impl Drop for Renderer<'_> {
    fn drop(&mut self) {
        // SAFETY: GL is still current (self.gl drops after this), as mjr_freeContext needs.
        unsafe {
            ffi::mjr_freeContext(&mut *self.context);
            ffi::mjv_freeScene(&mut *self.scene);
        }
    }
}
