//! [`Data`]: simulation state tied to its [`Model`].

use std::ptr::NonNull;

use nalgebra::{DMatrix, Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use super::ffi;
use super::model::{BodyId, KeyId, Model, SiteId};

use super::compat::WARNING_KINDS;

/// Simulation state for one model. Borrows the model, so it cannot outlive it.
pub struct Data<'m> {
    ptr: NonNull<ffi::mjData>,
    model: &'m Model,
    /// Row-major 6×nv scratch buffer for mj_jac (translation rows, then rotation rows).
    jac_rows: Vec<f64>,
}

// SAFETY: an mjData is owned by this value alone; moving it to another thread is fine as long
// as the model it borrows is Sync (it is).
unsafe impl Send for Data<'_> {}

macro_rules! slice_of {
    ($self:ident, $field:ident, $len:expr) => {
        // SAFETY: MuJoCo allocates `$field` with exactly `$len` entries for this model, and the
        // borrow of self keeps the mjData alive.
        unsafe { std::slice::from_raw_parts($self.raw().$field, $len) }
    };
    (mut $self:ident, $field:ident, $len:expr) => {
        // SAFETY: as above, and &mut self makes the view exclusive.
        unsafe { std::slice::from_raw_parts_mut($self.raw_mut().$field, $len) }
    };
}

impl<'m> Data<'m> {
    /// Allocates state for `model`, initialised to its reference configuration.
    pub fn new(model: &'m Model) -> Data<'m> {
        // SAFETY: the model pointer is valid; mj_makeData returns NULL only when out of memory.
        let raw = unsafe { ffi::mj_makeData(model.as_ptr()) };
        let ptr = NonNull::new(raw).expect("mj_makeData: out of memory");
        Data {
            ptr,
            model,
            jac_rows: vec![0.0; 6 * model.nv()],
        }
    }

    /// The model this state belongs to.
    pub fn model(&self) -> &'m Model {
        self.model
    }

    pub(super) fn raw(&self) -> &ffi::mjData {
        // SAFETY: ptr came from mj_makeData and stays valid until Drop.
        unsafe { self.ptr.as_ref() }
    }

    fn raw_mut(&mut self) -> &mut ffi::mjData {
        // SAFETY: as above; &mut self is exclusive.
        unsafe { self.ptr.as_mut() }
    }

    pub(crate) fn as_mut_ptr(&mut self) -> *mut ffi::mjData {
        self.ptr.as_ptr()
    }

    /// `out = M·v` with the joint-space mass matrix (armature included) of the current
    /// positions, as the last `step1` or `forward` computed it. Both slices hold nv values.
    pub(crate) fn mul_mass(&self, v: &[f64], out: &mut [f64]) {
        let nv = self.model.nv();
        assert!(v.len() == nv && out.len() == nv, "mul_mass needs nv values");
        // SAFETY: both buffers hold nv values (checked); mj_mulM reads qM, which mj_step1 and
        // mj_forward compute and which is always allocated.
        unsafe {
            ffi::mj_mulM(
                self.model.as_ptr(),
                self.ptr.as_ptr(),
                out.as_mut_ptr(),
                v.as_ptr(),
            )
        };
    }

