//! Helpers shared by the integration tests that load plugin libraries: building Rust plugin
//! cdylibs with cargo and C plugins with `cc`. Each test file of this crate includes this with
//! `mod common;`, the CLI's tests through their own `tests/common` (as `common::plugin`).

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root: the nearest directory above the including crate whose Cargo.toml
/// declares `[workspace]` (this file is included by tests of several crates).
pub fn workspace_root() -> PathBuf {
    let start = Path::new(env!("CARGO_MANIFEST_DIR"));
    start
        .ancestors()
        .find(|dir| {
            std::fs::read_to_string(dir.join("Cargo.toml"))
                .map(|t| t.lines().any(|l| l.trim() == "[workspace]"))
                .unwrap_or(false)
        })
        .expect("no workspace Cargo.toml above CARGO_MANIFEST_DIR")
        .to_path_buf()
}

/// The file name of a library called `stem` on this platform (`libstem.so` on Linux).
pub fn dylib_name(stem: &str) -> String {
    format!(
        "{}{stem}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    )
}

/// Build the plugin library of a workspace package (`cargo build -p <package> --lib` with
/// `features`, e.g. `&["plugin"]` for the bundled optimizers) into
/// `<workspace>/target/plugin-tests` and return the path of its cdylib.
///
/// A target directory of its own because the `cargo test` running this holds the lock of the
/// main one. Concurrent calls are serialized by cargo's own lock on that directory.
pub fn build_plugin_cdylib(package: &str, features: &[&str]) -> PathBuf {
    let target_dir = workspace_root().join("target/plugin-tests");
    let mut command = Command::new(env!("CARGO"));
    command
        .current_dir(workspace_root())
        .env("CARGO_TARGET_DIR", &target_dir)
        .args(["build", "--quiet", "--locked", "-p", package, "--lib"]);
    if !features.is_empty() {
        command.args(["--features", &features.join(",")]);
    }
    let status = command.status().expect("run cargo build");
    assert!(status.success(), "cargo build -p {package} failed");
    let path = target_dir
        .join("debug")
        .join(dylib_name(&package.replace('-', "_")));
    assert!(path.is_file(), "{} was not built", path.display());
    path
}

/// The example plugin `hill_climb` as a loadable library: the one `cargo test` built next to
/// this test executable (`target/<profile>/examples/`), else built now with cargo.
pub fn hill_climb_cdylib() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>/examples/libhill_climb.so
    if let Some(profile_dir) = exe.parent().and_then(Path::parent) {
        let path = profile_dir.join("examples").join(dylib_name("hill_climb"));
        if path.is_file() {
            return path;
        }
    }
    let target_dir = workspace_root().join("target/plugin-tests");
    let status = Command::new(env!("CARGO"))
        .current_dir(workspace_root())
        .env("CARGO_TARGET_DIR", &target_dir)
        .args([
            "build",
            "--quiet",
            "-p",
            "gfsclik-optimizer",
            "--example",
            "hill_climb",
        ])
        .status()
        .expect("run cargo build");
    assert!(status.success(), "cargo build --example hill_climb failed");
    let path = target_dir
        .join("debug/examples")
        .join(dylib_name("hill_climb"));
    assert!(path.is_file(), "{} was not built", path.display());
    path
}

/// Whether a C compiler `cc` is available; prints why a test is skipped if not.
pub fn cc_available(test: &str) -> bool {
    let found = Command::new("cc")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !found {
        eprintln!("SKIPPED {test}: no C compiler `cc` on PATH");
    }
    found
}

/// A fresh scratch directory for one test.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Compile `tests/c_plugin/<source>.c` of the including crate into the shared library
/// `<out_dir>/lib<stem>.so` ([`build_c`]).
pub fn build_c_plugin(source: &str, stem: &str, extra_args: &[&str], out_dir: &Path) -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = crate_dir.join("tests/c_plugin").join(format!("{source}.c"));
    build_c(&path, stem, extra_args, out_dir)
}

/// Compile the C file `source` against `optimizers/api/include/gfsclik_optimizer.h` into the
/// shared library `<out_dir>/lib<stem>.so`, with extra `cc` arguments (e.g. `-DLIAR_NULL_NAME`).
pub fn build_c(source: &Path, stem: &str, extra_args: &[&str], out_dir: &Path) -> PathBuf {
    let out = out_dir.join(dylib_name(stem));
    let output = Command::new("cc")
        .args([
            "-std=c11", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", "-O1",
        ])
        .arg("-I")
        .arg(workspace_root().join("optimizers/api/include"))
        .args(extra_args)
        .arg("-o")
        .arg(&out)
        .arg(source)
        .arg("-lm")
        .output()
        .expect("run cc");
    assert!(
        output.status.success(),
        "cc {} failed:\n{}",
        source.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    out
}
