//! Trajectories: where the end effector should be at time t.
//!
//! A trajectory file is TOML (see `trajectories/` and docs/trajectories.md):
//!
//! ```toml
//! start = [4.712389, -1.570796, 1.570796, 4.712389, 4.712389, 0.0]  # joint angles at t = 0 (rad), optional
//! duration = 4.0                                                       # default run length (s), optional
//!
//! [path]
//! kind = "circle"            # "fixed", "circle" or "waypoints" (points, interpolation)
//! center = [0.5, 0.0, 0.5]   # m
//! radius = 0.1               # m
//! frequency = 0.5            # revolutions per second
//! orientation = [0, 1, 0, 0] # optional: hold this end-effector orientation (w, x, y, z)
//! ```

use std::f64::consts::TAU;

use nalgebra::{UnitQuaternion, Vector3};

use crate::ik::Target;

mod file;

use crate::Error;

/// The trajectories shipped with simrun, by name. The files in `trajectories/` are the same
/// text; a file there with the same name takes precedence.
const BUILTIN: &[(&str, &str)] = &[
    ("fixed", include_str!("../trajectories/fixed.toml")),
    ("circle", include_str!("../trajectories/circle.toml")),
    ("square", include_str!("../trajectories/square.toml")),
    (
        "circle_down",
        include_str!("../trajectories/circle_down.toml"),
    ),
];

/// A goal path in world coordinates (m, s).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum GoalPath {
    /// One point, held for the whole run.
    Fixed {
        /// Goal position (m).
        position: [f64; 3],
    },
    /// A horizontal circle, starting at `center + (radius, 0, 0)`, counter-clockwise seen from
    /// above.
    Circle {
        /// Centre (m).
        center: [f64; 3],
        /// Radius (m), > 0.
        radius: f64,
        /// Revolutions per second (Hz).
        frequency: f64,
    },
    /// Timed points `[t, x, y, z]` (s, m), joined as `interpolation` says; held after the last.
    Waypoints {
        /// Points in increasing time, the first at t = 0.
        points: Vec<[f64; 4]>,
        /// How the points are joined.
        interpolation: Interpolation,
    },
}

/// How a waypoint path joins its points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Straight segments at constant velocity: the velocity jumps at each point.
    #[default]
    Linear,
    /// A cubic through every point (Catmull-Rom tangents, at rest at the first and last):
    /// velocity continuous, acceleration bounded, the path's own derivatives exact.
    Cubic,
}

/// A trajectory with the start configuration and run length it suggests: the tasks it sets,
/// one per end effector it steers.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Short name: the builtin name or the file stem.
    pub name: String,
    /// One-line description, if the file gives one.
    pub description: Option<String>,
    /// What the run steers, in order, never empty: a built-in trajectory or a file's `[path]`
    /// is one task on the run's end effector (`--site`, `--body`); a file's `[[task]]` tables
    /// are one task each, on the frame each names.
    pub tasks: Vec<Task>,
    /// Joint angles at t = 0 (rad); `None` means the model's reference pose.
    pub start: Option<Vec<f64>>,
    /// Suggested run length (s).
    pub duration: Option<f64>,
    /// Whether it is one of the built-in trajectories, found by name (`fixed`, `circle`,
    /// `square`): written for the built-in UR5e, and placed for other arms ([`Placement`]).
    pub builtin: bool,
    /// The parts of the first task the user gave on the command line (`--goal`, `--quat`):
    /// in world coordinates on every model, so placement leaves them as given.
    pub given: Given,
}

/// One end effector's part of a trajectory: which frame, where it goes, the orientation it
/// holds and its weight in the one cost all tasks share.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The frame it steers; `None` for the run's own end effector (`--site`, `--body`).
    pub frame: Option<Frame>,
    /// Where the frame goes.
    pub goal: TaskGoal,
    /// The orientation it holds, for a pose task (world axes; a relative task's, in its
    /// other frame's axes).
    pub orientation: Option<UnitQuaternion<f64>>,
    /// Its weight wᵢ in the cost Σ wᵢ‖eᵢ‖² (1 by default).
    pub weight: f64,
}

