//! End-to-end tests of `gfsclik export`: run the binary as a user would and check its files
//! and its errors.

#![allow(clippy::unwrap_used)]

mod common;

use common::{fails, files_in, ok, read_json};
use gfsclik_env::genome::Genome;
use std::fs;

fn count_prefix(text: &str, prefix: &str) -> usize {
    text.lines()
        .filter(|l| l.trim_start().starts_with(prefix))
        .count()
}

#[test]
fn export_neutral_genome_as_fll() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("neutral.json"), Genome::neutral().to_json()).unwrap();
    let report = ok(
        &["export", "--genome", "neutral.json", "--fll", "neutral.fll"],
        dir.path(),
    );
    assert!(report.contains("neutral.fll"), "{report}");
    let fll = fs::read_to_string(dir.path().join("neutral.fll")).unwrap();
    assert_eq!(count_prefix(&fll, "rule: "), 50, "{fll}");
    assert_eq!(count_prefix(&fll, "Engine: neutral"), 1);
    assert_eq!(count_prefix(&fll, "InputVariable: "), 2);
    assert_eq!(count_prefix(&fll, "OutputVariable: "), 2);
    assert_eq!(count_prefix(&fll, "RuleBlock: "), 2);
    // The neutral genome: every rule says M.
    assert_eq!(count_prefix(&fll, "rule: if e is kp_"), 25);
    assert!(fll
        .lines()
        .filter(|l| l.contains("rule: "))
        .all(|l| l.ends_with(" is M")));
    // The config's numbers are in the descriptions.
    assert!(fll.contains("e_norm = 0.2 m"), "{fll}");
    assert!(fll.contains("gain_scale = 2.0 with Kp0 = 100.0"), "{fll}");
    assert_eq!(files_in(dir.path()).len(), 2);
}

#[test]
fn export_json_and_samples_with_a_config() {
    let dir = tempfile::tempdir().unwrap();
    let genome = ok(&["genome", "--random", "4"], dir.path());
    fs::write(dir.path().join("g.json"), &genome).unwrap();
    fs::write(
        dir.path().join("c.toml"),
        "[scheduler]\ne_norm_m = 0.15\n[controller]\nkp0 = 90.0\n",
    )
    .unwrap();
    ok(
        &[
            "export",
            "--genome",
            "g.json",
            "--config",
            "c.toml",
            "--fll",
            "g.fll",
            "--json",
            "copy.json",
            "--samples",
            "5",
            "--name",
            "best run",
        ],
        dir.path(),
    );
    let fll = fs::read_to_string(dir.path().join("g.fll")).unwrap();
    assert!(fll.contains("Engine: best_run\n"), "{fll}");
    assert!(fll.contains("e_norm = 0.15 m"), "{fll}");
    assert!(fll.contains("Kp0 = 90.0"), "{fll}");
    // The JSON copy is the same genome.
    let copy = fs::read_to_string(dir.path().join("copy.json")).unwrap();
    let g = Genome::from_json(&genome).unwrap();
    assert_eq!(Genome::from_json(&copy).unwrap(), g);
    // Samples beside the FLL: our FIS on a 5×5 grid, bit for bit.
    let samples = read_json(&dir.path().join("g.samples.json"));
    assert_eq!(samples["format"], "gfsclik-fis-samples");
    let rows: Vec<[f64; 4]> = serde_json::from_value(samples["rows"].clone()).unwrap();
    assert_eq!(rows.len(), 25);
    for r in &rows {
        let [u1, u2] = g.fis_outputs(r[0], r[1]);
        assert_eq!([r[2], r[3]].map(f64::to_bits), [u1, u2].map(f64::to_bits));
    }
}

#[test]
fn bad_genome_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = Genome::neutral().to_json();
    text = text.replacen("\"a\": 0.25", "\"a\": 0.75", 1); // FIS1 e vertex a out of [0, 0.5]
    fs::write(dir.path().join("bad.json"), text).unwrap();
    let err = fails(
        &[
            "export",
            "--genome",
            "bad.json",
            "--fll",
            "out.fll",
            "--samples",
            "3",
        ],
        dir.path(),
    );
    assert!(err.contains("bad.json") && err.contains("σ1"), "{err}");
    fs::write(dir.path().join("syntax.json"), "{ not json").unwrap();
    let err = fails(
        &["export", "--genome", "syntax.json", "--json", "out.json"],
        dir.path(),
    );
    assert!(err.contains("syntax.json"), "{err}");
    let err = fails(
        &["export", "--genome", "missing.json", "--fll", "out.fll"],
        dir.path(),
    );
    assert!(err.contains("missing.json"), "{err}");
    assert_eq!(
        files_in(dir.path()),
        [dir.path().join("bad.json"), dir.path().join("syntax.json")]
    );
}

