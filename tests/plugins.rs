//! The dynamic plugin path end to end: the GA, CMA-ES and random-search cdylibs and the example
//! plugin, built by this test, loaded by `gfsclik train` from a path, by name through
//! `GFSCLIK_PLUGIN_PATH` and with `--plugin`. A loaded optimizer must give bit-identical results
//! to the same optimizer bundled into the binary: both go through the same C vtable.

#![allow(clippy::unwrap_used)]

mod common;

use common::{gfsclik_env, plugin, read_json, text};
use serde_json::Value;
use std::fs;
use std::path::Path;
use std::process::Command;

/// Runs `train` and returns result.json without timing and without the optimizer's source.
fn train(optimizer: &str, out: &Path, env: &[(&str, &str)]) -> Value {
    let o = gfsclik_env(
        &[
            "train",
            "--optimizer",
            optimizer,
            "--budget",
            "70",
            "--seed",
            "11",
            "--out",
            out.to_str().unwrap(),
            "--no-progress",
        ],
        out.parent().unwrap(),
        env,
    );
    assert!(o.status.success(), "{optimizer}: {}", text(&o.stderr));
    let mut v = read_json(&out.join("result.json"));
    let obj = v.as_object_mut().unwrap();
    obj.remove("timing");
    obj["optimizer"].as_object_mut().unwrap().remove("source");
    v
}

#[test]
fn loaded_cdylibs_match_the_bundled_optimizers() {
    let tmp = tempfile::tempdir().unwrap();
    for (package, name) in [
        ("gfsclik-ga", "ga"),
        ("gfsclik-cmaes", "cmaes"),
        ("gfsclik-random", "random"),
    ] {
        let lib = plugin::build_plugin_cdylib(package, &["plugin"]);
        let bundled = train(name, &tmp.path().join(format!("{name}-bundled")), &[]);
        let loaded = train(
            lib.to_str().unwrap(),
            &tmp.path().join(format!("{name}-loaded")),
            &[],
        );
        assert_eq!(
            bundled, loaded,
            "{name}: the cdylib differs from the bundled code"
        );
        let source =
            fs::read_to_string(tmp.path().join(format!("{name}-loaded/result.json"))).unwrap();
        assert!(
            source.contains(lib.to_str().unwrap()),
            "the result names the library file"
        );
    }
}

#[test]
fn example_plugin_loads_by_path_by_flag_and_from_the_search_path() {
    let tmp = tempfile::tempdir().unwrap();
    let lib = plugin::hill_climb_cdylib();
    // By path.
    let a = train(lib.to_str().unwrap(), &tmp.path().join("a"), &[]);
    assert_eq!(a["optimizer"]["name"], "hill_climb");
    assert_eq!(a["evaluations"], 70);
    // From the search path, by name; listed by `gfsclik optimizers`.
    let dir = tmp.path().join("plugins");
    fs::create_dir(&dir).unwrap();
    fs::copy(&lib, dir.join(lib.file_name().unwrap())).unwrap();
    let env = [("GFSCLIK_PLUGIN_PATH", dir.to_str().unwrap())];
    let b = train("hill_climb", &tmp.path().join("b"), &env);
    assert_eq!(a, b);
    let listing = gfsclik_env(&["optimizers"], tmp.path(), &env);
    assert!(listing.status.success());
    let listing = text(&listing.stdout);
    assert!(
        listing.lines().any(|l| l.starts_with("hill_climb")),
        "{listing}"
    );
    // With --plugin, for `optimizers`.
    let o = gfsclik_env(
        &["optimizers", "--json", "--plugin", lib.to_str().unwrap()],
        tmp.path(),
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: Value = serde_json::from_str(&text(&o.stdout)).unwrap();
    let hc = v["optimizers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "hill_climb")
        .unwrap();
    assert_eq!(hc["abi_version"], 1);
    assert_eq!(hc["default_config"]["lambda"], 8);
}

#[test]
fn a_plugin_built_without_the_entry_symbol_is_refused() {
    // The bundled crates built without their `plugin` feature have no entry symbol. Built into
    // a target directory of its own: the other tests build the same library with the feature.
    let target = plugin::workspace_root().join("target/plugin-tests-no-entry");
    let status = Command::new(env!("CARGO"))
        .current_dir(plugin::workspace_root())
        .env("CARGO_TARGET_DIR", &target)
        .args([
            "build",
            "--quiet",
            "--locked",
            "-p",
            "gfsclik-random",
            "--lib",
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let lib = target
        .join("debug")
        .join(plugin::dylib_name("gfsclik_random"));
    let tmp = tempfile::tempdir().unwrap();
    let copy = tmp.path().join("libno_entry.so");
    fs::copy(&lib, &copy).unwrap();
    let out = tmp.path().join("run");
    let o = gfsclik_env(
        &[
            "train",
            "--optimizer",
            copy.to_str().unwrap(),
            "--budget",
            "5",
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
        &[],
    );
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(
        err.contains("libno_entry.so") && err.contains("gfsclik_optimizer_entry"),
        "{err}"
    );
    assert!(!out.join("result.json").exists());
}
