//! quadcore: the platform-agnostic locomotion core (no I/O, no global state,
//! no threads required), built natively and for wasm32.

pub mod assess;
pub mod control;
pub mod estimate;
pub mod gait;
pub mod math;
pub mod model;
pub mod plan;
pub mod protocol;
pub mod qp;
pub mod sim;
