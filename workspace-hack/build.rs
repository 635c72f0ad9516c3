//! Nothing to build: this script exists so that the crate's `[build-dependencies]` (syn's host
//! features, see Cargo.toml) take part in feature unification.

fn main() {}
