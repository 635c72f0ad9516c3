//! The host loading real plugin libraries: the `hill_climb` example cdylib, and files that must
//! be refused with a message naming the file and the problem.

#![allow(clippy::unwrap_used)]

mod common;

use gfsclik_optimizer::{
    Instance, OptimizerError, Plugin, PluginSource, Registry, SearchSpace, Variable, ABI_VERSION,
};
use std::path::Path;

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

fn hill_climb() -> Plugin {
    Plugin::load(&common::hill_climb_cdylib()).unwrap()
}

/// Run `generations` ask/tell rounds on the sphere; return every candidate asked and the best
/// fitness of the first and the last generation.
fn run_sphere(instance: &mut Instance, generations: usize) -> (Vec<Vec<f64>>, f64, f64) {
    let mut all = Vec::new();
    let (mut first, mut last) = (f64::NAN, f64::NAN);
    for g in 0..generations {
        let batch = instance.ask().unwrap();
        assert!(!batch.is_empty());
        let fitness: Vec<f64> = batch.iter().map(|x| sphere(x)).collect();
        let best = fitness.iter().copied().fold(f64::INFINITY, f64::min);
        if g == 0 {
            first = best;
        }
        last = best;
        instance.tell(&fitness).unwrap();
        all.extend(batch);
    }
    (all, first, last)
}

#[test]
fn loads_the_example_and_reports_its_table() {
    let path = common::hill_climb_cdylib();
    let plugin = Plugin::load(&path).unwrap();
    assert_eq!(plugin.name(), "hill_climb");
    assert!(plugin.description().contains("hill climber"));
    assert_eq!(plugin.abi_version(), ABI_VERSION);
    assert_eq!(plugin.source(), &PluginSource::File(path.clone()));
    let config: serde_json::Value =
        serde_json::from_str(&plugin.default_config_json().unwrap()).unwrap();
    assert_eq!(config, serde_json::json!({"lambda": 8, "step": 0.1}));
    // Loading the same file twice is fine (the library stays loaded once).
    assert_eq!(Plugin::load(&path).unwrap().name(), "hill_climb");
}

#[test]
fn hill_climb_improves_on_the_sphere() {
    let space = SearchSpace::uniform_real(5, -5.0, 5.0).unwrap();
    let mut instance = hill_climb().create(&space, 7, "").unwrap();
    assert_eq!(instance.name(), "hill_climb");
    assert_eq!(instance.space(), &space);
    let (candidates, first, last) = run_sphere(&mut instance, 60);
    assert!(
        last < first * 0.1,
        "no improvement: first {first}, last {last}"
    );
    for c in &candidates {
        space.check(c).unwrap();
    }
    let status = instance.status_json().unwrap();
    assert_eq!(status["generation"], 60);
    assert!(status["best_fitness"].as_f64().unwrap() <= last);
}

#[test]
fn same_seed_gives_bit_identical_candidates() {
    let space = SearchSpace::new(vec![
        Variable::Real {
            lower: -2.0,
            upper: 3.0,
        },
        Variable::Integer {
            lower: -4,
            upper: 9,
        },
        Variable::Real {
            lower: 0.0,
            upper: 1.0,
        },
    ])
    .unwrap();
    let plugin = hill_climb();
    let config = r#"{"lambda": 5, "step": 0.2}"#;
    let bits = |seed: u64| -> Vec<u64> {
        let mut instance = plugin.create(&space, seed, config).unwrap();
        let (candidates, _, _) = run_sphere(&mut instance, 20);
        // Integer coordinates are integral and in bounds (checked by the host, here again).
        assert!(candidates.iter().all(|c| c[1].fract() == 0.0));
        candidates.iter().flatten().map(|x| x.to_bits()).collect()
    };
    let a = bits(42);
    assert_eq!(a.len(), (1 + 19 * 5) * 3);
    assert_eq!(a, bits(42));
    assert_ne!(a, bits(43));
}

