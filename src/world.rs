//! The arm among the world's geometry: which pairs of geoms the controller keeps apart, and
//! each tick the pairs near enough to matter, with their distance, witness points and how
//! the distance changes with the chain's joints.
//!
//! **Which pairs.** The ones MuJoCo itself would collide, by its own rules, read from the
//! model once: contype/conaffinity (either way round), `<exclude>`d body pairs, bodies
//! welded together, a body and its parent (unless the parent is the world or the model turns
//! the filter off), and every `<pair>`. Of those, a pair counts when one geom moves with the
//! chain's joints. It does not when the other geom is the hand's (a body below the chain with
//! joints of its own: fingers touch what they grasp), or when the pair already overlaps in
//! the start pose (the model's own overlap, which no motion can avoid; `-v` lists them).
//!
//! **Each tick.** The arm's geoms are placed by the chain's own forward kinematics at the
//! simulated arm's joint positions ([`ArmKinematics`]), the rest where the simulation has
//! them. A broad phase on bounding spheres drops the pairs farther apart than the margin
//! plus [`DETECTION`] plus the way each geom can cover at its speed before the joints stop
//! ([`Clearance::measure_moving`]);
//! the rest get an exact distance from parry's contact query on the geoms' primitives and
//! convex hulls, the same on both builds (tests compare it with current MuJoCo's
//! `mj_geomDistance`). 2.2's own convex collision (MPR) estimates the distance of cylinders
//! and meshes poorly, centimetres off with normals that jump, so it is not used for this.
//! Ellipsoids are taken as their bounding spheres (a distance on the safe side); height
//! fields are not measured.

use std::cell::OnceCell;

use nalgebra::{DVector, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::{
    Ball, Capsule, ConvexPolyhedron, Cuboid, Cylinder, HalfSpace, SharedShape,
};

use crate::drive::JointDrive;
use crate::kin::ArmKinematics;
use crate::mj::{BodyId, ChainBody, Data, GeomId, GeomShape, Model};

/// How far beyond the margin (m) a pair starts to count. A pair that enters at this distance
/// can still be slowed within the gain's time constant from the speeds the arm moves at.
pub const DETECTION: f64 = 0.05;

/// Distances (m) closer than this count as equal: a link that sits at the margin and that
/// no joint moves, such as a base link turning above the floor, stays at it.
pub const RESOLUTION: f64 = 1e-6;

/// Room (m) for a pair that starts touching, inside the margin ([`kept_apart`]).
pub const INSIDE_SLACK: f64 = 1e-4;

/// The distance (m) a pair that starts `distance` apart, inside `margin`, is kept apart: the
/// larger of half its start distance and its start distance less its shortfall from the
/// margin (a pair just inside the margin is kept nearly at it), less [`INSIDE_SLACK`]. That
/// leaves its distance room to vary as the arm moves, as that of two links' hulls around a
/// joint does, without pinning the joints that barely change it.
pub fn kept_apart(distance: f64, margin: f64) -> f64 {
    (0.5 * distance).max(2.0 * distance - margin) - INSIDE_SLACK
}

/// A pair of geoms near each other at the configuration asked about.
#[derive(Debug, Clone, PartialEq)]
pub struct Proximity {
    /// The arm's geom first, then the other.
    pub geoms: [GeomId; 2],
    /// Distance between them (m), negative when they overlap.
    pub distance: f64,
    /// The distance (m) the loop keeps them apart: the margin, or for a pair that started
    /// inside it, somewhat less than its distance then ([`kept_apart`]).
    pub keep: f64,
    /// Their nearest points (world, m), in the order of `geoms`.
    pub witness: [Vector3<f64>; 2],
    /// How the distance changes with each chain joint (m/rad, m/m): `nᵀ(J₂ − J₁)` at the
    /// witness points, `n` the unit normal from the first geom to the second.
    pub gradient: DVector<f64>,
}

/// Where a geom sits: on a chain body (its index in the chain, and its frame in that body's),
/// or elsewhere (placed where the simulation has it).
#[derive(Debug, Clone, Copy)]
enum Mount {
    Chain(usize, Isometry3<f64>),
    World,
}

/// One geom as the pairs use it.
struct Geom {
    mount: Mount,
    rbound: f64,
    plane: bool,
    /// Its shape for the exact query and the shape's frame in the geom's, made when a pair
    /// first needs it (a mesh's hull costs); `None` for a shape parry does not have.
    shape: OnceCell<Option<(SharedShape, Isometry3<f64>)>>,
}

/// The arm's geometry in a model and the pairs it keeps apart: built once per run.
pub struct Surroundings<'m> {
    model: &'m Model,
    geoms: Vec<Geom>,
    /// Arm geom first.
    pairs: Vec<[GeomId; 2]>,
    /// The geoms off the chain that some pair has and that move (objects, mocap bodies):
    /// placed from the simulation each tick.
    moving: Vec<GeomId>,
    /// Those welded to the world: placed from the simulation once.
    fixed: Vec<GeomId>,
    margin: f64,
}

