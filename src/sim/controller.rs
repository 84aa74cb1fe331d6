//! The controller's update law: the joint targets of the next tick from the state, the goal
//! and the arm's kinematics. Pure: no MuJoCo inside, so it can be tested on a toy arm.

use nalgebra::{DMatrix, DVector};

use crate::ik::{self, IkError, Kinematics, Solver, SolverOptions, Target};

/// Which closed-loop update to run: a name for a preset of [`LoopOptions`].
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    /// Kinematic target solve + velocity feed-forward + gravity compensation. Solves for the
    /// joint *targets* kinematically: the IK update is applied to the target configuration
    /// itself (its own forward kinematics, warm-started from the last tick), the target
    /// velocity is fed forward through the servo (`ctrl = target + kv/kp · q̇_target`), and
    /// gravity and Coriolis forces are cancelled through `qfrc_applied`. Keeps refining below
    /// `tol`; there `tol` only marks success in the metrics.
    Default,
    /// The blog's loop: Jacobian at the goal, targets from measured q, no update below tol,
    /// no compensation. It sags under gravity.
    Blog,
}

impl Controller {
    /// Every preset, in the order `--help` lists them.
    pub const ALL: [Controller; 2] = [Controller::Default, Controller::Blog];

    /// The name users type: `default` or `blog`.
    pub fn name(self) -> &'static str {
        match self {
            Controller::Default => "default",
            Controller::Blog => "blog",
        }
    }

    /// The options this preset stands for.
    pub fn options(self) -> LoopOptions {
        match self {
            Controller::Default => LoopOptions {
                jacobian_at_goal: false,
                kinematic_targets: true,
                gravity_compensation: true,
                velocity_feedforward: true,
                hold_below_tol: false,
            },
            Controller::Blog => LoopOptions {
                jacobian_at_goal: true,
                kinematic_targets: false,
                gravity_compensation: false,
                velocity_feedforward: false,
                hold_below_tol: true,
            },
        }
    }
}

impl std::fmt::Display for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The ingredients of a closed-loop update, each switchable so its effect can be measured
/// (`cargo run --release --example controller_study`). [`Controller`] names two presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LoopOptions {
    /// Take the Jacobian at the goal point instead of at the end effector (the blog's choice).
    pub jacobian_at_goal: bool,
    /// Apply the IK update to the target configuration itself, using the target's own
    /// forward kinematics warm-started from the last tick, instead of to the measured q.
    pub kinematic_targets: bool,
    /// Cancel gravity and Coriolis forces through `qfrc_applied`.
    pub gravity_compensation: bool,
    /// Feed the target velocity forward through the servo: `ctrl = target + kv/kp · q̇_target`.
    pub velocity_feedforward: bool,
    /// Leave the targets alone while ‖error‖ < tol (the blog's choice).
    pub hold_below_tol: bool,
}

impl LoopOptions {
    /// The preset these options are, if any.
    pub fn preset(&self) -> Option<Controller> {
        Controller::ALL.into_iter().find(|c| c.options() == *self)
    }
}

impl Default for LoopOptions {
    fn default() -> LoopOptions {
        Controller::Default.options()
    }
}

/// What shapes the update besides the state: the part of the loop's parameters the law reads.
#[derive(Debug, Clone, Copy)]
pub struct UpdateLaw<'a> {
    /// The update's ingredients.
    pub options: LoopOptions,
    /// Metres per radian when the goal has an orientation.
    pub rotation_weight: f64,
    /// Error (m) below which the blog holds its targets.
    pub tol: f64,
    /// IK updates per tick, with kinematic targets (one otherwise).
    pub updates_per_tick: u32,
    /// Largest change of a joint target per tick (rad).
    pub max_joint_step: Option<f64>,
    /// Posture pulled toward in the nullspace, with its gain per update.
    pub posture: Option<(&'a [f64], f64)>,
}

/// The controller: one solver and the buffers it reuses, so an update allocates nothing.
pub struct TargetUpdater {
    solver: Box<dyn Solver>,
    jacobian: DMatrix<f64>,
    residual: DVector<f64>,
    previous: DVector<f64>,
}

impl TargetUpdater {
    /// An updater for `nv` joints and `rows` task rows (3 for position goals, 6 for poses).
    pub fn new(solver: &SolverOptions, rows: usize, nv: usize) -> TargetUpdater {
        TargetUpdater {
            solver: solver.build(),
            jacobian: DMatrix::zeros(rows, nv),
            residual: DVector::zeros(rows),
            previous: DVector::zeros(nv),
        }
    }

