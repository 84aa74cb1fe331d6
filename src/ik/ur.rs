//! Closed-form inverse kinematics for arms with the UR geometry, every solution at once.
//!
//! The UR family's chain, read from its axes at q = 0 (not from names): six hinges; axis 1
//! perpendicular to axes 2, 3 and 4, which are parallel (shoulder, elbow, wrist 1); axis 5
//! perpendicular to them; axis 6 parallel to them at q = 0 and meeting axis 5 at a point W,
//! which therefore moves with the end effector alone. After Hawkins (2013), in the
//! product-of-exponentials form, so no Denavit-Hartenberg table is needed:
//! - every point of axis 5 keeps its distance along the shoulder axis, which fixes joint 1 from W
//!   (two solutions: shoulder left and right);
//! - the orientation left after joint 1 is a turn about the parallel axes, one about axis 5
//!   and one about axis 6 again: an Euler decomposition gives joint 5 (two: wrist up and down),
//!   joint 6 and the sum of joints 2, 3 and 4;
//! - the anchor of axis 4 then follows from W, and joints 2 and 3 are a planar two-link
//!   problem (two: elbow up and down).
//!
//! Up to 8 solutions. Where a family degenerates into a continuum — the wrist singularity
//! (axes 4 and 6 in line, sin θ5 = 0) or the shoulder singularity (W on axis 1) — one
//! representative is returned and the singularity is named.

use nalgebra::{DMatrix, Rotation3, Unit, Vector3};

use super::{Kinematics, Pose};

/// Tolerance for "parallel", "perpendicular" and "meeting" in the recognition (rad and m).
const GEOMETRY_TOL: f64 = 1e-6;
/// |sin θ5| below this is the wrist singularity; a horizontal distance of W from axis 1 below
/// this (m) is the shoulder singularity.
const SINGULAR_TOL: f64 = 1e-9;

/// Elbow angles within this of stretched or folded (rad) are the elbow singularity: the two
/// elbows' difference there is rounding, and merging them moves the pose by l·spread²/2, under
/// 1e-12 m for the UR5e.
const ELBOW_SPREAD: f64 = 1e-6;

/// Where the solutions degenerate: a family into a continuum, or two into one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Singularity {
    /// Axes 4 and 6 in line: only θ4 + θ6 is fixed; the representative has θ6 = 0.
    Wrist,
    /// W on axis 1: θ1 is free; the representative has θ1 = 0.
    Shoulder,
    /// The elbow stretched out (or folded back): elbow up and elbow down meet in one
    /// configuration, returned once.
    Elbow,
}

/// The solutions of one pose: joint angles as the closed form gives them (in (−π, π], not
/// yet wrapped into the joint ranges), and the singularity met, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct UrSolutions {
    /// Up to 8 configurations.
    pub solutions: Vec<[f64; 6]>,
    /// A continuum was met and represented by one configuration.
    pub singular: Option<Singularity>,
}

/// An arm recognised as UR-type: its geometry at q = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct UrArm {
    /// Axis 1 (unit) and a point on it.
    w1: Vector3<f64>,
    p1: Vector3<f64>,
    /// The direction of the parallel axes 2-4 (axis 2's), and each one's sign against it.
    a: Vector3<f64>,
    signs: [f64; 3],
    /// Points on axes 2, 3, 4.
    p2: Vector3<f64>,
    p3: Vector3<f64>,
    p4: Vector3<f64>,
    /// Axis 5 (unit), and axis 6's sign against `a`.
    b: Vector3<f64>,
    s6: f64,
    /// Where axes 5 and 6 meet, at q = 0.
    w: Vector3<f64>,
    /// The end effector at q = 0.
    home: Pose,
}

