//! The arm a run drives: the model, its end effector and its start pose. Runs, sweeps and
//! `simrun solve` all load an arm here, so each rule has one copy.

use std::path::PathBuf;
use std::sync::OnceLock;

use nalgebra::Vector3;

use crate::drive::JointDrive;
use crate::ik::Kinematics;
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::Model;
use crate::traj::{Placement, Trajectory};
use crate::Error;

/// Text of the built-in model.
pub const BUILTIN_MODEL: &str = include_str!("../models/ur5e.xml");

/// Where the model comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSource {
    /// The UR5e shipped inside the binary (`models/ur5e.xml`).
    Builtin,
    /// An MJCF file.
    File(PathBuf),
}

impl ModelSource {
    /// `--model PATH`, or the built-in model without it.
    pub fn from_flag(model: Option<&PathBuf>) -> ModelSource {
        model
            .cloned()
            .map_or(ModelSource::Builtin, ModelSource::File)
    }

    /// Loads the model.
    pub fn load(&self) -> Result<Model, Error> {
        match self {
            ModelSource::Builtin => Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml"),
            ModelSource::File(path) => Model::from_xml_path(path),
        }
    }

    /// How summaries name the model: `builtin:models/ur5e.xml`, or the file's path.
    pub fn describe(&self) -> String {
        match self {
            ModelSource::Builtin => "builtin:models/ur5e.xml".to_string(),
            ModelSource::File(f) => f.display().to_string(),
        }
    }
}

/// Which model and which point of it the IK steers, as the user named them.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSpec {
    /// The model.
    pub model: ModelSource,
    /// End-effector body name.
    pub body: String,
    /// End-effector site name, used instead of the body when given.
    pub site: Option<String>,
}

/// A loaded model that simrun can drive, with its end effector found.
pub struct Arm {
    /// The model.
    pub model: Model,
    /// The point the IK steers.
    pub ee: EndEffector,
    /// The servo of each joint of the end effector's chain, root first: the arm's joints.
    pub servos: Vec<JointDrive>,
    /// Whether this is the built-in UR5e, for which the built-in trajectories were written.
    pub builtin: bool,
}

/// Where a run's start pose came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartFrom {
    /// The trajectory's `start`, or `--init`.
    Given,
    /// The model's `home` keyframe.
    Home,
    /// The model's reference configuration `qpos0`.
    Qpos0,
}

impl std::fmt::Display for StartFrom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StartFrom::Given => "the given start pose",
            StartFrom::Home => "the keyframe \"home\"",
            StartFrom::Qpos0 => "the model's qpos0 (it has no keyframe \"home\")",
        })
    }
}

/// A trajectory made ready for an arm: placed for it, with the start pose.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The trajectory, placed for the arm when it is a built-in one on another model.
    pub trajectory: Trajectory,
    /// The start configuration (all `nq` values).
    pub start: Vec<f64>,
    /// Where the start pose came from.
    pub start_from: StartFrom,
    /// How a built-in trajectory was carried over to this arm, when it was.
    pub placement: Option<Placement>,
}

impl Arm {
    /// Loads `spec`, finds the end effector and the position servo of each joint on its
    /// chain. The rest of the scene (objects, grippers, passive joints) is simulated as
    /// MuJoCo would, not driven.
    pub fn load(spec: &ArmSpec) -> Result<Arm, Error> {
        let model = spec.model.load()?;
        if model.njnt() == 0 {
            return Err(Error::Model("the model has no joints to drive".into()));
        }
        let ee = EndEffector::find(&model, &spec.body, spec.site.as_deref())?;
        let chain = crate::drive::arm_chain(&model, ee.body(&model))?;
        if model.nu() == 0 {
            return Err(Error::Model(
                "the model has no actuators: simrun drives the arm's joints through position servos"
                    .into(),
            ));
        }
        let servos = crate::drive::chain_drives(&model, &chain)?;
        Ok(Arm {
            model,
            ee,
            servos,
            builtin: spec.model == ModelSource::Builtin,
        })
    }

    /// The model's `home` keyframe (all `nq` values), which `--posture` pulls toward.
    pub fn home(&self) -> Option<Vec<f64>> {
        self.model.key("home").map(|k| self.model.key_qpos(k))
    }

    /// The home pose for a posture pull that `flag` asked for; an error naming the flag when
    /// the model has no `home` keyframe.
    pub fn posture_target(&self, flag: &str) -> Result<Vec<f64>, Error> {
        self.home().ok_or_else(|| {
            Error::Config(format!(
                "{flag} pulls toward the keyframe \"home\", which the model does not have"
            ))
        })
    }

    /// The chain joints' values in a full configuration `qpos`.
    pub fn chain_q(&self, qpos: &[f64]) -> Vec<f64> {
        self.servos.iter().map(|s| qpos[s.qpos_adr]).collect()
    }

