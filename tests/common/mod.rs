//! Helpers shared by the CLI's integration tests: running the binary as a user would, reading
//! what it wrote, and (the optimizer crate's test helpers, as [`plugin`]) building plugin
//! libraries. Each test file includes this with `mod common;` and uses what it needs.

#![allow(dead_code, clippy::unwrap_used)]

#[path = "../../optimizers/api/tests/common/mod.rs"]
pub mod plugin;

use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The root of the `gfsclik` package (the workspace root).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The command `gfsclik args` in `cwd`, without the caller's `GFSCLIK_PLUGIN_PATH` (a test
/// sets it when it means to): for a test that spawns it (to signal or kill it) instead of
/// waiting for its output.
pub fn command(args: &[&str], cwd: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gfsclik"));
    cmd.args(args)
        .current_dir(cwd)
        .env_remove("GFSCLIK_PLUGIN_PATH");
    cmd
}

/// Runs `gfsclik args` in `cwd` with the variables `env` set ([`command`]).
pub fn gfsclik_env(args: &[&str], cwd: &Path, env: &[(&str, &str)]) -> Output {
    let mut cmd = command(args, cwd);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

/// Runs `gfsclik args` in `cwd` ([`gfsclik_env`] without variables).
pub fn gfsclik(args: &[&str], cwd: &Path) -> Output {
    gfsclik_env(args, cwd, &[])
}

/// Bytes of an output stream as text (invalid UTF-8 replaced, for messages).
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A command's standard output, which must be UTF-8.
pub fn stdout(out: &Output) -> String {
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// A command's standard error, which must be UTF-8.
pub fn stderr(out: &Output) -> String {
    String::from_utf8(out.stderr.clone()).unwrap()
}

/// Runs a command that must succeed; returns its standard output.
pub fn ok(args: &[&str], cwd: &Path) -> String {
    let out = gfsclik(args, cwd);
    assert!(
        out.status.success(),
        "gfsclik {args:?} failed:\n{}",
        text(&out.stderr)
    );
    stdout(&out)
}

/// Runs a command that must fail cleanly — exit status 1 (an error the command reports) or 2
/// (a usage error of the argument parser), never a panic — and returns its standard error.
pub fn fails(args: &[&str], cwd: &Path) -> String {
    let out = gfsclik(args, cwd);
    let err = text(&out.stderr);
    assert!(
        matches!(out.status.code(), Some(1 | 2)),
        "gfsclik {args:?} should fail with status 1 or 2, not {:?}:\n{err}",
        out.status
    );
    assert!(!err.contains("panicked"), "gfsclik {args:?}: {err}");
    err
}

/// The entries of `dir`, sorted.
pub fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// A JSON file, parsed.
pub fn read_json(path: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

/// The lines of a study's `<dir>/runs.jsonl` (records and failed runs), parsed.
pub fn records(dir: &Path) -> Vec<Value> {
    fs::read_to_string(dir.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Writes the study file `<dir>/study.toml`.
pub fn write_study(dir: &Path, text: &str) {
    fs::write(dir.join("study.toml"), text).unwrap();
}

/// A fresh temporary directory holding the study file `study.toml`.
pub fn study_dir(text: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    write_study(dir.path(), text);
    dir
}

/// The C random-search plugin the tests build in variants
/// (`optimizers/api/tests/c_plugin/random_c.c`).
pub fn random_c_source() -> PathBuf {
    root().join("optimizers/api/tests/c_plugin/random_c.c")
}
