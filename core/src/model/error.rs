//! Errors of robot-model construction and evaluation.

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

error_display!(ModelError {
    ModelError::Parse(m) => "URDF could not be parsed: {m}";
    ModelError::Structure(m) => "URDF kinematic tree is invalid: {m}";
    ModelError::Inertia(m) => "URDF inertia is invalid: {m}";
    ModelError::NonFinite(m) => "URDF holds a non-finite number: {m}";
    ModelError::NotQuadruped(m) => "not a quadruped: {m}";
    ModelError::State(m) => "invalid state: {m}";
});
