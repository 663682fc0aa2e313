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

pub mod error;
pub mod pose;
pub mod settle;
pub mod shape;
pub mod stable;

#[cfg(feature = "python")]
mod python;

/// The math types of the engine (f64 glam types, as rapier3d-f64 uses them).
pub mod math {
    /// A 3×3 matrix (column-major storage).
    pub type Mat3 = rapier3d_f64::math::Matrix;
    /// A 3-vector, metres where it is a position.
    pub type Vec3 = rapier3d_f64::math::Vector;
}

pub use error::{EngineError, Result};
pub use pose::{perceptible_difference, Equivalence, Pose};
pub use settle::SettleParams;
pub use shape::{decompose, DecompositionParams, MassProps, RigidObject, TriMeshData};
pub use stable::{imagine_stable_poses, DropOutcome, StablePose, StablePoseParams, StablePoseSet};
