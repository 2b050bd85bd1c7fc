//! Motion planning: CoM spline SQP, footholds, swing legs (docs/ALGORITHMS.md sections 3 to 5).
pub mod com;
pub mod foothold;
pub mod motion;
pub mod srb;
pub mod stance;
pub mod swing;
pub mod tilt;
pub mod verdict;
