//! The object's collision model: convex pieces for dynamic drops, and mass properties taken from
//! the real mesh (not from the union of pieces, which over-fills concave parts).

use crate::guard::catch_quietly;

use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::parry::shape::SharedShape;
use rapier3d::parry::transformation::try_convex_hull;
use rapier3d::parry::transformation::vhacd::{VHACDParameters, VHACD};
use rapier3d::parry::transformation::voxelization::FillMode;

use crate::error::{invalid_mesh, invalid_param, EngineError, Result};
use crate::math::{from_sim, mat_to_sim, to_sim, Mat3, Vec3};

/// A triangle mesh as plain data: vertices in metres, triangles as vertex indices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMeshData {
    /// Vertex positions, metres.
    pub vertices: Vec<Vec3>,
    /// Triangles, counter-clockwise seen from outside for closed meshes.
    pub faces: Vec<[u32; 3]>,
}

impl TriMeshData {
    /// Checks that the mesh is non-empty, finite and that every index is in range.
    pub fn validate(&self, what: &str) -> Result<()> {
        if self.vertices.is_empty() || self.faces.is_empty() {
            return Err(invalid_mesh(format!(
                "{what} has no vertices or no triangles"
            )));
        }
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(invalid_mesh(format!("{what}: vertex {i} is not finite")));
        }
        let n = self.vertices.len() as u32;
        if let Some(f) = self.faces.iter().find(|f| f.iter().any(|&i| i >= n)) {
            return Err(invalid_mesh(format!(
                "{what}: face {f:?} indexes past the {n} vertices"
            )));
        }
        Ok(())
    }

    /// Axis-aligned bounds `(min, max)` of the vertices.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds_of(self.vertices.iter().copied())
    }
}

/// Axis-aligned bounds `(min, max)` of a set of points (infinite for an empty set).
pub fn bounds_of(points: impl IntoIterator<Item = Vec3>) -> (Vec3, Vec3) {
    points.into_iter().fold(
        (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), v| (lo.min(v), hi.max(v)),
    )
}

/// Mass, centre of mass and inertia (about the centre of mass) of a rigid body, in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProps {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, metres, body frame.
    pub center_of_mass: Vec3,
    /// Inertia tensor about the centre of mass, kg·m², body axes.
    pub inertia: Mat3,
}

impl MassProps {
    /// Checks that mass and inertia are physical: positive mass, symmetric positive-definite
    /// inertia satisfying the triangle inequality of principal moments.
    pub fn validate(&self) -> Result<()> {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(invalid_param(format!(
                "mass must be positive and finite, got {}",
                self.mass
            )));
        }
        if !self.center_of_mass.is_finite() {
            return Err(invalid_param("centre of mass is not finite"));
        }
        let m = self.inertia;
        if !m.is_finite() {
            return Err(invalid_param("inertia is not finite"));
        }
        let asym = (m - m.transpose())
            .abs()
            .to_cols_array()
            .iter()
            .cloned()
            .fold(0.0, f64::max);
        let scale = m.abs().to_cols_array().iter().cloned().fold(0.0, f64::max);
        if asym > 1e-6 * scale.max(1e-12) {
            return Err(invalid_param("inertia tensor is not symmetric"));
        }
        // nalgebra (rapier's own) in f64: the principal moments of a thin rod differ by 1e-6.
        let r = crate::pose::mat_to_rows(&m);
        let p = rapier3d::na::Matrix3::from_fn(|i, j| r[i][j]).symmetric_eigenvalues();
        let p = Vec3::new(p[0], p[1], p[2]);
        let tol = 1e-9 * scale.max(1e-12);
        if p.min_element() <= 0.0 {
            return Err(invalid_param("inertia tensor is not positive definite"));
        }
        if p.x + p.y + tol < p.z || p.y + p.z + tol < p.x || p.z + p.x + tol < p.y {
            return Err(invalid_param(
                "principal moments violate the triangle inequality",
            ));
        }
        Ok(())
    }

    /// Exact mass properties of a closed, outward-oriented triangle mesh at `density` (kg/m³),
    /// by signed-volume integrals over the tetrahedra that the triangles span with the origin
    /// (in f64). Open or inward-wound meshes are rejected; the Python intake fills those by
    /// voxels instead.
    pub fn from_closed_mesh(mesh: &TriMeshData, density: f64) -> Result<MassProps> {
        mesh.validate("mesh")?;
        if !(density.is_finite() && density > 0.0) {
            return Err(invalid_param(format!(
                "density must be positive, got {density}"
            )));
        }
        let mut volume = 0.0;
        let mut first = Vec3::ZERO;
        // ∫ x xᵀ dV over the tetrahedron (0, a, b, c) = V/20 · (Σ vᵢvᵢᵀ + (Σ vᵢ)(Σ vᵢ)ᵀ).
        let mut second = Mat3::ZERO;
        let outer = |u: Vec3, v: Vec3| Mat3::from_cols(u * v.x, u * v.y, u * v.z);
        for f in &mesh.faces {
            let [a, b, c] = f.map(|i| mesh.vertices[i as usize]);
            let v = a.dot(b.cross(c)) / 6.0;
            let s = a + b + c;
            volume += v;
            first += s * (v / 4.0);
            second += (outer(a, a) + outer(b, b) + outer(c, c) + outer(s, s)) * (v / 20.0);
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN volume is refused too
        if !(volume > 0.0) {
            return Err(invalid_mesh(format!(
                "signed volume is {volume:.3e} m³: the mesh is open or its triangles face inwards"
            )));
        }
        let mass = density * volume;
        let com = first / volume;
        let about_com = second * density - outer(com, com) * mass;
        let trace = about_com.col(0).x + about_com.col(1).y + about_com.col(2).z;
        let props = MassProps {
            mass,
            center_of_mass: com,
            inertia: Mat3::from_diagonal(Vec3::splat(trace)) - about_com,
        };
        props.validate().map_err(|e| {
            invalid_mesh(format!("mesh is not closed or not outward-oriented ({e})"))
        })?;
        Ok(props)
    }

    /// The f32 mass properties the simulation uses.
    pub(crate) fn to_sim(self) -> MassProperties {
        MassProperties::with_inertia_matrix(
            to_sim(self.center_of_mass),
            self.mass as f32,
            mat_to_sim(self.inertia),
        )
    }
}

