//! Geoms and MuJoCo's own collision detection: each geom's shape, frame and collision bits,
//! the model's `<exclude>` and `<pair>` lists, and the contacts `mj_collision` finds, with
//! their distances and witness points. On current MuJoCo, [`Data::geom_distance`]
//! (`mj_geomDistance`) measures one pair.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use super::ffi;
use super::model::{BodyId, Model};
use super::Data;

/// A geom's id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GeomId(pub usize);

/// One contact `mj_collision` found: a pair of geoms within their margin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The two geoms, in MuJoCo's order.
    pub geoms: [GeomId; 2],
    /// Distance between the nearest points (m); negative when they overlap.
    pub distance: f64,
    /// The nearest point of each geom (world, m): the contact point less and plus half the
    /// distance along the normal.
    pub witness: [Vector3<f64>; 2],
    /// Unit normal, from the first geom toward the second.
    pub normal: Vector3<f64>,
}

/// A geom's shape in its own frame, as MuJoCo sizes it.
#[derive(Debug, Clone, PartialEq)]
pub enum GeomShape {
    /// An infinite plane through the origin, normal +z (MuJoCo collides planes as infinite).
    Plane,
    /// A sphere of this radius (m).
    Sphere(f64),
    /// A capsule along z: radius and half the length of its segment (m).
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Half-length of the axis segment (m).
        half_length: f64,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half-height (m).
        half_length: f64,
    },
    /// A box of these half-sizes (m).
    Box(Vector3<f64>),
    /// A mesh, by its vertices in the geom's frame (MuJoCo collides its convex hull).
    Mesh(Vec<Vector3<f64>>),
    /// An ellipsoid (its semi-axes are not needed here).
    Ellipsoid,
    /// A height field or other shape.
    Other,
}

impl Model {
    /// Number of geoms.
    pub fn ngeom(&self) -> usize {
        self.raw().ngeom as usize
    }

    /// The body a geom is attached to.
    pub fn geom_body(&self, geom: GeomId) -> BodyId {
        let m = self.raw();
        assert!(geom.0 < m.ngeom as usize, "geom id from another model");
        // SAFETY: geom_bodyid has ngeom entries.
        BodyId(unsafe { *m.geom_bodyid.add(geom.0) } as usize)
    }

    /// Sets every geom's collision margin (m): `mj_collision` then reports each pair it
    /// collides whose distance is below the larger of the two geoms' margins. For checking
    /// clearances with MuJoCo's own collision; a run's model keeps its own margins.
    pub fn set_geom_margins(&mut self, margin: f64) {
        let n = self.ngeom();
        // SAFETY: &mut self guarantees no Data is reading the model; geom_margin has ngeom
        // entries.
        unsafe {
            let m = self.ptr_mut().as_mut();
            std::slice::from_raw_parts_mut(m.geom_margin, n).fill(margin);
        }
    }

