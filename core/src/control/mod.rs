//! Whole-body control by hierarchical optimization (docs/ALGORITHMS.md section 6).

pub mod hierarchy;
pub mod wbc;

pub use hierarchy::{null_space, solve_hierarchy, HierarchySolution, Level};
pub use wbc::{MotionReference, WbcError, WbcGains, WbcOutput, WbcSettings, WholeBodyController};
pub mod locomotion;
pub use locomotion::{
    JointCommand, Locomotion, LocomotionError, LocomotionSettings, Measurement, Mode, PlanJob,
    TickReport,
};
pub mod closed_loop;
pub mod command_limits;
pub mod command_shaping;
pub use command_limits::CommandLimits;
pub mod fall;
pub use closed_loop::{ClosedLoop, TickLog};
pub use fall::{Fall, FallRule};
