//! The bundled path: the very same `hill_climb` source linked statically, driven through
//! `Plugin::bundled(optimizer_vtable())`, and identical to the library loaded from its cdylib.

#![allow(clippy::unwrap_used)]

mod common;

#[path = "../examples/hill_climb.rs"]
mod hill_climb;

use gfsclik_optimizer::{Plugin, PluginSource, Registry, SearchSpace};

fn candidates(plugin: &Plugin, seed: u64) -> Vec<u64> {
    let space = SearchSpace::uniform_real(4, -3.0, 3.0).unwrap();
    let mut instance = plugin.create(&space, seed, r#"{"lambda": 6}"#).unwrap();
    let mut bits = Vec::new();
    for _ in 0..15 {
        let batch = instance.ask().unwrap();
        let fitness: Vec<f64> = batch
            .iter()
            .map(|x| x.iter().map(|v| v * v).sum())
            .collect();
        instance.tell(&fitness).unwrap();
        bits.extend(batch.iter().flatten().map(|x| x.to_bits()));
    }
    bits
}

#[test]
fn bundled_table_is_checked_and_named() {
    let plugin = Plugin::bundled(hill_climb::optimizer_vtable()).unwrap();
    assert_eq!(plugin.name(), "hill_climb");
    assert_eq!(plugin.source(), &PluginSource::Bundled);
    assert_eq!(
        plugin.default_config_json().unwrap(),
        r#"{"lambda":8,"step":0.1}"#
    );
    // The entry symbol of this test binary returns the same table.
    assert!(std::ptr::eq(
        hill_climb::gfsclik_optimizer_entry(),
        hill_climb::optimizer_vtable()
    ));
}

#[test]
fn bundled_and_loaded_give_bit_identical_candidates() {
    let bundled = Plugin::bundled(hill_climb::optimizer_vtable()).unwrap();
    let loaded = Plugin::load(&common::hill_climb_cdylib()).unwrap();
    assert_eq!(candidates(&bundled, 11), candidates(&loaded, 11));
}

#[test]
fn registry_prefers_the_bundled_name_but_loads_explicit_paths() {
    let mut registry = Registry::new(&[hill_climb::optimizer_vtable()]).unwrap();
    assert_eq!(
        registry.resolve("hill_climb").unwrap().source(),
        &PluginSource::Bundled
    );
    // An explicit path is registered even though the name is taken.
    let path = common::hill_climb_cdylib();
    let loaded = registry.resolve(path.to_str().unwrap()).unwrap();
    assert_eq!(loaded.source(), &PluginSource::File(path.clone()));
    assert_eq!(registry.plugins().len(), 2);
    assert_eq!(
        registry.resolve("hill_climb").unwrap().source(),
        &PluginSource::Bundled
    );
    // The search path skips a name that is taken.
    let dir = common::scratch_dir("registry_prefers_bundled");
    std::fs::copy(&path, dir.join(common::dylib_name("hill_climb_copy"))).unwrap();
    let warnings = registry.scan_dirs(dir.as_os_str());
    assert_eq!(warnings.len(), 1);
    assert!(warnings[0]
        .to_string()
        .contains("already registered (bundled)"));

    let e = Registry::new(&[
        hill_climb::optimizer_vtable(),
        hill_climb::optimizer_vtable(),
    ])
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("two bundled optimizers are named `hill_climb`"),
        "{e}"
    );
}