    /// A geom's name, or `#id` when it has none.
    pub fn geom_name(&self, geom: GeomId) -> String {
        assert!(geom.0 < self.ngeom(), "geom id from another model");
        self.id2name(ffi::mjOBJ_GEOM, geom.0)
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| format!("#{}", geom.0))
    }

    /// The body a body moves with: itself when it has joints (or is mocap), else the nearest
    /// ancestor that does, or the world (id 0) for a body welded to it.
    pub fn body_weld(&self, body: BodyId) -> BodyId {
        let m = self.raw();
        assert!(body.0 < m.nbody as usize, "body id from another model");
        // SAFETY: body_weldid has nbody entries.
        BodyId(unsafe { *m.body_weldid.add(body.0) } as usize)
    }

    /// A body's parent (the world is its own parent).
    pub(crate) fn body_parent(&self, body: BodyId) -> BodyId {
        let m = self.raw();
        assert!(body.0 < m.nbody as usize, "body id from another model");
        // SAFETY: body_parentid has nbody entries.
        BodyId(unsafe { *m.body_parentid.add(body.0) } as usize)
    }

    /// Whether a geom is a plane (unbounded: no bounding sphere).
    pub(crate) fn geom_is_plane(&self, geom: GeomId) -> bool {
        let m = self.raw();
        assert!(geom.0 < m.ngeom as usize, "geom id from another model");
        // SAFETY: geom_type has ngeom entries.
        unsafe { *m.geom_type.add(geom.0) as u32 == ffi::mjGEOM_PLANE }
    }

    /// A geom's shape.
    pub fn geom_shape(&self, geom: GeomId) -> GeomShape {
        let m = self.raw();
        let n = m.ngeom as usize;
        assert!(geom.0 < n, "geom id from another model");
        // SAFETY: geom_type and geom_dataid have ngeom entries, geom_size 3 per geom.
        let (kind, size, data) = unsafe {
            (
                *m.geom_type.add(geom.0) as u32,
                std::slice::from_raw_parts(m.geom_size.add(3 * geom.0), 3),
                *m.geom_dataid.add(geom.0),
            )
        };
        match kind {
            ffi::mjGEOM_PLANE => GeomShape::Plane,
            ffi::mjGEOM_SPHERE => GeomShape::Sphere(size[0]),
            ffi::mjGEOM_CAPSULE => GeomShape::Capsule {
                radius: size[0],
                half_length: size[1],
            },
            ffi::mjGEOM_CYLINDER => GeomShape::Cylinder {
                radius: size[0],
                half_length: size[1],
            },
            ffi::mjGEOM_ELLIPSOID => GeomShape::Ellipsoid,
            ffi::mjGEOM_BOX => GeomShape::Box(Vector3::new(size[0], size[1], size[2])),
            ffi::mjGEOM_MESH if data >= 0 && (data as usize) < m.nmesh as usize => {
                let mesh = data as usize;
                // SAFETY: mesh < nmesh; its vertices sit at mesh_vertadr, 3 floats each, and
                // mesh_vert holds nmeshvert of them.
                let vertices = unsafe {
                    let adr = *m.mesh_vertadr.add(mesh) as usize;
                    let num = *m.mesh_vertnum.add(mesh) as usize;
                    std::slice::from_raw_parts(m.mesh_vert.add(3 * adr), 3 * num)
                };
                GeomShape::Mesh(
                    vertices
                        .chunks_exact(3)
                        .map(|v| Vector3::new(v[0].into(), v[1].into(), v[2].into()))
                        .collect(),
                )
            }
            _ => GeomShape::Other,
        }
    }

    /// Whether the model's options leave contacts on (no `<flag contact="disable"/>`).
    pub(crate) fn contacts_enabled(&self) -> bool {
        self.raw().opt.disableflags & ffi::mjDSBL_CONTACT as i32 == 0
    }

    /// Whether MuJoCo leaves out contacts between a body and its parent (the default; not
    /// when the parent is the world).
    pub(crate) fn filters_parent(&self) -> bool {
        self.raw().opt.disableflags & ffi::mjDSBL_FILTERPARENT as i32 == 0
    }

    /// A geom's `contype` and `conaffinity` bits.
    pub(crate) fn geom_collision_bits(&self, geom: GeomId) -> (i32, i32) {
        let m = self.raw();
        assert!(geom.0 < m.ngeom as usize, "geom id from another model");
        // SAFETY: both arrays have ngeom entries.
        unsafe { (*m.geom_contype.add(geom.0), *m.geom_conaffinity.add(geom.0)) }
    }

    /// The radius of a geom's bounding sphere about its frame's origin (m); 0 for a plane,
    /// which is unbounded.
    pub(crate) fn geom_rbound(&self, geom: GeomId) -> f64 {
        let m = self.raw();
        assert!(geom.0 < m.ngeom as usize, "geom id from another model");
        // SAFETY: geom_rbound has ngeom entries.
        unsafe { *m.geom_rbound.add(geom.0) }
    }

    /// A geom's frame in its body's frame: position (m) and orientation.
    pub(crate) fn geom_frame(&self, geom: GeomId) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let m = self.raw();
        assert!(geom.0 < m.ngeom as usize, "geom id from another model");
        // SAFETY: geom_pos holds 3 values per geom and geom_quat 4; geom < ngeom.
        unsafe { frame_at(m.geom_pos, m.geom_quat, geom.0) }
    }

    /// A body's frame in its parent's frame: position (m) and orientation.
    pub(crate) fn body_frame(&self, body: BodyId) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let m = self.raw();
        assert!(body.0 < m.nbody as usize, "body id from another model");
        // SAFETY: body_pos holds 3 values per body and body_quat 4; body < nbody.
        unsafe { frame_at(m.body_pos, m.body_quat, body.0) }
    }

    /// The body pairs `<exclude>` leaves out.
    pub(crate) fn excluded_body_pairs(&self) -> Vec<[BodyId; 2]> {
        let m = self.raw();
        let n = m.nexclude as usize;
        // SAFETY: exclude_signature has nexclude entries.
        let signatures = unsafe { std::slice::from_raw_parts(m.exclude_signature, n) };
        signatures
            .iter()
            .map(|&s| super::compat::signature_bodies(s).map(BodyId))
            .collect()
    }

    /// The geom pairs `<pair>` names: collided whatever their bits say.
    pub(crate) fn explicit_pairs(&self) -> Vec<[GeomId; 2]> {
        let m = self.raw();
        let n = m.npair as usize;
        // SAFETY: pair_geom1 and pair_geom2 have npair entries.
        let (a, b) = unsafe {
            (
                std::slice::from_raw_parts(m.pair_geom1, n),
                std::slice::from_raw_parts(m.pair_geom2, n),
            )
        };
        a.iter()
            .zip(b)
            .map(|(&a, &b)| [GeomId(a.max(0) as usize), GeomId(b.max(0) as usize)])
            .collect()
    }
}

