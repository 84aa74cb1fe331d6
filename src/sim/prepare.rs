//! Getting a run ready: the inputs checked, the arm placed at its start, the targets and the
//! actuators initialised, and the approach planned.

use nalgebra::{DVector, Vector3};

use super::approach::{self, ApproachMode, PlanReport};
use super::control::actuation::servo_command;
use super::control::{clamp_to_ranges, JointLoop, TargetUpdater, UpdateLaw};
use super::detour;
use super::metrics::MetricsAccumulator;
use super::params::{rate_limits, simulated_duration, tick_count, LoopParams, Posture};
use super::rehearsal::Rehearsal;
use super::{
    Actuation, Approach, ClosedLoop, Controller, Monitor, Plant, RateLimits, TaskSample, TaskState,
    Tasks,
};
use crate::drive::{arm_tree, chain_drives, JointDrive};
use crate::ik::{Kinematics, Pose, Target, TaskRows};
use crate::kin::{ArmKinematics, EndEffector};
use crate::mj::{Data, Model};
use crate::traj::{GoalMotion, Trajectory};
use crate::world::{Clearance, Surroundings};
use crate::Error;

impl<'a> Tasks<'a> {
    /// The tasks of `traj`, steering `ees`, each relative to its entry of `bases`; with
    /// `summaries`, each sums up its own figures (with those parameters' tolerances).
    fn new(
        traj: &'a Trajectory,
        (ees, bases): (Vec<EndEffector>, Vec<Option<EndEffector>>),
        summaries: Option<&LoopParams>,
    ) -> Tasks<'a> {
        let n = traj.tasks.len();
        let each = (traj.tasks.iter().zip(ees.into_iter().zip(bases)))
            .map(|(task, (ee, base))| TaskState {
                task,
                ee,
                base,
                measured: Pose::default(),
                base_measured: None,
                summary: summaries.map(|p| MetricsAccumulator::new(p.tol, p.rot_tol)),
            })
            .collect();
        let sample = TaskSample {
            ee: Vector3::zeros(),
            goal: Vector3::zeros(),
            error: 0.0,
            rot_error: None,
        };
        Tasks {
            each,
            targets: vec![Target::position(Vector3::zeros()); n],
            motions: vec![GoalMotion::at_rest(Vector3::zeros()); n],
            samples: vec![sample; n],
        }
    }
}

impl Controller {
    /// The controller of the chain joints `drives` for `params`: the update on `kin` with the
    /// task rows `rows`, from the targets `target`, and the joint loop within the rate limits.
    fn new(
        model: &Model,
        params: &LoopParams,
        drives: &[JointDrive],
        (mut kin, rows): (ArmKinematics, Vec<TaskRows>),
        target: DVector<f64>,
        posture: Option<Posture>,
    ) -> Result<Controller, Error> {
        let (n, nv, dt) = (drives.len(), model.nv(), model.timestep());
        let rates = rate_limits(drives, params)?;
        let joint_loop = JointLoop::new(
            params.options,
            params.effective_bandwidth(dt),
            dt,
            drives,
            model.integrator(),
        )
        .limiting(&rates);
        let task_dim = task_dimension(&mut kin, &rows, params.rotation_weight);
        let mut updater = TargetUpdater::for_tasks(&params.solver, rows, n);
        updater.set_task_dimension(task_dim);
        Ok(Controller {
            kin,
            updater,
            actuation: Actuation {
                joint_loop,
                accel: vec![0.0; nv],
                torque: vec![0.0; nv],
            },
            rates,
            posture,
            detour_posture: Posture {
                target: vec![0.0; n],
                gain: detour::PULL,
            },
            target,
            bias: vec![0.0; nv],
            friction: vec![0.0; n],
            has_friction: drives.iter().any(|d| d.friction.loss > 0.0),
            near_targets: Vec::new(),
        })
    }
}

