//! The actuation law: from the state, the joint targets and their motion, the input of each
//! chain actuator. simrun closes each joint's loop itself (ë + 2ωė + ω²e = 0 through the mass
//! matrix) or leaves it to the position servo with the targets' motion fed forward; a torque
//! motor is always driven through simrun's loop. Pure: the mass-matrix product is the
//! caller's (`M·a` from MuJoCo), everything else is arithmetic on the drive description.

use nalgebra::DVector;

use super::{Avoidance, LoopOptions, TargetUpdate};
use crate::drive::JointDrive;
use crate::mj::Integrator;
use crate::world::Proximity;

/// The servo input that holds the joint at `target` (rad or m), with `velocity` (per s) fed
/// forward through the servo's damping: `ctrl = g·(q* + kv/kp·q̇*)`.
pub(crate) fn servo_command(drive: &JointDrive, target: f64, velocity: f64) -> f64 {
    drive.gear * (target + drive.kv / drive.kp * velocity)
}

/// The input that makes the drive apply the joint torque (or force) `torque` with the joint
/// at `q`, moving at `qd`: for a servo `ctrl = g·q + (τ/g + kv·g·q̇)/kp` (its force is
/// `kp·(ctrl − g·q) − kv·g·q̇`, the joint feels g times that); for a motor `τ/(g·gain)`, within
/// its control range.
pub(crate) fn torque_command(drive: &JointDrive, torque: f64, q: f64, qd: f64) -> f64 {
    if let Some(gain) = drive.motor_gain {
        let ctrl = torque / (drive.gear * gain);
        return match drive.ctrl_range {
            Some((lo, hi)) => ctrl.clamp(lo, hi),
            None => ctrl,
        };
    }
    let g = drive.gear;
    g * q + (torque / g + drive.kv * g * qd) / drive.kp
}

/// Adds `torque` (N·m, or N) at the drive's joint to what its actuator is asked in `ctrl`
/// (all `nu`): `τ/(g·kp)` more for a servo, `τ/(g·gain)` for a motor, within a motor's
/// control range (MuJoCo clamps a servo's input to its range, and every force to its
/// force range, itself).
pub(crate) fn add_joint_torque(drive: &JointDrive, torque: f64, ctrl: &mut [f64]) {
    let c = &mut ctrl[drive.actuator.0];
    match drive.motor_gain {
        Some(gain) => {
            *c += torque / (drive.gear * gain);
            if let Some((lo, hi)) = drive.ctrl_range {
                *c = c.clamp(lo, hi);
            }
        }
        None => *c += torque / (drive.gear * drive.kp),
    }
}

/// The damping (N·m·s/rad) the integrator treats implicitly for this joint: the joint's own,
/// and under `implicit` integrators the servo's `kv` through the gear (g²·kv).
pub(crate) fn implicit_damping(drive: &JointDrive, integrator: Integrator) -> f64 {
    match integrator {
        Integrator::Rk4 => 0.0,
        Integrator::Euler => drive.damping,
        Integrator::Implicit => drive.damping + drive.gear * drive.gear * drive.kv,
    }
}

/// The joint state the law reads: the model's whole `qpos` and `qvel`.
#[derive(Debug, Clone, Copy)]
pub struct JointState<'a> {
    /// Joint positions (all `nq`).
    pub qpos: &'a [f64],
    /// Joint velocities (all `nv`).
    pub qvel: &'a [f64],
}

/// The joint loop's constants for one run: gains from the bandwidth, and the damping the
/// integrator treats implicitly, which the arm's effective inertia includes.
#[derive(Debug, Clone)]
pub struct JointLoop {
    options: LoopOptions,
    /// ω² (s⁻²) and 2ω (s⁻¹).
    kp: f64,
    kd: f64,
    dt: f64,
    /// Per chain joint (N·m·s/rad); zeros without [`LoopOptions::implicit_inertia`].
    implicit: Vec<f64>,
    /// Per chain joint, the speed and acceleration limits the joint itself keeps where simrun
    /// closes its loop ([`JointLoop::limiting`]); infinite for none.
    max_vel: Vec<f64>,
    max_acc: Vec<f64>,
}

/// What the joints are asked for: the acceleration (all `nv`, chain dofs set) and the torque
/// `M·accel` that gives it.
#[derive(Debug, Clone, Copy)]
pub struct Effort<'a> {
    /// Joint accelerations (rad/s² or m/s²).
    pub accel: &'a [f64],
    /// The torques that give them (N·m or N).
    pub torque: &'a [f64],
}

impl JointLoop {
    /// The loop at natural frequency `omega` (rad/s), critically damped, on a model stepping
    /// at `dt` with `integrator`.
    pub fn new(
        options: LoopOptions,
        omega: f64,
        dt: f64,
        drives: &[JointDrive],
        integrator: Integrator,
    ) -> JointLoop {
        let implicit = drives
            .iter()
            .map(|d| {
                if options.implicit_inertia {
                    implicit_damping(d, integrator)
                } else {
                    0.0
                }
            })
            .collect();
        let n = drives.len();
        JointLoop {
            options,
            kp: omega * omega,
            kd: 2.0 * omega,
            dt,
            implicit,
            max_vel: vec![f64::INFINITY; n],
            max_acc: vec![f64::INFINITY; n],
        }
    }

