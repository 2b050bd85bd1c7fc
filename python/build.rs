//! Nothing to build: the script exists so that the feature pins under
//! `[build-dependencies]` in Cargo.toml take part in the host's features.

fn main() {}