impl UrArm {
    /// Recognises the UR geometry in `kin`'s chain from its axes at q = 0; the error says
    /// which condition fails.
    pub fn recognise<K: Kinematics + ?Sized>(kin: &mut K) -> Result<UrArm, String> {
        let n = kin.limits().len();
        if n != 6 {
            return Err(format!("the chain has {n} joints, not 6"));
        }
        if kin.periodic().len() == 6 && !kin.periodic().iter().all(|&h| h) {
            return Err("a joint of the chain is a slide, not a hinge".into());
        }
        let mut jac = DMatrix::zeros(6, 6);
        let home = kin.evaluate(&[0.0; 6], true, &mut jac);
        // From the Jacobian: a hinge's rotation column is its axis ω, its linear column
        // v = ω × (e − p), so p = e + ω × v is the point of the axis nearest the end effector.
        let axis = |j: usize| Vector3::new(jac[(3, j)], jac[(4, j)], jac[(5, j)]);
        let point = |j: usize| {
            let v = Vector3::new(jac[(0, j)], jac[(1, j)], jac[(2, j)]);
            home.position + axis(j).cross(&v)
        };
        let w: Vec<Vector3<f64>> = (0..6).map(axis).collect();
        let p: Vec<Vector3<f64>> = (0..6).map(point).collect();
        if w.iter().any(|x| (x.norm() - 1.0).abs() > GEOMETRY_TOL) {
            return Err("a joint axis is not a hinge's unit axis".into());
        }
        let parallel = |x: &Vector3<f64>, y: &Vector3<f64>| x.cross(y).norm() < GEOMETRY_TOL;
        let perpendicular = |x: &Vector3<f64>, y: &Vector3<f64>| x.dot(y).abs() < GEOMETRY_TOL;
        let a = w[1];
        if !(parallel(&w[2], &a) && parallel(&w[3], &a)) {
            return Err("axes 2, 3 and 4 are not parallel".into());
        }
        if !perpendicular(&w[0], &a) {
            return Err("axis 1 is not perpendicular to axes 2-4".into());
        }
        if !perpendicular(&w[4], &a) {
            return Err("axis 5 is not perpendicular to axes 2-4".into());
        }
        if !parallel(&w[5], &a) {
            return Err("axis 6 is not parallel to axes 2-4 at q = 0".into());
        }
        // Axes 5 and 6 meet: the common normal has zero length.
        let normal = w[4].cross(&w[5]);
        if (p[5] - p[4]).dot(&normal).abs() > GEOMETRY_TOL {
            return Err("axes 5 and 6 do not meet".into());
        }
        // The meeting point: p5 + t ω5 on axis 6.
        let t = (p[5] - p[4]).cross(&w[5]).dot(&normal) / normal.norm_squared();
        let meet = p[4] + w[4] * t;
        let sign = |x: &Vector3<f64>| x.dot(&a).signum();
        Ok(UrArm {
            w1: w[0],
            p1: p[0],
            a,
            signs: [1.0, sign(&w[2]), sign(&w[3])],
            p2: p[1],
            p3: p[2],
            p4: p[3],
            b: w[4],
            s6: sign(&w[5]),
            w: meet,
            home,
        })
    }

