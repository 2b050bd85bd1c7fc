//! Whole-body control by hierarchical optimization (ALGORITHMS.md section 6).

pub mod hierarchy;
pub mod wbc;

pub use hierarchy::{null_space, solve_hierarchy, HierarchySolution, Level};
pub use wbc::{MotionReference, WbcError, WbcGains, WbcOutput, WbcSettings, WholeBodyController};
