//! End-to-end tests of the `gfsclik` binary: run it as a user would and check its output,
//! its files and its errors.

#![allow(clippy::unwrap_used)]

mod common;

use common::{files_in, gfsclik, ok, stderr, stdout};
use gfsclik_env::config::Config;
use gfsclik_env::genome::Genome;
use serde_json::Value;
use std::fs;
use std::path::Path;

const HEADER: &str = "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3,xd,yd,x,y,kp,kd";

/// Runs `simulate ... --json` and parses its output.
fn simulate_json(args: &[&str], cwd: &Path) -> Value {
    let mut all = vec!["simulate"];
    all.extend_from_slice(args);
    all.push("--json");
    serde_json::from_str(&ok(&all, cwd)).unwrap()
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
    let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    assert!(
        (a - b).abs() <= tol * scale,
        "{what}: {a} vs {b} (relative difference {})",
        (a - b).abs() / scale
    );
}

#[test]
fn simulate_prints_a_metrics_table() {
    let dir = tempfile::tempdir().unwrap();
    for scenario in ["train", "test"] {
        for controller in ["clik", "gfs"] {
            let text = ok(
                &[
                    "simulate",
                    "--scenario",
                    scenario,
                    "--controller",
                    controller,
                ],
                dir.path(),
            );
            for needle in [
                "effort",
                "RMSE",
                "max position error",
                "max velocity error",
                "joint limits",
                "penalties",
                "fitness J",
                scenario,
                controller,
            ] {
                assert!(text.contains(needle), "no `{needle}` in:\n{text}");
            }
        }
    }
}

#[test]
fn neutral_is_gfs_without_a_genome_as_in_python() {
    let dir = tempfile::tempdir().unwrap();
    let gfs = simulate_json(&["--scenario", "test", "--controller", "gfs"], dir.path());
    let neutral = simulate_json(
        &["--scenario", "test", "--controller", "neutral"],
        dir.path(),
    );
    assert_eq!(neutral["controller"], "neutral");
    assert_eq!(neutral["genome"], "neutral");
    for key in ["effort", "rmse", "fitness"] {
        assert_eq!(gfs[key], neutral[key], "{key}");
    }
}

#[test]
fn simulate_json_has_every_key() {
    let dir = tempfile::tempdir().unwrap();
    let v = simulate_json(&["--scenario", "test", "--controller", "gfs"], dir.path());
    for key in [
        "scenario",
        "controller",
        "genome",
        "effort",
        "rmse",
        "fitness",
        "joint_limit_violated",
        "joint_limit",
        "max_position_error",
        "max_velocity_error",
        "position_violation_time_s",
        "velocity_violation_time_s",
        "divergence",
        "penalties",
        "steps",
        "duration_s",
        "dt_s",
        "env_version",
        "fitness_version",
    ] {
        assert!(v.get(key).is_some(), "no `{key}` in {v}");
    }
    assert_eq!(v["scenario"], "test");
    assert_eq!(v["controller"], "gfs");
    assert_eq!(v["genome"], "neutral");
    assert_eq!(v["env_version"], gfsclik_env::ENV_VERSION);
    assert_eq!(v["fitness_version"], gfsclik_env::FITNESS_VERSION);
    assert!(v["joint_limit_violated"].is_boolean());
    assert!(f(&v, "effort") > 0.0 && f(&v, "rmse") > 0.0);
    assert!(f(&v, "fitness") >= f(&v, "effort"));
}

