//! No code: a dependency of the CLI and of the Python module whose `Cargo.toml` asks for the
//! union of their dependencies' features, so that both (and a workspace build) resolve the same
//! features and share one set of release artifacts. See its `Cargo.toml`.
