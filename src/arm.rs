//! The arm a run drives: the model, its end effector and its start pose. Runs, sweeps and
//! `simrun solve` all load an arm here, so each rule has one copy.

use std::path::PathBuf;
use std::sync::OnceLock;

use nalgebra::Vector3;

use crate::branch::{ChainJoints, Follower};
use crate::drive::JointDrive;
use crate::ik::Kinematics;
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::Data;
use crate::mj::Model;
use crate::traj::{GoalPath, Placement, Trajectory};
use crate::world::{Clearance, Surroundings};
use crate::Error;

/// Configurations sampled inside the ranges for the arm's reachable workspace, where a built-in
/// trajectory the placement rule put out of reach is moved to.
const WORKSPACE_SAMPLES: usize = 512;
/// Nearest workspace points tried, at each size.
const FIT_CANDIDATES: usize = 40;
/// Sizes tried: the placement's own, then half of it.
const FIT_SIZES: [f64; 2] = [1.0, 0.5];

/// The turns of a held orientation about the tool's axis a fitted path tries, the rule's own
/// first: a half turn, then the quarter turns.
const TOOL_TURNS: [f64; 4] = [
    0.0,
    std::f64::consts::PI,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
];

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
            ModelSource::Builtin => Ok(Model::from_xml_string(BUILTIN_MODEL, "ur5e.xml")?),
            ModelSource::File(path) => Ok(Model::from_xml_path(path)?),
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
    /// The point the IK steers: the first task's, when a trajectory steers several.
    pub ee: EndEffector,
    /// Every end effector a trajectory steers ([`Arm::load_for`]): `ee` alone for a
    /// trajectory of one.
    pub ees: Vec<EndEffector>,
    /// Per end effector: the frame a relative task holds it relative to.
    pub bases: Vec<Option<EndEffector>>,
    /// The servo of each joint of the end effector's chain, root first: the arm's joints.
    /// With several end effectors, the union of their chains ([`crate::drive::arm_tree`]).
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
    /// `qpos0` with the chain joints it puts outside their ranges moved to the nearest end.
    Qpos0InRange,
}