#[test]
fn trace_csv_has_the_header_one_row_per_step_and_agrees_with_the_json() {
    let dir = tempfile::tempdir().unwrap();
    let v = simulate_json(
        &[
            "--scenario",
            "train",
            "--controller",
            "clik",
            "--trace",
            "trace.csv",
        ],
        dir.path(),
    );
    assert_eq!(gfsclik_env::episode::TRACE_HEADER, HEADER);
    let text = fs::read_to_string(dir.path().join("trace.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    let steps = v["steps"].as_u64().unwrap() as usize;
    assert!(steps > 100);
    assert_eq!(rows.len(), steps);
    assert_eq!(v["trace_rows"].as_u64(), Some(steps as u64));
    assert!(rows.iter().all(|r| r.len() == 16));

    let dt = f(&v, "dt_s");
    for (k, r) in rows.iter().enumerate() {
        assert_rel(r[0], k as f64 * dt, 1e-12, "t column");
    }
    let effort: f64 = rows
        .iter()
        .map(|r| (r[7] * r[7] + r[8] * r[8] + r[9] * r[9]) * dt)
        .sum();
    assert_rel(effort, f(&v, "effort"), 1e-9, "effort from the trace");
    let mse: f64 = rows
        .iter()
        .map(|r| (r[10] - r[12]).powi(2) + (r[11] - r[13]).powi(2))
        .sum::<f64>()
        / rows.len() as f64;
    assert_rel(mse.sqrt(), f(&v, "rmse"), 1e-9, "RMSE from the trace");
    // Plain CLIK: the hand-tuned gains at every step.
    assert!(rows
        .iter()
        .all(|r| (r[14] - 1.0).abs() < 1e-15 && (r[15] - 1.0).abs() < 1e-15));
}

#[test]
fn plot_writes_a_valid_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    ok(
        &[
            "simulate",
            "--scenario",
            "test",
            "--controller",
            "gfs",
            "--plot",
            "fig.svg",
        ],
        dir.path(),
    );
    let svg = fs::read_to_string(dir.path().join("fig.svg")).unwrap();
    assert!(svg.trim_start().starts_with("<svg"), "{}", &svg[..100]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("<polyline") || svg.contains("<path"));
    assert!(svg.contains("joint angles") && svg.contains("workspace"));

    ok(
        &[
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "clik",
            "--plot",
            "fig.PNG",
            "--trace",
            "t.csv",
        ],
        dir.path(),
    );
    let png = fs::read(dir.path().join("fig.PNG")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 50_000, "PNG of only {} bytes", png.len());
    let img = image::load_from_memory(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (2000, 1150));
    let non_white = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(non_white > 20_000, "only {non_white} drawn pixels");
    // No temporary files left beside the outputs.
    assert_eq!(
        files_in(dir.path()),
        vec![
            dir.path().join("fig.PNG"),
            dir.path().join("fig.svg"),
            dir.path().join("t.csv")
        ]
    );
}

#[test]
fn gfs_with_the_default_genome_matches_plain_clik() {
    let dir = tempfile::tempdir().unwrap();
    for scenario in ["train", "test", "mc:3"] {
        let clik = simulate_json(
            &["--scenario", scenario, "--controller", "clik"],
            dir.path(),
        );
        let gfs = simulate_json(&["--scenario", scenario, "--controller", "gfs"], dir.path());
        for key in ["effort", "rmse", "fitness", "max_position_error"] {
            assert_rel(f(&gfs, key), f(&clik, key), 1e-9, key);
        }
    }
}

/// Round-trips `Genome::neutral()` through a JSON file: the GFS then equals plain CLIK.
#[test]
fn neutral_genome_file_matches_plain_clik() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("neutral.json"), Genome::neutral().to_json()).unwrap();
    for scenario in ["train", "test"] {
        let clik = simulate_json(
            &["--scenario", scenario, "--controller", "clik"],
            dir.path(),
        );
        let gfs = simulate_json(
            &[
                "--scenario",
                scenario,
                "--controller",
                "gfs",
                "--genome",
                "neutral.json",
                "--trace",
                "gfs.csv",
            ],
            dir.path(),
        );
        assert_eq!(gfs["genome"], "neutral.json");
        for key in ["effort", "rmse", "fitness"] {
            assert_rel(f(&gfs, key), f(&clik, key), 1e-9, key);
        }
        // The neutral GFS applies the hand-tuned gains.
        let text = fs::read_to_string(dir.path().join("gfs.csv")).unwrap();
        for line in text.lines().skip(1) {
            let r: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert!((r[14] - 1.0).abs() < 1e-9 && (r[15] - 1.0).abs() < 1e-9);
        }
    }
}