#[test]
fn bad_outputs_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("g.json"), Genome::neutral().to_json()).unwrap();
    // No output at all.
    fails(&["export", "--genome", "g.json"], dir.path());
    // Wrong extension, same file twice, the input itself, a missing directory.
    let err = fails(
        &["export", "--genome", "g.json", "--fll", "g.txt"],
        dir.path(),
    );
    assert!(err.contains(".fll"), "{err}");
    let err = fails(
        &[
            "export",
            "--genome",
            "g.json",
            "--json",
            "x.json",
            "--samples",
            "2",
            "--samples-out",
            "x.json",
        ],
        dir.path(),
    );
    assert!(err.contains("same file"), "{err}");
    let err = fails(
        &["export", "--genome", "g.json", "--json", "g.json"],
        dir.path(),
    );
    assert!(err.contains("genome file being read"), "{err}");
    let err = fails(
        &["export", "--genome", "g.json", "--fll", "nodir/x.fll"],
        dir.path(),
    );
    assert!(err.contains("nodir"), "{err}");
    // --samples-out needs --samples; --samples needs N ≥ 2.
    fails(
        &[
            "export",
            "--genome",
            "g.json",
            "--fll",
            "x.fll",
            "--samples-out",
            "s.json",
        ],
        dir.path(),
    );
    fails(
        &[
            "export",
            "--genome",
            "g.json",
            "--fll",
            "x.fll",
            "--samples",
            "1",
        ],
        dir.path(),
    );
    assert_eq!(files_in(dir.path()), [dir.path().join("g.json")]);
}

#[test]
fn export_plot_draws_the_controller_sheet() {
    let dir = tempfile::tempdir().unwrap();
    // A non-neutral genome: one vertex and one rule changed.
    let mut raw = Genome::neutral().to_raw();
    raw[0] = 0.1;
    raw[12] = 5.0;
    let text = Genome::from_raw(&raw).unwrap().to_json();
    fs::write(dir.path().join("g.json"), text).unwrap();
    let report = ok(
        &["export", "--genome", "g.json", "--plot", "sheet.png"],
        dir.path(),
    );
    assert!(report.contains("sheet.png"), "{report}");
    let png = fs::read(dir.path().join("sheet.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let img = image::load_from_memory(&png).unwrap();
    assert_eq!((img.width(), img.height()), (1800, 2300));
    // With the other outputs, and as SVG.
    ok(
        &[
            "export",
            "--genome",
            "g.json",
            "--plot",
            "sheet.svg",
            "--fll",
            "g.fll",
        ],
        dir.path(),
    );
    let svg = fs::read_to_string(dir.path().join("sheet.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Fig. 2"));
    assert!(dir.path().join("g.fll").exists());
    // Bad plot paths are refused before any work.
    let err = fails(
        &["export", "--genome", "g.json", "--plot", "sheet.txt"],
        dir.path(),
    );
    assert!(err.contains("sheet.txt") && err.contains(".png"), "{err}");
    let err = fails(
        &["export", "--genome", "g.json", "--plot", "g.json"],
        dir.path(),
    );
    assert!(err.contains("expected `.svg` or `.png`"), "{err}");
    let err = fails(
        &[
            "export", "--genome", "g.json", "--plot", "a.png", "--json", "a.png",
        ],
        dir.path(),
    );
    assert!(err.contains(".json"), "{err}");
    let err = fails(
        &["export", "--genome", "g.json", "--plot", "nodir/a.png"],
        dir.path(),
    );
    assert!(err.contains("nodir"), "{err}");
    assert!(!dir.path().join("a.png").exists());
}

#[test]
fn export_plot_refuses_bad_genomes_as_simulate_does() {
    let dir = tempfile::tempdir().unwrap();
    let bad_gene = Genome::neutral()
        .to_json()
        .replacen("\"a\": 0.25", "\"a\": 0.75", 1);
    fs::write(dir.path().join("gene.json"), bad_gene).unwrap();
    fs::write(dir.path().join("syntax.json"), "{ not json").unwrap();
    let bad_label = Genome::neutral()
        .to_json()
        .replacen("\"M\", \"M\"]", "\"M\", \"XL\"]", 1);
    fs::write(dir.path().join("label.json"), bad_label).unwrap();
    for genome in ["gene.json", "syntax.json", "label.json", "missing.json"] {
        let export = fails(
            &["export", "--genome", genome, "--plot", "out.png"],
            dir.path(),
        );
        let simulate = fails(
            &[
                "simulate",
                "--scenario",
                "train",
                "--controller",
                "gfs",
                "--genome",
                genome,
            ],
            dir.path(),
        );
        assert_eq!(export, simulate, "{genome}");
        assert!(export.contains(genome), "{export}");
    }
    assert!(!dir.path().join("out.png").exists());
}
