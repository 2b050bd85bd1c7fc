//! quadcore: the platform-agnostic locomotion core (no I/O, no global state,
//! no threads required), built natively and for wasm32.

/// `Display` and `std::error::Error` for an error enum, one message a
/// variant (`pattern => "format", args;`, the format as `write!` takes it),
/// so each error type states its messages and none repeats the impls.
macro_rules! error_display {
    ($name:ident { $($variant:pat => $format:literal $(, $arg:expr)*;)+ }) => {
        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                match self {
                    $($variant => write!(f, $format $(, $arg)*),)+
                }
            }
        }

        impl std::error::Error for $name {}
    };
}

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
pub mod search;
pub mod sim;