/// Where a task's frame goes: the kinds of task.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskGoal {
    /// Along a path in the world.
    World(GoalPath),
    /// Held at an offset from another frame of the model (`kind = "relative"`): the goal is
    /// `p_frame − p_to = offset` (m, world axes), wherever both are.
    Relative {
        /// The other frame.
        to: Frame,
        /// The offset (m, world axes).
        offset: [f64; 3],
    },
}

impl Task {
    /// A task on the run's own end effector along `path`, holding `orientation`, weight 1.
    pub fn on_run_end_effector(path: GoalPath, orientation: Option<UnitQuaternion<f64>>) -> Task {
        Task {
            frame: None,
            goal: TaskGoal::World(path),
            orientation,
            weight: 1.0,
        }
    }

    /// Its path in the world; `None` for a relative task.
    pub fn path(&self) -> Option<&GoalPath> {
        match &self.goal {
            TaskGoal::World(path) => Some(path),
            TaskGoal::Relative { .. } => None,
        }
    }

    /// The frame it is held relative to, for a relative task.
    pub fn relative_to(&self) -> Option<&Frame> {
        match &self.goal {
            TaskGoal::World(_) => None,
            TaskGoal::Relative { to, .. } => Some(to),
        }
    }

    /// Its goal's motion at time `t` (s): on its path in the world, or its offset, at rest,
    /// from the other frame.
    pub fn motion(&self, t: f64) -> GoalMotion {
        match &self.goal {
            TaskGoal::World(path) => path.motion(t),
            TaskGoal::Relative { offset, .. } => GoalMotion::at_rest(Vector3::from(*offset)),
        }
    }

    /// Its IK target at time `t` (s): [`Task::motion`]'s position and the orientation.
    pub fn target(&self, t: f64) -> Target {
        Target {
            position: self.motion(t).position,
            orientation: self.orientation,
        }
    }

    /// Whether its goal stands still: a fixed path, or an offset from another frame (which
    /// moves only as that frame does).
    pub fn stands_still(&self) -> bool {
        self.path().is_none_or(GoalPath::stands_still)
    }
}

/// A frame of the model a task names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Frame {
    /// A site, by name.
    Site(String),
    /// A body, by name.
    Body(String),
    /// A site of this name, else a body (a relative task's `frame`).
    Any(String),
}

impl Frame {
    /// As reports name it: `site NAME` or `body NAME`.
    pub fn describe(&self) -> String {
        match self {
            Frame::Site(s) => format!("site {s}"),
            Frame::Body(b) => format!("body {b}"),
            Frame::Any(f) => format!("frame {f}"),
        }
    }

    /// Its name.
    pub fn name(&self) -> &str {
        match self {
            Frame::Site(s) | Frame::Body(s) | Frame::Any(s) => s,
        }
    }
}

/// Which parts of a trajectory the command line replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Given {
    /// The path (`--goal`).
    pub path: bool,
    /// The held orientation (`--quat`).
    pub orientation: bool,
}

impl std::fmt::Display for GoalPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = |p: &[f64]| format!("({:.4}, {:.4}, {:.4}) m", p[0], p[1], p[2]);
        match self {
            GoalPath::Fixed { position } => write!(f, "fixed at {}", at(position)),
            GoalPath::Circle {
                center,
                radius,
                frequency,
            } => write!(
                f,
                "circle of radius {radius:.4} m at {frequency} Hz around {}",
                at(center)
            ),
            GoalPath::Waypoints { points, .. } => write!(
                f,
                "{} waypoints from {} to {}",
                points.len(),
                at(&points[0][1..]),
                at(&points[points.len() - 1][1..])
            ),
        }
    }
}

impl std::fmt::Display for TaskGoal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TaskGoal::World(path) => path.fmt(f),
            TaskGoal::Relative { to, offset } => write!(
                f,
                "held at ({:.4}, {:.4}, {:.4}) m from {}",
                offset[0],
                offset[1],
                offset[2],
                to.describe()
            ),
        }
    }
}

