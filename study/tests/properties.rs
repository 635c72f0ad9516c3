//! Property-based tests of the study crate's parsers (docs/LIMITS.md, "Property tests"), and
//! the regressions of issue 12 that live in this layer, each named after its class.
//!
//! 64 cases per property in the test command; `PROPTEST_CASES=5000 cargo test -p
//! gfsclik-study --test properties` for a long run.

#![allow(clippy::unwrap_used)]

use gfsclik_env::config::Config;
use gfsclik_study::files::{parse_document, Format};
use gfsclik_study::spec::Study;
use proptest::prelude::*;
use std::path::Path;

fn cases(default: u32) -> ProptestConfig {
    let mut config = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = default;
    }
    config
}

/// Every fixed-length array of the configuration: section, key, length, a valid element.
const ARRAYS: &[(&str, &str, usize, &str)] = &[
    ("arm", "link_lengths_m", 3, "0.3"),
    ("arm", "masses_kg", 3, "0.25"),
    ("arm", "joint_limits_rad", 3, "[-1.0, 1.0]"),
    ("plant", "mass_scale", 3, "1.0"),
    ("monte_carlo", "radius_m", 2, "0.4"),
    ("monte_carlo", "angle_rad", 2, "0.5"),
    ("monte_carlo", "path_radius_m", 2, "0.4"),
    ("monte_carlo", "start_offset_m", 2, "0.05"),
    ("monte_carlo", "duration_s", 2, "5.0"),
];

const STUDY: &str = r#"
name = "p"
seeds = 2
budget = 40
scenarios = ["train"]
monte_carlo = 3

[[optimizers]]
id = "random"
config = { batch_size = 4 }
"#;

proptest! {
    #![proptest_config(cases(64))]

    /// Class "strict arrays": any length of any fixed-length array gives, in TOML and in JSON,
    /// either the value (the right length) or the same message naming the key, the expected
    /// and the given length.
    #[test]
    fn prop_strict_arrays_same_message_in_toml_and_json(which in 0..ARRAYS.len(), len in 0usize..8) {
        let (section, key, n, item) = ARRAYS[which];
        let items = vec![item; len].join(", ");
        let toml_text = format!("[{section}]\n{key} = [{items}]\n");
        let json_text = format!("{{\"{section}\": {{\"{key}\": [{items}]}}}}");
        let t = parse_document::<Config>(&toml_text, Format::Toml);
        let j = parse_document::<Config>(&json_text, Format::Json);
        if len == n {
            prop_assert_eq!(t.unwrap(), j.unwrap());
        } else {
            let (t, j) = (t.unwrap_err(), j.unwrap_err());
            prop_assert_eq!(t.short(), j.short());
            let want = format!(
                "`{section}.{key}`: invalid length {len}, expected an array of length {n}"
            );
            prop_assert_eq!(t.short(), want);
        }
    }

    /// Inner rows of `joint_limits_rad` are strict too.
    #[test]
    fn prop_strict_matrix_rows(row in 0usize..3, len in 0usize..5) {
        let mut rows = vec!["[-1.0, 1.0]".to_string(); 3];
        rows[row] = format!("[{}]", vec!["0.5"; len].join(", "));
        let text = format!("[arm]\njoint_limits_rad = [{}]\n", rows.join(", "));
        let r = parse_document::<Config>(&text, Format::Toml);
        if len == 2 {
            prop_assert!(r.is_ok());
        } else {
            let e = r.unwrap_err().short();
            let want = format!(
                "`arm.joint_limits_rad[{row}]`: invalid length {len}, expected an array of length 2"
            );
            prop_assert_eq!(e, want);
        }
    }

    /// Mutated study files (a byte range replaced by random printable text): an error or a
    /// study, never a panic.
    #[test]
    fn prop_mutated_study_files_never_panic(
        at in 0usize..STUDY.len(),
        cut in 0usize..20,
        insert in prop::collection::vec(
            prop::sample::select(vec!['0', '9', '-', '"', '[', ']', '=', ',', '\n', 'x', '1', 'e']),
            0..8,
        ),
    ) {
        let end = (at + cut).min(STUDY.len());
        let text = format!("{}{}{}", &STUDY[..at], insert.iter().collect::<String>(), &STUDY[end..]);
        if let Err(e) = Study::from_toml(Path::new("p.toml"), &text) {
            prop_assert!(!e.chain().is_empty());
        }
    }
}

fn load(text: &str) -> Result<Study, String> {
    Study::from_toml(Path::new("s.toml"), text).map_err(|e| e.chain())
}

