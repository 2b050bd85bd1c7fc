//! quadcore: the platform-agnostic locomotion core (no I/O, no global state,
//! no threads required), built natively and for wasm32.

pub mod assess;
pub mod control;
pub mod estimate;
pub mod gait;
pub mod math;
pub mod model;
pub mod plan;
/// The robot bridge protocol, from the `quadproto` crate (`protocol/`): it
/// is `no_std` so that a robot's firmware links the same code, and is
/// re-exported here so the core and its users keep one path to it.
pub use quadproto as protocol;
pub mod qp;
pub mod sim;
