//! SE(3) poses and the coset maths of stable-pose imagination.
//!
//! Conventions (shared with the Python package): metres and radians, world z up, the support plane
//! at z = 0. A [`Pose`] maps points of a body frame to the world: `p_world = R · p_body + t`.
//! Euler angles are `R = R_ZYX(α, β, γ) = Rz(α)·Ry(β)·Rx(γ)` (yaw, pitch, roll about world axes).
//!
//! Planar motions `H = {(Rz(α), [x, y, 0])}` change neither stability nor what a camera above
//! the table sees, so poses are compared up to `H`: two poses are equivalent iff
//! `d_pcp(R1, R2) < Δφ` and `|z1 − z2| < Δz`.

use crate::math::{Mat3, Vec3};

/// A rigid transform body → world: rotation matrix plus translation (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation mapping body-frame vectors to the world frame.
    pub rotation: Mat3,
    /// Where the body frame's origin lands in the world, metres.
    pub translation: Vec3,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        rotation: Mat3::IDENTITY,
        translation: Vec3::ZERO,
    };

    /// A pose from a rotation and a translation.
    pub fn new(rotation: Mat3, translation: Vec3) -> Self {
        Pose {
            rotation,
            translation,
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse transform (world → body).
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Transforms a point of the body frame to the world.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// Whether every entry of the rotation and translation is finite.
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite()
    }
}

/// Element (row `i`, column `j`) of a matrix (glam stores columns).
#[inline]
pub fn at(m: &Mat3, i: usize, j: usize) -> f64 {
    m.col(j)[i]
}

/// A matrix from row-major entries.
pub fn mat_from_rows(rows: [[f64; 3]; 3]) -> Mat3 {
    Mat3::from_cols_array_2d(&rows).transpose()
}

/// Row-major entries of a matrix.
pub fn mat_to_rows(m: &Mat3) -> [[f64; 3]; 3] {
    m.transpose().to_cols_array_2d()
}

/// Rotation about world x by `a` radians.
pub fn rot_x(a: f64) -> Mat3 {
    Mat3::from_rotation_x(a)
}
/// Rotation about world y by `a` radians.
pub fn rot_y(a: f64) -> Mat3 {
    Mat3::from_rotation_y(a)
}
/// Rotation about world z by `a` radians.
pub fn rot_z(a: f64) -> Mat3 {
    Mat3::from_rotation_z(a)
}

/// `R_ZYX(yaw, pitch, roll) = Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn rzyx(yaw: f64, pitch: f64, roll: f64) -> Mat3 {
    rot_z(yaw) * rot_y(pitch) * rot_x(roll)
}

/// ZYX Euler angles `(yaw, pitch, roll)` of a rotation, with pitch in [−π/2, π/2].
///
/// At gimbal lock (|pitch| = π/2) yaw and roll are not separable; yaw is then set to 0 so that
/// the yaw-free representative keeps the whole rotation.
pub fn zyx_angles(r: &Mat3) -> (f64, f64, f64) {
    let s = (-at(r, 2, 0)).clamp(-1.0, 1.0);
    let pitch = s.asin();
    let cos_pitch = (at(r, 0, 0).powi(2) + at(r, 1, 0).powi(2)).sqrt();
    if cos_pitch > 1e-9 {
        let yaw = at(r, 1, 0).atan2(at(r, 0, 0));
        let roll = at(r, 2, 1).atan2(at(r, 2, 2));
        (yaw, pitch, roll)
    } else {
        (0.0, pitch, (-at(r, 1, 2)).atan2(at(r, 1, 1)))
    }
}

/// The yaw-free representative `R_ZYX(0, β, γ)` of the coset `{Rz(α)·R}`.
pub fn yaw_free(r: &Mat3) -> Mat3 {
    let (yaw, _, _) = zyx_angles(r);
    rot_z(-yaw) * *r
}