    /// Moves `target` (joint targets, rad; in: last tick's, out: this tick's) toward `goal`,
    /// with the arm measured at `measured` (rad). Targets stay within `kin`'s joint ranges.
    /// Returns the targets of the last tick, for velocity feed-forward.
    pub fn update(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        measured: &[f64],
        goal: &Target,
        target: &mut DVector<f64>,
    ) -> Result<&DVector<f64>, IkError> {
        let opts = &law.options;
        self.previous.copy_from(target);
        // The configuration the update starts from: the target itself (kinematic targets) or
        // the measured arm (the blog).
        let updates = if opts.kinematic_targets {
            law.updates_per_tick
        } else {
            target.copy_from_slice(measured);
            1
        };
        let mut moved = false;
        for _ in 0..updates {
            let pose = if opts.jacobian_at_goal {
                kin.evaluate_at(target.as_slice(), &goal.position, &mut self.jacobian)
            } else {
                let rotation = self.jacobian.nrows() == 6;
                kin.evaluate(target.as_slice(), rotation, &mut self.jacobian)
            };
            ik::linearize(
                goal,
                &pose.position,
                &pose.orientation,
                law.rotation_weight,
                &mut self.jacobian,
                &mut self.residual,
            );
            if opts.hold_below_tol && (goal.position - pose.position).norm() < law.tol {
                break;
            }
            let mut dq = self.solver.step(&self.jacobian, &self.residual, 0.0)?;
            if let Some((home, gain)) = law.posture {
                dq += nullspace_posture(&self.jacobian, target, home, gain);
            }
            self.hold_at_limits(law, kin.limits(), target, &mut dq)?;
            *target += dq;
            clamp_to_ranges(target, kin.limits());
            moved = true;
        }
        if !opts.kinematic_targets && !moved {
            target.copy_from(&self.previous); // the blog holds its last targets below tol
        }
        if let Some(cap) = law.max_joint_step {
            for (t_new, t_old) in target.iter_mut().zip(self.previous.iter()) {
                *t_new = t_new.clamp(t_old - cap, t_old + cap);
            }
        }
        Ok(&self.previous)
    }
}

impl TargetUpdater {
    /// Keeps `dq` inside the joint ranges without giving up the task: a joint the step would
    /// take past its range is held at the range's end, its column taken out of J, and the
    /// step solved again over the other joints (which, on a redundant arm, take over its
    /// share; the posture pull then moves only them). Repeats until no joint is pushed out.
    /// Allocates only when a joint is pushed out.
    fn hold_at_limits(
        &self,
        law: &UpdateLaw<'_>,
        limits: &[(f64, f64)],
        target: &DVector<f64>,
        dq: &mut DVector<f64>,
    ) -> Result<(), IkError> {
        let n = target.len();
        let outside = |k: usize, step: f64| {
            let (lo, hi) = limits[k];
            let v = target[k] + step;
            v < lo || v > hi
        };
        if !(0..n).any(|k| outside(k, dq[k])) {
            return Ok(());
        }
        let mut held: Vec<Option<f64>> = vec![None; n];
        for _ in 0..n {
            let mut newly = false;
            for k in 0..n {
                if held[k].is_none() && outside(k, dq[k]) {
                    let (lo, hi) = limits[k];
                    held[k] = Some((target[k] + dq[k]).clamp(lo, hi) - target[k]);
                    newly = true;
                }
            }
            if !newly {
                break;
            }
            let mut jacobian = self.jacobian.clone();
            let mut residual = self.residual.clone();
            for (k, step) in held.iter().enumerate() {
                if let Some(step) = step {
                    residual -= jacobian.column(k) * *step;
                    jacobian.column_mut(k).fill(0.0);
                }
            }
            let mut free = self.solver.step(&jacobian, &residual, 0.0)?;
            if let Some((home, gain)) = law.posture {
                free += nullspace_posture(&jacobian, target, home, gain);
            }
            for (k, step) in held.iter().enumerate() {
                if let Some(step) = step {
                    free[k] = *step;
                }
            }
            *dq = free;
        }
        Ok(())
    }
}

/// Motion toward `home` that leaves the end effector (to first order) where it is:
/// `(I − J⁺J) · gain · (home − q)`.
fn nullspace_posture(
    jac: &DMatrix<f64>,
    q: &DVector<f64>,
    home: &[f64],
    gain: f64,
) -> DVector<f64> {
    let n = q.len();
    let pinv = jac
        .clone()
        .pseudo_inverse(1e-9)
        .unwrap_or_else(|_| DMatrix::zeros(n, jac.nrows()));
    let projector = DMatrix::identity(n, n) - pinv * jac;
    projector * (DVector::from_column_slice(home) - q) * gain
}