/// One bad invocation: its arguments and what stderr must name.
struct Bad {
    args: &'static [&'static str],
    needles: &'static [&'static str],
}

const SIM: [&str; 5] = ["simulate", "--trace", "out.csv", "--plot", "out.png"];

#[test]
fn bad_input_fails_cleanly_and_writes_nothing() {
    let cases = [
        Bad {
            args: &["--scenario", "mc:9999", "--controller", "clik"],
            needles: &["mc:9999", "0..200"],
        },
        Bad {
            args: &["--scenario", "foo", "--controller", "clik"],
            needles: &["foo", "train", "mc:<index>"],
        },
        Bad {
            args: &["--scenario", "train", "--controller", "pid"],
            needles: &["pid", "clik", "gfs"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "gfs",
                "--genome",
                "missing.json",
            ],
            needles: &["missing.json", "genome"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "gfs",
                "--genome",
                "malformed.json",
            ],
            needles: &["malformed.json", "genome JSON"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--genome",
                "malformed.json",
            ],
            needles: &["--genome", "controller `clik`", "only applies to `gfs`"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "neutral",
                "--genome",
                "malformed.json",
            ],
            needles: &["--genome", "controller `neutral`", "only applies to `gfs`"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--config",
                "bad.toml",
            ],
            needles: &["bad.toml", "TOML parse error", "line 2"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--config",
                "unknown.toml",
            ],
            needles: &["unknown.toml", "unknown field `kpp`", "kp0"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--config",
                "negative.toml",
            ],
            needles: &["negative.toml", "controller.kp0", "-1", "[0, "],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--config",
                "badtype.json",
            ],
            needles: &["badtype.json", "expected f64", "\"kd0\": \"ten\""],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--config",
                "cfg.yaml",
            ],
            needles: &["cfg.yaml", ".toml", ".json"],
        },
        Bad {
            args: &[
                "--scenario",
                "train",
                "--controller",
                "clik",
                "--config",
                "absent.toml",
            ],
            needles: &["absent.toml", "cannot read"],
        },
        Bad {
            args: &[
                "--scenario",
                "mc:3",
                "--controller",
                "clik",
                "--config",
                "few.toml",
            ],
            needles: &["mc:3", "0..2"],
        },
    ];
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    fs::write(p.join("malformed.json"), "{ this is not json").unwrap();
    fs::write(p.join("bad.toml"), "[controller]\nkp0 = = 3\n").unwrap();
    fs::write(p.join("unknown.toml"), "[controller]\nkpp = 3.0\n").unwrap();
    fs::write(p.join("negative.toml"), "[controller]\nkp0 = -1.0\n").unwrap();
    fs::write(
        p.join("badtype.json"),
        "{\n  \"controller\": {\n    \"kd0\": \"ten\"\n  }\n}\n",
    )
    .unwrap();
    fs::write(p.join("cfg.yaml"), "controller: {}\n").unwrap();
    fs::write(p.join("few.toml"), "[monte_carlo]\ncount = 2\n").unwrap();
    let inputs = files_in(p);

    for case in &cases {
        let mut args = SIM.to_vec();
        args.extend_from_slice(case.args);
        let out = gfsclik(&args, p);
        let err = stderr(&out);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.starts_with("error:"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        for needle in case.needles {
            assert!(err.contains(needle), "{args:?}: no `{needle}` in:\n{err}");
        }
        assert!(stdout(&out).is_empty(), "{args:?} printed to stdout");
        assert_eq!(files_in(p), inputs, "{args:?} left files behind");
    }
}