impl<'a> ClosedLoop<'a> {
    /// Checks the inputs, places the arm at `start` and initialises the targets and the
    /// actuators: off-chain actuators (a gripper) hold the home keyframe's controls, the
    /// chain servos the start pose.
    pub(super) fn prepare(
        model: &'a Model,
        traj: &'a Trajectory,
        (ees, bases): (Vec<EndEffector>, Vec<Option<EndEffector>>),
        start: &[f64],
        params: &'a LoopParams,
        world: &'a Surroundings<'a>,
    ) -> Result<ClosedLoop<'a>, Error> {
        let bodies: Vec<_> = (ees.iter().chain(bases.iter().flatten()))
            .map(|e| e.body(model))
            .collect();
        let drives = chain_drives(model, &arm_tree(model, &bodies)?)?;
        let n = drives.len();
        let nq = model.nq();
        let dt = model.timestep();
        check_start_and_duration(start, nq, params.duration, dt)?;
        let posture = chain_posture(params.posture.as_ref(), &drives, nq)?;
        let kin = ArmKinematics::relative(model, &ees, &bases)?;
        let rows = task_rows(traj, &kin);
        let several = rows.len() > 1;
        let mut data = Data::new(model);
        data.qpos_mut().copy_from_slice(start);
        if let Some(home) = model.key("home") {
            data.ctrl_mut().copy_from_slice(&model.key_ctrl(home));
        }
        let mut target = DVector::from_iterator(n, drives.iter().map(|d| start[d.qpos_adr]));
        clamp_to_ranges(&mut target, kin.limits());
        for (k, d) in drives.iter().enumerate() {
            if d.motor_gain.is_none() {
                data.ctrl_mut()[d.actuator.0] = servo_command(d, target[k], 0.0);
            }
        }
        let warnings_at_start = data.warning_counts();
        let mut clearance = Clearance::new(world, &kin, &drives);
        data.kinematics(); // where the rest of the scene is, for the start pose's overlaps
        let start_overlaps = clearance.ignore_overlaps(&data, target.as_slice());
        // The approach plans one end effector's path in the world; several, or one held
        // relative to another frame, start where they are.
        let planned = !several && bases.iter().all(Option::is_none);
        let tasks = Tasks::new(traj, (ees, bases), several.then_some(params));
        let control = Controller::new(model, params, &drives, (kin, rows), target, posture)?;
        let plant = Plant {
            data,
            drives,
            q: vec![0.0; n],
            qvel: vec![0.0; n],
            ctrl: vec![0.0; n],
            force: vec![0.0; n],
            qpos: vec![0.0; nq],
            goal_marker: model.body("goal").and_then(|b| model.mocap_index(b)),
            warnings_at_start,
        };
        let mut run = ClosedLoop {
            model,
            params,
            traj,
            tasks,
            control,
            monitor: Monitor {
                summary: MetricsAccumulator::new(params.tol, params.rot_tol),
                clearance,
                measures: params.avoidance.is_some() && !world.pairs().is_empty(),
                start_overlaps,
                nearest_now: None,
                blocked_now: None,
                closest: Vec::new(),
                at_range_now: None,
                at_force_now: None,
                last_held: None,
                blocked_time: Vec::new(),
                held_spell: None,
            },
            approach: Approach {
                plan: PlanReport::direct(),
                motion: None,
                ticks: 0,
                lead: 0.0,
                velocity: DVector::zeros(n),
                acceleration: DVector::zeros(n),
                detour: None,
            },
            plant,
        };
        if planned && params.approach != ApproachMode::Direct {
            run.plan_approach(traj);
        }
        Ok(run)
    }

    /// Plans the approach the run's parameters ask for, from the targets at the start (see
    /// [`approach`]): the move onto the path's branch, when one is made, takes whole ticks,
    /// and the path starts at the first tick after it.
    fn plan_approach(&mut self, traj: &Trajectory) {
        let (params, control, plant) = (self.params, &self.control, &self.plant);
        let dt = self.model.timestep();
        let start = control.target.as_slice();
        let mut updater = TargetUpdater::new(&params.solver, kin_rows(traj), start.len());
        updater.set_task_dimension(control.updater.task_dimension());
        let plan = approach::Planning {
            kin: &control.kin,
            clearance: &mut self.monitor.clearance,
            state: &plant.data,
            traj,
            duration: simulated_duration(params.duration, dt),
            rotation_weight: params.rotation_weight,
            rates: &control.rates,
            move_rates: move_rates(self.model, &control.rates, &plant.drives),
            start,
            joint_names: plant.drives.iter().map(|d| d.joint.clone()).collect(),
            rehearsal: Rehearsal {
                law: UpdateLaw {
                    posture: control.posture.as_ref(),
                    ..params.law(&control.rates, dt)
                },
                updater,
                ticks: tick_count(params.duration, dt),
            },
        }
        .plan();
        let approach = &mut self.approach;
        approach.ticks =
            (plan.approach.as_ref()).map_or(0, |m| (m.duration() / dt).ceil() as usize);
        approach.lead = approach.ticks as f64 * dt;
        approach.plan = plan.report;
        approach.plan.mode = params.approach;
        if plan.approach.is_some() {
            approach.plan.duration_s = approach.lead;
        }
        approach.motion = plan.approach;
        let starts = plan.starts;
        if params.approach == ApproachMode::Detour
            && !approach.plan.branch_found
            && params.avoidance.is_some()
        {
            approach.detour = detour::DetourPlanning {
                kin: &control.kin,
                clearance: &mut self.monitor.clearance,
                state: &plant.data,
                traj,
                duration: simulated_duration(params.duration, dt),
                from: None,
                start,
                starts: &starts,
                rates: &control.rates,
                move_rates: &move_rates(self.model, &control.rates, &plant.drives),
            }
            .plan();
            approach.plan.detour = approach.detour.as_ref().map(|d| d.report.clone());
            // A detour from another branch than the start pose's begins with the move there.
            if let Some(motion) = approach.detour.as_mut().and_then(|d| d.approach.take()) {
                approach.ticks = (motion.duration() / dt).ceil() as usize;
                approach.lead = approach.ticks as f64 * dt;
                approach.plan.duration_s = approach.lead;
                approach.plan.branch_start = Some(motion.end().to_vec());
                approach.plan.local = false;
                approach.motion = Some(motion);
            }
        }
    }
}