impl<'m> Surroundings<'m> {
    /// The geometry around the chain `chain` (from [`crate::drive::arm_chain`]) in `model`,
    /// keeping pairs `margin` (m) apart.
    pub fn new(model: &'m Model, chain: &[ChainBody], margin: f64) -> Surroundings<'m> {
        // The chain body each body moves with, if any.
        let chain_index = |b: BodyId| {
            let weld = model.body_weld(b);
            (weld.0 != 0)
                .then(|| chain.iter().position(|c| c.id == weld))
                .flatten()
        };
        let below_chain = |b: BodyId| {
            let mut b = b;
            while b.0 != 0 {
                b = model.body_parent(b);
                if chain_index(b).is_some() {
                    return true;
                }
            }
            false
        };
        let ngeom = model.ngeom();
        let mut geoms = Vec::with_capacity(ngeom);
        let (mut arm, mut hand) = (vec![false; ngeom], vec![false; ngeom]);
        for g in (0..ngeom).map(GeomId) {
            let body = model.geom_body(g);
            let mount = match chain_index(body) {
                Some(i) => {
                    arm[g.0] = true;
                    Mount::Chain(i, frame_in(model, body, chain[i].id, g))
                }
                None => {
                    let weld = model.body_weld(body);
                    hand[g.0] = weld.0 != 0 && below_chain(weld);
                    Mount::World
                }
            };
            geoms.push(Geom {
                mount,
                rbound: model.geom_rbound(g),
                plane: model.geom_is_plane(g),
                shape: OnceCell::new(),
            });
        }
        let pairs = if model.contacts_enabled() {
            collidable_pairs(model, &arm, &hand)
        } else {
            Vec::new()
        };
        let mut others: Vec<GeomId> = pairs.iter().map(|p| p[1]).filter(|g| !arm[g.0]).collect();
        others.sort();
        others.dedup();
        let (fixed, moving) = others
            .into_iter()
            .partition(|&g| model.body_weld(model.geom_body(g)) == BodyId(0));
        Surroundings {
            model,
            geoms,
            pairs,
            moving,
            fixed,
            margin,
        }
    }

    /// The distance (m) the controller keeps pairs apart.
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// The pairs kept apart (the arm's geom first).
    pub fn pairs(&self) -> &[[GeomId; 2]] {
        &self.pairs
    }

    /// A geom's name and its body's, for messages.
    pub fn describe(&self, geom: GeomId) -> (String, String) {
        (
            self.model.geom_name(geom),
            self.model.body_name(self.model.geom_body(geom)),
        )
    }

    /// `geoms` at `distance` at time `t`, named.
    pub fn report(&self, geoms: [GeomId; 2], distance: f64, t: f64) -> PairReport {
        let [a, b] = geoms.map(|g| self.describe(g));
        PairReport {
            geoms: [a.0, b.0],
            bodies: [a.1, b.1],
            distance,
            t,
        }
    }
}

/// The pairs MuJoCo would collide that involve an `arm` geom and no `hand` geom, the arm's
/// first, each once.
fn collidable_pairs(model: &Model, arm: &[bool], hand: &[bool]) -> Vec<[GeomId; 2]> {
    let excluded = model.excluded_body_pairs();
    let explicit = model.explicit_pairs();
    let filter_parent = model.filters_parent();
    let weld = |g: GeomId| model.body_weld(model.geom_body(g));
    let dynamic = |a: GeomId, b: GeomId| {
        let (ba, bb) = (model.geom_body(a), model.geom_body(b));
        let (wa, wb) = (weld(a), weld(b));
        if wa == wb {
            return false;
        }
        let parent = |w: BodyId| model.body_weld(model.body_parent(w));
        if filter_parent && wa.0 != 0 && wb.0 != 0 && (wa == parent(wb) || wb == parent(wa)) {
            return false;
        }
        if excluded.contains(&[ba, bb]) || excluded.contains(&[bb, ba]) {
            return false;
        }
        let ((ta, aa), (tb, ab)) = (model.geom_collision_bits(a), model.geom_collision_bits(b));
        ta & ab != 0 || tb & aa != 0
    };
    let mut pairs = Vec::new();
    let ngeom = model.ngeom();
    for a in (0..ngeom).map(GeomId).filter(|a| arm[a.0]) {
        for b in (0..ngeom).map(GeomId) {
            if a == b || hand[b.0] || (arm[b.0] && b < a) {
                continue;
            }
            let named = explicit.contains(&[a, b]) || explicit.contains(&[b, a]);
            if named || dynamic(a, b) {
                pairs.push([a, b]);
            }
        }
    }
    pairs
}

/// Geom `g`'s frame in the frame of `chain_body`, which its body `body` is welded to.
fn frame_in(model: &Model, body: BodyId, chain_body: BodyId, g: GeomId) -> Isometry3<f64> {
    let (p, q) = model.geom_frame(g);
    let mut frame = Isometry3::from_parts(Translation3::from(p), q);
    let mut b = body;
    while b != chain_body && b.0 != 0 {
        let (p, q) = model.body_frame(b);
        frame = Isometry3::from_parts(Translation3::from(p), q) * frame;
        b = model.body_parent(b);
    }
    frame
}

/// Each tick's pairs near the arm.
pub struct Clearance<'w> {
    world: &'w Surroundings<'w>,
    kin: ArmKinematics,
    /// Per chain joint: its `qpos` address.
    joints: Vec<usize>,
    /// The arm's geoms' world poses at the configuration measured, by geom (others unset).
    poses: Vec<Isometry3<f64>>,
    near: Vec<Proximity>,
    /// Per pair of the world's: the distance kept ([`Proximity::keep`]), or `None` for a pair
    /// that overlaps in the start pose, left alone.
    keep: Vec<Option<f64>>,
    /// The pairs apart but inside the margin in the start pose, with their distance then.
    inside: Vec<([GeomId; 2], f64)>,
    /// Whether the geoms welded to the world have their poses.
    fixed_placed: bool,
    /// Per geom: how far (m) beyond the margin plus [`DETECTION`] a pair with it counts
    /// this tick, for the speed it moves at ([`Clearance::measure_moving`]); 0 for a
    /// configuration without motion.
    lookahead: Vec<f64>,
}