    /// The start configuration (all `nq` values): the model's `home` keyframe, else `qpos0`,
    /// with the chain joints set to `given` (one angle per chain joint, root first) when it
    /// is given. `what` names `given` in the errors: when its length is not the number of
    /// chain joints, or when a chain joint of it (or of `home`) is outside its range.
    pub fn start_pose(
        &self,
        given: Option<&[f64]>,
        what: &str,
    ) -> Result<(Vec<f64>, StartFrom), Error> {
        let (mut q, mut from) = match self.home() {
            Some(home) => (home, StartFrom::Home),
            None => (self.model.qpos0(), StartFrom::Qpos0),
        };
        if from == StartFrom::Home {
            self.check_ranges(&q, "the keyframe \"home\"")?;
        }
        if let Some(given) = given {
            self.check_pose(given, what)?;
            for (s, v) in self.servos.iter().zip(given) {
                q[s.qpos_adr] = *v;
            }
            self.check_ranges(&q, what)?;
            from = StartFrom::Given;
        }
        Ok((q, from))
    }

    /// The end effector as reports name it: `body B`, or `site S on body B`.
    pub fn describe_end_effector(&self) -> String {
        let body = self.model.body_name(self.ee.body(&self.model));
        match self.ee {
            EndEffector::Body(_) => format!("body {body}"),
            EndEffector::Site(s) => format!("site {} on body {body}", self.model.site_name(s)),
        }
    }

    /// Checks that `q` has one value per chain joint.
    pub fn check_pose(&self, q: &[f64], what: &str) -> Result<(), Error> {
        if q.len() != self.servos.len() {
            return Err(Error::Config(format!(
                "{what} has {} values; the arm has {} joints ({})",
                q.len(),
                self.servos.len(),
                self.servos
                    .iter()
                    .map(|s| s.joint.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        Ok(())
    }

    /// Checks that every chain joint of `qpos` is within its range (to 1e-9, rounding in a
    /// file).
    fn check_ranges(&self, qpos: &[f64], what: &str) -> Result<(), Error> {
        for s in &self.servos {
            if let Some((lo, hi)) = s.range {
                let v = qpos[s.qpos_adr];
                if !(lo - 1e-9..=hi + 1e-9).contains(&v) {
                    return Err(Error::Config(format!(
                        "{what} puts joint {} at {v}, outside its range [{lo}, {hi}]",
                        s.joint
                    )));
                }
            }
        }
        Ok(())
    }

    /// The first chain joint's world anchor and the end effector's position at `qpos`.
    fn reach(&self, qpos: &[f64]) -> Result<(Vector3<f64>, Vector3<f64>), Error> {
        let mut kin = ArmKinematics::new(&self.model, self.ee)?;
        let mut jac = nalgebra::DMatrix::zeros(3, kin.joints());
        let ee = kin.evaluate(&self.chain_q(qpos), false, &mut jac).position;
        let base = kin.anchors().next().expect("a chain has a joint");
        Ok((base, ee))
    }

    /// `traj` made ready for this arm. A built-in trajectory on another model than the
    /// built-in UR5e starts from the model's own start pose (`home`, else `qpos0`) and is
    /// placed by [`Placement`]: from the UR5e at its `home` pose onto this arm at its start.
    /// Any other trajectory, and whatever the command line gave (`--goal`, `--quat`), is used
    /// as written, in world coordinates, from the trajectory's `start` when it has one.
    pub fn setup(&self, traj: &Trajectory) -> Result<Setup, Error> {
        if traj.builtin && !self.builtin {
            let (start, start_from) = self.start_pose(None, "")?;
            let moves = !traj.given.path || (traj.orientation.is_some() && !traj.given.orientation);
            let placement = match moves {
                false => None,
                true => {
                    let (ur_base, ur_ee) = ur5e_reach()?;
                    let (base, ee) = self.reach(&start)?;
                    Some(Placement::between(ur_base, ur_ee, base, ee))
                }
            };
            return Ok(Setup {
                trajectory: match &placement {
                    Some(p) => traj.placed(p),
                    None => Trajectory {
                        start: None,
                        builtin: false,
                        ..traj.clone()
                    },
                },
                start,
                start_from,
                placement,
            });
        }
        let (start, start_from) = self.start_pose(
            traj.start.as_deref(),
            &format!("the start joint angles of trajectory {}", traj.name),
        )?;
        Ok(Setup {
            trajectory: traj.clone(),
            start,
            start_from,
            placement: None,
        })
    }
}

/// The built-in UR5e's first joint anchor and end effector (`wrist_3_link`) at its `home`
/// pose: where the built-in trajectories are placed from.
fn ur5e_reach() -> Result<(Vector3<f64>, Vector3<f64>), Error> {
    static REACH: OnceLock<(Vector3<f64>, Vector3<f64>)> = OnceLock::new();
    if let Some(r) = REACH.get() {
        return Ok(*r);
    }
    let arm = Arm::load(&ArmSpec {
        model: ModelSource::Builtin,
        body: "wrist_3_link".into(),
        site: None,
    })?;
    let home = arm.home().expect("the built-in UR5e has a home keyframe");
    let reach = arm.reach(&home)?;
    Ok(*REACH.get_or_init(|| reach))
}