/// How a built-in trajectory, written for the built-in UR5e, is carried over to another arm:
/// every point `g` becomes `to + scale · Rz(yaw) · (g − from)`, where `from` and `to` are the
/// two arms' first joint anchors, `scale` the ratio of their reaches (anchor to end effector
/// at the start pose) and `yaw` the turn about the vertical between the directions in which
/// they reach. Horizontal paths stay horizontal; the built-in UR5e maps onto itself. A held
/// orientation R becomes `Rz(yaw) · R · Rz(tool_turn)`: turned with the path, and about the
/// end effector's own z axis (the tool's, pointing where the path points it) when the arm
/// holds the tool that way round only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The UR5e's first joint anchor (m).
    pub from: Vector3<f64>,
    /// The arm's first joint anchor (m).
    pub to: Vector3<f64>,
    /// Ratio of the arm's reach to the UR5e's.
    pub scale: f64,
    /// Turn about the vertical (rad).
    pub yaw: f64,
    /// Turn of a held orientation about the end effector's own z axis (rad).
    pub tool_turn: f64,
}

impl Placement {
    /// The placement that carries an arm reaching from `from` to `from_ee` onto one reaching
    /// from `to` to `to_ee`.
    pub fn between(
        from: Vector3<f64>,
        from_ee: Vector3<f64>,
        to: Vector3<f64>,
        to_ee: Vector3<f64>,
    ) -> Placement {
        let (a, b) = (from_ee - from, to_ee - to);
        Placement {
            from,
            to,
            scale: b.norm() / a.norm().max(1e-9),
            yaw: b.y.atan2(b.x) - a.y.atan2(a.x),
            tool_turn: 0.0,
        }
    }

    fn turn(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw)
    }

    /// Where the point `g` (m) goes.
    pub fn point(&self, g: [f64; 3]) -> [f64; 3] {
        let p = self.to + self.turn() * (Vector3::from(g) - self.from) * self.scale;
        [p.x, p.y, p.z]
    }
}

impl Trajectory {
    /// The same trajectory carried over by `placement`: positions moved, lengths scaled, a
    /// held orientation turned with it; no start pose (the arm starts from its own). What
    /// the user gave ([`Given`]) stays as given, in world coordinates.
    pub fn placed(&self, placement: &Placement) -> Trajectory {
        let tasks = self.tasks.iter().enumerate().map(|(i, task)| {
            // What the user gave is the first task's.
            let given = match i {
                0 => self.given,
                _ => Given::default(),
            };
            Task {
                goal: match &task.goal {
                    TaskGoal::World(path) if !given.path => TaskGoal::World(path.placed(placement)),
                    goal => goal.clone(),
                },
                orientation: match given.orientation {
                    true => task.orientation,
                    false => task.orientation.map(|q| {
                        let tool = UnitQuaternion::from_axis_angle(
                            &Vector3::z_axis(),
                            placement.tool_turn,
                        );
                        placement.turn() * q * tool
                    }),
                },
                ..task.clone()
            }
        });
        Trajectory {
            tasks: tasks.collect(),
            start: None,
            // Placed: its points are now this arm's, used as written.
            builtin: false,
            ..self.clone()
        }
    }
}

impl GoalPath {
    /// The same path carried over by `placement`: positions moved, lengths scaled.
    pub fn placed(&self, placement: &Placement) -> GoalPath {
        match self {
            GoalPath::Fixed { position } => GoalPath::Fixed {
                position: placement.point(*position),
            },
            GoalPath::Circle {
                center,
                radius,
                frequency,
            } => GoalPath::Circle {
                center: placement.point(*center),
                radius: radius * placement.scale,
                frequency: *frequency,
            },
            GoalPath::Waypoints {
                points,
                interpolation,
            } => GoalPath::Waypoints {
                interpolation: *interpolation,
                points: points
                    .iter()
                    .map(|p| {
                        let q = placement.point([p[1], p[2], p[3]]);
                        [p[0], q[0], q[1], q[2]]
                    })
                    .collect(),
            },
        }
    }

    /// Whether the goal stands still on it (a fixed point).
    pub fn stands_still(&self) -> bool {
        matches!(self, GoalPath::Fixed { .. })
    }

    /// The point it is moved by when placed: a fixed goal, a circle's centre, the waypoints'
    /// mean.
    pub fn anchor(&self) -> Vector3<f64> {
        match self {
            GoalPath::Fixed { position } => Vector3::from(*position),
            GoalPath::Circle { center, .. } => Vector3::from(*center),
            GoalPath::Waypoints { points, .. } => {
                let sum: Vector3<f64> = points.iter().map(|p| Vector3::new(p[1], p[2], p[3])).sum();
                sum / points.len().max(1) as f64
            }
        }
    }

