//! `GFSCLIK_PLUGIN_PATH`: the one test that sets the process environment, alone in its binary
//! so no other test reads the environment concurrently.

#![allow(clippy::unwrap_used)]

mod common;

use gfsclik_optimizer::{Registry, PLUGIN_PATH_ENV};

#[test]
fn scan_search_path_reads_the_environment_variable() {
    let mut registry = Registry::new(&[]).unwrap();
    std::env::remove_var(PLUGIN_PATH_ENV);
    assert!(registry.scan_search_path().is_empty());
    assert!(registry.plugins().is_empty());

    let dir = common::scratch_dir("search_path_env");
    std::fs::copy(
        common::hill_climb_cdylib(),
        dir.join(common::dylib_name("hill_climb")),
    )
    .unwrap();
    // An empty entry is skipped; a missing directory is a warning, not fatal.
    let value =
        std::env::join_paths([std::path::PathBuf::new(), dir.join("nope"), dir.clone()]).unwrap();
    std::env::set_var(PLUGIN_PATH_ENV, &value);
    let warnings = registry.scan_search_path();
    std::env::remove_var(PLUGIN_PATH_ENV);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].to_string().contains("nope"));
    assert_eq!(registry.resolve("hill_climb").unwrap().name(), "hill_climb");
}