/// Clamps each joint into its range.
pub fn clamp_to_ranges(q: &mut DVector<f64>, limits: &[(f64, f64)]) {
    for (v, (lo, hi)) in q.iter_mut().zip(limits) {
        *v = v.clamp(*lo, *hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::testing::Planar;
    use nalgebra::Vector3;

    fn law(options: LoopOptions) -> UpdateLaw<'static> {
        UpdateLaw {
            options,
            rotation_weight: 0.3,
            tol: 0.01,
            updates_per_tick: 4,
            max_joint_step: None,
            posture: None,
        }
    }

    fn distance(kin: &mut Planar, q: &DVector<f64>, goal: &Target) -> f64 {
        let mut j = DMatrix::zeros(3, 2);
        (kin.evaluate(q.as_slice(), false, &mut j).position - goal.position).norm()
    }

    #[test]
    fn kinematic_targets_converge_on_the_goal_without_the_arm_moving() {
        let mut kin = Planar {
            limits: vec![(-3.0, 3.0); 2],
        };
        let goal = Target::position(Vector3::new(1.2, 0.8, 0.0));
        let mut updater = TargetUpdater::new(&SolverOptions::default(), 3, 2);
        let mut target = DVector::from_vec(vec![0.3, 0.6]);
        let start = distance(&mut kin, &target, &goal);
        let law = law(Controller::Default.options());
        for _ in 0..20 {
            updater
                .update(&law, &mut kin, &[0.3, 0.6], &goal, &mut target)
                .unwrap();
        }
        let end = distance(&mut kin, &target, &goal);
        assert!(start > 0.3 && end < 1e-6, "{start} -> {end}");
    }

    #[test]
    fn the_blog_starts_from_the_measured_arm_and_holds_below_tol() {
        let mut kin = Planar {
            limits: vec![(-3.0, 3.0); 2],
        };
        let goal = Target::position(Vector3::new(1.2, 0.8, 0.0));
        let mut updater = TargetUpdater::new(&SolverOptions::default(), 3, 2);
        let law = law(Controller::Blog.options());
        // One update from the measured q, whatever the last targets were.
        let mut a = DVector::from_vec(vec![2.0, -1.0]);
        let mut b = DVector::from_vec(vec![-1.0, 0.5]);
        updater
            .update(&law, &mut kin, &[0.3, 0.6], &goal, &mut a)
            .unwrap();
        updater
            .update(&law, &mut kin, &[0.3, 0.6], &goal, &mut b)
            .unwrap();
        assert!((a - &b).norm() < 1e-15);
        // Already within tol: the targets stay as they were.
        let reached = DVector::from_vec(vec![0.3, 0.6]);
        let mut j = DMatrix::zeros(3, 2);
        let here = Target::position(kin.evaluate(&[0.3, 0.6], false, &mut j).position);
        let mut held = DVector::from_vec(vec![0.1, 0.2]);
        updater
            .update(&law, &mut kin, reached.as_slice(), &here, &mut held)
            .unwrap();
        assert_eq!(held.as_slice(), &[0.1, 0.2]);
    }

    #[test]
    fn targets_respect_ranges_and_the_step_cap() {
        let mut kin = Planar {
            limits: vec![(-0.5, 0.5), (-3.0, 3.0)],
        };
        let goal = Target::position(Vector3::new(-1.0, 1.0, 0.0));
        let mut updater = TargetUpdater::new(&SolverOptions::default(), 3, 2);
        let mut capped = law(Controller::Default.options());
        capped.max_joint_step = Some(0.01);
        let mut target = DVector::from_vec(vec![0.0, 0.5]);
        let previous = target.clone();
        updater
            .update(&capped, &mut kin, &[0.0, 0.5], &goal, &mut target)
            .unwrap();
        assert!((target.clone() - previous).amax() <= 0.01 + 1e-15);
        let free = law(Controller::Default.options());
        for _ in 0..200 {
            updater
                .update(&free, &mut kin, &[0.0, 0.5], &goal, &mut target)
                .unwrap();
            assert!(target[0].abs() <= 0.5);
        }
        assert_eq!(target[0], 0.5, "pinned at the range, reaching left");
    }

    #[test]
    fn a_preset_has_one_name_on_the_command_line_in_files_and_in_messages() {
        use clap::ValueEnum;
        for c in Controller::ALL {
            let flag = c.to_possible_value().unwrap();
            assert_eq!(flag.get_name(), c.name());
            assert_eq!(serde_json::to_value(c).unwrap(), c.name());
        }
        assert_eq!(Controller::value_variants(), &Controller::ALL[..]);
    }

    #[test]
    fn presets_are_recognised_from_their_options() {
        for c in Controller::ALL {
            assert_eq!(c.options().preset(), Some(c));
        }
        let mut custom = Controller::Default.options();
        custom.velocity_feedforward = false;
        assert_eq!(custom.preset(), None);
    }
}