/// A path to something that never ends (a device) is refused before anything is read, for
/// `--config` and `--optimizer-config` alike (a regular file over the cap: by its size, in the
/// study crate's tests).
#[cfg(unix)]
#[test]
fn config_files_over_the_cap_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::os::unix::fs::symlink("/dev/zero", p.join("z.toml")).unwrap();
    for args in [
        &[
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "clik",
            "--config",
            "z.toml",
        ][..],
        &[
            "train",
            "--optimizer-config",
            "z.toml",
            "--budget",
            "40",
            "--out",
            "r",
        ][..],
    ] {
        let out = gfsclik(args, p);
        assert!(!out.status.success(), "{args:?} accepted /dev/zero");
        let err = stderr(&out);
        // A device is refused by its type, before anything is read (the cap would stop a
        // read of it too, but a pipe may never deliver the byte past it).
        assert!(
            err.contains("`z.toml` is a character device: expected a regular file"),
            "{args:?}: {err}"
        );
    }
    assert!(!p.join("r").exists());
}

#[test]
fn bad_output_paths_fail_before_simulating() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let base = ["simulate", "--scenario", "train", "--controller", "clik"];
    let cases: [(&[&str], &[&str]); 5] = [
        (&["--plot", "fig.jpg"], &["fig.jpg", ".svg", ".png"]),
        (&["--plot", "fig"], &["fig", ".svg", ".png"]),
        (
            &["--trace", "nowhere/t.csv"],
            &["nowhere", "does not exist"],
        ),
        (&["--trace", "."], &["directory"]),
        (
            &["--trace", "same.svg", "--plot", "same.svg"],
            &["same.svg", "must end in .csv"],
        ),
    ];
    for (extra, needles) in cases {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        let out = gfsclik(&args, p);
        let err = stderr(&out);
        assert!(!out.status.success(), "{args:?} succeeded");
        for needle in needles {
            assert!(err.contains(needle), "{args:?}: no `{needle}` in:\n{err}");
        }
        assert!(files_in(p).is_empty(), "{args:?} left files behind");
    }
}

#[test]
fn an_existing_trace_is_untouched_on_failure_and_replaced_on_success() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    fs::write(p.join("trace.csv"), "precious").unwrap();
    fs::write(p.join("fig.svg"), "precious too").unwrap();
    fs::write(p.join("negative.toml"), "[controller]\nkp0 = -1.0\n").unwrap();
    let before = files_in(p);
    for extra in [
        &["--config", "negative.toml"][..],
        &["--scenario", "mc:100000"][..],
        &["--plot", "fig.gif"][..],
    ] {
        let mut args = vec![
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "clik",
            "--trace",
            "trace.csv",
            "--plot",
            "fig.svg",
        ];
        args.extend_from_slice(extra);
        let out = gfsclik(&args, p);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert_eq!(fs::read_to_string(p.join("trace.csv")).unwrap(), "precious");
        assert_eq!(
            fs::read_to_string(p.join("fig.svg")).unwrap(),
            "precious too"
        );
        assert_eq!(files_in(p), before);
    }
    ok(
        &[
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "clik",
            "--trace",
            "trace.csv",
        ],
        p,
    );
    let text = fs::read_to_string(p.join("trace.csv")).unwrap();
    assert!(text.starts_with(HEADER));
    assert_eq!(files_in(p), before);
}

#[test]
fn scenarios_lists_train_test_and_monte_carlo() {
    let dir = tempfile::tempdir().unwrap();
    let text = ok(&["scenarios"], dir.path());
    for needle in ["train", "test", "mc:0", "mc:4", "pick", "place", "--all"] {
        assert!(text.contains(needle), "no `{needle}` in:\n{text}");
    }
    assert!(!text.contains("mc:5 "));

    let v: Value =
        serde_json::from_str(&ok(&["scenarios", "--json", "--all"], dir.path())).unwrap();
    let list = v["scenarios"].as_array().unwrap();
    assert_eq!(v["monte_carlo_count"], 200);
    assert_eq!(list.len(), 202);
    assert_eq!(list[0]["name"], "train");
    assert_eq!(list[1]["name"], "test");
    assert_eq!(list[201]["name"], "mc:199");
    for s in list {
        for key in [
            "q0_rad",
            "pick_m",
            "place_m",
            "duration_s",
            "start_end_effector_m",
        ] {
            assert!(s.get(key).is_some(), "no `{key}` in {s}");
        }
    }
    // The listed training scenario is the one simulated.
    let sim = simulate_json(&["--scenario", "train", "--controller", "clik"], dir.path());
    assert_rel(
        f(&list[0], "duration_s"),
        f(&sim, "duration_s"),
        1e-9,
        "train duration",
    );

    fs::write(dir.path().join("few.toml"), "[monte_carlo]\ncount = 3\n").unwrap();
    let v: Value = serde_json::from_str(&ok(
        &["scenarios", "--json", "--all", "--config", "few.toml"],
        dir.path(),
    ))
    .unwrap();
    assert_eq!(v["scenarios"].as_array().unwrap().len(), 5);
}