    /// How much of it shows all of it (s): a circle's period, the last waypoint's time, none
    /// for a fixed goal.
    pub fn period(&self) -> f64 {
        match self {
            GoalPath::Fixed { .. } => 0.0,
            GoalPath::Circle { frequency, .. } => 1.0 / frequency,
            GoalPath::Waypoints { points, .. } => points.last().map_or(0.0, |p| p[0]),
        }
    }
}

impl Trajectory {
    /// Replaces the goal of a fixed trajectory of one task, in world coordinates. Fails for
    /// one that is not a fixed goal.
    pub fn set_fixed_goal(&mut self, goal: [f64; 3]) -> Result<(), Error> {
        match self.tasks.as_mut_slice() {
            [Task {
                goal: TaskGoal::World(GoalPath::Fixed { position }),
                ..
            }] => {
                *position = goal;
                self.given.path = true;
                Ok(())
            }
            _ => Err(crate::limits::Invalid::refused(
                "--goal",
                format!(
                    "--goal applies to a fixed trajectory; {} is not one",
                    self.name
                ),
            )
            .into()),
        }
    }

    /// Holds `orientation` along the first task's path, in world coordinates.
    pub fn set_orientation(&mut self, orientation: UnitQuaternion<f64>) {
        self.tasks[0].orientation = Some(orientation);
        self.given.orientation = true;
    }

    /// The first task: the one the goal marker, the plots and the placement follow.
    pub fn first(&self) -> &Task {
        &self.tasks[0]
    }

    /// The first task's IK target at time `t` (s).
    pub fn target(&self, t: f64) -> Target {
        self.first().target(t)
    }

    /// The first task's goal position (m) at time `t` (s).
    pub fn goal(&self, t: f64) -> Vector3<f64> {
        self.motion(t).position
    }

    /// The first task's goal position, velocity and acceleration at time `t` (s), from the
    /// path's own derivatives: exact for a circle and for waypoints joined by a cubic; a
    /// linear waypoint path moves at constant velocity along each segment (its corners are
    /// velocity steps, which the controller's limits smooth).
    pub fn motion(&self, t: f64) -> GoalMotion {
        self.first().motion(t)
    }

    /// Whether its tasks name the frames they steer (a file's `[[task]]` tables); else it is
    /// one task on the run's end effector.
    pub fn names_frames(&self) -> bool {
        self.tasks.iter().any(|t| t.frame.is_some())
    }

    /// Whether any task holds an orientation.
    pub fn holds_orientation(&self) -> bool {
        self.tasks.iter().any(|t| t.orientation.is_some())
    }
}

impl GoalPath {
    /// The goal's position, velocity and acceleration at time `t` (s) on this path (see
    /// [`Trajectory::motion`]).
    pub fn motion(&self, t: f64) -> GoalMotion {
        match self {
            GoalPath::Fixed { position } => GoalMotion::at_rest(Vector3::from(*position)),
            GoalPath::Circle {
                center,
                radius,
                frequency,
            } => {
                let w = TAU * frequency;
                let (s, c) = (w * t).sin_cos();
                GoalMotion {
                    position: Vector3::new(
                        center[0] + radius * c,
                        center[1] + radius * s,
                        center[2],
                    ),
                    velocity: Vector3::new(-radius * w * s, radius * w * c, 0.0),
                    acceleration: Vector3::new(-radius * w * w * c, -radius * w * w * s, 0.0),
                }
            }
            GoalPath::Waypoints {
                points,
                interpolation,
            } => {
                let at = |p: &[f64; 4]| Vector3::new(p[1], p[2], p[3]);
                let next = points.partition_point(|p| p[0] <= t);
                if next == 0 {
                    return GoalMotion::at_rest(at(&points[0]));
                }
                if next == points.len() {
                    return GoalMotion::at_rest(at(&points[next - 1]));
                }
                let (i, a, b) = (next - 1, &points[next - 1], &points[next]);
                let h = b[0] - a[0];
                let s = (t - a[0]) / h;
                match interpolation {
                    Interpolation::Linear => GoalMotion {
                        position: at(a) * (1.0 - s) + at(b) * s,
                        velocity: (at(b) - at(a)) / h,
                        acceleration: Vector3::zeros(),
                    },
                    Interpolation::Cubic => {
                        // Hermite segment with Catmull-Rom tangents, at rest at both ends.
                        let tangent = |k: usize| {
                            if k == 0 || k + 1 == points.len() {
                                Vector3::zeros()
                            } else {
                                (at(&points[k + 1]) - at(&points[k - 1]))
                                    / (points[k + 1][0] - points[k - 1][0])
                            }
                        };
                        let (p0, p1, m0, m1) = (at(a), at(b), tangent(i) * h, tangent(i + 1) * h);
                        let (s2, s3) = (s * s, s * s * s);
                        GoalMotion {
                            position: p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
                                + m0 * (s3 - 2.0 * s2 + s)
                                + p1 * (3.0 * s2 - 2.0 * s3)
                                + m1 * (s3 - s2),
                            velocity: (p0 * (6.0 * s2 - 6.0 * s)
                                + m0 * (3.0 * s2 - 4.0 * s + 1.0)
                                + p1 * (6.0 * s - 6.0 * s2)
                                + m1 * (3.0 * s2 - 2.0 * s))
                                / h,
                            acceleration: (p0 * (12.0 * s - 6.0)
                                + m0 * (6.0 * s - 4.0)
                                + p1 * (6.0 - 12.0 * s)
                                + m1 * (6.0 * s - 2.0))
                                / (h * h),
                        }
                    }
                }
            }
        }
    }
}