/// Entry `i` of a model's position (3 per entry) and quaternion (4, w first) arrays.
///
/// # Safety
/// Both arrays must hold more than `i` entries.
unsafe fn frame_at(
    pos: *const f64,
    quat: *const f64,
    i: usize,
) -> (Vector3<f64>, UnitQuaternion<f64>) {
    // SAFETY: the caller guarantees entry i exists in both.
    let (p, q) = unsafe {
        (
            std::slice::from_raw_parts(pos.add(3 * i), 3),
            std::slice::from_raw_parts(quat.add(4 * i), 4),
        )
    };
    (
        Vector3::new(p[0], p[1], p[2]),
        UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3])),
    )
}

impl Data<'_> {
    /// A geom's world position (m) and orientation, as the last kinematics left them.
    pub fn geom_pose(&self, geom: GeomId) -> (Vector3<f64>, Matrix3<f64>) {
        let n = self.model().ngeom();
        assert!(geom.0 < n, "geom id from another model");
        let raw = self.raw();
        // SAFETY: geom_xpos holds 3 values per geom, geom_xmat 9 (row-major).
        let (p, r) = unsafe {
            (
                std::slice::from_raw_parts(raw.geom_xpos.add(3 * geom.0), 3),
                std::slice::from_raw_parts(raw.geom_xmat.add(9 * geom.0), 9),
            )
        };
        (Vector3::new(p[0], p[1], p[2]), Matrix3::from_row_slice(r))
    }

    /// Kinematics of the current positions, then MuJoCo's collision detection (broad and
    /// narrow phase): afterwards [`Data::contacts`] lists every pair within its margin.
    pub fn collide(&mut self) {
        self.kinematics();
        // SAFETY: model and data belong together; mj_kinematics has run.
        unsafe { ffi::mj_collision(self.model().as_ptr(), self.as_mut_ptr()) }
    }

    /// The contacts of the last collision detection ([`Data::collide`], [`Data::forward`] or
    /// a step).
    pub fn contacts(&self) -> impl Iterator<Item = Contact> + '_ {
        let raw = self.raw();
        let n = raw.ncon.max(0) as usize;
        // SAFETY: contact holds at least ncon entries after collision detection.
        let contacts = unsafe { std::slice::from_raw_parts(raw.contact, n) };
        contacts.iter().map(|c| {
            let normal = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
            let pos = Vector3::new(c.pos[0], c.pos[1], c.pos[2]);
            let half = normal * (0.5 * c.dist);
            Contact {
                geoms: [
                    GeomId(c.geom1.max(0) as usize),
                    GeomId(c.geom2.max(0) as usize),
                ],
                distance: c.dist,
                witness: [pos - half, pos + half],
                normal,
            }
        })
    }

    /// `mj_geomDistance`: the smallest signed distance between two geoms (m), up to
    /// `distmax`, and the segment from the first's nearest point to the second's. Needs
    /// current kinematics. `None` on 2.2, which has no such call.
    pub fn geom_distance(
        &mut self,
        geoms: [GeomId; 2],
        distmax: f64,
    ) -> Option<(f64, [Vector3<f64>; 2])> {
        let n = self.model().ngeom();
        assert!(
            geoms[0].0 < n && geoms[1].0 < n,
            "geom id from another model"
        );
        #[cfg(mujoco3)]
        {
            let mut fromto = [0.0f64; 6];
            // SAFETY: geom ids checked; fromto holds 6 values.
            let d = unsafe {
                ffi::mj_geomDistance(
                    self.model().as_ptr(),
                    self.as_mut_ptr(),
                    geoms[0].0 as i32,
                    geoms[1].0 as i32,
                    distmax,
                    fromto.as_mut_ptr(),
                )
            };
            Some((
                d,
                [
                    Vector3::new(fromto[0], fromto[1], fromto[2]),
                    Vector3::new(fromto[3], fromto[4], fromto[5]),
                ],
            ))
        }
        #[cfg(not(mujoco3))]
        {
            let _ = distmax;
            None
        }
    }
}
