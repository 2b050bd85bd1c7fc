//! Errors of robot-model construction and evaluation.

use std::fmt;

/// Everything that can be wrong with a robot description or a state passed to the model.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// The text is not a URDF the parser understands (malformed XML, missing attributes).
    Parse(String),
    /// The URDF is well-formed XML but describes no valid kinematic tree.
    Structure(String),
    /// Masses or inertias are physically impossible or missing where they are needed.
    Inertia(String),
    /// A number in the file is NaN or infinite.
    NonFinite(String),
    /// The tree is valid but it is not a quadruped with four three-joint legs.
    NotQuadruped(String),
    /// A state vector has the wrong length or holds non-finite numbers.
    State(String),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Parse(m) => write!(f, "URDF could not be parsed: {m}"),
            ModelError::Structure(m) => write!(f, "URDF kinematic tree is invalid: {m}"),
            ModelError::Inertia(m) => write!(f, "URDF inertia is invalid: {m}"),
            ModelError::NonFinite(m) => write!(f, "URDF holds a non-finite number: {m}"),
            ModelError::NotQuadruped(m) => write!(f, "not a quadruped: {m}"),
            ModelError::State(m) => write!(f, "invalid state: {m}"),
        }
    }
}

impl std::error::Error for ModelError {}
