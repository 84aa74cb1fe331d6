//! The controller's update law: the joint targets of the next tick from the state, the goal
//! and the arm's kinematics. Pure: no MuJoCo inside, so it can be tested on a toy arm.

use nalgebra::{DMatrix, DVector, SMatrix};

use crate::ik::{self, IkError, Kinematics, Solver, SolverOptions, Target};
use crate::traj::GoalMotion;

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
                acceleration_feedforward: true,
                computed_torque: true,
                implicit_inertia: true,
                singularity_damping: true,
                hold_below_tol: false,
            },
            Controller::Blog => LoopOptions {
                jacobian_at_goal: true,
                kinematic_targets: false,
                gravity_compensation: false,
                velocity_feedforward: false,
                acceleration_feedforward: false,
                computed_torque: false,
                implicit_inertia: false,
                singularity_damping: false,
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
    /// Feed the targets' velocity forward: through the servo (`ctrl = target + kv/kp ·
    /// q̇_target`), or into the joint loop of [`LoopOptions::computed_torque`].
    pub velocity_feedforward: bool,
    /// Feed the targets' acceleration forward as the torque `M_eff · q̈_target`, through the
    /// mass matrix (armature included).
    pub acceleration_feedforward: bool,
    /// Close each joint's loop in simrun at `--bandwidth` instead of living with the servo's
    /// own pole: the servo is sent the input that makes it apply `τ = M_eff (q̈_t + 2ω(q̇_t −
    /// q̇) + ω²(q_t − q))`. A torque motor is always driven this way (it has no loop of its own).
    pub computed_torque: bool,
    /// Take `M_eff = M + dt·D`, the inertia the integrator gives the arm when it treats the
    /// damping `D` (joint damping, the servo's `kv`) implicitly; plain `M` without.
    pub implicit_inertia: bool,
    /// Damping that grows as the arm nears a singularity, from the smallest singular value of
    /// the Jacobian (see [`singularity_damping`]), on top of the solver's own.
    pub singularity_damping: bool,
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
    /// Physics timestep (s).
    pub dt: f64,
    /// Velocity and acceleration limits of the joint targets, one per chain joint.
    pub rates: &'a RateLimits,
    /// Posture pulled toward in the nullspace, with its gain per update.
    pub posture: Option<(&'a [f64], f64)>,
}

/// Per-joint limits on the joint targets' motion: speed (rad/s or m/s) and acceleration
/// (rad/s² or m/s²), one entry per chain joint, every entry > 0 (infinite for none).
#[derive(Debug, Clone, PartialEq)]
pub struct RateLimits {
    /// Largest |q̇_target| per joint.
    pub velocity: Vec<f64>,
    /// Largest |q̈_target| per joint.
    pub acceleration: Vec<f64>,
}

impl RateLimits {
    /// No limit on `n` joints.
    pub fn none(n: usize) -> RateLimits {
        RateLimits {
            velocity: vec![f64::INFINITY; n],
            acceleration: vec![f64::INFINITY; n],
        }
    }
}

/// Which limit shaped this tick's target step, if any: the joint whose limit set the scale.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Bound {
    /// The joint whose velocity limit (or braking distance to its range) bound.
    pub velocity: Option<usize>,
    /// The joint whose acceleration limit bound.
    pub acceleration: Option<usize>,
}

/// The singularity rule: extra damping (added to `JJᵀ`, in m²) that grows from 0 as the
/// Jacobian's smallest singular value `sigma` falls below `SINGULAR_BELOW`, to
/// `SINGULAR_DAMPING` at a singularity: `SINGULAR_DAMPING · (1 − (σ/ε)²)` for σ < ε
/// (Maciejewski and Klein's rule; ε and the ceiling measured on the UR5e, see the README).
pub fn singularity_damping(sigma: f64) -> f64 {
    if sigma >= SINGULAR_BELOW {
        0.0
    } else {
        SINGULAR_DAMPING * (1.0 - (sigma / SINGULAR_BELOW).powi(2))
    }
}

/// The smallest singular value (m/rad) below which [`singularity_damping`] grows.
pub const SINGULAR_BELOW: f64 = 0.05;
/// The damping [`singularity_damping`] reaches at a singularity (m²).
pub const SINGULAR_DAMPING: f64 = 0.05;

