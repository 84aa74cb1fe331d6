//! How simrun drives the arm: which actuator moves each chain joint, and whether it is a
//! position servo or a torque motor. This is simrun's policy over the model's actuators
//! ([`crate::mj::ActuatorSpec`]); the actuation law that uses it is
//! [`crate::sim::control::actuation`].

use crate::mj::{ActuatorId, Bias, BodyId, ChainBody, Gain, JointKind, Model};
use crate::Error;

/// One chain joint and the actuator driving it, through a gear `g`: either a position servo
/// (the actuator's length is `g·q`, its force `kp·(ctrl − g·q) − kv·g·q̇`, and the joint feels
/// `g` times that force, so `ctrl = g·q*` holds the joint at `q*`), or a torque motor (force
/// `gain·ctrl`), whose loop simrun closes itself.
#[derive(Debug, Clone, PartialEq)]
pub struct JointDrive {
    /// Joint name as written in the model.
    pub joint: String,
    /// Index of the joint's coordinate in `qpos`.
    pub qpos_adr: usize,
    /// Index of the joint's degree of freedom in `qvel`, `qfrc_*` and Jacobian columns.
    pub dof_adr: usize,
    /// Actuator driving the joint.
    pub actuator: ActuatorId,
    /// Position gain (N·m/rad).
    pub kp: f64,
    /// Velocity damping gain (N·m·s/rad).
    pub kv: f64,
    /// Joint range (rad); `None` when the joint is unlimited.
    pub range: Option<(f64, f64)>,
    /// Actuator force range (N·m); `None` when unlimited.
    pub force_range: Option<(f64, f64)>,
    /// Transmission gear (the actuator's `gear`, first entry); never 0.
    pub gear: f64,
    /// The actuator's control range, when it is limited (MuJoCo clamps `ctrl` to it).
    pub ctrl_range: Option<(f64, f64)>,
    /// For a torque motor, its gain (force per unit of ctrl); `None` for a position servo,
    /// whose `kp` and `kv` are then the model's (a motor's are 0 here: simrun chooses them).
    pub motor_gain: Option<f64>,
    /// Hinge (rad) or slide (m).
    pub hinge: bool,
    /// The joint's own damping (`dof_damping`, N·m·s/rad).
    pub damping: f64,
    /// Its dof's dry friction (`frictionloss`) as MuJoCo's soft constraint takes it.
    pub friction: DryFriction,
}

impl JointDrive {
    /// The joint targets the drive can be sent: the joint range, and for a servo within its
    /// control range divided by the gear (a motor's control range bounds torque, not position).
    pub(crate) fn target_range(&self) -> (f64, f64) {
        let (mut lo, mut hi) = self.range.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        if let Some((c_lo, c_hi)) = self.ctrl_range.filter(|_| self.motor_gain.is_none()) {
            let (a, b) = (c_lo / self.gear, c_hi / self.gear);
            lo = lo.max(a.min(b));
            hi = hi.min(a.max(b));
        }
        (lo, hi)
    }
}

/// The drive of each joint of `chain` (from [`arm_chain`]), in chain order. Joints
/// off the chain and the actuators driving them are not looked at.
///
/// Fails, naming the joint, unless each chain joint is driven by exactly one position servo
/// (`gaintype fixed`, `biastype affine`, bias `0 −kp −kv`) or torque motor with a non-zero gear.
pub fn chain_drives(model: &Model, chain: &[ChainBody]) -> Result<Vec<JointDrive>, Error> {
    let actuators = model.actuators();
    let mut drives = Vec::new();
    for cj in chain.iter().flat_map(|b| &b.joints) {
        let j = cj.id;
        let drivers: Vec<_> = actuators.iter().filter(|a| a.joint == Some(j)).collect();
        let a = match drivers.as_slice() {
            [a] => *a,
            [] => {
                return Err(Error::Model(format!(
                    "joint {} on the end effector's chain has no actuator: simrun drives each chain joint through a position servo",
                    model.joint_name(j)
                )))
            }
            _ => {
                return Err(Error::Model(format!(
                    "joint {} is driven by {} actuators; simrun needs exactly one position servo per chain joint",
                    model.joint_name(j),
                    drivers.len()
                )))
            }
        };
        let kp = match a.gain {
            Gain::Fixed(kp) if kp > 0.0 => Some(kp),
            _ => None,
        };
        let (servo, motor) = match (kp, a.bias) {
            (Some(kp), Bias::Affine(b)) if b[0] == 0.0 && (b[1] + kp).abs() <= 1e-9 * kp => {
                (Some((kp, -b[2])), None)
            }
            // A torque motor: force = gain · ctrl, no bias.
            (Some(gain), Bias::None) => (None, Some(gain)),
            _ => {
                return Err(Error::Model(format!(
                    "actuator {} on joint {} is neither a position servo (gaintype=\"fixed\" biastype=\"affine\" biasprm=\"0 -kp -kv\" with kp = gainprm) nor a torque motor (<motor>)",
                    a.name,
                    model.joint_name(j)
                )))
            }
        };
        let gear = a.gear;
        if !gear.is_finite() || gear == 0.0 {
            return Err(Error::Model(format!(
                "actuator {} on joint {} has gear {gear}: it cannot move the joint",
                a.name,
                model.joint_name(j)
            )));
        }
        let (kp, kv) = servo.unwrap_or((0.0, 0.0));
        drives.push(JointDrive {
            motor_gain: motor,
            joint: model.joint_name(j),
            qpos_adr: cj.qpos_adr,
            dof_adr: cj.dof,
            actuator: a.id,
            kp,
            kv,
            range: model.joint_range(j),
            force_range: a.force_range,
            gear,
            ctrl_range: a.ctrl_range,
            hinge: cj.kind == JointKind::Hinge,
            damping: model.dof_damping(cj.dof),
            friction: DryFriction::of(model, cj.dof),
        });
    }
    Ok(drives)
}

