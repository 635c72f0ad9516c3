//! Plugins written in C against `include/gfsclik_optimizer.h`: the header's layout equals the
//! Rust table's, a C random search runs through the host, and a C plugin that lies about its
//! buffers is refused without undefined behaviour. Skipped (with a message) without `cc`.

#![allow(clippy::unwrap_used)]

mod common;

use gfsclik_optimizer::abi::{CVariable, OptimizerVTable};
use gfsclik_optimizer::{OptimizerError, Plugin, SearchSpace, Variable, ABI_VERSION};
use std::collections::HashMap;
use std::mem::{offset_of, size_of};
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

/// The C plugins, compiled once per test binary.
fn c_plugin(source: &'static str) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| common::scratch_dir("c_abi"));
    let path = dir.join(common::dylib_name(source));
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = LOCK.lock().unwrap();
    if !path.is_file() {
        common::build_c_plugin(source, source, &[], dir);
    }
    path
}

#[test]
fn header_layout_matches_the_rust_table() {
    if !common::cc_available("header_layout_matches_the_rust_table") {
        return;
    }
    let crate_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let exe = common::scratch_dir("c_abi_layout").join("layout");
    let output = Command::new("cc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(crate_dir.join("include"))
        .arg("-o")
        .arg(&exe)
        .arg(crate_dir.join("tests/c_plugin/layout.c"))
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed = String::from_utf8(Command::new(&exe).output().unwrap().stdout).unwrap();
    let c: HashMap<&str, usize> = printed
        .lines()
        .map(|line| {
            let (key, value) = line.split_once(' ').unwrap();
            (key, value.parse().unwrap())
        })
        .collect();
    let rust = [
        ("GfsclikVariable", size_of::<CVariable>()),
        ("GfsclikVariable.kind", offset_of!(CVariable, kind)),
        ("GfsclikVariable.lower", offset_of!(CVariable, lower)),
        ("GfsclikVariable.upper", offset_of!(CVariable, upper)),
        ("GfsclikOptimizerVTable", size_of::<OptimizerVTable>()),
        (
            "GfsclikOptimizerVTable.abi_version",
            offset_of!(OptimizerVTable, abi_version),
        ),
        (
            "GfsclikOptimizerVTable.name",
            offset_of!(OptimizerVTable, name),
        ),
        (
            "GfsclikOptimizerVTable.description",
            offset_of!(OptimizerVTable, description),
        ),
        (
            "GfsclikOptimizerVTable.default_config",
            offset_of!(OptimizerVTable, default_config),
        ),
        (
            "GfsclikOptimizerVTable.create",
            offset_of!(OptimizerVTable, create),
        ),
        (
            "GfsclikOptimizerVTable.ask",
            offset_of!(OptimizerVTable, ask),
        ),
        (
            "GfsclikOptimizerVTable.tell",
            offset_of!(OptimizerVTable, tell),
        ),
        (
            "GfsclikOptimizerVTable.status_json",
            offset_of!(OptimizerVTable, status_json),
        ),
        (
            "GfsclikOptimizerVTable.destroy",
            offset_of!(OptimizerVTable, destroy),
        ),
        (
            "GfsclikOptimizerVTable.last_error",
            offset_of!(OptimizerVTable, last_error),
        ),
        ("ABI_VERSION", ABI_VERSION as usize),
    ];
    for (key, value) in rust {
        assert_eq!(
            c.get(key),
            Some(&value),
            "{key}: C {:?}, Rust {value}",
            c.get(key)
        );
    }
    assert_eq!(c.len(), rust.len());
}

fn mixed_space() -> SearchSpace {
    SearchSpace::new(vec![
        Variable::Real {
            lower: -1.0,
            upper: 2.0,
        },
        Variable::Integer { lower: 0, upper: 4 },
    ])
    .unwrap()
}

fn run_to_completion(plugin: &Plugin, seed: u64, config: &str) -> Vec<u64> {
    let mut instance = plugin.create(&mixed_space(), seed, config).unwrap();
    let mut bits = Vec::new();
    loop {
        let batch = instance.ask().unwrap();
        if batch.is_empty() {
            break;
        }
        let fitness: Vec<f64> = batch.iter().map(|x| x[0] * x[0] + x[1]).collect();
        instance.tell(&fitness).unwrap();
        bits.extend(batch.iter().flatten().map(|x| x.to_bits()));
    }
    // Finished: the empty batch leaves nothing pending.
    assert!(matches!(
        instance.tell(&[]),
        Err(OptimizerError::Protocol(_))
    ));
    let status = instance.status_json().unwrap();
    assert_eq!(status["batches"], 10);
    assert!(status["best"].as_f64().unwrap() < 1.0);
    bits
}

#[test]
fn c_random_search_runs_through_the_host() {
    if !common::cc_available("c_random_search_runs_through_the_host") {
        return;
    }
    let plugin = Plugin::load(&c_plugin("random_c")).unwrap();
    assert_eq!(plugin.name(), "random_c");
    assert_eq!(plugin.description(), "uniform random search, written in C");
    assert_eq!(plugin.default_config_json().unwrap(), r#"{"batch": 4}"#);
    let a = run_to_completion(&plugin, 9, "");
    assert_eq!(a.len(), 10 * 4 * 2);
    assert_eq!(a, run_to_completion(&plugin, 9, "{}"));
    assert_ne!(a, run_to_completion(&plugin, 10, ""));
    assert_eq!(
        run_to_completion(&plugin, 9, r#"{"batch": 3}"#).len(),
        10 * 3 * 2
    );

    let e = plugin
        .create(&mixed_space(), 9, r#"{"batch": 0}"#)
        .unwrap_err();
    assert!(matches!(e, OptimizerError::InvalidConfig { .. }), "{e}");
    assert!(
        e.to_string().contains("field `batch` is out of range"),
        "{e}"
    );
}

#[test]
fn c_plugin_that_lies_is_refused() {
    if !common::cc_available("c_plugin_that_lies_is_refused") {
        return;
    }
    let plugin = Plugin::load(&c_plugin("liar")).unwrap();
    let space = SearchSpace::uniform_real(2, -1.0, 1.0).unwrap();

    let mut i = plugin.create(&space, 0, "null_buffer").unwrap();
    let e = i.ask().unwrap_err();
    assert!(e.to_string().contains("null or misaligned buffer"), "{e}");
    assert!(i.ask().unwrap_err().to_string().contains("unusable"));

    let mut i = plugin.create(&space, 0, "huge_count").unwrap();
    let e = i.ask().unwrap_err();
    assert!(matches!(e, OptimizerError::InvalidCandidate(_)), "{e}");
    assert!(e.to_string().contains("maximum batch of 65536"), "{e}");

    let mut i = plugin.create(&space, 0, "fail").unwrap();
    let e = i.ask().unwrap_err();
    assert!(e.to_string().contains("the liar refuses to ask"), "{e}");

    let i = plugin.create(&space, 0, "bad_status").unwrap();
    let e = i.status_json().unwrap_err();
    assert!(e.to_string().contains("not valid JSON"), "{e}");

    // The honest mode: one candidate of zeros.
    let mut i = plugin.create(&space, 0, "").unwrap();
    assert_eq!(i.ask().unwrap().len(), 1);
    i.tell(&[0.0]).unwrap();
}

/// Class "plugin counts": a plugin's `ask` count is trusted only up to the maximum batch and
/// only the rows the driver will evaluate are read. `count_liar` lends exactly 4 rows that end
/// at an inaccessible page, so reading one value more would crash this test with SIGSEGV (it
/// does, with a budget of 5 below).
#[test]
fn plugin_counts_that_lie_are_refused_without_reading_past_the_buffer() {
    use gfsclik_optimizer::driver;
    use std::sync::atomic::AtomicBool;
    if !common::cc_available("plugin_counts_that_lie_are_refused_without_reading_past_the_buffer") {
        return;
    }
    let plugin = Plugin::load(&c_plugin("count_liar")).unwrap();
    let space = SearchSpace::uniform_real(3, 0.0, 1.0).unwrap();
    for mode in ["huge", "over_max", "negative"] {
        let mut i = plugin.create(&space, 0, mode).unwrap();
        let e = i.ask().unwrap_err();
        assert!(
            matches!(e, OptimizerError::InvalidCandidate(_)),
            "{mode}: {e}"
        );
        let text = e.to_string();
        assert!(
            text.contains("maximum batch of 65536") && text.contains("nothing was read"),
            "{mode}: {text}"
        );
        assert!(
            i.ask().unwrap_err().to_string().contains("unusable"),
            "{mode}"
        );
        // Through the driver, with any budget, the same refusal.
        let mut i = plugin.create(&space, 0, mode).unwrap();
        let stop = AtomicBool::new(false);
        let e = driver::run(
            &mut i,
            1_000,
            |b| Ok::<_, String>(vec![0.0; b.len()]),
            |_| {},
            &stop,
        )
        .unwrap_err();
        assert!(e.to_string().contains("maximum batch"), "{mode}: {e}");
    }
    // A count above the 4 lent rows but within the maximum batch cannot be seen through the
    // ABI; with a budget of 4 the driver copies only the 4 rows it evaluates.
    let mut i = plugin.create(&space, 0, "beyond:1000").unwrap();
    let stop = AtomicBool::new(false);
    let outcome = driver::run(
        &mut i,
        4,
        |b| Ok::<_, String>(b.iter().map(|x| x[0]).collect()),
        |_| {},
        &stop,
    )
    .unwrap();
    assert_eq!(outcome.evaluations, 4);
    assert_eq!(
        outcome.stop_reason,
        gfsclik_optimizer::StopReason::BudgetExhausted
    );
    // The honest mode runs batch after batch.
    let mut i = plugin.create(&space, 0, "").unwrap();
    let outcome = driver::run(
        &mut i,
        12,
        |b| Ok::<_, String>(vec![1.0; b.len()]),
        |_| {},
        &stop,
    )
    .unwrap();
    assert_eq!((outcome.evaluations, outcome.generations), (12, 3));
}
