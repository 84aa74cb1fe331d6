//! [`Model`]: an owned, immutable-after-load `mjModel`.

use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::path::Path;
use std::ptr::NonNull;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

mod chain;

pub use chain::{ActuatorSpec, Bias, ChainBody, ChainJoint, Gain, JointKind};

use super::ffi;
use super::Error;

/// Id of a body, valid for the model that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyId(pub(crate) usize);
/// Id of a site, valid for the model that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SiteId(pub(crate) usize);
/// Id of an actuator, valid for the model that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActuatorId(pub(crate) usize);
/// Id of a keyframe, valid for the model that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyId(pub(crate) usize);
/// Id of a camera, valid for the model that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraId(pub(crate) usize);

/// A model's integrator, as far as the controller cares: which damping it treats implicitly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler: joint damping implicit.
    Euler,
    /// Runge-Kutta 4: everything explicit.
    Rk4,
    /// `implicit` (and `implicitfast`): joint damping and actuator velocity gains implicit.
    Implicit,
}

/// A compiled MuJoCo model. Immutable once loaded except for the offscreen buffer size, so it
/// is shared freely between threads.
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
}

// SAFETY: an mjModel is a plain block of memory that MuJoCo only reads during simulation and
// rendering; simrun mutates it only through `&mut self`.
unsafe impl Send for Model {}
// SAFETY: see above; shared references only read.
unsafe impl Sync for Model {}

const ERROR_LEN: usize = 1000;

impl Model {
    /// Loads an MJCF file. Meshes and textures are found relative to the file, as MuJoCo does.
    pub fn from_xml_path(path: &Path) -> Result<Model, Error> {
        super::init()?;
        let shown = path.display().to_string();
        let meta = std::fs::metadata(path)
            .map_err(|e| Error::Model(format!("cannot read model {shown}: {}", io_reason(&e))))?;
        if !meta.is_file() {
            return Err(Error::Model(format!("model {shown} is not a file")));
        }
        std::fs::File::open(path)
            .map_err(|e| Error::Model(format!("cannot read model {shown}: {}", io_reason(&e))))?;
        let c_path = CString::new(path.as_os_str().as_encoded_bytes())
            .map_err(|_| Error::Model(format!("model path {shown} contains a NUL byte")))?;
        let mut err = [0 as c_char; ERROR_LEN];
        // SAFETY: c_path is NUL-terminated; err is a writable buffer of the length passed.
        let raw = unsafe {
            ffi::mj_loadXML(
                c_path.as_ptr(),
                std::ptr::null(),
                err.as_mut_ptr(),
                ERROR_LEN as i32,
            )
        };
        Self::from_raw(raw, &err, &shown)
    }

    /// Compiles a model from MJCF text held in memory. `name` is used in error messages and as
    /// the virtual file name; the text must not reference other files.
    pub fn from_xml_string(xml: &str, name: &str) -> Result<Model, Error> {
        super::init()?;
        let file_name = CString::new(name)
            .ok()
            .filter(|n| n.as_bytes().len() < super::compat::MAX_VFS_NAME)
            .ok_or_else(|| Error::Model(format!("invalid virtual model name {name:?}")))?;
        let mut err = [0 as c_char; ERROR_LEN];
        // SAFETY: err is writable for its whole length.
        let raw = unsafe { super::compat::load_xml_from_memory(xml, &file_name, &mut err) }
            .map_err(|why| Error::Model(format!("{name}: {why}")))?;
        Self::from_raw(raw, &err, name)
    }

    fn from_raw(raw: *mut ffi::mjModel, err: &[c_char], shown: &str) -> Result<Model, Error> {
        match NonNull::new(raw) {
            Some(ptr) => Ok(Model { ptr }),
            None => {
                // SAFETY: MuJoCo writes a NUL-terminated message into the buffer it was given.
                let text = one_line(&unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy());
                Err(Error::Model(
                    match super::compat::newer_feature(&text, shown) {
                        Some(hint) => hint,
                        None => format!("MuJoCo rejected {shown}: {text}"),
                    },
                ))
            }
        }
    }

    pub(crate) fn raw(&self) -> &ffi::mjModel {
        // SAFETY: ptr came from mj_loadXML and stays valid until Drop.
        unsafe { self.ptr.as_ref() }
    }

    pub(crate) fn as_ptr(&self) -> *const ffi::mjModel {
        self.ptr.as_ptr()
    }

