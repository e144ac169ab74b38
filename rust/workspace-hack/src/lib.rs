//! No code: this crate exists for the dependency features its Cargo.toml
//! turns on (why is written there).