/// Where the goal is and how it moves at one instant (m, m/s, m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalMotion {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Acceleration (m/s²).
    pub acceleration: Vector3<f64>,
}

impl GoalMotion {
    /// A goal standing still at `position`.
    pub fn at_rest(position: Vector3<f64>) -> GoalMotion {
        GoalMotion {
            position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_trajectory_is_a_list_of_tasks() {
        // A built-in path is one task on the run's end effector, weight 1.
        let circle = Trajectory::find("circle").unwrap();
        assert_eq!(circle.tasks.len(), 1);
        assert_eq!(circle.first().frame, None);
        assert_eq!(circle.first().weight, 1.0);
        assert!(!circle.names_frames() && !circle.holds_orientation());
        assert!(matches!(
            circle.first().path(),
            Some(GoalPath::Circle { .. })
        ));
        // Tasks name their frames; a relative one holds its offset from the other frame,
        // standing still there.
        let text = "[[task]]\nsite = \"a\"\n[task.path]\nkind = \"circle\"\ncenter = [0.4, 0, 0.4]\nradius = 0.1\nfrequency = 1\n\
                    [[task]]\nbody = \"b\"\nweight = 2\n[task.path]\nkind = \"relative\"\nframe = \"a\"\noffset = [0, -0.5, 0]\norientation = [1, 0, 0, 0]\n";
        let two = Trajectory::parse(text, "two", "two.toml").unwrap();
        assert!(two.names_frames() && two.holds_orientation());
        assert_eq!(two.tasks[0].frame, Some(Frame::Site("a".into())));
        assert!(!two.tasks[0].stands_still());
        let held = &two.tasks[1];
        assert_eq!(held.frame, Some(Frame::Body("b".into())));
        assert_eq!(held.weight, 2.0);
        assert_eq!(held.relative_to(), Some(&Frame::Any("a".into())));
        assert_eq!(held.path(), None);
        assert!(held.stands_still());
        assert_eq!(
            held.motion(1.3),
            GoalMotion::at_rest(Vector3::new(0.0, -0.5, 0.0))
        );
        // --goal replaces a fixed goal of one task, and nothing else.
        let mut fixed = Trajectory::find("fixed").unwrap();
        fixed.set_fixed_goal([0.1, 0.2, 0.3]).unwrap();
        assert_eq!(fixed.goal(0.0), Vector3::new(0.1, 0.2, 0.3));
        let mut two = two;
        let e = two.set_fixed_goal([0.1, 0.2, 0.3]).unwrap_err().to_string();
        assert!(e.contains("--goal applies to a fixed trajectory"), "{e}");
    }

    #[test]
    fn cubic_waypoints_pass_through_every_point_with_continuous_velocity() {
        let text = "[path]\nkind = \"waypoints\"\ninterpolation = \"cubic\"\npoints = [[0, 0.5, 0, 0.5], [1, 0.6, 0.1, 0.5], [2.5, 0.4, 0.1, 0.6], [3, 0.4, -0.1, 0.5]]\n";
        let traj = Trajectory::parse(text, "cubic", "test").unwrap();
        let Some(GoalPath::Waypoints { points, .. }) = traj.first().path() else {
            panic!("{:?}", traj.tasks)
        };
        for p in points {
            let m = traj.motion(p[0]);
            assert!(
                (m.position - Vector3::new(p[1], p[2], p[3])).norm() < 1e-12,
                "{p:?}"
            );
        }
        // At rest at both ends; velocity continuous across the inner points.
        assert!(traj.motion(0.0).velocity.norm() < 1e-12);
        assert!(traj.motion(3.0 - 1e-12).velocity.norm() < 1e-9);
        for t in [1.0, 2.5] {
            let (a, b) = (
                traj.motion(t - 1e-9).velocity,
                traj.motion(t + 1e-9).velocity,
            );
            assert!((a - b).norm() < 1e-6, "velocity jumps at {t}: {a} vs {b}");
        }
        // Velocity and acceleration are the position's derivatives.
        let h = 1e-5;
        for t in [0.3, 1.7, 2.8] {
            let (before, at, after) = (traj.motion(t - h), traj.motion(t), traj.motion(t + h));
            let v = (after.position - before.position) / (2.0 * h);
            let a = (after.velocity - before.velocity) / (2.0 * h);
            assert!((v - at.velocity).norm() < 1e-6, "t = {t}");
            assert!((a - at.acceleration).norm() < 1e-4, "t = {t}");
        }
        // Linear is the default; a misspelt interpolation is an error at its line.
        let linear = Trajectory::find("square").unwrap();
        assert!(matches!(
            linear.first().path(),
            Some(GoalPath::Waypoints {
                interpolation: Interpolation::Linear,
                ..
            })
        ));
        let bad = text.replace("\"cubic\"", "\"spline\"");
        let e = Trajectory::parse(&bad, "bad", "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml:3:") && e.contains("spline"), "{e}");
        let wrong =
            "[path]\nkind = \"fixed\"\nposition = [0.5, 0, 0.5]\ninterpolation = \"cubic\"\n";
        let e = Trajectory::parse(wrong, "w", "w.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("interpolation does not apply to a fixed path"),
            "{e}"
        );
    }

    #[test]
    fn builtins_parse() {
        for (name, _) in BUILTIN {
            Trajectory::find(name).unwrap();
        }
    }

    #[test]
    fn circle_starts_on_the_positive_x_side_and_turns_counter_clockwise() {
        let t = Trajectory::parse(
            "[path]\nkind = \"circle\"\ncenter = [0.5, 0.0, 0.5]\nradius = 0.1\nfrequency = 0.5\n",
            "c",
            "test",
        )
        .unwrap();
        assert!((t.goal(0.0) - Vector3::new(0.6, 0.0, 0.5)).norm() < 1e-12);
        assert!((t.goal(0.5) - Vector3::new(0.5, 0.1, 0.5)).norm() < 1e-12);
        assert!((t.goal(2.0) - t.goal(0.0)).norm() < 1e-12);
    }

    #[test]
    fn waypoints_interpolate_and_hold() {
        let t = Trajectory::parse(
            "[path]\nkind = \"waypoints\"\npoints = [[0, 0, 0, 0], [2, 2, 0, 0]]\n",
            "w",
            "test",
        )
        .unwrap();
        assert!((t.goal(1.0) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((t.goal(5.0) - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn errors_name_the_line_and_what_was_expected() {
        let err = Trajectory::parse(
            "duration = 4.0\n[path]\nkind = \"circle\"\nradius = \"big\"\n",
            "x",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(err.starts_with("f.toml:4:"), "{err}");
        let err = Trajectory::parse(
            "[path]\nkind = \"fixed\"\nposition = [1, 2, 3]\nspeed = 2\n",
            "x",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("f.toml:4:") && err.contains("unknown field"),
            "{err}"
        );
        let err = Trajectory::parse(
            "[path]\nkind = \"circle\"\ncenter = [0, 0, 0]\nradius = -1\nfrequency = 1\n",
            "x",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("radius"), "{err}");
        let err = Trajectory::parse(
            "[path]\nkind = \"fixed\"\nposition = [nan, 0, 0]\n",
            "x",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("finite"), "{err}");
        let err = Trajectory::parse("", "x", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("path"), "{err}");
    }
}