    /// Number of joints.
    pub(crate) fn njnt(&self) -> usize {
        self.raw().njnt as usize
    }
    /// Number of generalized coordinates.
    pub fn nq(&self) -> usize {
        self.raw().nq as usize
    }
    /// Number of degrees of freedom.
    pub fn nv(&self) -> usize {
        self.raw().nv as usize
    }
    /// Number of actuators.
    pub fn nu(&self) -> usize {
        self.raw().nu as usize
    }
    /// Number of mocap bodies.
    pub(crate) fn nmocap(&self) -> usize {
        self.raw().nmocap as usize
    }
    /// Physics timestep (s).
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    /// The compiled model as MuJoCo serializes it (`mj_saveModel`): every number it simulates
    /// with, the contents of included files and meshes among them. Two models with the same
    /// bytes simulate alike.
    pub(crate) fn to_bytes(&self) -> Vec<u8> {
        // SAFETY: the model is valid; mj_sizeModel only reads it.
        let size = unsafe { ffi::mj_sizeModel(self.as_ptr()) };
        let mut buffer = vec![0u8; size.max(0) as usize];
        // SAFETY: buffer holds exactly the size MuJoCo asked for; a null filename means "write
        // to the buffer".
        unsafe {
            ffi::mj_saveModel(
                self.as_ptr(),
                std::ptr::null(),
                buffer.as_mut_ptr().cast(),
                size,
            )
        };
        buffer
    }

    /// How the model integrates in time.
    pub fn integrator(&self) -> Integrator {
        match self.raw().opt.integrator as u32 {
            0 => Integrator::Euler,
            1 => Integrator::Rk4,
            // implicit, and implicitfast where the build has it: both treat damping implicitly.
            _ => Integrator::Implicit,
        }
    }

    /// The free camera's vertical field of view, azimuth and elevation (deg) from
    /// `visual.global`.
    pub(crate) fn free_camera_angles(&self) -> (f64, f64, f64) {
        let g = &self.raw().vis.global;
        (g.fovy as f64, g.azimuth as f64, g.elevation as f64)
    }

    /// Offscreen framebuffer size (width, height) in pixels.
    pub fn offscreen_size(&self) -> (u32, u32) {
        let g = &self.raw().vis.global;
        (g.offwidth.max(0) as u32, g.offheight.max(0) as u32)
    }

    /// Grows the offscreen framebuffer so frames of `width`×`height` fit. MuJoCo 2.2 cannot
    /// resize it once a rendering context exists, and silently returns a corrupted image when
    /// asked for more, so this must happen before a [`super::Renderer`] is made.
    pub fn ensure_offscreen_size(&mut self, width: u32, height: u32) {
        // SAFETY: &mut self guarantees no Data or Renderer is reading the model right now.
        let g = unsafe { &mut self.ptr.as_mut().vis.global };
        g.offwidth = g.offwidth.max(width as i32);
        g.offheight = g.offheight.max(height as i32);
    }

    /// The model's pointer, for the setters of this module's siblings (which take
    /// `&mut self`, so that no Data or Renderer reads the model meanwhile).
    pub(super) fn ptr_mut(&mut self) -> &mut NonNull<ffi::mjModel> {
        &mut self.ptr
    }

    /// Multisamples of the offscreen buffer (`visual/quality offsamples`; 0 is none), for
    /// renderers made after this.
    pub fn set_offsamples(&mut self, samples: u32) {
        // SAFETY: as in ensure_offscreen_size.
        unsafe { self.ptr.as_mut().vis.quality.offsamples = samples as i32 };
    }

    /// Multisamples of the offscreen buffer.
    pub fn offsamples(&self) -> u32 {
        self.raw().vis.quality.offsamples.max(0) as u32
    }

    fn name2id(&self, kind: u32, name: &str) -> Option<usize> {
        let c_name = CString::new(name).ok()?;
        // SAFETY: model pointer valid; name NUL-terminated. mj_name2id returns -1 when absent.
        let id = unsafe { ffi::mj_name2id(self.as_ptr(), kind as i32, c_name.as_ptr()) };
        usize::try_from(id).ok()
    }

    pub(super) fn id2name(&self, kind: u32, id: usize) -> Option<String> {
        // SAFETY: callers pass ids below the object count; mj_id2name returns NULL or a
        // NUL-terminated name owned by the model.
        let p = unsafe { ffi::mj_id2name(self.as_ptr(), kind as i32, id as i32) };
        if p.is_null() {
            None
        } else {
            // SAFETY: non-null pointer to a NUL-terminated string inside the model.
            Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        }
    }

    /// Looks a body up by name.
    pub fn body(&self, name: &str) -> Option<BodyId> {
        self.name2id(ffi::mjOBJ_BODY, name).map(BodyId)
    }
    /// Looks a site up by name.
    pub fn site(&self, name: &str) -> Option<SiteId> {
        self.name2id(ffi::mjOBJ_SITE, name).map(SiteId)
    }
    /// Looks a keyframe up by name.
    pub fn key(&self, name: &str) -> Option<KeyId> {
        self.name2id(ffi::mjOBJ_KEY, name).map(KeyId)
    }
    /// Looks a camera up by name.
    pub fn camera(&self, name: &str) -> Option<CameraId> {
        self.name2id(ffi::mjOBJ_CAMERA, name).map(CameraId)
    }