/// Perceptible difference `d_pcp(R1, R2) = arccos(n_zᵀ · R2·R1ᵀ · n_z)`, radians in [0, π].
///
/// It is the angle by which the world-vertical direction, seen from the body, differs between
/// the two poses; it is invariant under planar rotations applied on the left of either pose.
pub fn perceptible_difference(r1: &Mat3, r2: &Mat3) -> f64 {
    // n_zᵀ·R2·R1ᵀ·n_z = (R2ᵀ n_z)·(R1ᵀ n_z): the dot product of the two body-frame "up" vectors.
    // atan2 of sine and cosine stays accurate near 0 and π, where arccos loses half the digits.
    let up1 = r1.row(2);
    let up2 = r2.row(2);
    up1.cross(up2).length().atan2(up1.dot(up2))
}

/// Tolerances of functional and perceptible equivalence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equivalence {
    /// Δφ_es: largest perceptible difference of equivalent poses, radians.
    pub max_angle: f64,
    /// Δz_es: largest height difference of equivalent poses, metres.
    pub max_height: f64,
}

impl Default for Equivalence {
    fn default() -> Self {
        // The paper's defaults; measured on the test shapes they separate every analytic coset.
        Equivalence {
            max_angle: 0.05,
            max_height: 0.01,
        }
    }
}

impl Equivalence {
    /// Whether `g2 = h·g1` for some planar motion `h`, within the tolerances; heights are the z of
    /// the same body point (the translations) in both poses.
    pub fn equivalent(&self, g1: &Pose, g2: &Pose) -> bool {
        perceptible_difference(&g1.rotation, &g2.rotation) < self.max_angle
            && (g1.translation.z - g2.translation.z).abs() < self.max_height
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: &Mat3, b: &Mat3, tol: f64) -> bool {
        (0..3).all(|i| (0..3).all(|j| (at(a, i, j) - at(b, i, j)).abs() < tol))
    }

    #[test]
    fn rzyx_matches_elementary_rotations() {
        // Rz(90°) maps x to y; Ry(90°) maps z to x; Rx(90°) maps y to z.
        assert!((rot_z(PI / 2.0) * Vec3::X - Vec3::Y).length() < 1e-12);
        assert!((rot_y(PI / 2.0) * Vec3::Z - Vec3::X).length() < 1e-12);
        assert!((rot_x(PI / 2.0) * Vec3::Y - Vec3::Z).length() < 1e-12);
    }

    #[test]
    fn zyx_angles_round_trip() {
        for &(a, b, c) in &[
            (0.3, -0.7, 2.1),
            (-2.9, 1.2, -0.4),
            (1.0, 0.0, 0.0),
            (0.0, PI / 2.0, 0.5),
        ] {
            let r = rzyx(a, b, c);
            let (a2, b2, c2) = zyx_angles(&r);
            assert!(close(&rzyx(a2, b2, c2), &r, 1e-9), "{a} {b} {c}");
        }
    }

    #[test]
    fn d_pcp_of_known_rotations() {
        let r1 = Mat3::IDENTITY;
        assert!(perceptible_difference(&r1, &rot_z(1.3)).abs() < 1e-12);
        assert!((perceptible_difference(&r1, &rot_x(0.4)) - 0.4).abs() < 1e-12);
        assert!((perceptible_difference(&r1, &rot_y(PI)) - PI).abs() < 1e-6);
    }

    #[test]
    fn d_pcp_is_invariant_under_planar_rotations() {
        let r1 = rzyx(0.2, 0.9, -1.4);
        let r2 = rzyx(-1.0, 0.1, 0.7);
        let d = perceptible_difference(&r1, &r2);
        let d2 = perceptible_difference(&(rot_z(0.8) * r1), &(rot_z(-2.2) * r2));
        assert!((d - d2).abs() < 1e-12);
    }

    #[test]
    fn yaw_free_is_in_the_same_coset() {
        let r = rzyx(1.1, 0.3, -0.6);
        let rep = yaw_free(&r);
        assert!(perceptible_difference(&r, &rep) < 1e-12);
        assert!(close(&rep, &rzyx(0.0, 0.3, -0.6), 1e-9));
    }

    #[test]
    fn pose_inverse_composes_to_identity() {
        let g = Pose::new(rzyx(0.3, 0.2, 0.1), Vec3::new(1.0, -2.0, 0.5));
        let e = g.compose(&g.inverse());
        assert!(close(&e.rotation, &Mat3::IDENTITY, 1e-12));
        assert!(e.translation.length() < 1e-12);
    }
}