impl<'w> Clearance<'w> {
    /// Measures `world` for the arm `kin` describes, whose joints `drives` drive.
    pub fn new(
        world: &'w Surroundings<'w>,
        kin: &ArmKinematics,
        drives: &[JointDrive],
    ) -> Clearance<'w> {
        Clearance {
            world,
            kin: kin.clone(),
            joints: drives.iter().map(|d| d.qpos_adr).collect(),
            poses: vec![Isometry3::identity(); world.geoms.len()],
            near: Vec::new(),
            keep: vec![Some(world.margin); world.pairs.len()],
            inside: Vec::new(),
            fixed_placed: false,
            lookahead: vec![0.0; world.geoms.len()],
        }
    }

    /// The world this measures.
    pub fn world(&self) -> &'w Surroundings<'w> {
        self.world
    }

    /// Notes the pairs that overlap with the world as `state` has it and the chain at `q`:
    /// the start pose's own overlaps, left alone from then on, and the pairs inside the
    /// margin, kept somewhat less than their start distance apart ([`kept_apart`]). Returns
    /// the overlaps, with their distances.
    pub fn ignore_overlaps(&mut self, state: &Data<'_>, q: &[f64]) -> Vec<([GeomId; 2], f64)> {
        let margin = self.world.margin;
        self.keep.fill(Some(margin));
        let inside: Vec<([GeomId; 2], f64)> = self
            .measure(state, q)
            .iter()
            .filter(|p| p.distance < margin)
            .map(|p| (p.geoms, p.distance))
            .collect();
        for &(geoms, distance) in &inside {
            if let Some(i) = self.world.pairs.iter().position(|&p| p == geoms) {
                self.keep[i] = (distance >= 0.0).then_some(kept_apart(distance, margin));
            }
        }
        self.near.clear();
        let (overlaps, apart) = inside.into_iter().partition(|p| p.1 < 0.0);
        self.inside = apart;
        overlaps
    }

    /// The pairs [`Clearance::ignore_overlaps`] found apart but inside the margin, with their
    /// distance then; each is kept [`kept_apart`].
    pub(crate) fn started_inside(&self) -> &[([GeomId; 2], f64)] {
        &self.inside
    }

    /// The closest pair at `q` (as [`Clearance::measure`] has them) nearer than the loop
    /// keeps it ([`Proximity::keep`], less [`RESOLUTION`]), with its distance: a configuration with such a pair
    /// cannot be tracked, since the loop holds the arm back short of it.
    pub fn too_close(&mut self, state: &Data<'_>, q: &[f64]) -> Option<([GeomId; 2], f64)> {
        self.measure(state, q)
            .iter()
            .find(|p| p.distance < p.keep - RESOLUTION)
            .map(|p| (p.geoms, p.distance))
    }

    /// The pairs the last [`Clearance::measure`] found, closest first.
    pub fn near(&self) -> &[Proximity] {
        &self.near
    }

    /// The pairs within the margin plus [`DETECTION`] with the world as `state` has it (the
    /// geoms off the chain: objects, mocap bodies, the static scene, as its last kinematics
    /// left them; the static scene's from the first call, since it does not move) and the chain's joints at `q` (chain order), closest first.
    pub fn measure(&mut self, state: &Data<'_>, q: &[f64]) -> &[Proximity] {
        self.lookahead.fill(0.0);
        self.measure_with_lookahead(state, q)
    }

    /// [`Clearance::measure`] for the arm at `q` moving at `qvel` (chain order): a pair
    /// also counts while it is nearer than the way its geoms can cover within `horizon`
    /// (s) at their speed (each geom's speed bounded by its centre's and its bounding
    /// sphere turning), so that a fast arm sees what it must brake for in time.
    pub fn measure_moving(
        &mut self,
        state: &Data<'_>,
        q: &[f64],
        qvel: &[f64],
        horizon: f64,
    ) -> &[Proximity] {
        debug_assert_eq!(qvel.len(), self.joints.len());
        if self.world.pairs.is_empty() {
            self.near.clear();
            return &self.near;
        }
        self.kin.pose(q);
        for (g, geom) in self.world.geoms.iter().enumerate() {
            self.lookahead[g] = match geom.mount {
                Mount::Chain(i, local) => {
                    let f = self.kin.frames()[i];
                    let centre = f.position + f.orientation * local.translation.vector;
                    let (mut linear, mut turning) = (Vector3::zeros(), 0.0);
                    for &k in self.kin.moved_by(i) {
                        linear += self.kin.point_column(k, &centre) * qvel[k];
                        turning += qvel[k].abs();
                    }
                    (linear.norm() + turning * geom.rbound) * horizon
                }
                Mount::World => 0.0,
            };
        }
        self.measure_with_lookahead(state, q)
    }

    /// [`Clearance::measure`] with this tick's per-geom lookahead.
    fn measure_with_lookahead(&mut self, state: &Data<'_>, q: &[f64]) -> &[Proximity] {
        let world = self.world;
        self.near.clear();
        if world.pairs.is_empty() {
            return &self.near;
        }
        debug_assert_eq!(q.len(), self.joints.len());
        self.kin.pose(q);
        let frames = self.kin.frames();
        for (g, geom) in world.geoms.iter().enumerate() {
            if let Mount::Chain(i, local) = geom.mount {
                let f = frames[i];
                self.poses[g] =
                    Isometry3::from_parts(Translation3::from(f.position), f.orientation) * local;
            }
        }
        if !self.fixed_placed {
            for &g in &world.fixed {
                let (p, r) = state.geom_pose(g);
                self.poses[g.0] = isometry(&p, &r);
            }
            self.fixed_placed = true;
        }
        for &g in &world.moving {
            let (p, r) = state.geom_pose(g);
            self.poses[g.0] = isometry(&p, &r);
        }
        for (&pair, &keep) in world.pairs.iter().zip(&self.keep) {
            let Some(keep) = keep else {
                continue;
            };
            let [a, b] = pair;
            let reach = world.margin + DETECTION + self.lookahead[a.0] + self.lookahead[b.0];
            let (pose_a, pose_b) = (self.poses[a.0], self.poses[b.0]);
            if !near_enough(
                &world.geoms[a.0],
                &pose_a,
                &world.geoms[b.0],
                &pose_b,
                reach,
            ) {
                continue;
            }
            let Some((distance, witness, normal)) = exact(world, pair, &pose_a, &pose_b, reach)
            else {
                continue;
            };
            let gradient = self.gradient(pair, &witness, &normal);
            self.near.push(Proximity {
                geoms: pair,
                distance,
                keep,
                witness,
                gradient,
            });
        }
        self.near.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        &self.near
    }

    /// `nᵀ(J₂ − J₁)` for the pair's witness points, each moved by the chain joints that move
    /// its geom (none for a geom off the chain).
    fn gradient(
        &self,
        pair: [GeomId; 2],
        witness: &[Vector3<f64>; 2],
        n: &Vector3<f64>,
    ) -> DVector<f64> {
        let mut g = DVector::zeros(self.joints.len());
        for (side, sign) in [(0, -1.0), (1, 1.0)] {
            if let Mount::Chain(i, _) = self.world.geoms[pair[side].0].mount {
                for &k in self.kin.moved_by(i) {
                    g[k] += sign * n.dot(&self.kin.point_column(k, &witness[side]));
                }
            }
        }
        g
    }
}