    /// Advances the simulation by one timestep.
    pub fn step(&mut self) {
        // SAFETY: model and data belong together (the borrow guarantees it).
        unsafe { ffi::mj_step(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// First half of [`Data::step`]: computes everything that depends on positions and
    /// velocities (body poses, bias forces) for the current state. Set `ctrl` and
    /// `qfrc_applied` after it, then call [`Data::step2`]; the two together equal `step`.
    pub fn step1(&mut self) {
        // SAFETY: as in step.
        unsafe { ffi::mj_step1(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// Second half of [`Data::step`]: actuation, acceleration and integration.
    pub fn step2(&mut self) {
        // SAFETY: as in step.
        unsafe { ffi::mj_step2(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// The joints' acceleration (length nv) under the forces set so far, without
    /// constraints: the actuators' from `ctrl`, passive and bias forces, `qfrc_applied`.
    /// MuJoCo's `qacc_smooth`, computed as [`Data::step2`] will compute it
    /// (`mj_fwdActuation`, `mj_fwdAcceleration`; both only read the state, so `step2`
    /// repeats them to the same result). Call it between [`Data::step1`] and `step2`.
    pub(crate) fn smooth_acceleration(&mut self) -> &[f64] {
        // SAFETY: as in step; step1 has computed what both read (transmission, velocities,
        // bias and passive forces, the factored mass matrix).
        unsafe {
            ffi::mj_fwdActuation(self.model.as_ptr(), self.ptr.as_ptr());
            ffi::mj_fwdAcceleration(self.model.as_ptr(), self.ptr.as_ptr());
        }
        slice_of!(self, qacc_smooth, self.model.nv())
    }

    /// Recomputes all derived quantities for the current state without advancing time.
    pub fn forward(&mut self) {
        // SAFETY: as in step.
        unsafe { ffi::mj_forward(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// Forward kinematics only: body and site poses plus what the Jacobians need.
    /// Far cheaper than [`Data::forward`]; the camera framing uses it on a scratch state.
    pub fn kinematics(&mut self) {
        // SAFETY: as in step. mj_comPos fills cdof and subtree_com, which mj_jac reads.
        unsafe {
            ffi::mj_kinematics(self.model.as_ptr(), self.ptr.as_ptr());
            ffi::mj_comPos(self.model.as_ptr(), self.ptr.as_ptr());
        }
    }

    /// Everything the renderer reads from positions: [`Data::kinematics`] plus camera and light
    /// poses (without `mj_camlight`, model lights sit at the origin and light nothing).
    pub fn kinematics_for_render(&mut self) {
        self.kinematics();
        // SAFETY: as in step.
        unsafe { ffi::mj_camlight(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// Resets the state to a keyframe (qpos, qvel, ctrl, time).
    pub fn reset_to_key(&mut self, key: KeyId) {
        assert!(
            key.0 < self.model.raw().nkey as usize,
            "keyframe id from another model"
        );
        // SAFETY: the key id is in range for this model.
        unsafe { ffi::mj_resetDataKeyframe(self.model.as_ptr(), self.ptr.as_ptr(), key.0 as i32) }
    }

    /// Joint positions (rad or m), length nq.
    pub fn qpos(&self) -> &[f64] {
        slice_of!(self, qpos, self.model.nq())
    }
    /// Mutable joint positions.
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        let n = self.model.nq();
        slice_of!(mut self, qpos, n)
    }
    /// Joint velocities, length nv.
    pub fn qvel(&self) -> &[f64] {
        slice_of!(self, qvel, self.model.nv())
    }
    /// Actuator controls, length nu.
    pub fn ctrl(&self) -> &[f64] {
        slice_of!(self, ctrl, self.model.nu())
    }
    /// Mutable actuator controls.
    pub fn ctrl_mut(&mut self) -> &mut [f64] {
        let n = self.model.nu();
        slice_of!(mut self, ctrl, n)
    }
    /// Joint positions and velocities to read, and the actuator controls to write, at once.
    pub(crate) fn state_and_ctrl_mut(&mut self) -> (&[f64], &[f64], &mut [f64]) {
        let (nq, nv, nu) = (self.model.nq(), self.model.nv(), self.model.nu());
        let raw = self.raw_mut();
        // SAFETY: qpos, qvel and ctrl are three distinct arrays MuJoCo allocates with nq, nv
        // and nu entries; &mut self makes the views exclusive to this call's borrow.
        unsafe {
            (
                std::slice::from_raw_parts(raw.qpos, nq),
                std::slice::from_raw_parts(raw.qvel, nv),
                std::slice::from_raw_parts_mut(raw.ctrl, nu),
            )
        }
    }
    /// Actuator forces of the last step, length nu.
    pub(crate) fn actuator_force(&self) -> &[f64] {
        slice_of!(self, actuator_force, self.model.nu())
    }
    /// Bias forces (gravity, Coriolis, centrifugal) for the current state, length nv.
    /// Valid after [`Data::step1`] or [`Data::forward`].
    pub fn qfrc_bias(&self) -> &[f64] {
        slice_of!(self, qfrc_bias, self.model.nv())
    }
    /// Passive forces (joint springs and damping, fluid forces, and body gravity compensation
    /// where the build has it) for the current state, length nv. Valid after
    /// [`Data::step1`] or [`Data::forward`].
    pub(crate) fn qfrc_passive(&self) -> &[f64] {
        slice_of!(self, qfrc_passive, self.model.nv())
    }

    /// How many warnings of each kind MuJoCo has recorded in this `Data` (`mjData.warning`),
    /// in `WARNING_KINDS` order.
    pub fn warning_counts(&self) -> [i32; WARNING_KINDS.len()] {
        let w = &self.raw().warning;
        std::array::from_fn(|k| w[k].number)
    }

    /// What a warning recorded in this `Data` since `before` (from [`Data::warning_counts`])
    /// says, if there is one (of several kinds, the last in MuJoCo's order: bad numbers before
    /// full buffers): read from this `Data`'s own record, so that another thread's warning can
    /// never be quoted.
    pub fn new_warning(&self, before: &[i32; WARNING_KINDS.len()]) -> Option<String> {
        let w = &self.raw().warning;
        (0..WARNING_KINDS.len())
            .rev()
            .find(|&k| w[k].number > before[k])
            .map(|k| WARNING_KINDS[k].replace("{}", &w[k].lastinfo.to_string()))
    }

    /// World position of a body's frame origin (m).
    pub fn body_pos(&self, body: BodyId) -> Vector3<f64> {
        assert!(
            body.0 < self.model.raw().nbody as usize,
            "body id from another model"
        );
        let xpos = slice_of!(self, xpos, 3 * self.model.raw().nbody as usize);
        Vector3::from_column_slice(&xpos[3 * body.0..3 * body.0 + 3])
    }

    /// World position of a site (m).
    pub fn site_pos(&self, site: SiteId) -> Vector3<f64> {
        assert!(
            site.0 < self.model.raw().nsite as usize,
            "site id from another model"
        );
        let xpos = slice_of!(self, site_xpos, 3 * self.model.raw().nsite as usize);
        Vector3::from_column_slice(&xpos[3 * site.0..3 * site.0 + 3])
    }

    /// Sets the position of mocap body number `index` (see [`Model::mocap_index`]).
    pub fn set_mocap_pos(&mut self, index: usize, pos: &Vector3<f64>) {
        let n = self.model.nmocap();
        assert!(index < n, "mocap index out of range");
        let mocap = slice_of!(mut self, mocap_pos, 3 * n);
        mocap[3 * index..3 * index + 3].copy_from_slice(pos.as_slice());
    }

    /// Jacobian of the world point `point`, taken as fixed to `body`, into `out`: 3×nv
    /// (translation) or 6×nv (translation rows, then rotation rows; world frame). Needs
    /// up-to-date kinematics ([`Data::kinematics`], [`Data::step1`] or [`Data::forward`]).
    pub fn jacobian(&mut self, body: BodyId, point: &Vector3<f64>, out: &mut DMatrix<f64>) {
        let nv = self.model.nv();
        assert!(
            body.0 < self.model.raw().nbody as usize,
            "body id from another model"
        );
        assert!(
            out.ncols() == nv && (out.nrows() == 3 || out.nrows() == 6),
            "Jacobian must be 3×nv or 6×nv"
        );
        let rotation = out.nrows() == 6;
        let (jacp, jacr) = self.jac_rows.split_at_mut(3 * nv);
        // SAFETY: body id checked above (mj_jac does not check it); jacp and jacr each hold
        // 3×nv values; point holds 3; jacr may be NULL.
        unsafe {
            ffi::mj_jac(
                self.model.as_ptr(),
                self.ptr.as_ptr(),
                jacp.as_mut_ptr(),
                if rotation {
                    jacr.as_mut_ptr()
                } else {
                    std::ptr::null_mut()
                },
                point.as_ptr(),
                body.0 as i32,
            )
        };
        // MuJoCo's rows are row-major; nalgebra is column-major.
        for r in 0..out.nrows() {
            for c in 0..nv {
                out[(r, c)] = self.jac_rows[r * nv + c];
            }
        }
    }

    /// World orientation of a body's frame.
    pub fn body_quat(&self, body: BodyId) -> UnitQuaternion<f64> {
        assert!(
            body.0 < self.model.raw().nbody as usize,
            "body id from another model"
        );
        let q = &slice_of!(self, xquat, 4 * self.model.raw().nbody as usize)
            [4 * body.0..4 * body.0 + 4];
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
    }

    /// World orientation of a site.
    pub(crate) fn site_quat(&self, site: SiteId) -> UnitQuaternion<f64> {
        assert!(
            site.0 < self.model.raw().nsite as usize,
            "site id from another model"
        );
        let m = &slice_of!(self, site_xmat, 9 * self.model.raw().nsite as usize)
            [9 * site.0..9 * site.0 + 9];
        let rot = Matrix3::from_row_slice(m);
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot))
    }
}

impl Drop for Data<'_> {
    fn drop(&mut self) {
        // SAFETY: ptr came from mj_makeData and is freed once.
        unsafe { ffi::mj_deleteData(self.ptr.as_ptr()) }
    }
}
