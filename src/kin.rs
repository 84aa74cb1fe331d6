//! The arm's kinematics for the IK solvers, computed by MuJoCo on a scratch [`Data`].

use nalgebra::{DMatrix, UnitQuaternion, Vector3};

use crate::ik::{Kinematics, Pose};
use crate::mj::{BodyId, ChainJoint, Data, Model, SiteId};
use crate::Error;

/// The point the IK steers: a body's frame or a site.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndEffector {
    /// A body's frame origin and orientation.
    Body(BodyId),
    /// A site's position and orientation.
    Site(SiteId),
}

impl EndEffector {
    /// Looks up `--site` if given, else `--body`; the error lists what the model has.
    pub fn find(model: &Model, body: &str, site: Option<&str>) -> Result<EndEffector, Error> {
        match site {
            Some(name) => model.site(name).map(EndEffector::Site).ok_or_else(|| {
                let sites = model.site_names();
                Error::Config(format!(
                    "no site named {name:?} in the model (sites: {})",
                    if sites.is_empty() {
                        "none".to_string()
                    } else {
                        sites.join(", ")
                    }
                ))
            }),
            None => model.body(body).map(EndEffector::Body).ok_or_else(|| {
                Error::Config(format!(
                    "no body named {body:?} in the model (bodies: {})",
                    model.body_names().join(", ")
                ))
            }),
        }
    }

    /// The body the end effector moves with.
    pub fn body(self, model: &Model) -> BodyId {
        match self {
            EndEffector::Body(b) => b,
            EndEffector::Site(s) => model.site_body(s),
        }
    }

    /// Position and orientation in `data` (kinematics must be current).
    pub fn pose(self, data: &Data) -> Pose {
        match self {
            EndEffector::Body(b) => Pose {
                position: data.body_pos(b),
                orientation: data.body_quat(b),
            },
            EndEffector::Site(s) => Pose {
                position: data.site_pos(s),
                orientation: data.site_quat(s),
            },
        }
    }
}

/// [`Kinematics`] of a model whose degrees of freedom are all hinge or slide joints: MuJoCo's
/// forward kinematics (`mj_kinematics`) on a scratch [`Data`], and the Jacobian from the joint
/// axes of the end effector's chain ([`Data::chain_jacobian`]).
pub struct ArmKinematics<'m> {
    data: Data<'m>,
    end_effector: EndEffector,
    chain: Vec<ChainJoint>,
    limits: Vec<(f64, f64)>,
}

impl<'m> ArmKinematics<'m> {
    /// Kinematics of `model` for `end_effector`; joint limits from the model's ranges.
    pub fn new(model: &'m Model, end_effector: EndEffector) -> Result<ArmKinematics<'m>, Error> {
        let servos = model.position_servos()?;
        let mut limits = vec![(f64::NEG_INFINITY, f64::INFINITY); model.nq()];
        for s in &servos {
            if let Some(range) = s.range {
                limits[s.qpos_adr] = range;
            }
        }
        // position_servos has checked that every joint is a hinge or slide.
        let chain = model.joint_chain(end_effector.body(model)).ok_or_else(|| {
            Error::Model("the end effector moves with a free or ball joint".into())
        })?;
        Ok(ArmKinematics {
            data: Data::new(model),
            end_effector,
            chain,
            limits,
        })
    }

    /// The pose at `q` and the Jacobian taken at `point` (world) instead of the end effector.
    /// The blog's controller takes it at the goal.
    pub fn evaluate_at(
        &mut self,
        q: &[f64],
        point: Option<&Vector3<f64>>,
        jacobian: &mut DMatrix<f64>,
    ) -> Pose {
        self.data.qpos_mut().copy_from_slice(q);
        self.data.positions();
        let pose = self.end_effector.pose(&self.data);
        self.data
            .chain_jacobian(&self.chain, point.unwrap_or(&pose.position), jacobian);
        pose
    }

    /// The end-effector pose at `q`, without a Jacobian.
    pub fn pose(&mut self, q: &[f64]) -> Pose {
        self.data.qpos_mut().copy_from_slice(q);
        self.data.positions();
        self.end_effector.pose(&self.data)
    }
}

impl Kinematics for ArmKinematics<'_> {
    fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    fn evaluate(&mut self, q: &[f64], rotation: bool, jacobian: &mut DMatrix<f64>) -> Pose {
        debug_assert_eq!(jacobian.nrows(), if rotation { 6 } else { 3 });
        self.evaluate_at(q, None, jacobian)
    }
}

/// Orientation of a pose as `w, x, y, z`.
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