/// Class "unbounded sizes": an optimizer size that would exhaust memory is refused when the
/// study file is loaded, by the optimizer's own check (the one `train` uses).
#[test]
fn unbounded_sizes_in_a_study_file_are_refused_at_load() {
    for (id, config, key) in [
        (
            "ga",
            "population_size = 1000000000",
            "population_size = 1000000000",
        ),
        (
            "ga",
            "population_size = 9223372036854775807",
            "population_size",
        ),
        ("random", "batch_size = 100000000", "batch_size = 100000000"),
        ("cmaes", "population_size = 100000", "population_size"),
    ] {
        let text = format!(
            "seeds = 1\nbudget = 40\n[[optimizers]]\nid = \"{id}\"\nconfig = {{ {config} }}\n"
        );
        let e = load(&text).unwrap_err();
        assert!(e.contains(key) && e.contains("65536"), "{id}: {e}");
    }
    let e = load("seeds = 1\nbudget = 40\nmonte_carlo = 1000000\n[[optimizers]]\nid = \"ga\"\n")
        .unwrap_err();
    assert!(e.contains("monte_carlo") && e.contains("10000"), "{e}");
    let e = load("seeds = 1\nbudget = 1000000000\n[[optimizers]]\nid = \"ga\"\n").unwrap_err();
    assert!(e.contains("budget") && e.contains("100000000"), "{e}");
}

/// Class "duplicates": a scenario, seed or optimizer id listed twice is refused at load.
#[test]
fn duplicates_in_a_study_file_are_refused() {
    let e = load(
        "seeds = 1\nbudget = 4\nscenarios = [\"train\", \"train\"]\n[[optimizers]]\nid = \"ga\"\n",
    )
    .unwrap_err();
    assert!(
        e.contains("`scenarios` lists scenario `train` twice"),
        "{e}"
    );
    let e = load("seeds = [1, 1]\nbudget = 4\n[[optimizers]]\nid = \"ga\"\n").unwrap_err();
    assert!(e.contains("seed 1 twice"), "{e}");
    let e =
        load("seeds = 1\nbudget = 4\n[[optimizers]]\nid = \"ga\"\n[[optimizers]]\nid = \"ga\"\n")
            .unwrap_err();
    assert!(e.contains("id `ga`"), "{e}");
}

/// Class "strict arrays" inside a study's `[config]`: the key path names the section.
#[test]
fn strict_arrays_in_a_study_config() {
    let e = load("seeds = 1\nbudget = 4\n[config.arm]\nmasses_kg = [1.0, 2.0, 3.0, 4.0]\n[[optimizers]]\nid = \"ga\"\n")
        .unwrap_err();
    assert!(
        e.contains("`config.arm.masses_kg`: invalid length 4, expected an array of length 3"),
        "{e}"
    );
}

/// Class "messages that mislead": comparing with a directory that has no records says so.
#[test]
fn messages_compare_with_a_missing_directory() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(&path, STUDY).unwrap();
    let study = Study::load(&path).unwrap();
    std::fs::create_dir_all(&study.out).unwrap();
    std::fs::write(study.out.join("runs.jsonl"), "").unwrap();
    let e = gfsclik_study::compare_outputs(&study, Path::new("/nonexistent"))
        .unwrap_err()
        .chain();
    assert!(
        e.contains("/nonexistent") && e.contains("no `runs.jsonl`"),
        "{e}"
    );
}

/// Class "unbounded reads": every reader is capped, a device behind a symlink included.
#[cfg(unix)]
#[test]
fn unbounded_reads_are_capped() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["z.json", "z.toml"] {
        let zero = dir.path().join(name);
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    }
    let json = dir.path().join("z.json");
    let toml = dir.path().join("z.toml");
    let results = [
        gfsclik_study::files::load_genome(&json)
            .map(|_| ())
            .unwrap_err()
            .chain(),
        gfsclik_study::files::load_config(Some(&toml))
            .map(|_| ())
            .unwrap_err()
            .chain(),
        Study::load(&toml).map(|_| ()).unwrap_err().chain(),
        gfsclik_study::optimizers::load_optimizer_config(&json)
            .map(|_| ())
            .unwrap_err()
            .chain(),
    ];
    // Refused by its type before anything is read (a device or a pipe may never end, or
    // never deliver a byte); a regular file over the cap is refused by its size (files.rs).
    for e in results {
        assert!(
            e.contains("is a character device: expected a regular file"),
            "{e}"
        );
    }
}