/// Refuses a start pose that is not one value per joint position, and a run shorter than one
/// timestep `dt`.
fn check_start_and_duration(start: &[f64], nq: usize, duration: f64, dt: f64) -> Result<(), Error> {
    use crate::limits::Invalid;
    if start.len() != nq {
        let why = format!(
            "start pose has {} values, the model has {nq} joint positions",
            start.len()
        );
        return Err(Invalid::refused("start", why).into());
    }
    if tick_count(duration, dt) == 0 {
        let why = format!("duration {duration} s is shorter than one timestep ({dt} s)");
        return Err(Invalid::refused("--duration", why).into());
    }
    Ok(())
}

/// Share of the acceleration a joint's actuator force range gives it that the approach's
/// move asks for: the rest is left for the servo's own error, friction and what the
/// inertia at `qpos0` underestimates.
const MOVE_FORCE_SHARE: f64 = 0.5;

/// The limits of the move onto a branch: `rates`, with each joint's acceleration within
/// [`MOVE_FORCE_SHARE`] of what its force range gives it at its inverse inertia at `qpos0`.
/// A move the actuators cannot follow leaves the arm behind it when the path starts: the
/// Sawyer's 9 N·m wrists on a move planned at 18 rad/s² were 56 mm off the path 0.3 s in.
fn move_rates(model: &Model, rates: &RateLimits, drives: &[JointDrive]) -> RateLimits {
    let mut limits = rates.clone();
    for (a, d) in limits.acceleration.iter_mut().zip(drives) {
        if let Some((lo, hi)) = d.force_range {
            let torque = d.gear.abs() * lo.abs().min(hi.abs());
            *a = a.min(MOVE_FORCE_SHARE * torque * model.dof_inverse_inertia(d.dof_adr));
        }
    }
    limits
}

/// The posture pull in the chain's coordinates, from `posture`'s `nq` values.
fn chain_posture(
    posture: Option<&Posture>,
    drives: &[JointDrive],
    nq: usize,
) -> Result<Option<Posture>, Error> {
    Ok(match posture {
        Some(p) if p.target.len() != nq => {
            return Err(crate::limits::Invalid::refused(
                "--posture",
                format!(
                    "posture has {} values, the model has {nq} joint positions",
                    p.target.len()
                ),
            )
            .into())
        }
        Some(p) => Some(Posture {
            target: drives.iter().map(|d| p.target[d.qpos_adr]).collect(),
            gain: p.gain,
        }),
        None => None,
    })
}

/// The rows of each of `traj`'s tasks, with its weight as [`balanced_weights`] sets it.
fn task_rows(traj: &Trajectory, kin: &ArmKinematics) -> Vec<TaskRows> {
    let given: Vec<f64> = traj.tasks.iter().map(|t| t.weight).collect();
    let joints: Vec<Vec<usize>> = (0..given.len()).map(|i| kin.task_joints(i)).collect();
    (traj.tasks.iter().zip(balanced_weights(&given, &joints)))
        .map(|(t, weight)| TaskRows {
            rotation: t.orientation.is_some(),
            weight,
        })
        .collect()
}