/// The chain from the world to `body` ([`Model::joint_chain`]) when simrun can drive it: no
/// mocap body on the way, only hinge and slide joints, and at least one of them. An error
/// names the body or joint otherwise.
pub fn arm_chain(model: &Model, body: BodyId) -> Result<Vec<ChainBody>, Error> {
    arm_tree(model, &[body])
}

/// The union of the chains from the world to each of `bodies` ([`Model::joint_tree`]), when
/// simrun can drive every one ([`arm_chain`]'s rules): the joints several end effectors move,
/// shared joints once.
pub fn arm_tree(model: &Model, bodies: &[BodyId]) -> Result<Vec<ChainBody>, Error> {
    let chain = model.joint_tree(bodies);
    for b in &chain {
        if b.mocap {
            return Err(Error::Model(format!(
                "the end effector moves with mocap body {}: simrun drives joints",
                model.body_name(b.id)
            )));
        }
        for j in &b.joints {
            let what = match j.kind {
                JointKind::Hinge | JointKind::Slide => continue,
                JointKind::Free => "free",
                JointKind::Ball => "ball",
            };
            return Err(Error::Model(format!(
                "joint {} on the end effector's chain is a {what} joint: simrun drives hinge and slide joints",
                model.joint_name(j.id)
            )));
        }
    }
    if chain.iter().all(|b| b.joints.is_empty()) {
        return Err(Error::Model(
            "the end effector's chain has no joints: it is fixed to the world".into(),
        ));
    }
    Ok(chain)
}

/// The drives of the chain from the world to `body`: [`arm_chain`] then [`chain_drives`].
pub fn arm_drives(model: &Model, body: BodyId) -> Result<Vec<JointDrive>, Error> {
    chain_drives(model, &arm_chain(model, body)?)
}

/// A degree of freedom's dry friction (`frictionloss`) as MuJoCo's friction-loss constraint
/// takes it. The constraint is soft: in each step its force f solves
/// R·f = −(b·v + a) within |f| ≤ `loss`, with v the dof's velocity, a its acceleration under
/// every other force (through the plain mass matrix, even under the implicit integrators;
/// exact while no other constraint, a contact or a limit, acts at once), b =
/// 2/(dmax·timeconst) from the dof's friction `solref` and `solimp`, and the regulariser
/// R = (1 − d0)/d0 · `dof_invweight0` (MuJoCo's diagonal approximation at `qpos0`). So
/// below a speed of `loss`·R/b, at rest, it acts as a damper of b/R; above, it takes `loss`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DryFriction {
    /// The most force it takes (`frictionloss`, N·m or N); 0 for none.
    pub loss: f64,
    /// b (1/s). (The time constant is taken as at least two timesteps, as MuJoCo does.)
    pub damping: f64,
    /// R (the constraint's units: (N·m)⁻¹·rad/s² for a hinge).
    pub regulariser: f64,
}

impl DryFriction {
    /// Dof `dof`'s friction in `model`.
    pub fn of(model: &Model, dof: usize) -> DryFriction {
        let ([timeconst, _], [d0, dmax, ..], invweight) = model.dof_friction_softness(dof);
        let timeconst = timeconst.max(2.0 * model.timestep());
        let d0 = d0.clamp(1e-4, 0.9999);
        DryFriction {
            loss: model.dof_frictionloss(dof),
            damping: 2.0 / (dmax.clamp(1e-4, 0.9999) * timeconst),
            regulariser: ((1.0 - d0) / d0 * invweight).max(1e-15),
        }
    }

    /// The force (N·m or N) the constraint will take from the dof, as the opposite of what
    /// it applies, while the dof moves at `velocity` with `acceleration` under the other
    /// forces: `clamp((b·v + a)/R, −loss, loss)`. Applying exactly this force to the dof
    /// cancels the constraint's own in the same step (the constraint then sees `a`
    /// unchanged, so it solves to the same force), whichever of its two regimes it is in.
    pub fn force(&self, velocity: f64, acceleration: f64) -> f64 {
        if self.loss == 0.0 {
            return 0.0;
        }
        ((self.damping * velocity + acceleration) / self.regulariser).clamp(-self.loss, self.loss)
    }

    /// The speed (rad/s or m/s) above which, at rest otherwise, the constraint takes all
    /// of `loss`: `loss`·R/b.
    pub fn saturation(&self) -> f64 {
        self.loss * self.regulariser / self.damping
    }
}
