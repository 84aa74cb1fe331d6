//! What the model says of an arm: the joint chain from the world to a body, and the actuators
//! with their gains and biases as MuJoCo defines them.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::super::compat::Flag;
use super::super::ffi;
use super::{ActuatorId, BodyId, Model};

/// An actuator as the model gives it: what it drives, and its gain and bias as MuJoCo
/// defines them (force = gain·ctrl + bias₀ + bias₁·length + bias₂·velocity).
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorSpec {
    /// Its id.
    pub id: ActuatorId,
    /// Its name, or `#N` when it has none.
    pub name: String,
    /// The joint it drives, for a joint transmission.
    pub joint: Option<usize>,
    /// Its gain.
    pub gain: Gain,
    /// Its bias.
    pub bias: Bias,
    /// The transmission's gear (first entry).
    pub gear: f64,
    /// Its force range, when limited.
    pub force_range: Option<(f64, f64)>,
    /// Its control range, when limited.
    pub ctrl_range: Option<(f64, f64)>,
}

/// An actuator's gain type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gain {
    /// `gaintype="fixed"`, with `gainprm[0]`.
    Fixed(f64),
    /// Any other.
    Other,
}

/// An actuator's bias type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bias {
    /// `biastype="none"`.
    None,
    /// `biastype="affine"`, with `biasprm[0..3]`.
    Affine([f64; 3]),
    /// Any other.
    Other,
}

/// A joint's kind, as MuJoCo names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotates about its axis.
    Hinge,
    /// Moves along its axis.
    Slide,
    /// Rotates about its anchor (a quaternion).
    Ball,
    /// Six degrees of freedom.
    Free,
}

/// A joint on the path from the world to a body (see [`Model::joint_chain`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainJoint {
    /// The joint's id.
    pub id: usize,
    /// Its kind.
    pub kind: JointKind,
    /// Its coordinate in `qpos`.
    pub qpos_adr: usize,
    /// Its degree of freedom (column of the Jacobian).
    pub dof: usize,
    /// Anchor in the body's frame (m).
    pub pos: Vector3<f64>,
    /// Unit axis in the body's frame.
    pub axis: Vector3<f64>,
    /// The coordinate's value in the reference configuration (`qpos0`).
    pub qpos0: f64,
}

/// One body on the path from the world to a body: its frame relative to its parent, and its
/// joints in model order.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainBody {
    /// The body's id.
    pub id: BodyId,
    /// Its parent's index in the list it is part of (`None`: the world). A chain's bodies
    /// each follow their parent; a tree of several chains ([`Model::joint_tree`]) lists a
    /// parent before its children.
    pub parent: Option<usize>,
    /// Whether it is a mocap body (moved by `mocap_pos`, not by joints).
    pub mocap: bool,
    /// Position in the parent's frame (m).
    pub pos: Vector3<f64>,
    /// Orientation in the parent's frame.
    pub quat: UnitQuaternion<f64>,
    /// Its joints.
    pub joints: Vec<ChainJoint>,
}