/// The controller: one solver and the buffers it reuses, so an update allocates nothing
/// unless a joint is held at its range.
pub struct TargetUpdater {
    solver: Box<dyn Solver>,
    jacobian: DMatrix<f64>,
    residual: DVector<f64>,
    previous: DVector<f64>,
    step: DVector<f64>,
    velocity: DVector<f64>,
    /// The targets' own motion last tick (their step / dt): what the limits compare with.
    last_velocity: DVector<f64>,
    acceleration: DVector<f64>,
    ahead: DVector<f64>,
    jac_ahead: DMatrix<f64>,
    task: DVector<f64>,
    /// This tick's reachable ranges: the joint ranges, narrowed to where each joint can still
    /// brake before their ends.
    ranges: Vec<(f64, f64)>,
    bound: Bound,
    manipulability: f64,
    target_error: f64,
    target_rot_error: f64,
}

impl TargetUpdater {
    /// An updater for `nv` joints and `rows` task rows (3 for position goals, 6 for poses).
    pub fn new(solver: &SolverOptions, rows: usize, nv: usize) -> TargetUpdater {
        TargetUpdater {
            solver: solver.build(),
            jacobian: DMatrix::zeros(rows, nv),
            residual: DVector::zeros(rows),
            previous: DVector::zeros(nv),
            step: DVector::zeros(nv),
            velocity: DVector::zeros(nv),
            last_velocity: DVector::zeros(nv),
            acceleration: DVector::zeros(nv),
            ahead: DVector::zeros(nv),
            jac_ahead: DMatrix::zeros(rows, nv),
            task: DVector::zeros(rows),
            ranges: vec![(f64::NEG_INFINITY, f64::INFINITY); nv],
            bound: Bound::default(),
            manipulability: f64::INFINITY,
            target_error: 0.0,
            target_rot_error: 0.0,
        }
    }

    /// The joint targets' velocity this tick (rad/s): the trajectory's velocity mapped
    /// through the Jacobian while the targets follow the goal, else their own step per tick.
    pub fn velocity(&self) -> &DVector<f64> {
        &self.velocity
    }

    /// The joint targets' acceleration this tick (rad/s²), as [`TargetUpdater::velocity`].
    pub fn acceleration(&self) -> &DVector<f64> {
        &self.acceleration
    }

    /// Which limit bound this tick's step.
    pub fn bound(&self) -> Bound {
        self.bound
    }

    /// The manipulability of the task Jacobian at the targets, this tick ([`manipulability`]).
    pub fn manipulability(&self) -> f64 {
        self.manipulability
    }

    /// How far (m) the targets' own end effector is from the goal after this tick's update:
    /// what the arm can at best reach.
    pub fn target_error(&self) -> f64 {
        self.target_error
    }

    /// How far (rad) the targets' own end effector is turned from the goal's orientation, for
    /// pose goals (0 otherwise).
    pub fn target_rot_error(&self) -> f64 {
        self.target_rot_error
    }