#[test]
fn config_output_parses_back_and_reproduces_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let toml_text = ok(&["config"], p);
    let parsed: Config = toml::from_str(&toml_text).unwrap();
    assert_eq!(parsed, Config::default());
    fs::write(p.join("full.toml"), &toml_text).unwrap();

    let json_text = ok(&["config", "--json"], p);
    let parsed: Config = serde_json::from_str(&json_text).unwrap();
    assert_eq!(parsed, Config::default());
    fs::write(p.join("full.json"), &json_text).unwrap();

    let default = simulate_json(&["--scenario", "test", "--controller", "clik"], p);
    for file in ["full.toml", "full.json"] {
        let v = simulate_json(
            &[
                "--scenario",
                "test",
                "--controller",
                "clik",
                "--config",
                file,
            ],
            p,
        );
        assert_rel(f(&v, "effort"), f(&default, "effort"), 0.0, file);
        assert_rel(f(&v, "rmse"), f(&default, "rmse"), 0.0, file);
    }

    // A partial config changes only what it names, and `config --config` shows the merge.
    fs::write(p.join("part.toml"), "[controller]\nkp0 = 55.5\n").unwrap();
    let merged: Config = toml::from_str(&ok(&["config", "--config", "part.toml"], p)).unwrap();
    let mut expected = Config::default();
    expected.controller.kp0 = 55.5;
    assert_eq!(merged, expected);
    let v = simulate_json(
        &[
            "--scenario",
            "test",
            "--controller",
            "clik",
            "--config",
            "part.toml",
        ],
        p,
    );
    assert!((f(&v, "effort") - f(&default, "effort")).abs() > 1e-6);
}

#[test]
fn help_documents_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let top = ok(&["--help"], dir.path());
    for needle in ["simulate", "scenarios", "config", "Examples"] {
        assert!(top.contains(needle), "no `{needle}` in:\n{top}");
    }
    let sim = ok(&["simulate", "--help"], dir.path());
    for needle in [
        "--scenario",
        "--controller",
        "--genome",
        "neutral",
        "--config",
        "--trace",
        "--plot",
        ".svg",
        "--json",
        "mc:<index>",
    ] {
        assert!(sim.contains(needle), "no `{needle}` in:\n{sim}");
    }
    ok(&["scenarios", "--help"], dir.path());
    ok(&["config", "--help"], dir.path());
}