/// The broad phase: whether two geoms' bounding spheres (a plane's half-space) come within
/// `reach`.
fn near_enough(a: &Geom, pa: &Isometry3<f64>, b: &Geom, pb: &Isometry3<f64>, reach: f64) -> bool {
    let gap = match (a.plane, b.plane) {
        (false, false) => {
            (pa.translation.vector - pb.translation.vector).norm() - a.rbound - b.rbound
        }
        (true, false) => above_plane(pa, &pb.translation.vector) - b.rbound,
        (false, true) => above_plane(pb, &pa.translation.vector) - a.rbound,
        (true, true) => f64::INFINITY,
    };
    gap < reach
}

/// How far `point` is above the plane with frame `plane` (its normal is the frame's z).
fn above_plane(plane: &Isometry3<f64>, point: &Vector3<f64>) -> f64 {
    let normal = plane.rotation * Vector3::z();
    normal.dot(&(point - plane.translation.vector))
}

/// The exact distance of `pair` at these poses, their nearest points and the unit normal
/// from the first toward the second; `None` when farther apart than `reach` or when parry
/// has no query for the pair.
fn exact(
    world: &Surroundings<'_>,
    pair: [GeomId; 2],
    pa: &Isometry3<f64>,
    pb: &Isometry3<f64>,
    reach: f64,
) -> Option<(f64, [Vector3<f64>; 2], Vector3<f64>)> {
    let shape = |g: GeomId| {
        world.geoms[g.0]
            .shape
            .get_or_init(|| exact_shape(&world.model.geom_shape(g), world.geoms[g.0].rbound))
            .as_ref()
    };
    let (s1, l1) = shape(pair[0])?;
    let (s2, l2) = shape(pair[1])?;
    let (p1, p2) = (pa * l1, pb * l2);
    if world.geoms[pair[1].0].plane {
        // parry 0.22 answers a shape against a half-space wrongly in that order (centimetres
        // off, the plane's point mirrored); the half-space first is right, so ask that way.
        let c = parry3d_f64::query::contact(&p2, s2.as_ref(), &p1, s1.as_ref(), reach).ok()??;
        return Some((
            c.dist,
            [c.point2.coords, c.point1.coords],
            c.normal2.into_inner(),
        ));
    }
    let c = parry3d_f64::query::contact(&p1, s1.as_ref(), &p2, s2.as_ref(), reach).ok()??;
    Some((
        c.dist,
        [c.point1.coords, c.point2.coords],
        c.normal1.into_inner(),
    ))
}

