//! chairprep's physics imagination engine.
//!
//! A pure-Rust library on rapier and parry: the object's collision model ([`shape`]), pose and
//! coset maths ([`pose`]), settle detection ([`settle`]) and stable-pose imagination
//! ([`stable`]). The Python binding lives behind the `python` cargo feature, so `cargo test`
//! and `cargo bench` never build pyo3.
//!
//! Units are SI (metres, kilograms, seconds, radians); the world's z axis points up and the
//! support plane is z = 0.
#![warn(missing_docs)]

pub mod agent;
pub mod body;
pub mod classify;
pub mod error;
mod guard;
pub mod pose;
pub mod sam;
pub mod settle;
pub mod shape;
pub mod sitting;
pub mod stable;

#[cfg(feature = "python")]
mod python;

/// The math types of the engine's API: f64 glam types. The physics itself runs in f32 (rapier's
/// default build, measured 1.6× faster than rapier3d-f64 on a chair-like compound); poses,
/// mass properties and coset maths stay in f64, and values cross into the simulation in one
/// place ([`math::to_sim`] / [`math::from_sim`]).
pub mod math {
    use rapier3d::glamx;

    /// A 3×3 matrix (column-major storage), f64.
    pub type Mat3 = glamx::DMat3;
    /// A 3-vector, metres where it is a position, f64.
    pub type Vec3 = glamx::DVec3;

    /// A vector for the f32 simulation.
    pub fn to_sim(v: Vec3) -> rapier3d::math::Vector {
        v.as_vec3()
    }

    /// A vector back from the f32 simulation.
    pub fn from_sim(v: rapier3d::math::Vector) -> Vec3 {
        v.as_dvec3()
    }

    /// A matrix for the f32 simulation.
    pub fn mat_to_sim(m: Mat3) -> rapier3d::math::Matrix {
        m.as_mat3()
    }

    /// A pose for the f32 simulation (its rotation renormalised after the cast).
    pub fn pose_to_sim(p: &crate::pose::Pose) -> rapier3d::math::Pose {
        rapier3d::math::Pose::from_parts(
            to_sim(p.translation),
            rapier3d::math::Rotation::from_mat3(&mat_to_sim(p.rotation)).normalize(),
        )
    }

    /// A pose read back from the f32 simulation; the quaternion is renormalised in f64 so that
    /// the rotation matrices users get are orthonormal to f64 precision.
    pub fn pose_from_sim(p: &rapier3d::math::Pose) -> crate::pose::Pose {
        let q = p.rotation.as_dquat().normalize();
        crate::pose::Pose::new(Mat3::from_quat(q), from_sim(p.translation))
    }
}

pub use body::{
    simulate_body, BodyDropParams, BodyMass, BodyOutcome, BodySpec, ContactPoint, Primitive,
    PrimitiveContacts, PrimitiveShape,
};
pub use error::{EngineError, Result};
pub use pose::{perceptible_difference, Equivalence, Pose};
pub use settle::SettleParams;
pub use shape::{decompose, DecompositionParams, MassProps, RigidObject, TriMeshData};
pub use stable::{imagine_stable_poses, DropOutcome, StablePose, StablePoseParams, StablePoseSet};
