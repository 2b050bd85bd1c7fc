//! Bridge runs more than one test file asks for (`#[path]`-included).

/// Standing 5 s and no walk, the height bound (0.65 m) above the default
/// robot's stance: the robot is below it however it stands.
pub const BELOW_THE_HEIGHT_BOUND: [&str; 6] =
    ["--stand", "5", "--duration", "0", "--min-height", "0.65"];