#[test]
fn a_failing_episode_is_reported_traced_and_plotted() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    // Far too stiff for the time step: the closed loop blows up within a few steps.
    fs::write(
        p.join("unstable.toml"),
        "[controller]\nkp0 = 1000000.0\nkd0 = 0.0\n[simulation]\ndt_s = 0.02\n",
    )
    .unwrap();
    let v = simulate_json(
        &[
            "--scenario",
            "test",
            "--controller",
            "clik",
            "--config",
            "unstable.toml",
            "--trace",
            "t.csv",
            "--plot",
            "f.png",
        ],
        p,
    );
    assert!(f(&v, "fitness").is_finite());
    assert!(f(&v, "fitness") >= 1e10, "no penalty in {v}");
    let rows = fs::read_to_string(p.join("t.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows as u64, v["steps"].as_u64().unwrap());
    let png = fs::read(p.join("f.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");

    let table = ok(
        &[
            "simulate",
            "--scenario",
            "test",
            "--controller",
            "clik",
            "--config",
            "unstable.toml",
        ],
        p,
    );
    assert!(
        table.contains("DIVERGED") || table.contains("VIOLATED"),
        "{table}"
    );
}

/// A genome file with a gene out of its range is refused, naming the gene, the value and the
/// range; nothing is written.
#[test]
fn out_of_range_gene_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let mut doc: Value = serde_json::from_str(&Genome::neutral().to_json()).unwrap();
    doc["fis_kp"]["e"]["a"] = Value::from(5.0);
    fs::write(p.join("bad_gene.json"), doc.to_string()).unwrap();
    let before = files_in(p);
    let out = gfsclik(
        &[
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "gfs",
            "--genome",
            "bad_gene.json",
            "--trace",
            "t.csv",
        ],
        p,
    );
    let err = stderr(&out);
    assert!(!out.status.success());
    for needle in ["bad_gene.json", "σ1", "5", "[0, 0.5]"] {
        assert!(err.contains(needle), "no `{needle}` in:\n{err}");
    }
    assert_eq!(files_in(p), before);
}

#[test]
fn genome_command_prints_readable_genomes() {
    let dir = tempfile::tempdir().unwrap();
    let neutral = ok(&["genome"], dir.path());
    assert_eq!(Genome::from_json(&neutral).unwrap(), Genome::neutral());
    let a = ok(&["genome", "--random", "7"], dir.path());
    let b = ok(&["genome", "--random", "7"], dir.path());
    let c = ok(&["genome", "--random", "8"], dir.path());
    assert_eq!(a, b, "the same seed gives the same genome");
    assert_ne!(a, c);
    let g = Genome::from_json(&a).unwrap();
    // --normalized decodes with the shared decoder: the genome's own normalized form maps back.
    let x: Vec<f64> = g.to_normalized().to_vec();
    fs::write(
        dir.path().join("x.json"),
        serde_json::to_string(&x).unwrap(),
    )
    .unwrap();
    let decoded = ok(&["genome", "--normalized", "x.json"], dir.path());
    assert_eq!(
        Genome::from_json(&decoded).unwrap().to_raw()[12..],
        g.to_raw()[12..]
    );
    // A random genome is a different controller from plain CLIK.
    fs::write(dir.path().join("g.json"), &a).unwrap();
    let gfs = simulate_json(
        &[
            "--scenario",
            "test",
            "--controller",
            "gfs",
            "--genome",
            "g.json",
        ],
        dir.path(),
    );
    let clik = simulate_json(&["--scenario", "test", "--controller", "clik"], dir.path());
    assert!((f(&gfs, "effort") - f(&clik, "effort")).abs() > 1e-3);
}

#[test]
fn genome_command_rejects_bad_normalized_vectors() {
    let dir = tempfile::tempdir().unwrap();
    for (content, needle) in [
        ("[1, 2]", "genome has 2 genes, expected 62"),
        ("{\"a\": 1}", "not a JSON array of numbers"),
        (&format!("[{}]", vec!["1.5"; 62].join(",")), "σ1"),
    ] {
        fs::write(dir.path().join("x.json"), content).unwrap();
        let out = gfsclik(&["genome", "--normalized", "x.json"], dir.path());
        assert!(!out.status.success());
        assert!(stderr(&out).contains(needle), "{}", stderr(&out));
        assert!(stdout(&out).is_empty());
    }
    let out = gfsclik(&["genome", "--normalized", "missing.json"], dir.path());
    assert!(!out.status.success() && stderr(&out).contains("missing.json"));
}

#[test]
fn trace_files_must_be_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out = gfsclik(
        &[
            "simulate",
            "--scenario",
            "train",
            "--controller",
            "clik",
            "--trace",
            "out.png",
        ],
        dir.path(),
    );
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("out.png") && stderr(&out).contains(".csv"),
        "{}",
        stderr(&out)
    );
    assert!(files_in(dir.path()).is_empty());
}