/// A geom's shape for parry's queries, with its frame in the geom's: parry's cylinders run
/// along y, MuJoCo's along z. An ellipsoid becomes its bounding sphere (`rbound`); `None` for
/// a height field or a mesh without a hull.
fn exact_shape(shape: &GeomShape, rbound: f64) -> Option<(SharedShape, Isometry3<f64>)> {
    let same = Isometry3::identity();
    Some(match shape {
        GeomShape::Plane => (SharedShape::new(HalfSpace::new(Vector3::z_axis())), same),
        GeomShape::Sphere(r) => (SharedShape::new(Ball::new(*r)), same),
        GeomShape::Capsule {
            radius,
            half_length,
        } => (
            SharedShape::new(Capsule::new_z(*half_length, *radius)),
            same,
        ),
        GeomShape::Cylinder {
            radius,
            half_length,
        } => (
            SharedShape::new(Cylinder::new(*half_length, *radius)),
            Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2),
        ),
        GeomShape::Box(half) => (SharedShape::new(Cuboid::new(*half)), same),
        GeomShape::Mesh(vertices) => {
            let points: Vec<_> = vertices.iter().map(|v| (*v).into()).collect();
            (
                SharedShape::new(ConvexPolyhedron::from_convex_hull(&points)?),
                same,
            )
        }
        GeomShape::Ellipsoid => (SharedShape::new(Ball::new(rbound)), same),
        GeomShape::Other => return None,
    })
}