    /// Every solution for the end-effector pose `target`; none when it is out of reach.
    pub fn solve(&self, target: &Pose) -> UrSolutions {
        let rot = |axis: &Vector3<f64>, angle: f64| {
            Rotation3::from_axis_angle(&Unit::new_unchecked(*axis), angle)
        };
        // The change of the end effector's orientation from q = 0, and where W is now.
        let turn = (target.orientation * self.home.orientation.inverse()).to_rotation_matrix();
        let w_t = target.position + turn * (self.w - self.home.position);
        let mut singular = None;
        let mut solutions = Vec::new();

        // Joint 1: a' · (W − p1) = a · (W0 − p1), with a' = R(ω1, θ1) a.
        let c = self.a.dot(&(self.w - self.p1));
        let mut u = w_t - self.p1;
        u -= self.w1 * self.w1.dot(&u);
        let side = self.w1.cross(&self.a);
        let r = u.norm();
        let theta1s: Vec<f64> = if r < SINGULAR_TOL && c.abs() < SINGULAR_TOL {
            // W on axis 1 of an arm without a shoulder offset: any θ1 will do.
            singular = Some(Singularity::Shoulder);
            vec![0.0]
        } else if r < c.abs() - SINGULAR_TOL {
            return UrSolutions {
                solutions,
                singular,
            };
        } else {
            let gamma = side.dot(&u).atan2(self.a.dot(&u));
            let spread = (c / r).clamp(-1.0, 1.0).acos();
            if spread < 1e-9 {
                // W in the plane of axes 1 and 2: shoulder left and right meet.
                singular = Some(Singularity::Shoulder);
            }
            dedup_angles(vec![gamma + spread, gamma - spread])
        };

        let bxa = self.b.cross(&self.a);
        for &t1 in &theta1s {
            // What is left after joint 1: R(a, θ234) R(b, θ5) R(a, s6 θ6).
            let left = rot(&self.w1, t1).inverse() * turn;
            // cos θ5 = a · left a; sin θ5 = ± the part of left a across a (atan2 keeps θ5
            // exact near 0 and π, where acos loses half the digits).
            let la = left * self.a;
            let cos5 = self.a.dot(&la);
            let sin5 = (la - self.a * cos5).norm();
            let t5 = sin5.atan2(cos5);
            for t5 in dedup_angles(vec![t5, -t5]) {
                let s5 = t5.sin();
                let t6 = if s5.abs() < SINGULAR_TOL {
                    singular = Some(Singularity::Wrist);
                    0.0
                } else {
                    // v = leftᵀ a = R(a, −s6θ6) R(b, −θ5) a.
                    let v = left.inverse() * self.a;
                    let phi = (-self.b.dot(&v) / s5).atan2(-bxa.dot(&v) / s5);
                    -self.s6 * phi
                };
                // R(a, θ234) = left R(a, s6θ6)ᵀ R(b, θ5)ᵀ, read off on a vector across a.
                let m = left * rot(&self.a, self.s6 * t6).inverse() * rot(&self.b, t5).inverse();
                let mc = m * bxa;
                let t234 = self.b.dot(&mc).atan2(bxa.dot(&mc));
                // The anchor of axis 4, back in the frame before joint 1.
                let link4 = rot(&self.w1, t1) * rot(&self.a, t234);
                let p4_t = w_t - link4 * (self.w - self.p4);
                let p4_local = rot(&self.w1, t1).inverse() * (p4_t - self.p1) + self.p1;
                let (planar, stretched) = self.planar(&p4_local);
                if stretched {
                    singular = singular.or(Some(Singularity::Elbow));
                }
                for (phi2, phi3) in planar {
                    let phi4 = t234 - phi2 - phi3;
                    let q = [
                        t1,
                        phi2 * self.signs[0],
                        phi3 * self.signs[1],
                        phi4 * self.signs[2],
                        t5,
                        t6,
                    ];
                    solutions.push(q.map(wrap_pi));
                }
            }
        }
        UrSolutions {
            solutions,
            singular,
        }
    }