/// Parameters of parry's V-HACD convex decomposition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecompositionParams {
    /// Voxel resolution along the longest axis.
    pub resolution: u32,
    /// Largest concavity tolerated in a piece, as a fraction of the object's size.
    pub concavity: f64,
    /// Upper bound on the number of convex pieces.
    pub max_hulls: u32,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        // Resolution 64 keeps chair legs (a few cm on a 1 m chair) as separate pieces while
        // decomposing a reference chair in well under a second in release builds.
        DecompositionParams {
            resolution: 64,
            concavity: 0.01,
            max_hulls: 64,
        }
    }
}

/// Approximate convex decomposition of a mesh by parry's V-HACD; each piece is the exact convex
/// hull of the mesh vertices that fall inside it. Panics inside V-HACD become errors.
pub fn decompose(mesh: &TriMeshData, params: &DecompositionParams) -> Result<Vec<TriMeshData>> {
    mesh.validate("mesh")?;
    if params.resolution < 8 || params.resolution > 512 {
        return Err(invalid_param(format!(
            "resolution must be in [8, 512], got {}",
            params.resolution
        )));
    }
    if !(params.concavity > 0.0 && params.concavity < 1.0) {
        return Err(invalid_param(format!(
            "concavity must be in (0, 1), got {}",
            params.concavity
        )));
    }
    if params.max_hulls == 0 {
        return Err(invalid_param("max_hulls must be at least 1"));
    }
    let vparams = VHACDParameters {
        resolution: params.resolution,
        concavity: params.concavity as f32,
        max_convex_hulls: params.max_hulls,
        // Flood fill keeps closed meshes solid. On open meshes (scans, the reference chairs) it
        // leaks and leaves surface voxels; the exact hulls below still give every part volume.
        fill_mode: FillMode::FloodFill {
            detect_cavities: false,
        },
        ..VHACDParameters::default()
    };
    // V-HACD's clipping-plane search can hit a degenerate hull and panic (parry issue #223,
    // seen on a rotated reference chair); a slightly different voxel grid avoids the degenerate
    // configuration, so retry at neighbouring resolutions before giving up.
    let retries = [0i64, 8, -8, 16, -16];
    let points: Vec<_> = mesh.vertices.iter().map(|v| to_sim(*v)).collect();
    let vhacd = retries
        .iter()
        .map(|&dr| (params.resolution as i64 + dr).clamp(8, 512) as u32)
        .find_map(|resolution| {
            let p = VHACDParameters {
                resolution,
                ..vparams
            };
            catch_quietly(|| VHACD::decompose(&p, &points, &mesh.faces, true))
        })
        .ok_or_else(|| {
            EngineError::Simulation(
                "convex decomposition (V-HACD) failed at every resolution tried".into(),
            )
        })?;
    // Each piece is the exact hull of the mesh's own surface inside the part's voxels. parry's
    // `compute_exact_convex_hulls` unwraps its hull and panics on near-degenerate point sets
    // (seen on a reference chair), so hull each part with the fallible routine and fall back
    // to the part's voxel hull.
    let pieces: Vec<TriMeshData> = vhacd
        .voxel_parts()
        .iter()
        .filter_map(|part| {
            // A part only a voxel thick can cut the surface in a flat sliver: its exact hull has
            // no volume (seen on a pocketed block chair), and then the voxel hull stands in.
            let exact =
                catch_quietly(|| part.compute_primitive_intersections(&points, &mesh.faces))
                    .and_then(|pts| try_convex_hull(&pts).ok())
                    .filter(hull_has_volume);
            let hull = exact.or_else(|| {
                catch_quietly(|| part.compute_convex_hull(1))
                    .and_then(|(pts, _)| try_convex_hull(&pts).ok())
                    .filter(hull_has_volume)
            });
            hull.map(|(v, faces)| TriMeshData {
                    vertices: v.into_iter().map(from_sim).collect(),
                    faces,
                })
        })
        .collect();
    if pieces.is_empty() {
        return Err(invalid_mesh(
            "convex decomposition produced no piece with volume",
        ));
    }
    Ok(pieces)
}