impl std::fmt::Display for StartFrom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StartFrom::Given => "the given start pose",
            StartFrom::Home => "the keyframe \"home\"",
            StartFrom::Qpos0 => "the model's qpos0 (it has no keyframe \"home\")",
            StartFrom::Qpos0InRange => {
                "the model's qpos0 (it has no keyframe \"home\"), with the joints it puts outside their ranges moved to the nearest end"
            }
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
    /// Why and how far the placement was moved so that the arm can follow the whole path,
    /// when the placement rule alone put it out of reach.
    pub fitted: Option<String>,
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
        let body = ee.body(&model);
        let ees = (vec![ee], vec![None]);
        Self::steering(model, ees, &[body], spec.model == ModelSource::Builtin)
    }

    /// [`Arm::load`] for `traj`: the end effector of each task, `spec`'s body or site for a
    /// task that names none, and the arm the union of their chains.
    pub fn load_for(spec: &ArmSpec, traj: &Trajectory) -> Result<Arm, Error> {
        if !traj.names_frames() {
            return Self::load(spec);
        }
        let model = spec.model.load()?;
        let ees = EndEffector::of_tasks(&model, traj, None)?;
        let bases = EndEffector::bases_of_tasks(&model, traj, None)?;
        let mut bodies: Vec<_> = ees.iter().map(|e| e.body(&model)).collect();
        bodies.extend(bases.iter().flatten().map(|e| e.body(&model)));
        Self::steering(
            model,
            (ees, bases),
            &bodies,
            spec.model == ModelSource::Builtin,
        )
    }

    /// The arm of `model` that moves the end effectors `ees`: the joints from the world to
    /// each of `bodies` (theirs, and the frames relative tasks refer to).
    fn steering(
        model: Model,
        (ees, bases): (Vec<EndEffector>, Vec<Option<EndEffector>>),
        bodies: &[crate::mj::BodyId],
        builtin: bool,
    ) -> Result<Arm, Error> {
        let chain = crate::drive::arm_tree(&model, bodies)?;
        if model.nu() == 0 {
            return Err(Error::Model(
                "the model has no actuators: simrun drives the arm's joints through position servos"
                    .into(),
            ));
        }
        let servos = crate::drive::chain_drives(&model, &chain)?;
        Ok(Arm {
            model,
            ee: ees[0],
            ees,
            bases,
            servos,
            builtin,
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
            crate::limits::Invalid::refused(
                flag,
                format!("{flag} pulls toward the keyframe \"home\", which the model does not have"),
            )
            .into()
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
        // qpos0 is where the model was written, not a pose anyone chose: a joint it puts
        // outside its range (robosuite's Jaco, joint 2 at 0 with a range from 0.82) would
        // start pressed into its limit, so it starts at the range's nearest end instead.
        if from == StartFrom::Qpos0 {
            for s in &self.servos {
                if let Some((lo, hi)) = s.range {
                    let v = &mut q[s.qpos_adr];
                    if !(lo..=hi).contains(v) {
                        *v = v.clamp(lo, hi);
                        from = StartFrom::Qpos0InRange;
                    }
                }
            }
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
    pub(crate) fn describe_end_effector(&self) -> String {
        let all: Vec<String> = (self.ees.iter().zip(&self.bases))
            .map(|(e, base)| match base {
                Some(b) => format!(
                    "{} relative to {}",
                    e.describe(&self.model),
                    b.describe(&self.model)
                ),
                None => e.describe(&self.model),
            })
            .collect();
        all.join("; ")
    }

    /// Checks that `q` has one value per chain joint.
    pub(crate) fn check_pose(&self, q: &[f64], what: &str) -> Result<(), Error> {
        if q.len() != self.servos.len() {
            return Err(crate::limits::Invalid::refused(
                what,
                format!(
                    "{what} has {} values; the arm has {} joints ({})",
                    q.len(),
                    self.servos.len(),
                    self.servos
                        .iter()
                        .map(|s| s.joint.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
            .into());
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
                    return Err(crate::limits::Invalid::refused(
                        what,
                        format!(
                            "{what} puts joint {} at {v}, outside its range [{lo}, {hi}]",
                            s.joint
                        ),
                    )
                    .into());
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
            let moves = !traj.given.path || (traj.holds_orientation() && !traj.given.orientation);
            let (placement, fitted) = match moves {
                false => (None, None),
                true => {
                    let (ur_base, ur_ee) = ur5e_reach()?;
                    let (base, ee) = self.reach(&start)?;
                    let (placement, fitted) =
                        self.fit(traj, &start, Placement::between(ur_base, ur_ee, base, ee))?;
                    (Some(placement), fitted)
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
                fitted,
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
            fitted: None,
        })
    }

    /// `placement` of the built-in `traj`, moved into the arm's own reachable workspace when
    /// the arm cannot follow the placed path the whole way from `start` ([`Follower`]: inside
    /// the ranges, continuously, keeping the collision margin): to the nearest of
    /// [`WORKSPACE_SAMPLES`] reachable points (end-effector positions of configurations inside the ranges and free of
    /// overlaps) where it can, at its own size or at half of it. The placement as given, and
    /// no note, when it fits, or when nothing does.
    fn fit(
        &self,
        traj: &Trajectory,
        start: &[f64],
        placement: Placement,
    ) -> Result<(Placement, Option<String>), Error> {
        let chain = crate::drive::arm_chain(&self.model, self.ee.body(&self.model))?;
        let world = Surroundings::new(&self.model, &chain, 0.0);
        let kin = ArmKinematics::new(&self.model, self.ee)?;
        let mut data = Data::new(&self.model);
        data.qpos_mut().copy_from_slice(start);
        data.kinematics();
        let q0 = self.chain_q(start);
        let mut clearance = Clearance::new(&world, &kin, &self.servos);
        clearance.ignore_overlaps(&data, &q0);
        let default = |(hinge, slide): (f64, f64)| -> Vec<f64> {
            (self.servos.iter())
                .map(|s| if s.hinge { hinge } else { slide })
                .collect()
        };
        let joints = ChainJoints {
            speed: default(crate::limits::DEFAULT_MAX_JOINT_VEL),
            accel: default(crate::limits::DEFAULT_MAX_JOINT_ACC),
            names: self.servos.iter().map(|s| s.joint.clone()).collect(),
        };
        let follows = |placed: &Trajectory, clearance: &mut Clearance<'_>| {
            Follower::new(
                &kin,
                clearance,
                &data,
                placed,
                placed.first().path().map_or(0.0, GoalPath::period),
                crate::ik::SolveOptions::default().rotation_weight,
                joints.clone(),
            )
            .has_branch(&q0)
        };
        let placed = traj.placed(&placement);
        let why = match follows(&placed, &mut clearance) {
            Ok(()) => return Ok((placement, None)),
            Err(why) => why.into_iter().next().unwrap_or_default(),
        };
        // A held orientation may be one the arm holds only the other way round about the
        // tool's axis (its wrist roll cannot turn a full half turn, say): turned first, where
        // the rule put the path.
        let turns: &[f64] = match traj.holds_orientation() && !traj.given.orientation {
            true => &TOOL_TURNS,
            false => &TOOL_TURNS[..1],
        };
        for &tool_turn in &turns[1..] {
            let turned = Placement {
                tool_turn,
                ..placement
            };
            if follows(&traj.placed(&turned), &mut clearance).is_ok() {
                let note = format!(
                    "its orientation turned {:.0}° about the tool's axis to one the arm holds the whole way (placed by the rule, {why})",
                    tool_turn.to_degrees()
                );
                return Ok((turned, Some(note)));
            }
        }
        let mut reachable = workspace(&kin, &mut clearance, &data);
        let anchor = placed.first().path().map_or(placement.to, GoalPath::anchor);
        reachable.sort_by(|a, b| (a - anchor).norm().total_cmp(&(b - anchor).norm()));
        for size in FIT_SIZES {
            for point in reachable.iter().take(FIT_CANDIDATES) {
                for &tool_turn in turns {
                    let moved = Placement {
                        to: point + (placement.to - anchor) * size,
                        scale: placement.scale * size,
                        tool_turn,
                        ..placement
                    };
                    if follows(&traj.placed(&moved), &mut clearance).is_ok() {
                        let turned = match tool_turn == 0.0 {
                            true => String::new(),
                            false => format!(
                                ", its orientation turned {:.0}° about the tool's axis,",
                                tool_turn.to_degrees()
                            ),
                        };
                        let note = format!(
                            "moved {:.1} cm{}{turned} to where the arm follows it the whole way (placed by the rule, {why})",
                            (point - anchor).norm() * 100.0,
                            if size < 1.0 { " and halved" } else { "" },
                        );
                        return Ok((moved, Some(note)));
                    }
                }
            }
        }
        Ok((placement, None))
    }
}

/// The arm's own workspace: where its end effector gets inside the ranges, clear of the
/// world ([`WORKSPACE_SAMPLES`] configurations, spread over the ranges by a low-discrepancy
/// sequence).
fn workspace(
    kin: &ArmKinematics,
    clearance: &mut Clearance<'_>,
    data: &Data<'_>,
) -> Vec<Vector3<f64>> {
    let mut sampler = kin.clone();
    let limits = kin.limits().to_vec();
    let mut reachable: Vec<Vector3<f64>> = Vec::new();
    for k in 0..WORKSPACE_SAMPLES {
        let q: Vec<f64> = (limits.iter().enumerate())
            .map(|(j, &(lo, hi))| {
                let f =
                    (0.5 + 0.618_033_988_75 * (k as f64 + 1.0) * (1.0 + 0.414 * j as f64)).fract();
                let (lo, hi) = match lo.is_finite() && hi.is_finite() {
                    true => (lo, hi),
                    false => (-std::f64::consts::PI, std::f64::consts::PI),
                };
                lo + (hi - lo) * f
            })
            .collect();
        let clear = clearance
            .measure(data, &q)
            .first()
            .is_none_or(|p| p.distance >= 0.0);
        if clear {
            reachable.push(sampler.pose(&q).position);
        }
    }
    reachable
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