/// The weights the loop uses: weights trade between tasks that share joints, so each group of
/// tasks joined through shared joints (`joints[i]`, the joints task `i` moves) is scaled
/// so that its heaviest task weighs 1. A task on joints no other task moves then weighs 1,
/// and tracks as it would alone, whatever weight it was given; within a group only the
/// ratios count, as in the cost Σ wᵢ‖eᵢ‖².
fn balanced_weights(given: &[f64], joints: &[Vec<usize>]) -> Vec<f64> {
    let n = given.len();
    // Each task's group: the smallest task index it is joined to.
    let mut group: Vec<usize> = (0..n).collect();
    let shares = |a: &[usize], b: &[usize]| a.iter().any(|k| b.contains(k));
    let mut changed = true;
    while changed {
        changed = false;
        for i in 0..n {
            for j in 0..n {
                if group[j] < group[i] && shares(&joints[i], &joints[j]) {
                    group[i] = group[j];
                    changed = true;
                }
            }
        }
    }
    (0..n)
        .map(|i| {
            let heaviest = (0..n)
                .filter(|&j| group[j] == group[i])
                .map(|j| given[j])
                .fold(0.0, f64::max);
            given[i] / heaviest
        })
        .collect()
}

/// Task rows of `traj`'s first task: 6 for a pose path, 3 for a position path.
fn kin_rows(traj: &Trajectory) -> usize {
    if traj.first().orientation.is_some() {
        6
    } else {
        3
    }
}

/// The dimension of the tasks `kin`'s arm can do (their rows stacked, rotation rows weighted
/// by `rotation_weight`): the rank of its Jacobian at a generic configuration inside the joint
/// ranges (a start pose may be singular). 3 (or 6) for a spatial arm; 2 for a planar chain or
/// an arm of two joints.
fn task_dimension(kin: &mut ArmKinematics, tasks: &[TaskRows], rotation_weight: f64) -> usize {
    let q: Vec<f64> = kin
        .limits()
        .iter()
        .enumerate()
        .map(|(k, &(lo, hi))| {
            // Fractions that no two joints share, so that no axes line up by design.
            let f = (0.29 + 0.618 * k as f64).fract();
            if lo.is_finite() && hi.is_finite() {
                lo + (hi - lo) * f
            } else {
                0.4 + 1.3 * f
            }
        })
        .collect();
    let mut jac = nalgebra::DMatrix::zeros(TaskRows::total(tasks), q.len());
    let mut poses = vec![crate::ik::Pose::default(); tasks.len()];
    kin.evaluate_tasks(&q, tasks, &mut jac, &mut poses);
    crate::ik::weight_task_rows(&mut jac, tasks, rotation_weight);
    crate::linalg::task_dimension(&jac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::arm_chain;

    #[test]
    fn weights_trade_only_between_tasks_that_share_joints() {
        // Tasks 0 and 1 share joint 0 (a torso); task 2 has joints of its own; task 3 shares
        // one with task 1, so it is in their group too.
        let joints = [vec![0, 1], vec![0, 2], vec![3, 4], vec![2, 5]];
        let w = balanced_weights(&[4.0, 2.0, 1e-3, 1.0], &joints);
        assert_eq!(w, vec![1.0, 0.5, 1.0, 0.25]);
        assert_eq!(
            balanced_weights(&[1.0, 1.0], &[vec![0], vec![1]]),
            [1.0, 1.0]
        );
    }

    #[test]
    fn the_move_asks_no_joint_for_more_than_half_what_its_force_range_gives() {
        // Joint a: a 3 N·m servo through a gear of 2 (6 N·m at the joint); joint b: unlimited.
        let model = Model::from_xml_string(
            r#"<mujoco>
              <worldbody>
                <body name="a"><joint name="a" axis="0 0 1"/>
                  <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
                  <body name="b" pos="0.3 0 0"><joint name="b" axis="0 0 1"/>
                    <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
                  </body>
                </body>
              </worldbody>
              <actuator>
                <position joint="a" kp="100" gear="2" forcelimited="true" forcerange="-3 4"/>
                <position joint="b" kp="100"/>
              </actuator>
            </mujoco>"#,
            "two.xml",
        )
        .unwrap();
        let chain = arm_chain(&model, crate::mj::BodyId(2)).unwrap();
        let drives = chain_drives(&model, &chain).unwrap();
        let rates = RateLimits {
            velocity: vec![3.0; 2],
            acceleration: vec![1e4; 2],
        };
        let moving = move_rates(&model, &rates, &drives);
        let expected = 0.5 * 6.0 * model.dof_inverse_inertia(0);
        assert!(expected < 1e4 && expected > 0.0, "{expected}");
        assert!((moving.acceleration[0] - expected).abs() < 1e-9 * expected);
        assert_eq!(
            moving.acceleration[1], 1e4,
            "no force range: the loop's limit"
        );
        assert_eq!(moving.velocity, rates.velocity);
    }
}
