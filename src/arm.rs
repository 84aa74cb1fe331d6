//! The arm a run drives: the model, its end effector and its start pose. Runs, sweeps and
//! `simrun solve` all load an arm here, so each rule has one copy.

use std::path::PathBuf;

use crate::kin::EndEffector;
use crate::mj::{Model, ServoParams};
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
    /// The servo of each joint.
    pub servos: Vec<ServoParams>,
}

impl Arm {
    /// Loads `spec`, checks that every joint has a position servo and finds the end effector.
    pub fn load(spec: &ArmSpec) -> Result<Arm, Error> {
        let model = spec.model.load()?;
        let servos = model.position_servos()?;
        let ee = EndEffector::find(&model, &spec.body, spec.site.as_deref())?;
        Ok(Arm { model, ee, servos })
    }

    /// The model's `home` keyframe, which `--posture` pulls toward.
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

    /// The start configuration: `given` (a trajectory's start, `--init`), else the model's
    /// `home` keyframe, else all zeros. `what` names `given` in the error when its length
    /// does not match the model.
    pub fn start_pose(&self, given: Option<&[f64]>, what: &str) -> Result<Vec<f64>, Error> {
        match given {
            Some(q) => {
                self.check_pose(q, what)?;
                Ok(q.to_vec())
            }
            None => Ok(self.home().unwrap_or_else(|| vec![0.0; self.model.nq()])),
        }
    }

    /// Checks that `q` has one value per joint position of the model.
    pub fn check_pose(&self, q: &[f64], what: &str) -> Result<(), Error> {
        if q.len() != self.model.nq() {
            return Err(Error::Config(format!(
                "{what} has {} values; the model has {}",
                q.len(),
                self.model.nq()
            )));
        }
        Ok(())
    }
}