    /// Moves `target` (joint targets, rad; in: last tick's, out: this tick's) toward `goal`,
    /// moving as `motion` says, with the arm measured at `measured` (rad). Targets stay within
    /// `kin`'s joint ranges and `law.rates`; [`TargetUpdater::velocity`] and
    /// [`TargetUpdater::acceleration`] then give their motion, for feed-forward.
    pub fn update(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        measured: &[f64],
        goal: &Target,
        motion: &GoalMotion,
        target: &mut DVector<f64>,
    ) -> Result<(), IkError> {
        let opts = &law.options;
        self.previous.copy_from(target);
        // How far each joint may go this tick before it could no longer stop at its range's
        // end: a joint that would go further is held there like one at its range, and the
        // others take over its share of the task.
        // (Where braking allows the joint's full speed, its range is left as it is: the speed
        // limit scales the whole step instead.)
        let mut ranges = std::mem::take(&mut self.ranges);
        for (k, r) in ranges.iter_mut().enumerate() {
            let (lo, hi) = kin.limits()[k];
            let (a, v, q) = (law.rates.acceleration[k], law.rates.velocity[k], target[k]);
            let reach = |room: f64| {
                let brake = braking_speed(a, room.max(0.0), law.dt, 1.5);
                if brake < v {
                    brake * law.dt
                } else {
                    f64::INFINITY
                }
            };
            *r = (
                lo.max(q - reach(q - lo)).min(q),
                hi.min(q + reach(hi - q)).max(q),
            );
        }
        // The configuration the update starts from: the target itself (kinematic targets) or
        // the measured arm (the blog).
        let updates = if opts.kinematic_targets {
            // Warm start where the targets are heading: last tick's velocity carried on (the
            // goal's own motion mapped through J while the targets follow it, so that no
            // motion in the nullspace carries on by itself).
            target.axpy(law.dt, &self.velocity, 1.0);
            clamp_to_ranges(target, &ranges);
            law.updates_per_tick
        } else {
            target.copy_from_slice(measured);
            1
        };
        let rotation = self.jacobian.nrows() == 6;
        let mut moved = false;
        let mut extra_damping = 0.0;
        for update in 0..updates {
            let pose = if opts.jacobian_at_goal {
                kin.evaluate_at(target.as_slice(), &goal.position, &mut self.jacobian)
            } else {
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
            if update == 0 && opts.singularity_damping {
                extra_damping = singularity_damping(smallest_singular_value(&self.jacobian));
            }
            if opts.hold_below_tol && (goal.position - pose.position).norm() < law.tol {
                break;
            }
            let mut dq = self
                .solver
                .step(&self.jacobian, &self.residual, extra_damping)?;
            if let Some((home, gain)) = law.posture {
                dq += nullspace_posture(&self.jacobian, target, home, gain, law, updates);
            }
            if let Some(away) = away_from_ends(kin.limits(), target, self.jacobian.nrows()) {
                dq += nullspace_posture(&self.jacobian, target, away.as_slice(), 1.0, law, updates);
            }
            self.hold_at_limits(law, &ranges, target, &mut dq, extra_damping)?;
            *target += dq;
            clamp_to_ranges(target, &ranges);
            moved = true;
        }
        if !opts.kinematic_targets && !moved {
            target.copy_from(&self.previous); // the blog holds its last targets below tol
        }
        self.ranges = ranges;
        // Where the targets would go, and how they would move there: the goal's own
        // velocity and acceleration mapped through the Jacobian at the new targets
        // (q̇ = J⁺ẋ, q̈ = J⁺(ẍ − J̇q̇)) when they follow the goal (kinematic targets).
        let mut pose = kin.evaluate(target.as_slice(), rotation, &mut self.jacobian);
        self.manipulability = manipulability(&self.jacobian, law.rotation_weight);
        if opts.kinematic_targets {
            self.goal_motion(law, kin, motion, target, extra_damping);
        } else {
            self.velocity.fill(0.0);
            self.acceleration.fill(0.0);
        }
        // This tick's step, within the rate limits.
        self.step.copy_from(target);
        self.step -= &self.previous;
        self.bound = limit_step(
            &mut self.step,
            &self.velocity,
            &self.last_velocity,
            &self.previous,
            kin.limits(),
            law.rates,
            law.dt,
        );
        if self.bound != Bound::default() {
            // The limits shape the motion: the targets' velocity and acceleration are the
            // limited steps' own.
            target.copy_from(&self.previous);
            *target += &self.step;
            clamp_to_ranges(target, kin.limits());
            self.velocity.copy_from(target);
            self.velocity -= &self.previous;
            self.velocity /= law.dt;
            self.acceleration.copy_from(&self.velocity);
            self.acceleration -= &self.last_velocity;
            self.acceleration /= law.dt;
            pose = kin.evaluate(target.as_slice(), rotation, &mut self.jacobian);
            self.manipulability = manipulability(&self.jacobian, law.rotation_weight);
        } else if !opts.kinematic_targets {
            self.velocity.copy_from(&self.step);
            self.velocity /= law.dt;
            self.acceleration.copy_from(&self.velocity);
            self.acceleration -= &self.last_velocity;
            self.acceleration /= law.dt;
        }
        self.target_error = (goal.position - pose.position).norm();
        self.target_rot_error = goal
            .orientation
            .map_or(0.0, |g| ik::rotation_error(&g, &pose.orientation).norm());
        // Kept for the next tick: the limits compare with what the targets did.
        self.last_velocity.copy_from(target);
        self.last_velocity -= &self.previous;
        self.last_velocity /= law.dt;
        Ok(())
    }
}

impl TargetUpdater {
    /// Sets the targets' velocity and acceleration from the goal's, through the Jacobian at
    /// `target` (in `self.jacobian`, unscaled): `q̇ = J⁺ẋ`, `q̈ = J⁺(ẍ − J̇q̇)`, with `J̇q̇` from
    /// a difference of J along q̇, each scaled into the rate limits as a whole. The
    /// velocity is taken half a tick back, as the integrator steps.
    fn goal_motion(
        &mut self,
        law: &UpdateLaw<'_>,
        kin: &mut dyn Kinematics,
        motion: &GoalMotion,
        target: &DVector<f64>,
        extra_damping: f64,
    ) {
        let rotation = self.jacobian.nrows() == 6;
        scale_rotation_rows(&mut self.jacobian, law.rotation_weight);
        let floor = 1e-6 + extra_damping;
        self.task.fill(0.0);
        self.task.fixed_rows_mut::<3>(0).copy_from(&motion.velocity);
        dls_solve(&self.jacobian, &self.task, floor, &mut self.velocity);
        // A joint held at the end of this tick's range cannot follow: the others take over.
        for _ in 0..target.len() {
            let mut held = false;
            for (k, &(lo, hi)) in self.ranges.iter().enumerate() {
                let v = self.velocity[k];
                if (v > 0.0 && target[k] >= hi) || (v < 0.0 && target[k] <= lo) {
                    self.jacobian.column_mut(k).fill(0.0);
                    held = true;
                }
            }
            if !held {
                break;
            }
            dls_solve(&self.jacobian, &self.task, floor, &mut self.velocity);
        }
        self.task.fill(0.0);
        self.task
            .fixed_rows_mut::<3>(0)
            .copy_from(&motion.acceleration);
        let speed = self.velocity.amax();
        if speed > 0.0 {
            // A step of 10⁻⁶ rad along q̇: the difference's own error (h·J̈q̇²) is far below
            // what it measures, and rounding (10⁻¹⁶/h) too.
            let h = 1e-6 / speed;
            self.ahead.copy_from(target);
            self.ahead.axpy(h, &self.velocity, 1.0);
            kin.evaluate(self.ahead.as_slice(), rotation, &mut self.jac_ahead);
            scale_rotation_rows(&mut self.jac_ahead, law.rotation_weight);
            self.jac_ahead -= &self.jacobian;
            self.task
                .gemv(-1.0 / h, &self.jac_ahead, &self.velocity, 1.0);
        }
        dls_solve(&self.jacobian, &self.task, floor, &mut self.acceleration);
        // The velocity the integrator's step carries is the one half a tick back (semi-implicit
        // Euler moves q by dt·v_next): feeding q̇ − dt/2·q̈ makes the tick grid's targets exact
        // (0.049 → 0.003 mm RMS on the circle).
        self.velocity.axpy(-0.5 * law.dt, &self.acceleration, 1.0);
        scale_into(&mut self.velocity, &law.rates.velocity);
        scale_into(&mut self.acceleration, &law.rates.acceleration);
    }
}

/// Limits `step` (in: the change of the targets the IK asks for this tick, starting at `from`;
/// out: the change made) given the targets' velocity along the goal, `track` (rad/s), and last
/// tick's velocity `last`. The step becomes `v·dt` for the velocity
///
/// `v = track + c·lag`, `lag = step − track·dt`,
///
/// where `c` ≤ 1/dt is the largest rate at which every joint can still brake to a stop over its
/// share of the lag at its acceleration limit (so catching up never overshoots), and then:
/// - speed: `v` scaled as a whole to |v| ≤ v_max, and toward a range's end to no more than
///   the joint can still brake from before it;
/// - acceleration: the change from `last` to `v` scaled as a whole to |Δv| ≤ a_max·dt.
///
/// Scaling whole vectors keeps the direction of travel (and of its change): no joint is
/// clipped on its own. Returns the joints whose limits set each scale.
fn limit_step(
    step: &mut DVector<f64>,
    track: &DVector<f64>,
    last: &DVector<f64>,
    from: &DVector<f64>,
    ranges: &[(f64, f64)],
    rates: &RateLimits,
    dt: f64,
) -> Bound {
    let n = step.len();
    let mut bound = Bound::default();
    // Catching up on the lag at a rate every joint can brake from.
    let mut rate = 1.0 / dt;
    for k in 0..n {
        let lag = (step[k] - track[k] * dt).abs();
        let c = braking_speed(rates.acceleration[k], lag, dt, 0.5) / lag;
        if c < rate {
            rate = c;
            bound.acceleration = Some(k);
        }
    }
    for k in 0..n {
        step[k] = track[k] + (step[k] - track[k] * dt) * rate; // now a velocity
    }
    // Speed, and braking before the ranges' ends.
    let mut scale = 1.0;
    for k in 0..n {
        let (lo, hi) = ranges[k];
        let room = if step[k] > 0.0 {
            hi - from[k]
        } else {
            from[k] - lo
        };
        let cap =
            rates.velocity[k].min(braking_speed(rates.acceleration[k], room.max(0.0), dt, 1.5));
        let s = cap / step[k].abs();
        if s < scale {
            scale = s;
            bound.velocity = Some(k);
        }
    }
    if scale < 1.0 {
        *step *= scale;
    }
    // Acceleration: blend from the last velocity toward the new one.
    let mut scale = 1.0;
    for k in 0..n {
        let s = rates.acceleration[k] * dt / (step[k] - last[k]).abs();
        if s < scale {
            scale = s;
            bound.acceleration = Some(k);
        }
    }
    for k in 0..n {
        step[k] = (last[k] + (step[k] - last[k]) * scale.min(1.0)) * dt;
    }
    bound
}

/// The speed from which a joint decelerating at `a` per tick of `dt` still stops within
/// `distance`, counting this tick's own motion: the largest `v` with
/// `v²/(2a) + 3/2·v·dt ≤ distance` (stepping down by `a·dt` a tick covers `v²/(2a) + v·dt/2`;
/// the extra `v·dt` is the tick about to be taken); infinite without a limit.
fn braking_speed(a: f64, distance: f64, dt: f64, margin: f64) -> f64 {
    if !a.is_finite() || !distance.is_finite() {
        return f64::INFINITY;
    }
    let h = margin * a * dt;
    // −h + √(h² + 2ad), written so that a tiny distance does not cancel to 0.
    2.0 * a * distance / (h + (h * h + 2.0 * a * distance).sqrt())
}

/// Scales `v` as a whole so that |v_k| ≤ cap_k for every k.
fn scale_into(v: &mut DVector<f64>, caps: &[f64]) {
    let scale = v
        .iter()
        .zip(caps)
        .map(|(x, cap)| cap / x.abs())
        .fold(1.0, f64::min);
    if scale < 1.0 {
        *v *= scale;
    }
}

/// Multiplies the rotation rows of a 6-row Jacobian by `weight` (as [`ik::linearize`] does).
fn scale_rotation_rows(jac: &mut DMatrix<f64>, weight: f64) {
    if jac.nrows() == 6 {
        jac.rows_mut(3, 3).scale_mut(weight);
    }
}

/// `out = Jᵀ (JJᵀ + μI)⁻¹ x`: the damped least-squares solution of `J out = x`.
fn dls_solve(jac: &DMatrix<f64>, x: &DVector<f64>, mu: f64, out: &mut DVector<f64>) {
    // Position and pose tasks (3 and 6 rows) solve on the stack: this runs twice a tick.
    let solved = match jac.nrows() {
        3 => dls_fixed::<3>(jac, x, mu, out),
        6 => dls_fixed::<6>(jac, x, mu, out),
        m => (jac * jac.transpose() + DMatrix::identity(m, m) * mu)
            .cholesky()
            .map(|c| out.copy_from(&(jac.transpose() * c.solve(x)))),
    };
    if solved.is_none() {
        out.fill(0.0);
    }
}

fn dls_fixed<const M: usize>(
    jac: &DMatrix<f64>,
    x: &DVector<f64>,
    mu: f64,
    out: &mut DVector<f64>,
) -> Option<()> {
    let j = jac.fixed_rows::<M>(0);
    let jjt: SMatrix<f64, M, M> = j * j.transpose() + SMatrix::<f64, M, M>::identity() * mu;
    let y = jjt.cholesky()?.solve(&x.fixed_rows::<M>(0).into_owned());
    out.gemv_tr(1.0, &j, &y, 0.0);
    Some(())
}

/// `JJᵀ` of a 3- or 6-row Jacobian, on the stack.
fn gram<const M: usize>(jac: &DMatrix<f64>) -> SMatrix<f64, M, M> {
    let j = jac.fixed_rows::<M>(0);
    j * j.transpose()
}

/// The smallest singular value of `jac` (m×n, m ≤ n): the square root of `JJᵀ`'s smallest
/// eigenvalue.
pub fn smallest_singular_value(jac: &DMatrix<f64>) -> f64 {
    let smallest = match jac.nrows() {
        3 => smallest_eigenvalue3(&gram::<3>(jac)),
        6 => gram::<6>(jac).symmetric_eigenvalues().min(),
        _ => (jac * jac.transpose()).symmetric_eigenvalues().min(),
    };
    smallest.max(0.0).sqrt()
}

/// The smallest eigenvalue of a symmetric 3×3 matrix, in closed form (the trigonometric
/// solution of its characteristic cubic): this runs every tick.
fn smallest_eigenvalue3(a: &nalgebra::Matrix3<f64>) -> f64 {
    let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let q = a.trace() / 3.0;
    let spread = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2);
    let p = ((spread + 2.0 * off) / 6.0).sqrt();
    if p <= f64::EPSILON * q.abs().max(f64::MIN_POSITIVE) {
        return q; // a multiple of the identity
    }
    let b = (a - nalgebra::Matrix3::identity() * q) / p;
    let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

/// Yoshikawa's manipulability `√det(J Jᵀ)` of the task Jacobian `jac` (3 position rows, or
/// 6 with the rotation rows, which are scaled by `rotation_weight` as the IK weighs them):
/// 0 at a singularity. In m³ for position goals.
pub fn manipulability(jac: &DMatrix<f64>, rotation_weight: f64) -> f64 {
    // Scaling three rows by w scales det(JJᵀ) by w⁶.
    let det = match jac.nrows() {
        3 => gram::<3>(jac).determinant(),
        _ => gram::<6>(jac).determinant() * rotation_weight.powi(6),
    };
    det.max(0.0).sqrt()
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
        extra_damping: f64,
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
            let mut free = self.solver.step(&jacobian, &residual, extra_damping)?;
            if let Some((home, gain)) = law.posture {
                free += nullspace_posture(&jacobian, target, home, gain, law, law.updates_per_tick);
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

/// How close to a range's end (rad or m) a joint of a redundant arm starts being pushed back.
pub const END_MARGIN: f64 = 0.3;

/// For an arm with joints to spare (more joints than task rows), the configuration a joint
/// within [`END_MARGIN`] of a range's end is pushed toward: back from the end by 5% of how far
/// it is inside the margin, per update; `None` when no joint is that close, or the arm has no
/// joints to spare. Used as a posture in the nullspace, it steers the redundancy away from the
/// ends before a joint must be held there (the iiwa 14's elbow on the circle).
fn away_from_ends(ranges: &[(f64, f64)], q: &DVector<f64>, rows: usize) -> Option<DVector<f64>> {
    if q.len() <= rows {
        return None;
    }
    // The push on each joint within END_MARGIN of a range's end; most ticks have none, and
    // then nothing is allocated.
    let push = |k: usize, &(lo, hi): &(f64, f64)| {
        let margin = END_MARGIN.min(0.25 * (hi - lo));
        let (to_lo, to_hi) = (q[k] - lo, hi - q[k]);
        if to_lo < margin {
            0.05 * (margin - to_lo)
        } else if to_hi < margin {
            -0.05 * (margin - to_hi)
        } else {
            0.0
        }
    };
    if ranges.iter().enumerate().all(|(k, r)| push(k, r) == 0.0) {
        return None;
    }
    let mut away = q.clone();
    for (k, range) in ranges.iter().enumerate() {
        away[k] += push(k, range);
    }
    Some(away)
}

/// Motion toward `home` that leaves the end effector (to first order) where it is:
/// `(I − J⁺J) · gain · (home − q)`, scaled as a whole so that over a tick of `updates` it
/// moves no joint faster than half its speed limit: the other half is the task's, so that
/// the pull never slows the end effector down.
fn nullspace_posture(
    jac: &DMatrix<f64>,
    q: &DVector<f64>,
    home: &[f64],
    gain: f64,
    law: &UpdateLaw<'_>,
    updates: u32,
) -> DVector<f64> {
    let n = q.len();
    let pinv = jac
        .clone()
        .pseudo_inverse(1e-9)
        .unwrap_or_else(|_| DMatrix::zeros(n, jac.nrows()));
    let projector = DMatrix::identity(n, n) - pinv * jac;
    let mut pull = projector * (DVector::from_column_slice(home) - q) * gain;
    let per_update = law.dt / f64::from(updates.max(1));
    let caps: Vec<f64> = law
        .rates
        .velocity
        .iter()
        .map(|v| 0.5 * v * per_update)
        .collect();
    scale_into(&mut pull, &caps);
    pull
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

    const DT: f64 = 0.002;

    fn law(options: LoopOptions, rates: &RateLimits) -> UpdateLaw<'_> {
        UpdateLaw {
            options,
            rotation_weight: 0.3,
            tol: 0.01,
            updates_per_tick: 4,
            dt: DT,
            rates,
            posture: None,
        }
    }

    fn still(goal: &Target) -> GoalMotion {
        GoalMotion::at_rest(goal.position)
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
        let rates = RateLimits::none(2);
        let law = law(Controller::Default.options(), &rates);
        for _ in 0..20 {
            updater
                .update(
                    &law,
                    &mut kin,
                    &[0.3, 0.6],
                    &goal,
                    &still(&goal),
                    &mut target,
                )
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
        let rates = RateLimits::none(2);
        let law = law(Controller::Blog.options(), &rates);
        // One update from the measured q, whatever the last targets were.
        let mut a = DVector::from_vec(vec![2.0, -1.0]);
        let mut b = DVector::from_vec(vec![-1.0, 0.5]);
        updater
            .update(&law, &mut kin, &[0.3, 0.6], &goal, &still(&goal), &mut a)
            .unwrap();
        updater
            .update(&law, &mut kin, &[0.3, 0.6], &goal, &still(&goal), &mut b)
            .unwrap();
        assert!((a - &b).norm() < 1e-15);
        // Already within tol: the targets stay as they were.
        let reached = DVector::from_vec(vec![0.3, 0.6]);
        let mut j = DMatrix::zeros(3, 2);
        let here = Target::position(kin.evaluate(&[0.3, 0.6], false, &mut j).position);
        let mut held = DVector::from_vec(vec![0.1, 0.2]);
        updater
            .update(
                &law,
                &mut kin,
                reached.as_slice(),
                &here,
                &still(&here),
                &mut held,
            )
            .unwrap();
        assert_eq!(held.as_slice(), &[0.1, 0.2]);
    }

    #[test]
    fn targets_never_move_faster_or_accelerate_harder_than_their_limits() {
        let mut kin = Planar {
            limits: vec![(-0.5, 0.5), (-3.0, 3.0)],
        };
        // Far goals that make the IK ask for big jumps, one after the other, reversing.
        let goals = [
            Target::position(Vector3::new(-1.0, 1.0, 0.0)),
            Target::position(Vector3::new(1.5, -0.5, 0.0)),
            Target::position(Vector3::new(1.22, 1.26, 0.0)),
        ];
        let rates = RateLimits {
            velocity: vec![2.0, 1.0],
            acceleration: vec![20.0, 5.0],
        };
        let limited = law(Controller::Default.options(), &rates);
        let mut updater = TargetUpdater::new(&SolverOptions::default(), 3, 2);
        let mut target = DVector::from_vec(vec![0.0, 0.5]);
        let (mut last_v, mut bound_v, mut bound_a) = (DVector::zeros(2), 0, 0);
        for tick in 0..3000 {
            let goal = &goals[tick / 1000];
            let before = target.clone();
            updater
                .update(
                    &limited,
                    &mut kin,
                    &[0.0, 0.5],
                    goal,
                    &still(goal),
                    &mut target,
                )
                .unwrap();
            let v = (&target - &before) / DT;
            let a = (&v - &last_v) / DT;
            for k in 0..2 {
                assert!(
                    v[k].abs() <= rates.velocity[k] * (1.0 + 1e-9),
                    "tick {tick}: v {v}"
                );
                assert!(
                    a[k].abs() <= rates.acceleration[k] * (1.0 + 1e-6),
                    "tick {tick}: a {a}"
                );
                assert!(target[0].abs() <= 0.5);
            }
            // Where a limit bound, feed-forward sees the limited motion.
            if updater.bound() != Bound::default() {
                assert!((updater.velocity() - &v).amax() < 1e-9);
            }
            bound_v += updater.bound().velocity.is_some() as usize;
            bound_a += updater.bound().acceleration.is_some() as usize;
            last_v = v;
        }
        assert!(bound_v > 10 && bound_a > 10, "{bound_v} {bound_a}");
        // It still gets there: the last goal is reached, with joint 0 inside its range.
        assert!(distance(&mut kin, &target, &goals[2]) < 1e-6);
    }

    #[test]
    fn a_limited_step_keeps_the_direction_of_travel() {
        let rates = RateLimits {
            velocity: vec![1.0, 1.0, 1.0],
            acceleration: vec![f64::INFINITY; 3],
        };
        let ranges = [(-10.0, 10.0); 3];
        let mut step = DVector::from_vec(vec![0.01, -0.004, 0.002]);
        let asked = step.clone();
        let zero = DVector::zeros(3);
        let bound = limit_step(&mut step, &zero, &zero, &zero, &ranges, &rates, DT);
        assert_eq!(bound.velocity, Some(0));
        assert!((step[0] - DT).abs() < 1e-15, "joint 0 at its limit: {step}");
        assert!(
            (&step / step[0] - &asked / asked[0]).amax() < 1e-12,
            "same direction"
        );
    }

    #[test]
    fn a_joint_brakes_before_the_end_of_its_range() {
        let rates = RateLimits {
            velocity: vec![10.0],
            acceleration: vec![50.0],
        };
        let ranges = [(-1.0, 1.0)];
        // Running at 3 rad/s toward the upper end, asked to go far past it.
        let (mut q, mut v) = (0.5, DVector::from_vec(vec![3.0]));
        for _ in 0..500 {
            let mut step = DVector::from_vec(vec![1.0]);
            let from = DVector::from_vec(vec![q]);
            limit_step(
                &mut step,
                &DVector::zeros(1),
                &v,
                &from,
                &ranges,
                &rates,
                DT,
            );
            let v_new = step[0] / DT;
            assert!((v_new - v[0]).abs() <= 50.0 * DT * (1.0 + 1e-9));
            q += step[0];
            v[0] = v_new;
            assert!(q <= 1.0 + 1e-12, "overshot to {q}");
        }
        assert!(q > 0.99, "still gets close: {q}");
    }

    #[test]
    fn the_closed_form_smallest_eigenvalue_agrees_with_nalgebras() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..1000 {
            let m = nalgebra::Matrix3::from_fn(|_, _| next());
            let a = m * m.transpose();
            let exact = a.symmetric_eigenvalues().min();
            assert!((smallest_eigenvalue3(&a) - exact).abs() < 1e-12, "{a}");
        }
        assert_eq!(
            smallest_eigenvalue3(&(nalgebra::Matrix3::identity() * 2.0)),
            2.0
        );
    }

    #[test]
    fn damping_grows_toward_a_singularity() {
        assert_eq!(singularity_damping(SINGULAR_BELOW), 0.0);
        assert_eq!(singularity_damping(1.0), 0.0);
        assert_eq!(singularity_damping(0.0), SINGULAR_DAMPING);
        let (a, b) = (singularity_damping(0.03), singularity_damping(0.01));
        assert!(0.0 < a && a < b && b < SINGULAR_DAMPING);
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        assert!(
            smallest_singular_value(&j).abs() < 1e-12,
            "rank 2 of 3 rows"
        );
        let j = DMatrix::from_row_slice(3, 3, &[3.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.5]);
        assert!((smallest_singular_value(&j) - 0.5).abs() < 1e-12);
        assert!((manipulability(&j, 1.0) - 3.0).abs() < 1e-12);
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