impl Model {
    /// The bodies from the world (excluded) down to `body`, with the constants of their frames
    /// and joints: what forward kinematics of that chain needs.
    pub fn joint_chain(&self, body: BodyId) -> Vec<ChainBody> {
        let m = self.raw();
        let (nbody, njnt, nq) = (m.nbody as usize, m.njnt as usize, m.nq as usize);
        assert!(body.0 < nbody, "body id from another model");
        // SAFETY: MuJoCo sizes these arrays by nbody, njnt and nq (times the widths given in
        // mjmodel.h).
        let (parent, body_pos, body_quat, mocap, jntadr, jntnum) = unsafe {
            (
                std::slice::from_raw_parts(m.body_parentid, nbody),
                std::slice::from_raw_parts(m.body_pos, 3 * nbody),
                std::slice::from_raw_parts(m.body_quat, 4 * nbody),
                std::slice::from_raw_parts(m.body_mocapid, nbody),
                std::slice::from_raw_parts(m.body_jntadr, nbody),
                std::slice::from_raw_parts(m.body_jntnum, nbody),
            )
        };
        let (jnt_type, qposadr, dofadr, jnt_pos, jnt_axis, qpos0) = unsafe {
            (
                std::slice::from_raw_parts(m.jnt_type, njnt),
                std::slice::from_raw_parts(m.jnt_qposadr, njnt),
                std::slice::from_raw_parts(m.jnt_dofadr, njnt),
                std::slice::from_raw_parts(m.jnt_pos, 3 * njnt),
                std::slice::from_raw_parts(m.jnt_axis, 3 * njnt),
                std::slice::from_raw_parts(m.qpos0, nq),
            )
        };
        let v3 = |a: &[f64], i: usize| Vector3::new(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
        let mut chain = Vec::new();
        let mut b = body.0;
        while b != 0 {
            let mut joints = Vec::new();
            for j in (jntadr[b].max(0) as usize..).take(jntnum[b].max(0) as usize) {
                let kind = match jnt_type[j] as u32 {
                    ffi::mjJNT_HINGE => JointKind::Hinge,
                    ffi::mjJNT_SLIDE => JointKind::Slide,
                    ffi::mjJNT_BALL => JointKind::Ball,
                    _ => JointKind::Free,
                };
                let adr = qposadr[j] as usize;
                joints.push(ChainJoint {
                    id: j,
                    kind,
                    qpos_adr: adr,
                    dof: dofadr[j] as usize,
                    pos: v3(jnt_pos, j),
                    axis: v3(jnt_axis, j),
                    qpos0: qpos0[adr],
                });
            }
            let q = &body_quat[4 * b..4 * b + 4];
            chain.push(ChainBody {
                id: BodyId(b),
                parent: None,
                mocap: mocap[b] >= 0,
                pos: v3(body_pos, b),
                quat: UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3])),
                joints,
            });
            b = parent[b] as usize;
        }
        chain.reverse();
        for (i, body) in chain.iter_mut().enumerate() {
            body.parent = i.checked_sub(1);
        }
        chain
    }

    /// The union of the chains from the world to each of `bodies` ([`Model::joint_chain`]):
    /// the first body's chain, then the bodies of each next chain that no earlier one has,
    /// each after its parent. A body shared by several chains (a torso, a common base) is
    /// listed once. For one body this is its chain.
    pub fn joint_tree(&self, bodies: &[BodyId]) -> Vec<ChainBody> {
        let mut tree: Vec<ChainBody> = Vec::new();
        for &body in bodies {
            let mut parent = None;
            for mut b in self.joint_chain(body) {
                match tree.iter().position(|t| t.id == b.id) {
                    Some(i) => parent = Some(i),
                    None => {
                        b.parent = parent;
                        tree.push(b);
                        parent = Some(tree.len() - 1);
                    }
                }
            }
        }
        tree
    }

    /// Every actuator as the model describes it, in id order.
    pub fn actuators(&self) -> Vec<ActuatorSpec> {
        let m = self.raw();
        let nu = m.nu as usize;
        // SAFETY (all slices below): MuJoCo sizes these arrays by nu (times the per-entry
        // width given in mjmodel.h).
        let (trntype, trnid, gaintype, gainprm, biastype, biasprm, forcelimited, forcerange) = unsafe {
            (
                std::slice::from_raw_parts(m.actuator_trntype, nu),
                std::slice::from_raw_parts(m.actuator_trnid, 2 * nu),
                std::slice::from_raw_parts(m.actuator_gaintype, nu),
                std::slice::from_raw_parts(m.actuator_gainprm, ffi::mjNGAIN as usize * nu),
                std::slice::from_raw_parts(m.actuator_biastype, nu),
                std::slice::from_raw_parts(m.actuator_biasprm, ffi::mjNBIAS as usize * nu),
                std::slice::from_raw_parts(m.actuator_forcelimited, nu),
                std::slice::from_raw_parts(m.actuator_forcerange, 2 * nu),
            )
        };
        let (gear, ctrllimited, ctrlrange) = unsafe {
            (
                std::slice::from_raw_parts(m.actuator_gear, 6 * nu),
                std::slice::from_raw_parts(m.actuator_ctrllimited, nu),
                std::slice::from_raw_parts(m.actuator_ctrlrange, 2 * nu),
            )
        };
        (0..nu)
            .map(|a| {
                let g = &gainprm[ffi::mjNGAIN as usize * a..];
                let b = &biasprm[ffi::mjNBIAS as usize * a..];
                ActuatorSpec {
                    id: ActuatorId(a),
                    name: self
                        .id2name(ffi::mjOBJ_ACTUATOR, a)
                        .unwrap_or_else(|| format!("#{a}")),
                    joint: (trntype[a] as u32 == ffi::mjTRN_JOINT).then_some(trnid[2 * a] as usize),
                    gain: match gaintype[a] as u32 {
                        ffi::mjGAIN_FIXED => Gain::Fixed(g[0]),
                        _ => Gain::Other,
                    },
                    bias: match biastype[a] as u32 {
                        ffi::mjBIAS_NONE => Bias::None,
                        ffi::mjBIAS_AFFINE => Bias::Affine([b[0], b[1], b[2]]),
                        _ => Bias::Other,
                    },
                    gear: gear[6 * a],
                    force_range: forcelimited[a]
                        .is_set()
                        .then(|| (forcerange[2 * a], forcerange[2 * a + 1])),
                    ctrl_range: ctrllimited[a]
                        .is_set()
                        .then(|| (ctrlrange[2 * a], ctrlrange[2 * a + 1])),
                }
            })
            .collect()
    }

    /// A joint's name, or `#id` when it has none.
    pub(crate) fn joint_name(&self, joint: usize) -> String {
        assert!(joint < self.njnt(), "joint id from another model");
        self.id2name(ffi::mjOBJ_JOINT, joint)
            .unwrap_or_else(|| format!("#{joint}"))
    }

    /// A joint's range, when it is limited.
    pub(crate) fn joint_range(&self, joint: usize) -> Option<(f64, f64)> {
        let m = self.raw();
        let njnt = m.njnt as usize;
        assert!(joint < njnt, "joint id from another model");
        // SAFETY: jnt_limited has njnt entries, jnt_range 2 per joint.
        let (limited, range) = unsafe {
            (
                std::slice::from_raw_parts(m.jnt_limited, njnt),
                std::slice::from_raw_parts(m.jnt_range, 2 * njnt),
            )
        };
        limited[joint]
            .is_set()
            .then(|| (range[2 * joint], range[2 * joint + 1]))
    }

    /// A degree of freedom's damping (`dof_damping`, N·m·s/rad).
    pub fn dof_damping(&self, dof: usize) -> f64 {
        let m = self.raw();
        assert!(dof < m.nv as usize, "dof from another model");
        // SAFETY: dof_damping has nv entries; dof < nv.
        unsafe { *m.dof_damping.add(dof) }
    }

    /// A degree of freedom's dry friction (`dof_frictionloss`, N·m or N).
    pub fn dof_frictionloss(&self, dof: usize) -> f64 {
        let m = self.raw();
        assert!(dof < m.nv as usize, "dof from another model");
        // SAFETY: dof_frictionloss has nv entries; dof < nv.
        unsafe { *m.dof_frictionloss.add(dof) }
    }

    /// A degree of freedom's inverse inertia at `qpos0` (`dof_invweight0`: the diagonal of
    /// M⁻¹ there; 1/(kg·m²) for a hinge): its acceleration per unit of force.
    pub(crate) fn dof_inverse_inertia(&self, dof: usize) -> f64 {
        let m = self.raw();
        assert!(dof < m.nv as usize, "dof from another model");
        // SAFETY: dof_invweight0 has nv entries; dof < nv.
        unsafe { *m.dof_invweight0.add(dof) }
    }

    /// How MuJoCo softens a degree of freedom's friction-loss constraint: its `solref`
    /// (time constant, damping ratio), its `solimp` (d0, dmax, width, midpoint, power) and
    /// its inverse inertia at `qpos0` (`dof_invweight0`, the constraint's diagonal).
    pub fn dof_friction_softness(&self, dof: usize) -> ([f64; 2], [f64; 5], f64) {
        let m = self.raw();
        assert!(dof < m.nv as usize, "dof from another model");
        // SAFETY: dof_solref holds 2 and dof_solimp 5 values per dof, dof_invweight0 one;
        // dof < nv.
        unsafe {
            let r = std::slice::from_raw_parts(m.dof_solref.add(2 * dof), 2);
            let i = std::slice::from_raw_parts(m.dof_solimp.add(5 * dof), 5);
            (
                [r[0], r[1]],
                [i[0], i[1], i[2], i[3], i[4]],
                self.dof_inverse_inertia(dof),
            )
        }
    }
}