    /// The loop keeping each joint within `rates`: where simrun closes a joint's loop, the
    /// acceleration it asks for is capped at the joint's acceleration limit, and at what takes
    /// its speed to the speed limit within the tick. The targets already keep the limits; the
    /// cap keeps the PD's correction of the joint's lag from taking the joint past them (it
    /// did by 13% in speed and 15% in acceleration at the start of a limited motion).
    pub fn limiting(mut self, rates: &super::RateLimits) -> JointLoop {
        self.max_vel.clone_from(&rates.velocity);
        self.max_acc.clone_from(&rates.acceleration);
        self
    }

    /// The accelerations chain joint `k`, moving at `qd`, may be given: |a| ≤ a_max, and
    /// |qd + a·dt| ≤ v_max; a joint already faster than that is slowed at a_max (a box of one
    /// point).
    pub fn acceleration_box(&self, k: usize, qd: f64) -> (f64, f64) {
        let (v, acc) = (self.max_vel[k], self.max_acc[k]);
        let hi = acc.min((v - qd) / self.dt);
        let lo = (-acc).max((-v - qd) / self.dt);
        if lo <= hi {
            (lo, hi)
        } else if qd > 0.0 {
            (-acc, -acc)
        } else {
            (acc, acc)
        }
    }

    /// `a` (the acceleration asked of chain joint `k`, moving at `qd`) within the joint's
    /// limits ([`JointLoop::acceleration_box`]).
    fn within_limits(&self, k: usize, a: f64, qd: f64) -> f64 {
        let (lo, hi) = self.acceleration_box(k, qd);
        a.clamp(lo, hi)
    }

    /// Whether simrun closes every one of `drives`' loops, so that the acceleration it asks
    /// for is the one the joints get (what [`JointLoop::keep_clear`] needs).
    pub(crate) fn closes_all(&self, drives: &[JointDrive]) -> bool {
        drives.iter().all(|d| self.closes(d))
    }

    /// Keeps the simulated arm clear of the pairs `near` (measured at its state `state`):
    /// the accelerations `accel` (all `nv`, from [`JointLoop::acceleration`]) changed as
    /// [`super::avoid::keep_plant_clear`] says, within each joint's limits. Returns the pair
    /// that bound.
    pub fn keep_clear(
        &self,
        drives: &[JointDrive],
        state: JointState<'_>,
        near: &[Proximity],
        avoidance: &Avoidance,
        accel: &mut [f64],
    ) -> Option<usize> {
        if near.is_empty() || !self.closes_all(drives) {
            return None;
        }
        let n = drives.len();
        let qvel = DVector::from_iterator(n, drives.iter().map(|d| state.qvel[d.dof_adr]));
        let mut asked = DVector::from_iterator(n, drives.iter().map(|d| accel[d.dof_adr]));
        let boxes: Vec<(f64, f64)> = (0..n).map(|k| self.acceleration_box(k, qvel[k])).collect();
        let bound =
            super::avoid::keep_plant_clear(&mut asked, &qvel, &boxes, near, avoidance, self.dt)?;
        for (d, a) in drives.iter().zip(asked.iter()) {
            accel[d.dof_adr] = *a;
        }
        Some(bound)
    }

    /// Whether simrun closes this drive's loop (rather than its servo).
    fn closes(&self, drive: &JointDrive) -> bool {
        self.options.computed_torque || drive.motor_gain.is_some()
    }

    /// The velocity fed forward for chain joint `k`.
    fn velocity(&self, update: &TargetUpdate<'_>, k: usize) -> f64 {
        if self.options.velocity_feedforward {
            update.velocity[k]
        } else {
            0.0
        }
    }

    /// The joint acceleration asked for, into `accel` (all `nv`, chain dofs set): the
    /// targets' own, plus (where simrun closes the loop) the PD toward them. `M_eff` times it
    /// is the torque to apply.
    pub fn acceleration(
        &self,
        drives: &[JointDrive],
        state: JointState<'_>,
        target: &[f64],
        update: &TargetUpdate<'_>,
        accel: &mut [f64],
    ) {
        accel.fill(0.0);
        for (k, d) in drives.iter().enumerate() {
            let (q, qd) = (state.qpos[d.qpos_adr], state.qvel[d.dof_adr]);
            let velocity = self.velocity(update, k);
            let mut a = if self.options.acceleration_feedforward {
                update.acceleration[k]
            } else {
                0.0
            };
            if self.closes(d) {
                a += self.kd * (velocity - qd) + self.kp * (target[k] - q);
                a = self.within_limits(k, a, qd);
            }
            accel[d.dof_adr] = a;
        }
    }

    /// Each chain actuator's input into `ctrl` (all `nu`), for the `effort` of
    /// [`JointLoop::acceleration`].
    pub fn commands(
        &self,
        drives: &[JointDrive],
        state: JointState<'_>,
        target: &[f64],
        update: &TargetUpdate<'_>,
        effort: Effort<'_>,
        ctrl: &mut [f64],
    ) {
        let Effort { accel, torque } = effort;
        for (k, d) in drives.iter().enumerate() {
            let (q, qd) = (state.qpos[d.qpos_adr], state.qvel[d.dof_adr]);
            let tau = torque[d.dof_adr] + self.dt * self.implicit[k] * accel[d.dof_adr];
            ctrl[d.actuator.0] = if self.closes(d) {
                torque_command(d, tau, q, qd)
            } else {
                // The servo's own loop toward the target, with the targets' velocity and the
                // feed-forward torque added to its input.
                servo_command(d, target[k], self.velocity(update, k)) + tau / (d.gear * d.kp)
            };
        }
    }
}
