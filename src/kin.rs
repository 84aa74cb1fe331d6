//! The end effector, and the arm's kinematics for the IK solvers.

use nalgebra::{DMatrix, Unit, UnitQuaternion, Vector3};

use crate::ik::{Kinematics, Pose, TaskRows};
use crate::mj::{BodyId, ChainBody, Data, JointKind, Model, SiteId};
use crate::traj::{Frame, Trajectory};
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
            Some(name) => model
                .site(name)
                .map(EndEffector::Site)
                .ok_or_else(|| Error::NotFound {
                    kind: "site",
                    name: name.to_string(),
                    available: model.site_names(),
                }),
            None => model
                .body(body)
                .map(EndEffector::Body)
                .ok_or_else(|| Error::NotFound {
                    kind: "body",
                    name: body.to_string(),
                    available: model.body_names(),
                }),
        }
    }

    /// The frames `traj`'s tasks steer, found in `model`: one end effector per task (`run`,
    /// the run's own, for a task that names none), none steered by two tasks of its own (a
    /// relative task may share its frame with one).
    pub fn of_tasks(
        model: &Model,
        traj: &Trajectory,
        run: Option<EndEffector>,
    ) -> Result<Vec<EndEffector>, Error> {
        let mut found = Vec::new();
        for task in &traj.tasks {
            let e = match (&task.frame, run) {
                (Some(frame), _) => EndEffector::of_frame(model, frame)?,
                (None, Some(run)) => run,
                (None, None) => {
                    return Err(Error::Trajectory(format!(
                        "trajectory {} steers the run's end effector, and none was given",
                        traj.name
                    )))
                }
            };
            let world = task.relative_to().is_none();
            let twice = world
                && (found.iter().zip(&traj.tasks))
                    .any(|(f, t)| *f == e && t.relative_to().is_none());
            if twice {
                return Err(Error::Trajectory(format!(
                    "trajectory {} has two tasks for {}: give each end effector one task",
                    traj.name,
                    Self::task_frame(model, task, e)
                )));
            }
            found.push(e);
        }
        Ok(found)
    }

    /// How a task's frame is named in messages: as the task names it, else as `own`, the end
    /// effector it steers.
    fn task_frame(model: &Model, task: &crate::traj::Task, own: EndEffector) -> String {
        match &task.frame {
            Some(frame) => frame.describe(),
            None => own.describe(model),
        }
    }

    /// Per task of `traj` (`run` as in [`EndEffector::of_tasks`]): the frame a relative task
    /// holds its own relative to, found in `model`; `None` for the others.
    pub(crate) fn bases_of_tasks(
        model: &Model,
        traj: &Trajectory,
        run: Option<EndEffector>,
    ) -> Result<Vec<Option<EndEffector>>, Error> {
        let ees = EndEffector::of_tasks(model, traj, run)?;
        (traj.tasks.iter().zip(ees))
            .map(|(task, own)| match task.relative_to() {
                None => Ok(None),
                Some(frame) => {
                    let base = EndEffector::of_frame(model, frame)?;
                    let named = Self::task_frame(model, task, own);
                    if base == own {
                        return Err(Error::Trajectory(format!(
                            "trajectory {}: a relative task holds {} relative to itself",
                            traj.name,
                            frame.describe()
                        )));
                    }
                    // A frame welded to the world is no frame to move with: the task is a
                    // fixed goal. One welded to the task's own end effector moves with it
                    // rigidly: no motion changes the offset.
                    let weld = |e: EndEffector| model.body_weld(e.body(model));
                    if weld(base) == crate::mj::BodyId(0) {
                        return Err(Error::Trajectory(format!(
                            "trajectory {}: a relative task holds {named} relative to {}, which is fixed in the world; give the goal as a fixed path (kind = \"fixed\", position in world coordinates)",
                            traj.name,
                            frame.describe()
                        )));
                    }
                    if weld(base) == weld(own) {
                        return Err(Error::Trajectory(format!(
                            "trajectory {}: a relative task holds {named} relative to {}, which moves rigidly with it, so no motion changes the offset",
                            traj.name,
                            frame.describe()
                        )));
                    }
                    Ok(Some(base))
                }
            })
            .collect()
    }

    /// The site or body `frame` names.
    fn of_frame(model: &Model, frame: &Frame) -> Result<EndEffector, Error> {
        match frame {
            Frame::Site(s) => EndEffector::find(model, "", Some(s)),
            Frame::Body(b) => EndEffector::find(model, b, None),
            Frame::Any(name) => match model.site(name) {
                Some(s) => Ok(EndEffector::Site(s)),
                None => EndEffector::find(model, name, None).map_err(|_| {
                    Error::Model(format!(
                        "no site or body named {name:?} in the model (sites: {}; bodies: {})",
                        model.site_names().join(", "),
                        model.body_names().join(", ")
                    ))
                }),
            },
        }
    }

    /// As reports name it: `body B`, or `site S on body B`.
    pub fn describe(self, model: &Model) -> String {
        let body = model.body_name(self.body(model));
        match self {
            EndEffector::Body(_) => format!("body {body}"),
            EndEffector::Site(s) => format!("site {} on body {body}", model.site_name(s)),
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

/// [`Kinematics`] of the end effector's chain: the hinge and slide joints from the world to
/// it, whatever else the model holds. With several end effectors ([`ArmKinematics::tasks`]),
/// of the union of their chains, shared joints once.
///
/// The IK updates evaluate the end effector several times a tick at configurations that are
/// not the simulated state, so this computes the forward kinematics of the end effector's
/// chain itself — MuJoCo's `mj_kinematics` recurrence over the chain's bodies only, from the
/// model's constants ([`crate::drive::arm_chain`]) — and the Jacobian from the joints' world axes
/// (a hinge's column is `axis × (point − anchor)`, its rotation rows `axis`; a slide's column
/// is `axis`). Both agree with MuJoCo (`mj_kinematics`, `mj_jac`) to rounding
/// (tests/model.rs), at a fraction of the cost of running those on a scratch `mjData`
/// (`sweep_bench` prints both; docs/benchmarks.md has the figures).
#[derive(Debug, Clone)]
pub struct ArmKinematics {
    /// The chain's bodies, or the tree of several chains, each after its parent.
    chain: Vec<ChainBody>,
    /// The end effectors, the first one the [`Kinematics`] pose, then the frames relative
    /// tasks refer to.
    tips: Vec<Tip>,
    /// Per task: its end effector's tip, and for a relative task the other frame's.
    task_tips: Vec<(usize, Option<usize>)>,
    /// World anchor and axis of each joint at the last evaluation, with its column (its index
    /// in the chain) and kind.
    axes: Vec<(usize, bool, Vector3<f64>, Vector3<f64>)>,
    limits: Vec<(f64, f64)>,
    /// Per joint: a hinge, whose kinematics repeat every 2π turn.
    hinges: Vec<bool>,
    /// Per chain body: the joints (columns) that move it, root first.
    moved_by: Vec<Vec<usize>>,
    /// Each chain body's world frame at the last evaluation.
    frames: Vec<BodyFrame>,
    /// A scratch Jacobian of one end effector, for [`Kinematics::evaluate_tasks`].
    scratch: DMatrix<f64>,
}

/// One end effector of an [`ArmKinematics`].
#[derive(Debug, Clone)]
struct Tip {
    /// Its body's index in the chain.
    body: usize,
    /// Its frame in that body's frame.
    frame: (Vector3<f64>, UnitQuaternion<f64>),
}

/// A chain body's world frame at the last evaluated configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyFrame {
    /// Origin (m).
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

impl ArmKinematics {
    /// Kinematics of the chain from the world to `end_effector`, in the chain's own
    /// coordinates: one value per chain joint, root first (what [`crate::drive::arm_drives`]
    /// lists). Joint limits are the joint ranges, narrowed to what each servo's control range
    /// can command.
    pub fn new(model: &Model, end_effector: EndEffector) -> Result<ArmKinematics, Error> {
        Self::tasks(model, &[end_effector])
    }

    /// Kinematics of several end effectors on the union of their chains
    /// ([`crate::drive::arm_tree`]), in its coordinates: one value per joint of the tree, in
    /// its order. [`Kinematics::evaluate`] is the first end effector's;
    /// [`Kinematics::evaluate_tasks`] stacks them all.
    pub fn tasks(model: &Model, end_effectors: &[EndEffector]) -> Result<ArmKinematics, Error> {
        Self::relative(model, end_effectors, &vec![None; end_effectors.len()])
    }

    /// [`ArmKinematics::tasks`] where task `i` with `bases[i]` is relative: its pose is the
    /// offset of its end effector from that frame, `p − p_base` (world axes), with the
    /// orientation `R_base⁻¹R` (in the base's frame) for a task of 6 rows, and its Jacobian
    /// `J − J_base`, the rotation rows `R_baseᵀ(ω − ω_base)`. The tree holds both frames'
    /// chains.
    pub fn relative(
        model: &Model,
        end_effectors: &[EndEffector],
        bases: &[Option<EndEffector>],
    ) -> Result<ArmKinematics, Error> {
        let mut frames: Vec<EndEffector> = end_effectors.to_vec();
        let mut task_tips = Vec::with_capacity(end_effectors.len());
        for (i, base) in bases.iter().enumerate() {
            let other = base.map(|b| match frames.iter().position(|f| *f == b) {
                Some(k) => k,
                None => {
                    frames.push(b);
                    frames.len() - 1
                }
            });
            task_tips.push((i, other));
        }
        let end_effectors = frames.as_slice();
        let bodies: Vec<_> = end_effectors.iter().map(|e| e.body(model)).collect();
        let chain = crate::drive::arm_tree(model, &bodies)?;
        let servos = crate::drive::chain_drives(model, &chain)?;
        let limits = servos.iter().map(|s| s.target_range()).collect();
        let hinges = servos.iter().map(|s| s.hinge).collect();
        let tips = end_effectors
            .iter()
            .zip(&bodies)
            .map(|(e, b)| Tip {
                body: chain
                    .iter()
                    .position(|c| c.id == *b)
                    .expect("a tip is in its chain"),
                frame: match e {
                    EndEffector::Body(_) => (Vector3::zeros(), UnitQuaternion::identity()),
                    EndEffector::Site(s) => model.site_frame(*s),
                },
            })
            .collect();
        let mut moved_by: Vec<Vec<usize>> = Vec::with_capacity(chain.len());
        let mut k = 0;
        for body in &chain {
            let mut joints = body.parent.map_or_else(Vec::new, |p| moved_by[p].clone());
            joints.extend(k..k + body.joints.len());
            k += body.joints.len();
            moved_by.push(joints);
        }
        Ok(ArmKinematics {
            chain,
            tips,
            task_tips,
            axes: Vec::with_capacity(k),
            limits,
            hinges,
            moved_by,
            frames: Vec::new(),
            scratch: DMatrix::zeros(0, 0),
        })
    }

    /// Each chain body's world frame at the last evaluated configuration, root first.
    pub fn frames(&self) -> &[BodyFrame] {
        &self.frames
    }

    /// The joints (columns, root first) that move chain body `body`: all before it on a
    /// chain; its ancestors' in a tree.
    pub(crate) fn moved_by(&self, body: usize) -> &[usize] {
        &self.moved_by[body]
    }

    /// The joints (columns) task `i` moves: its end effector's, and a relative task's other
    /// frame's, in increasing order.
    pub(crate) fn task_joints(&self, i: usize) -> Vec<usize> {
        let (tip, base) = self.task_tips[i];
        let mut joints: Vec<usize> = std::iter::once(tip)
            .chain(base)
            .flat_map(|t| self.moved_by[self.tips[t].body].iter().copied())
            .collect();
        joints.sort_unstable();
        joints.dedup();
        joints
    }

    /// Frame `i`'s pose at the last evaluated configuration: the tasks' end effectors in
    /// order, then the frames relative tasks refer to (those no task steers).
    pub(crate) fn tip_pose(&self, i: usize) -> Pose {
        let tip = &self.tips[i];
        let f = self.frames[tip.body];
        Pose {
            position: f.position + f.orientation * tip.frame.0,
            orientation: f.orientation * tip.frame.1,
        }
    }

    /// The linear velocity Jacobian column of chain joint `k` at the world point `point`
    /// (on a body that joint moves), at the last evaluated configuration.
    pub(crate) fn point_column(&self, k: usize, point: &Vector3<f64>) -> Vector3<f64> {
        let (_, hinge, anchor, axis) = self.axes[k];
        if hinge {
            axis.cross(&(point - anchor))
        } else {
            axis
        }
    }

    /// Number of chain joints: the length of `q` and the Jacobian's columns.
    pub fn joints(&self) -> usize {
        self.limits.len()
    }

    /// The world anchor of each chain joint at the last evaluated configuration, root first.
    pub fn anchors(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.axes.iter().map(|a| a.2)
    }

    /// The pose at `q` and the Jacobian (3 or 6 rows) taken at `point` (world), or at the
    /// end effector when `None`.
    pub fn jacobian_at(
        &mut self,
        q: &[f64],
        point: Option<&Vector3<f64>>,
        jacobian: &mut DMatrix<f64>,
    ) -> Pose {
        let pose = self.pose(q);
        let point = point.unwrap_or(&pose.position);
        jacobian.fill(0.0);
        self.tip_jacobian(0, point, jacobian);
        pose
    }

    /// End effector `i`'s Jacobian (3 or 6 rows) at `point`, from the last evaluation, into
    /// the columns of the joints that move it (the others are left alone).
    fn tip_jacobian(&self, i: usize, point: &Vector3<f64>, jacobian: &mut DMatrix<f64>) {
        let rotation = jacobian.nrows() == 6;
        for &k in &self.moved_by[self.tips[i].body] {
            let (dof, hinge, anchor, axis) = self.axes[k];
            let linear = if hinge {
                axis.cross(&(point - anchor))
            } else {
                axis
            };
            jacobian.fixed_view_mut::<3, 1>(0, dof).copy_from(&linear);
            if rotation && hinge {
                jacobian.fixed_view_mut::<3, 1>(3, dof).copy_from(&axis);
            }
        }
    }

    /// The end-effector pose at `q`, without a Jacobian.
    pub fn pose(&mut self, q: &[f64]) -> Pose {
        self.axes.clear();
        self.frames.clear();
        let mut k = 0;
        for body in &self.chain {
            let (mut pos, mut quat) = match body.parent {
                Some(p) => (self.frames[p].position, self.frames[p].orientation),
                None => (Vector3::zeros(), UnitQuaternion::identity()),
            };
            pos += quat * body.pos;
            quat *= body.quat;
            for j in &body.joints {
                let axis = quat * j.axis;
                let anchor = quat * j.pos + pos;
                let value = q[k] - j.qpos0;
                if j.kind == JointKind::Hinge {
                    // A turn about the axis through the anchor (the axis is a unit vector).
                    quat *= UnitQuaternion::from_axis_angle(&Unit::new_unchecked(j.axis), value);
                    pos = anchor - quat * j.pos;
                } else {
                    pos += axis * value;
                }
                self.axes
                    .push((k, j.kind == JointKind::Hinge, anchor, axis));
                k += 1;
            }
            quat.renormalize_fast();
            self.frames.push(BodyFrame {
                position: pos,
                orientation: quat,
            });
        }
        self.tip_pose(0)
    }
}

impl Kinematics for ArmKinematics {
    fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    fn periodic(&self) -> &[bool] {
        &self.hinges
    }

    fn evaluate(&mut self, q: &[f64], rotation: bool, jacobian: &mut DMatrix<f64>) -> Pose {
        debug_assert_eq!(jacobian.nrows(), if rotation { 6 } else { 3 });
        self.jacobian_at(q, None, jacobian)
    }

    fn evaluate_tasks(
        &mut self,
        q: &[f64],
        tasks: &[TaskRows],
        jacobian: &mut DMatrix<f64>,
        poses: &mut [Pose],
    ) {
        if let ([task], [(0, None)]) = (tasks, self.task_tips.as_slice()) {
            poses[0] = self.evaluate(q, task.rotation, jacobian);
            return;
        }
        debug_assert_eq!(tasks.len(), self.task_tips.len());
        self.pose(q);
        jacobian.fill(0.0);
        let mut row = 0;
        let mut scratch = std::mem::replace(&mut self.scratch, DMatrix::zeros(0, 0));
        for (i, task) in tasks.iter().enumerate() {
            let (tip, base) = self.task_tips[i];
            let mut pose = self.tip_pose(tip);
            let rows = task.rows();
            scratch.resize_mut(rows, q.len(), 0.0);
            scratch.fill(0.0);
            self.tip_jacobian(tip, &pose.position, &mut scratch);
            jacobian.rows_mut(row, rows).copy_from(&scratch);
            if let Some(b) = base {
                // Relative: p − p_b (world axes) and R_b⁻¹R (in b's frame), so the rotation
                // rows are R_bᵀ(ω − ω_b).
                let other = self.tip_pose(b);
                scratch.fill(0.0);
                self.tip_jacobian(b, &other.position, &mut scratch);
                let mut block = jacobian.rows_mut(row, rows);
                block -= &scratch;
                if rows == 6 {
                    let to_b = other.orientation.inverse().to_rotation_matrix();
                    for c in 0..q.len() {
                        let w: nalgebra::Vector3<f64> = block.fixed_view::<3, 1>(3, c).into_owned();
                        block.fixed_view_mut::<3, 1>(3, c).copy_from(&(to_b * w));
                    }
                    pose.orientation = other.orientation.inverse() * pose.orientation;
                }
                pose.position -= other.position;
            }
            poses[i] = pose;
            row += rows;
        }
        self.scratch = scratch;
    }

    fn pose(&mut self, q: &[f64]) -> Pose {
        ArmKinematics::pose(self, q)
    }

    fn evaluate_at(
        &mut self,
        q: &[f64],
        point: &Vector3<f64>,
        jacobian: &mut DMatrix<f64>,
    ) -> Pose {
        self.jacobian_at(q, Some(point), jacobian)
    }
}

/// Orientation of a pose as `w, x, y, z`.
pub(crate) fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