/// Whether a closed hull (as `try_convex_hull` returns it) encloses a volume: at least four
/// points and a volume above 1e-6 of its bounding cube, the test [`RigidObject::new`] applies.
fn hull_has_volume((vertices, faces): &(Vec<rapier3d::math::Vector>, Vec<[u32; 3]>)) -> bool {
    if vertices.len() < 4 || faces.is_empty() {
        return false;
    }
    let v: Vec<Vec3> = vertices.iter().map(|p| from_sim(*p)).collect();
    let six_volume: f64 = faces
        .iter()
        .map(|f| {
            let (a, b, c) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    let (lo, hi) = v.iter().fold((v[0], v[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    (six_volume.abs() / 6.0) > 1e-6 * (hi - lo).max_element().powi(3)
}

/// A rigid object ready to simulate: a compound of convex pieces and its real mass properties.
#[derive(Clone)]
pub struct RigidObject {
    pieces: Vec<TriMeshData>,
    mass: MassProps,
    shape: SharedShape,
    support_points: Vec<Vec3>,
}

impl std::fmt::Debug for RigidObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RigidObject")
            .field("pieces", &self.pieces.len())
            .field("mass", &self.mass)
            .finish()
    }
}

impl RigidObject {
    /// Builds the collision compound from convex pieces (each is re-hulled, so any point set
    /// whose hull has volume is accepted) and attaches the given mass properties.
    pub fn new(pieces: Vec<TriMeshData>, mass: MassProps) -> Result<RigidObject> {
        if pieces.is_empty() {
            return Err(invalid_mesh("an object needs at least one convex piece"));
        }
        mass.validate()?;
        let mut parts = Vec::with_capacity(pieces.len());
        let mut support_points = Vec::new();
        for (i, piece) in pieces.iter().enumerate() {
            if piece.vertices.is_empty() || piece.vertices.iter().any(|v| !v.is_finite()) {
                return Err(invalid_mesh(format!(
                    "convex piece {i} is empty or not finite"
                )));
            }
            let points: Vec<_> = piece.vertices.iter().map(|v| to_sim(*v)).collect();
            let hull = catch_quietly(|| SharedShape::convex_hull(&points))
                .flatten()
                .ok_or_else(|| invalid_mesh(format!("convex piece {i} is flat or degenerate")))?;
            let (lo, hi) = piece.bounds();
            let size = (hi - lo).max_element();
            if (hull.mass_properties(1.0).mass() as f64) <= 1e-6 * size.powi(3) {
                return Err(invalid_mesh(format!(
                    "convex piece {i} is flat or degenerate (no volume)"
                )));
            }
            if let Some(poly) = hull.as_convex_polyhedron() {
                support_points.extend(poly.points().iter().map(|p| from_sim(*p)));
            }
            parts.push((rapier3d::math::Pose::IDENTITY, hull));
        }
        let shape = SharedShape::compound(parts);
        Ok(RigidObject {
            pieces,
            mass,
            shape,
            support_points,
        })
    }

    /// Builds an object from a closed mesh: V-HACD pieces and exact mass at `density`.
    pub fn from_closed_mesh(
        mesh: &TriMeshData,
        density: f64,
        params: &DecompositionParams,
    ) -> Result<Self> {
        let mass = MassProps::from_closed_mesh(mesh, density)?;
        RigidObject::new(decompose(mesh, params)?, mass)
    }

    /// The convex pieces, body frame.
    pub fn pieces(&self) -> &[TriMeshData] {
        &self.pieces
    }

    /// Mass properties, body frame.
    pub fn mass(&self) -> &MassProps {
        &self.mass
    }

    /// The shared collision shape, f32 (cheap to clone into many worlds).
    pub fn shape(&self) -> &SharedShape {
        &self.shape
    }

    /// Vertices of the convex pieces: the only points that can touch a plane.
    pub fn support_points(&self) -> &[Vec3] {
        &self.support_points
    }

    /// Largest distance of a support point from the centre of mass, metres.
    pub fn radius(&self) -> f64 {
        let c = self.mass.center_of_mass;
        self.support_points
            .iter()
            .map(|p| (*p - c).length())
            .fold(0.0, f64::max)
    }
}

/// An axis-aligned box `[-h, h]` as a closed mesh, outward-oriented (for tests and benches).
pub fn box_mesh(half_extents: Vec3) -> TriMeshData {
    let h = half_extents;
    let vertices = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        })
        .collect();
    let faces = vec![
        [0, 2, 1],
        [1, 2, 3], // -z
        [4, 5, 6],
        [5, 7, 6], // +z
        [0, 1, 4],
        [1, 5, 4], // -y
        [2, 6, 3],
        [3, 6, 7], // +y
        [0, 4, 2],
        [2, 4, 6], // -x
        [1, 3, 5],
        [3, 7, 5], // +x
    ];
    TriMeshData { vertices, faces }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_mass_matches_the_cuboid_formula() {
        let mesh = box_mesh(Vec3::new(0.15, 0.1, 0.05));
        let mp = MassProps::from_closed_mesh(&mesh, 600.0).unwrap();
        let (a, b, c) = (0.3f64, 0.2f64, 0.1f64);
        let m = 600.0 * a * b * c;
        assert!((mp.mass - m).abs() < 1e-9);
        assert!(mp.center_of_mass.length() < 1e-12);
        let ixx = m * (b * b + c * c) / 12.0;
        assert!((mp.inertia.col(0).x - ixx).abs() < 1e-9);
        let izz = m * (a * a + b * b) / 12.0;
        assert!((mp.inertia.col(2).z - izz).abs() < 1e-9);
    }

    #[test]
    fn inside_out_mesh_is_rejected() {
        let mut mesh = box_mesh(Vec3::splat(0.1));
        for f in &mut mesh.faces {
            f.swap(1, 2);
        }
        assert!(matches!(
            MassProps::from_closed_mesh(&mesh, 600.0),
            Err(EngineError::InvalidMesh(_))
        ));
    }

    #[test]
    fn bad_meshes_are_rejected() {
        let mut mesh = box_mesh(Vec3::splat(0.1));
        mesh.vertices[3].x = f64::NAN;
        assert!(mesh.validate("m").is_err());
        let mut mesh = box_mesh(Vec3::splat(0.1));
        mesh.faces[0][0] = 99;
        assert!(mesh.validate("m").is_err());
        assert!(TriMeshData::default().validate("m").is_err());
    }

    #[test]
    fn convex_box_decomposes_into_one_piece_with_its_corners() {
        let mesh = box_mesh(Vec3::new(0.2, 0.1, 0.05));
        let pieces = decompose(&mesh, &DecompositionParams::default()).unwrap();
        assert_eq!(pieces.len(), 1);
        // Decomposition runs in f32: corners come back to f32 precision.
        let (lo, hi) = pieces[0].bounds();
        assert!((hi - Vec3::new(0.2, 0.1, 0.05)).abs().max_element() < 1e-6);
        assert!((lo + Vec3::new(0.2, 0.1, 0.05)).abs().max_element() < 1e-6);
    }

    #[test]
    fn flat_piece_is_rejected() {
        let flat = TriMeshData {
            vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
            faces: vec![[0, 1, 2], [1, 3, 2]],
        };
        let mass = MassProps::from_closed_mesh(&box_mesh(Vec3::splat(0.1)), 600.0).unwrap();
        assert!(RigidObject::new(vec![flat], mass).is_err());
    }
}
