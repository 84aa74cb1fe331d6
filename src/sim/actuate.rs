//! The tick's inputs to the arm: each chain actuator's from the joint loop, kept clear of
//! the pairs near the simulated arm, and the compensation through the same actuators.

use super::control::actuation::{add_joint_torque, Effort};
use super::control::{Avoidance, JointState, LoopOptions, TargetUpdate};
use super::{Actuation, Controller, Plant};
use crate::world::Proximity;

impl Actuation {
    /// Sets every chain actuator's input for the targets `target` moving as `update` says,
    /// the arm kept clear of the pairs `guard` names (measured on it this tick). Returns the
    /// pair that held the arm back.
    pub(super) fn actuate(
        &mut self,
        plant: &mut Plant<'_>,
        target: &[f64],
        update: &TargetUpdate<'_>,
        guard: Option<(&[Proximity], &Avoidance)>,
    ) -> Option<usize> {
        let (joint_loop, drives, data) = (&self.joint_loop, &plant.drives, &mut plant.data);
        let state = JointState {
            qpos: data.qpos(),
            qvel: data.qvel(),
        };
        joint_loop.acceleration(drives, state, target, update, &mut self.accel);
        let held = guard.and_then(|(near, avoidance)| {
            joint_loop.keep_clear(drives, state, near, avoidance, &mut self.accel)
        });
        data.mul_mass(&self.accel, &mut self.torque);
        let (qpos, qvel, ctrl) = data.state_and_ctrl_mut();
        joint_loop.commands(
            drives,
            JointState { qpos, qvel },
            target,
            update,
            Effort {
                accel: &self.accel,
                torque: &self.torque,
            },
            ctrl,
        );
        held
    }
}

impl Controller {
    /// The compensation, through each chain joint's own actuator (so within its force and
    /// control ranges, where MuJoCo clamps it): gravity, Coriolis and passive forces
    /// cancelled (with gravity compensation), and the force dry friction will take fed
    /// forward (with friction feed-forward). Nothing acts on the arm from outside its
    /// actuators: an actuator that saturates leaves the arm short, and the run says so.
    pub(super) fn apply_forces(&mut self, options: LoopOptions, plant: &mut Plant<'_>) {
        let data = &mut plant.data;
        if options.gravity_compensation {
            self.bias.copy_from_slice(data.qfrc_bias());
            for (b, p) in self.bias.iter_mut().zip(data.qfrc_passive()) {
                *b -= p;
            }
            for d in &plant.drives {
                add_joint_torque(d, self.bias[d.dof_adr], data.ctrl_mut());
            }
        }
        if !(options.friction_feedforward && self.has_friction) {
            return;
        }
        // The friction constraint's force depends on the acceleration every other force
        // gives (DryFriction::force): with this tick's inputs set, MuJoCo's own.
        let smooth = data.smooth_acceleration();
        for (f, d) in self.friction.iter_mut().zip(&plant.drives) {
            *f = smooth[d.dof_adr];
        }
        for (f, d) in self.friction.iter_mut().zip(&plant.drives) {
            *f = d.friction.force(data.qvel()[d.dof_adr], *f);
        }
        for (f, d) in self.friction.iter().zip(&plant.drives) {
            add_joint_torque(d, *f, data.ctrl_mut());
        }
    }
}