#[test]
fn bad_configuration_is_invalid_config_naming_the_field() {
    let space = SearchSpace::uniform_real(2, -1.0, 1.0).unwrap();
    let plugin = hill_climb();
    let cases = [
        (r#"{"lambda": 0}"#, "lambda"),
        (r#"{"step": 2.5}"#, "step"),
        (r#"{"lambda": 8, "sigma": 1}"#, "sigma"),
        (r#"{"lambda": "many"}"#, "\"many\", expected usize"),
        ("not json", "expected"),
    ];
    for (config, field) in cases {
        match plugin.create(&space, 1, config) {
            Err(OptimizerError::InvalidConfig { optimizer, message }) => {
                assert_eq!(optimizer, "hill_climb");
                assert!(message.contains(field), "{config}: {message}");
            }
            other => panic!("{config}: expected InvalidConfig, got {other:?}"),
        }
    }
    let e = plugin.create(&space, 1, r#"{"step": 2.5}"#).unwrap_err();
    assert!(e.to_string().contains("(0, 1]"), "{e}");
    assert!(matches!(
        plugin.create(&space, 1, "{\0}"),
        Err(OptimizerError::InvalidConfig { .. })
    ));
}

#[test]
fn host_enforces_the_protocol() {
    let space = SearchSpace::uniform_real(3, -1.0, 1.0).unwrap();
    let mut instance = hill_climb().create(&space, 3, "").unwrap();
    assert!(matches!(
        instance.tell(&[1.0]),
        Err(OptimizerError::Protocol(_))
    ));
    let batch = instance.ask().unwrap();
    assert_eq!(batch.len(), 1);
    let e = instance.ask().unwrap_err();
    assert!(matches!(e, OptimizerError::Protocol(_)), "{e}");
    let e = instance.tell(&[1.0, 2.0]).unwrap_err();
    assert!(matches!(e, OptimizerError::InvalidFitness(_)), "{e}");
    assert!(
        e.to_string().contains("got 2 fitness values, expected 1"),
        "{e}"
    );
    let e = instance.tell(&[f64::NAN]).unwrap_err();
    assert!(e.to_string().contains("fitness 0 = NaN"), "{e}");
    let e = instance.tell(&[f64::INFINITY]).unwrap_err();
    assert!(e.to_string().contains("inf"), "{e}");
    // Rejected values leave the batch pending: the correct tell still works.
    instance.tell(&[0.5]).unwrap();
    assert_eq!(instance.ask().unwrap().len(), 8);
}

#[test]
fn instances_move_between_threads() {
    let space = SearchSpace::uniform_real(2, -1.0, 1.0).unwrap();
    let mut instance = hill_climb().create(&space, 5, "").unwrap();
    let batch = instance.ask().unwrap();
    let mut instance = std::thread::spawn(move || {
        instance.tell(&vec![1.0; batch.len()]).unwrap();
        instance
    })
    .join()
    .unwrap();
    assert_eq!(instance.ask().unwrap().len(), 8);
}

fn assert_load_error(path: &Path, needle: &str) -> String {
    match Plugin::load(path) {
        Err(e @ OptimizerError::PluginLoad { .. }) => {
            let message = e.to_string();
            assert!(
                message.contains(&path.display().to_string()),
                "message does not name the file: {message}"
            );
            assert!(
                message.contains(needle),
                "expected `{needle}` in: {message}"
            );
            message
        }
        other => panic!("{}: expected PluginLoad, got {other:?}", path.display()),
    }
}

#[test]
fn refuses_a_missing_file() {
    let dir = common::scratch_dir("refuses_a_missing_file");
    assert_load_error(&dir.join("libnothing.so"), "does not exist");
    assert_load_error(&dir, "not a file");
}

#[test]
fn refuses_a_text_file_named_like_a_library() {
    let dir = common::scratch_dir("refuses_a_text_file");
    let path = dir.join(common::dylib_name("foo"));
    std::fs::write(&path, "this is not a library\n").unwrap();
    assert_load_error(&path, "not a loadable shared library");
}

#[test]
fn refuses_a_library_without_the_entry_symbol() {
    if !common::cc_available("refuses_a_library_without_the_entry_symbol") {
        return;
    }
    let dir = common::scratch_dir("refuses_no_entry");
    let path = common::build_c_plugin("no_entry", "no_entry", &[], &dir);
    assert_load_error(&path, "lacks the entry symbol `gfsclik_optimizer_entry`");
}

#[test]
fn refuses_another_abi_version_naming_both() {
    if !common::cc_available("refuses_another_abi_version_naming_both") {
        return;
    }
    let dir = common::scratch_dir("refuses_bad_version");
    let path = common::build_c_plugin("bad_version", "bad_version", &[], &dir);
    let message = assert_load_error(&path, "ABI version mismatch");
    assert!(message.contains("999"), "{message}");
    assert!(
        message.contains(&format!("ABI version {ABI_VERSION}")),
        "{message}"
    );
}

#[test]
fn refuses_a_table_with_a_null_name() {
    if !common::cc_available("refuses_a_table_with_a_null_name") {
        return;
    }
    let dir = common::scratch_dir("refuses_null_name");
    let path = common::build_c_plugin("liar", "liar_null_name", &["-DLIAR_NULL_NAME"], &dir);
    assert_load_error(&path, "its name is null");
}

#[test]
fn registry_resolves_names_and_paths() {
    let path = common::hill_climb_cdylib();
    let mut registry = Registry::new(&[]).unwrap();
    let e = registry.resolve("hill_climb").unwrap_err();
    assert!(matches!(e, OptimizerError::UnknownOptimizer { .. }), "{e}");
    assert!(e.to_string().contains("(none registered)"), "{e}");

    let plugin = registry.resolve(path.to_str().unwrap()).unwrap();
    assert_eq!(plugin.name(), "hill_climb");
    // Now registered by name; loading the same file again does not register it twice.
    assert_eq!(registry.resolve("hill_climb").unwrap().name(), "hill_climb");
    registry.load_file(&path).unwrap();
    assert_eq!(registry.plugins().len(), 1);

    let e = registry.resolve("cmaes").unwrap_err();
    assert!(e.to_string().contains("`hill_climb`"), "{e}");
    let e = registry.resolve("./no/such/libplugin.so").unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
    let e = registry.resolve("libmissing.so").unwrap_err();
    assert!(matches!(e, OptimizerError::PluginLoad { .. }), "{e}");
}

#[test]
fn registry_scans_directories_with_warnings() {
    let dir = common::scratch_dir("registry_scan");
    let good = dir.join(common::dylib_name("a_hill_climb"));
    std::fs::copy(common::hill_climb_cdylib(), &good).unwrap();
    // A second copy under another file name: same optimizer name, skipped with a warning.
    std::fs::copy(
        common::hill_climb_cdylib(),
        dir.join(common::dylib_name("b_again")),
    )
    .unwrap();
    std::fs::write(dir.join(common::dylib_name("c_text")), "not a library").unwrap();
    std::fs::write(dir.join("README.txt"), "ignored: not a library extension").unwrap();
    let missing = dir.join("missing-dir");

    let search_path = std::env::join_paths([dir.clone(), missing.clone()]).unwrap();
    let mut registry = Registry::new(&[]).unwrap();
    let warnings = registry.scan_dirs(&search_path);
    let names: Vec<&str> = registry.plugins().iter().map(Plugin::name).collect();
    assert_eq!(names, ["hill_climb"]);
    assert_eq!(registry.plugins()[0].source(), &PluginSource::File(good));
    let messages: Vec<String> = warnings.iter().map(ToString::to_string).collect();
    assert_eq!(messages.len(), 3, "{messages:#?}");
    assert!(messages[0].contains("b_again") && messages[0].contains("already registered"));
    assert!(messages[1].contains("c_text") && messages[1].contains("not a loadable"));
    assert!(messages[2].contains("missing-dir") && messages[2].contains("cannot read"));
}