    /// Turns (φ2, φ3) about `a` of joints 2 and 3 that bring the anchor of axis 4 to `goal`
    /// (all in the frame before joint 1): elbow up and elbow down, and whether the two met
    /// (the elbow singularity: within [`ELBOW_SPREAD`] of stretched or folded, one is returned).
    fn planar(&self, goal: &Vector3<f64>) -> (Vec<(f64, f64)>, bool) {
        let flat = |x: Vector3<f64>| x - self.a * self.a.dot(&x);
        let (u2, u3) = (flat(self.p3 - self.p2), flat(self.p4 - self.p3));
        let d = flat(goal - self.p2);
        let (l2, l3) = (u2.norm(), u3.norm());
        if l2 < GEOMETRY_TOL || l3 < GEOMETRY_TOL {
            return (Vec::new(), false);
        }
        // |u2 + R(a, φ3) u3|² = |d|²  ⇔  u2 · R(a, φ3) u3 = (|d|² − l2² − l3²) / 2.
        let beta = u2.dot(&self.a.cross(&u3)).atan2(u2.dot(&u3));
        let cos = (d.norm_squared() - l2 * l2 - l3 * l3) / (2.0 * l2 * l3);
        if !(-1.0 - 1e-9..=1.0 + 1e-9).contains(&cos) {
            return (Vec::new(), false);
        }
        let spread = cos.clamp(-1.0, 1.0).acos();
        // Near stretched (spread 0) or folded (spread π) the two elbows differ by rounding
        // (acos of 1 − ε is √(2ε), 1e-8 rad): one configuration, the singularity named.
        let stretched = spread < ELBOW_SPREAD || std::f64::consts::PI - spread < ELBOW_SPREAD;
        let spread = match stretched {
            true if spread < 1.0 => 0.0,
            true => std::f64::consts::PI,
            false => spread,
        };
        let solutions = dedup_angles(vec![beta + spread, beta - spread])
            .into_iter()
            .map(|phi3| {
                let r3 = Rotation3::from_axis_angle(&Unit::new_unchecked(self.a), phi3);
                let v = u2 + r3 * u3;
                let phi2 = self.a.dot(&v.cross(&d)).atan2(v.dot(&d));
                (phi2, phi3)
            })
            .collect();
        (solutions, stretched)
    }
}

/// `angles` without near-duplicates (equal within 1e-12 rad, modulo 2π).
fn dedup_angles(angles: Vec<f64>) -> Vec<f64> {
    let mut kept: Vec<f64> = Vec::new();
    for x in angles {
        if !kept.iter().any(|k| wrap_pi(x - k).abs() < 1e-12) {
            kept.push(x);
        }
    }
    kept
}

/// `x` in (−π, π].
fn wrap_pi(x: f64) -> f64 {
    let y = (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if y <= -std::f64::consts::PI {
        y + std::f64::consts::TAU
    } else {
        y
    }
}

/// One solution wrapped into the joint ranges and checked by forward kinematics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CheckedSolution {
    /// Joint angles (rad), inside the ranges.
    pub qpos: Vec<f64>,
    /// Position error of `qpos`'s forward kinematics (m).
    pub error: f64,
    /// Orientation error (rad).
    pub rotation_error: f64,
}

/// Every geometrically distinct solution for `target` inside `kin`'s joint ranges (angles
/// wrapped by whole turns into the ranges, the one nearest 0 where a range holds two; a
/// solution that no turn brings inside is dropped), each checked by `kin`'s forward
/// kinematics, and the singularity met. An error when the chain is not UR-type.
pub fn all_solutions<K: Kinematics + ?Sized>(
    kin: &mut K,
    arm: &UrArm,
    target: &Pose,
) -> (Vec<CheckedSolution>, Option<Singularity>) {
    let found = arm.solve(target);
    let limits = kin.limits().to_vec();
    let mut kept: Vec<CheckedSolution> = Vec::new();
    for q in &found.solutions {
        let Some(qpos) = q
            .iter()
            .zip(&limits)
            .map(|(&x, &(lo, hi))| into_range(x, lo, hi))
            .collect::<Option<Vec<f64>>>()
        else {
            continue;
        };
        if kept.iter().any(|k| {
            k.qpos
                .iter()
                .zip(&qpos)
                .all(|(a, b)| wrap_pi(a - b).abs() < 1e-9)
        }) {
            continue;
        }
        let pose = kin.pose(&qpos);
        kept.push(CheckedSolution {
            error: (pose.position - target.position).norm(),
            rotation_error: super::rotation_error(&target.orientation, &pose.orientation).norm(),
            qpos,
        });
    }
    (kept, found.singular)
}

/// `x` moved by whole turns into [lo, hi], nearest 0 when several turns fit; `None` if none.
fn into_range(x: f64, lo: f64, hi: f64) -> Option<f64> {
    (-3..=3)
        .map(|k| x + k as f64 * std::f64::consts::TAU)
        .filter(|v| (lo..=hi).contains(v))
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
}