/// The rigid motion of a frame at `p` with orientation `r`.
fn isometry(p: &Vector3<f64>, r: &Matrix3<f64>) -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Isometry3::from_parts(Translation3::from(*p), rotation)
}

/// A pair of geoms as summary.json names it: geoms, their bodies, their distance (m) and when
/// (s of simulated time).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairReport {
    /// The arm's geom, then the other.
    pub geoms: [String; 2],
    /// Their bodies.
    pub bodies: [String; 2],
    /// Their distance (m); negative for an overlap.
    pub distance: f64,
    /// When (s).
    pub t: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pair_inside_the_margin_is_kept_nearly_at_its_start_distance_and_never_further() {
        let margin = 0.005;
        // Just inside the margin: nearly the margin; deep inside: half; touching: the slack.
        assert!((kept_apart(0.00499, margin) - 0.00488).abs() < 1e-12);
        assert!((kept_apart(0.001, margin) - 0.0004).abs() < 1e-12);
        assert!((kept_apart(0.0, margin) + INSIDE_SLACK).abs() < 1e-15);
        for i in 0..=500 {
            let d = margin * i as f64 / 500.0;
            let kept = kept_apart(d, margin);
            assert!(kept < d && kept >= 0.5 * d - INSIDE_SLACK, "{d}: {kept}");
        }
    }
}