    /// The body a site is attached to.
    pub fn site_body(&self, site: SiteId) -> BodyId {
        let m = self.raw();
        assert!(site.0 < m.nsite as usize, "site id from another model");
        // SAFETY: site_bodyid has nsite entries.
        BodyId(unsafe { *m.site_bodyid.add(site.0) } as usize)
    }

    /// All bodies, the world (id 0) first.
    pub fn bodies(&self) -> impl Iterator<Item = BodyId> {
        (0..self.raw().nbody as usize).map(BodyId)
    }

    /// Names of all cameras, in id order.
    pub(crate) fn camera_names(&self) -> Vec<String> {
        (0..self.raw().ncam as usize)
            .filter_map(|i| self.id2name(ffi::mjOBJ_CAMERA, i))
            .filter(|n| !n.is_empty())
            .collect()
    }

    /// A site's name, or `#id` when it has none.
    pub(crate) fn site_name(&self, site: SiteId) -> String {
        assert!(
            site.0 < self.raw().nsite as usize,
            "site id from another model"
        );
        self.id2name(ffi::mjOBJ_SITE, site.0)
            .unwrap_or_else(|| format!("#{}", site.0))
    }

    /// Names of all sites, in id order (unnamed sites are skipped).
    pub(crate) fn site_names(&self) -> Vec<String> {
        (0..self.raw().nsite as usize)
            .filter_map(|i| self.id2name(ffi::mjOBJ_SITE, i))
            .filter(|n| !n.is_empty())
            .collect()
    }

    /// The actuator's name, or `actuator N` when it has none.
    pub(crate) fn actuator_name(&self, actuator: ActuatorId) -> String {
        self.id2name(ffi::mjOBJ_ACTUATOR, actuator.0)
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| format!("actuator {}", actuator.0))
    }

    /// A body's name, or `#id` when it has none.
    pub fn body_name(&self, body: BodyId) -> String {
        assert!(
            body.0 < self.raw().nbody as usize,
            "body id from another model"
        );
        self.id2name(ffi::mjOBJ_BODY, body.0)
            .unwrap_or_else(|| format!("#{}", body.0))
    }

    /// Names of all bodies, in id order (unnamed bodies are skipped).
    pub(crate) fn body_names(&self) -> Vec<String> {
        (0..self.raw().nbody as usize)
            .filter_map(|i| self.id2name(ffi::mjOBJ_BODY, i))
            .filter(|n| !n.is_empty())
            .collect()
    }

    /// The keyframe's joint positions.
    pub fn key_qpos(&self, key: KeyId) -> Vec<f64> {
        let m = self.raw();
        assert!(key.0 < m.nkey as usize, "keyframe id from another model");
        let nq = self.nq();
        // SAFETY: key_qpos holds nkey×nq values; key.0 < nkey.
        unsafe { std::slice::from_raw_parts(m.key_qpos.add(key.0 * nq), nq) }.to_vec()
    }

    /// Index into `mocap_pos` of a mocap body, or `None` if the body is not a mocap body.
    pub fn mocap_index(&self, body: BodyId) -> Option<usize> {
        let m = self.raw();
        assert!(body.0 < m.nbody as usize, "body id from another model");
        // SAFETY: body_mocapid has nbody entries.
        let id = unsafe { *m.body_mocapid.add(body.0) };
        usize::try_from(id).ok()
    }

    /// A site's frame in its body's frame: position (m) and orientation.
    pub(crate) fn site_frame(&self, site: SiteId) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let m = self.raw();
        let n = m.nsite as usize;
        assert!(site.0 < n, "site id from another model");
        // SAFETY: site_pos and site_quat hold 3 and 4 values per site.
        let (pos, quat) = unsafe {
            (
                std::slice::from_raw_parts(m.site_pos, 3 * n),
                std::slice::from_raw_parts(m.site_quat, 4 * n),
            )
        };
        let (p, q) = (
            &pos[3 * site.0..3 * site.0 + 3],
            &quat[4 * site.0..4 * site.0 + 4],
        );
        (
            Vector3::new(p[0], p[1], p[2]),
            UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }

    /// The reference configuration `qpos0` (all `nq` values).
    pub fn qpos0(&self) -> Vec<f64> {
        let m = self.raw();
        // SAFETY: qpos0 holds nq values.
        unsafe { std::slice::from_raw_parts(m.qpos0, self.nq()) }.to_vec()
    }

    /// The keyframe's controls (all `nu` values).
    pub(crate) fn key_ctrl(&self, key: KeyId) -> Vec<f64> {
        let m = self.raw();
        assert!(key.0 < m.nkey as usize, "keyframe id from another model");
        let nu = self.nu();
        // SAFETY: key_ctrl holds nkey×nu values; key.0 < nkey.
        unsafe { std::slice::from_raw_parts(m.key_ctrl.add(key.0 * nu), nu) }.to_vec()
    }
}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: ptr came from mj_loadXML; Data and Renderer borrow the model, so none is alive.
        unsafe { ffi::mj_deleteModel(self.ptr.as_ptr()) }
    }
}

fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}
