//! Errors of the engine. Every variant says what was wrong; the Python layer maps them onto the
//! `chairprep.errors` tree (`InvalidMesh` → `MeshError`, `InvalidParameter` → `InputError`,
//! `Simulation` → `SimulationError`).

/// What can go wrong in the engine.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EngineError {
    /// The mesh or a convex piece cannot be used (empty, non-finite, degenerate, bad indices).
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    /// A parameter is outside its valid range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// The simulation could not produce a result.
    #[error("simulation failed: {0}")]
    Simulation(String),
}

/// Result alias of the engine.
pub type Result<T> = std::result::Result<T, EngineError>;

pub(crate) fn invalid_param(msg: impl Into<String>) -> EngineError {
    EngineError::InvalidParameter(msg.into())
}

pub(crate) fn invalid_mesh(msg: impl Into<String>) -> EngineError {
    EngineError::InvalidMesh(msg.into())
}
