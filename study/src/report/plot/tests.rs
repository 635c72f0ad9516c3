//! Rendering tests of every figure: valid SVG and PNG for normal and degenerate input, clear
//! errors for empty or non-finite input. With `GFSCLIK_PLOT_SAMPLES=<dir>` the normal figures
//! are also written there as PNG, for looking at.

use super::*;
use gfsclik_env::config::Config;
use gfsclik_env::control::{ConstantScheduler, FuzzyScheduler};
use gfsclik_env::episode::{self, PreparedScenario};
use gfsclik_env::genome::{Genome, GENOME_LEN};
use gfsclik_env::scenario::ScenarioId;

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

fn assert_valid(format: PlotFormat, bytes: &[u8]) {
    match format {
        PlotFormat::Svg => {
            let text = std::str::from_utf8(bytes).expect("SVG is UTF-8");
            assert!(text.starts_with("<svg"), "{}", &text[..text.len().min(80)]);
            assert!(text.trim_end().ends_with("</svg>"));
        }
        PlotFormat::Png => {
            assert!(bytes.len() > 1000);
            assert_eq!(&bytes[..8], PNG_MAGIC);
        }
    }
}

/// Renders in both formats, checks them and optionally saves the PNG as `name`.
fn both(name: &str, render: impl Fn(PlotFormat) -> Result<Vec<u8>>) {
    for format in [PlotFormat::Svg, PlotFormat::Png] {
        let bytes = render(format).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert_valid(format, &bytes);
        if format == PlotFormat::Png {
            if let Some(dir) = std::env::var_os("GFSCLIK_PLOT_SAMPLES") {
                let dir = std::path::PathBuf::from(dir);
                std::fs::create_dir_all(&dir).expect("sample dir");
                std::fs::write(dir.join(format!("{name}.png")), &bytes).expect("write sample");
            }
        }
    }
}

fn error_of(result: Result<Vec<u8>>) -> String {
    match result {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{e:#}"),
    }
}

/// A fixed, non-neutral genome so that the GFS differs from plain CLIK.
fn some_genome() -> Genome {
    let x: Vec<f64> = (0..GENOME_LEN)
        .map(|i| (0.37 * (i as f64 + 1.0)).sin() * 0.6)
        .collect();
    Genome::from_normalized(&x).expect("genome")
}

struct Episodes {
    cfg: Config,
    scenario: gfsclik_env::scenario::Scenario,
    clik: EpisodeResult,
    gfs: EpisodeResult,
}

fn episodes(id: ScenarioId) -> Episodes {
    let cfg = Config::default();
    let scenario = id.build(&cfg).expect("scenario");
    let prepared = PreparedScenario::new(&cfg, &scenario).expect("prepared");
    let clik = episode::run(&prepared, &mut ConstantScheduler, true);
    let mut fuzzy = FuzzyScheduler::new(some_genome(), cfg.scheduler.gain_scale);
    let gfs = episode::run(&prepared, &mut fuzzy, true);
    Episodes {
        cfg,
        scenario,
        clik,
        gfs,
    }
}

fn comparison_input<'a>(
    e: &'a Episodes,
    clik_rows: &'a [TraceRow],
    gfs_rows: &'a [TraceRow],
) -> ComparisonPlotInput<'a> {
    ComparisonPlotInput {
        scenario: &e.scenario,
        arm: &e.cfg.arm,
        clik_rows,
        gfs_rows,
        clik: &e.clik,
        gfs: &e.gfs,
        position_error_limit_m: e.cfg.fitness.position_error_limit_m,
    }
}

#[test]
fn comparison_renders_train_and_test() {
    for (name, id) in [
        ("comparison_train", ScenarioId::Train),
        ("comparison_test", ScenarioId::Test),
    ] {
        let e = episodes(id);
        let clik_rows = e.clik.trace.clone().unwrap_or_default();
        let gfs_rows = e.gfs.trace.clone().unwrap_or_default();
        assert!(!clik_rows.is_empty() && !gfs_rows.is_empty());
        let input = comparison_input(&e, &clik_rows, &gfs_rows);
        both(name, |f| render_comparison(f, &input));
    }
}

#[test]
fn comparison_degenerate_and_bad_input() {
    let e = episodes(ScenarioId::Train);
    let rows = e.clik.trace.clone().unwrap_or_default();
    // A single row each.
    let one = &rows[..1];
    let input = comparison_input(&e, one, one);
    both("comparison_single_row", |f| render_comparison(f, &input));
    // Empty trace: a clear error.
    let input = comparison_input(&e, &[], &rows);
    let msg = error_of(render_comparison(PlotFormat::Png, &input));
    assert!(msg.contains("clik_rows is empty"), "{msg}");
    // A NaN torque is named.
    let mut bad = rows.clone();
    bad[7].tau[1] = f64::NAN;
    let input = comparison_input(&e, &rows, &bad);
    let msg = error_of(render_comparison(PlotFormat::Svg, &input));
    assert!(msg.contains("gfs_rows[7].tau2 is NaN"), "{msg}");
    let mut input = comparison_input(&e, &rows, &rows);
    input.position_error_limit_m = f64::INFINITY;
    let msg = error_of(render_comparison(PlotFormat::Svg, &input));
    assert!(msg.contains("position_error_limit_m is inf"), "{msg}");
}

/// `n` synthetic Monte Carlo paths (a bent line each) and metrics.
fn mc_data(n: usize) -> (Vec<Vec<[f64; 2]>>, [Vec<f64>; 4]) {
    let paths = (0..n)
        .map(|i| {
            let a = i as f64 * 0.7;
            let (x0, y0) = (0.6 * a.cos(), 0.6 * a.sin().abs() + 0.1);
            let (x1, y1) = (0.9 * (a * 1.3).cos(), 0.8 * (a * 0.9).sin().abs() + 0.05);
            (0..=20)
                .map(|k| {
                    let s = f64::from(k) / 20.0;
                    let bend = 0.15 * (std::f64::consts::PI * s).sin();
                    [x0 + (x1 - x0) * s, y0 + (y1 - y0) * s + bend]
                })
                .collect()
        })
        .collect();
    let clik_e: Vec<f64> = (0..n)
        .map(|i| 60.0 + 25.0 * (i as f64 * 0.31).sin().abs())
        .collect();
    let gfs_e: Vec<f64> = clik_e
        .iter()
        .enumerate()
        .map(|(i, c)| c * (0.85 + 0.1 * (i as f64).cos().abs()))
        .collect();
    let clik_r: Vec<f64> = (0..n)
        .map(|i| 0.01 + 0.02 * (i as f64 * 0.17).cos().abs())
        .collect();
    let gfs_r: Vec<f64> = clik_r
        .iter()
        .enumerate()
        .map(|(i, c)| c * (0.8 + 0.4 * (i as f64 * 0.53).sin().abs()))
        .collect();
    (paths, [clik_e, gfs_e, clik_r, gfs_r])
}

fn mc_input<'a>(paths: &'a [Vec<[f64; 2]>], m: &'a [Vec<f64>; 4]) -> MonteCarloPlotInput<'a> {
    MonteCarloPlotInput {
        paths,
        reach_m: 1.2,
        clik_effort: &m[0],
        gfs_effort: &m[1],
        clik_rmse: &m[2],
        gfs_rmse: &m[3],
    }
}

#[test]
fn monte_carlo_renders() {
    let (paths, m) = mc_data(200);
    both("monte_carlo", |f| {
        render_monte_carlo(f, &mc_input(&paths, &m))
    });
    // Four decades of effort (one diverged run) → log axes; a zero RMSE; ties.
    let (paths, mut m) = mc_data(50);
    m[0][3] = 5e5;
    m[1][3] = 3e5;
    m[2][0] = 0.0;
    m[3][0] = 0.0;
    m[3][5] = m[2][5];
    both("monte_carlo_wide", |f| {
        render_monte_carlo(f, &mc_input(&paths, &m))
    });
}

#[test]
fn monte_carlo_degenerate_and_bad_input() {
    // One trajectory, identical values, a one-point path and an empty path.
    let paths = vec![vec![[0.5, 0.5]], Vec::new()];
    let m = [vec![70.0], vec![70.0], vec![0.0], vec![0.0]];
    both("monte_carlo_single", |f| {
        render_monte_carlo(f, &mc_input(&paths, &m))
    });
    // No paths at all.
    both("monte_carlo_no_paths", |f| {
        render_monte_carlo(f, &mc_input(&[], &m))
    });

    let empty = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    let msg = error_of(render_monte_carlo(
        PlotFormat::Png,
        &mc_input(&paths, &empty),
    ));
    assert!(msg.contains("empty"), "{msg}");
    let short = [vec![1.0, 2.0], vec![1.0], vec![1.0, 2.0], vec![1.0, 2.0]];
    let msg = error_of(render_monte_carlo(
        PlotFormat::Png,
        &mc_input(&paths, &short),
    ));
    assert!(
        msg.contains("gfs_effort has 1 values but clik_effort has 2"),
        "{msg}"
    );
    let nan = [
        vec![1.0, 2.0],
        vec![1.0, 2.0],
        vec![1.0, f64::NAN],
        vec![1.0, 2.0],
    ];
    let msg = error_of(render_monte_carlo(PlotFormat::Svg, &mc_input(&paths, &nan)));
    assert!(msg.contains("clik_rmse[1] is NaN"), "{msg}");
    let bad_path = vec![vec![[0.0, f64::INFINITY]]];
    let ok = [vec![1.0], vec![1.0], vec![1.0], vec![1.0]];
    let msg = error_of(render_monte_carlo(
        PlotFormat::Svg,
        &mc_input(&bad_path, &ok),
    ));
    assert!(msg.contains("paths[0][0].y is inf"), "{msg}");
    let mut input = mc_input(&paths, &ok);
    input.reach_m = 0.0;
    let msg = error_of(render_monte_carlo(PlotFormat::Svg, &input));
    assert!(msg.contains("reach_m"), "{msg}");
}

#[test]
fn convergence_renders() {
    // A GA-like curve: penalised (1e15+) at first, then converging to ~60.
    let ga: Vec<(u64, f64)> = (0..60u64)
        .map(|b| {
            let e = (b + 1) * 50;
            let j = if b < 3 {
                3e15 / (b as f64 + 1.0)
            } else {
                60.0 + 40.0 * (-(b as f64) / 8.0).exp()
            };
            (e, j)
        })
        .collect();
    let cma: Vec<(u64, f64)> = (0..40u64)
        .map(|b| ((b + 1) * 75, 62.0 + 30.0 * (-(b as f64) / 5.0).exp()))
        .collect();
    let curves: [(&str, &[(u64, f64)]); 2] = [("GA (Table 2)", &ga), ("CMA-ES", &cma)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: Some(("plain CLIK", 67.69)),
        title: None,
    };
    both("convergence", |f| render_convergence(f, &input));
    // Only converged values: one panel.
    let curves: [(&str, &[(u64, f64)]); 1] = [("CMA-ES", &cma)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: Some(("plain CLIK", 67.69)),
        title: None,
    };
    both("convergence_narrow", |f| render_convergence(f, &input));
}

#[test]
fn convergence_degenerate_and_bad_input() {
    let single: [(u64, f64); 1] = [(100, 61.5)];
    let curves: [(&str, &[(u64, f64)]); 1] = [("GA", &single)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: None,
        title: None,
    };
    both("convergence_single", |f| render_convergence(f, &input));
    // Equal values, a zero-evaluation start, baseline equal to the curve.
    let flat: [(u64, f64); 3] = [(0, 60.0), (10, 60.0), (20, 60.0)];
    let curves: [(&str, &[(u64, f64)]); 1] = [("GA", &flat)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: Some(("plain CLIK", 60.0)),
        title: None,
    };
    both("convergence_flat", |f| render_convergence(f, &input));
    // Only penalised values, J = 0, unsorted points.
    let odd: [(u64, f64); 3] = [(20, 0.0), (0, 1e16), (10, 2e15)];
    let curves: [(&str, &[(u64, f64)]); 1] = [("GA", &odd)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: Some(("plain CLIK", 67.0)),
        title: None,
    };
    both("convergence_odd", |f| render_convergence(f, &input));

    let none: [(&str, &[(u64, f64)]); 0] = [];
    let input = ConvergencePlotInput {
        curves: &none,
        baseline: None,
        title: None,
    };
    let msg = error_of(render_convergence(PlotFormat::Png, &input));
    assert!(msg.contains("no curves"), "{msg}");
    let curves: [(&str, &[(u64, f64)]); 2] = [("GA", &single), ("CMA-ES", &[])];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: None,
        title: None,
    };
    let msg = error_of(render_convergence(PlotFormat::Png, &input));
    assert!(msg.contains("(`CMA-ES`) has no points"), "{msg}");
    let nan: [(u64, f64); 2] = [(1, 70.0), (2, f64::NAN)];
    let curves: [(&str, &[(u64, f64)]); 1] = [("GA", &nan)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: None,
        title: None,
    };
    let msg = error_of(render_convergence(PlotFormat::Svg, &input));
    assert!(
        msg.contains("(`GA`) point 1") && msg.contains("NaN"),
        "{msg}"
    );
    let curves: [(&str, &[(u64, f64)]); 1] = [("GA", &single)];
    let input = ConvergencePlotInput {
        curves: &curves,
        baseline: Some(("plain CLIK", f64::INFINITY)),
        title: None,
    };
    let msg = error_of(render_convergence(PlotFormat::Svg, &input));
    assert!(msg.contains("baseline `plain CLIK` is inf"), "{msg}");
}

/// The operating points of the GFS episode of `e` (its trace through the scenario's own
/// `fis_inputs_of_trace`).
fn operating_points(e: &Episodes) -> Vec<[f64; 2]> {
    let prepared = PreparedScenario::new(&e.cfg, &e.scenario).expect("prepared");
    prepared.fis_inputs_of_trace(e.gfs.trace.as_deref().unwrap_or_default())
}

fn controller_input<'a>(
    genome: &'a Genome,
    name: &'a str,
    visits: &'a [OperatingPoints<'a>],
) -> ControllerPlotInput<'a> {
    ControllerPlotInput {
        genome,
        gain_scale: Config::default().scheduler.gain_scale,
        name,
        visits,
    }
}

#[test]
fn neutral_surfaces_are_flat_at_one() {
    let neutral = Genome::neutral();
    let data = controller_data(&controller_input(&neutral, "neutral", &[])).expect("data");
    for s in &data.surfaces {
        assert_eq!(s.e.len(), SURFACE_POINTS);
        assert_eq!(s.edot.len(), SURFACE_POINTS);
        assert_eq!(s.e.first().map(|v| v.to_bits()), Some(0.0_f64.to_bits()));
        assert_eq!(s.e.last().map(|v| v.to_bits()), Some(1.0_f64.to_bits()));
        assert_eq!(
            s.edot.first().map(|v| v.to_bits()),
            Some((-1.0_f64).to_bits())
        );
        assert_eq!(s.edot.last().map(|v| v.to_bits()), Some(1.0_f64.to_bits()));
        assert_eq!(s.values.len(), SURFACE_POINTS);
        for row in &s.values {
            assert_eq!(row.len(), SURFACE_POINTS);
            for v in row {
                assert!((v - 1.0).abs() <= 1e-12, "{v}");
            }
        }
        let (lo, hi) = s.range();
        assert!(hi - lo <= 2e-12, "{lo} .. {hi}");
    }
    // Every rule of the neutral genome says M.
    for cells in &data.rules {
        assert!(cells
            .iter()
            .all(|c| c.label == gfsclik_env::fuzzy::Label::M));
        assert!(cells.iter().all(|c| c.fired.is_none()));
    }
}

#[test]
fn surfaces_are_the_genomes_fis_outputs() {
    let g = some_genome();
    let data = controller_data(&controller_input(&g, "g", &[])).expect("data");
    let (lo, hi) = data.surfaces[0].range();
    assert!(
        hi - lo > 0.1,
        "a non-neutral genome has a non-flat K_p surface"
    );
    for (f, s) in data.surfaces.iter().enumerate() {
        for j in (0..SURFACE_POINTS).step_by(7) {
            for i in (0..SURFACE_POINTS).step_by(5) {
                let u = g.fis_outputs(s.e[i], s.edot[j])[f];
                assert_eq!(s.values[j][i].to_bits(), (2.0 * u).to_bits());
            }
        }
    }
}

#[test]
fn rule_grid_matches_the_genome() {
    let g = some_genome();
    let raw = g.to_raw();
    let data = controller_data(&controller_input(&g, "g", &[])).expect("data");
    for (f, cells) in data.rules.iter().enumerate() {
        assert_eq!(cells.len(), 25);
        let mut seen = std::collections::BTreeSet::new();
        for c in cells {
            // The gene's own name says which rule it is: Table 1 has rows ė and columns e.
            let spec = gfsclik_env::genome::gene_spec(c.sigma - 1);
            let fis = if f == 0 { "FIS1 (Kp)" } else { "FIS2 (Kd)" };
            let labels = gfsclik_env::fuzzy::LABELS;
            assert_eq!(
                spec.name,
                format!("{fis} rule e={}, edot={}", labels[c.col], labels[c.row])
            );
            assert_eq!(
                (c.label.index() as f64 + 1.0).to_bits(),
                raw[c.sigma - 1].to_bits(),
                "σ{}",
                c.sigma
            );
            seen.insert(c.sigma);
        }
        let first = 13 + 25 * f;
        assert_eq!(seen, (first..first + 25).collect());
    }
    // σ13 (FIS1, e = VS, ė = VS) is the top-left cell; σ14 (ė = S) the one below it.
    assert_eq!((data.rules[0][0].row, data.rules[0][0].col), (0, 0));
    assert_eq!(data.rules[0][0].sigma, 13);
    assert_eq!(data.rules[0][5].sigma, 14);
    assert_eq!(data.rules[1][1].sigma, 43);
}

#[test]
fn rule_firing_counts_the_operating_points() {
    let e = episodes(ScenarioId::Test);
    let points = operating_points(&e);
    let g = some_genome();
    let visits = [OperatingPoints {
        label: "testing",
        points: &points,
    }];
    let data = controller_data(&controller_input(&g, "g", &visits)).expect("data");
    for (f, cells) in data.rules.iter().enumerate() {
        let fis = if f == 0 { g.fis_kp() } else { g.fis_kd() };
        // The rules that fire at the first point (the start error) fired at least once.
        let mu_e = fis.e.memberships(points[0][0]);
        let mu_d = fis.edot.memberships(points[0][1]);
        for c in cells {
            let share = c.fired.expect("visits given");
            assert!((0.0..=1.0).contains(&share));
            if mu_e[c.col].min(mu_d[c.row]) > 0.0 {
                assert!(share > 0.0, "σ{}", c.sigma);
            }
        }
        // Each point fires 1 to 4 rules.
        let total: f64 = cells.iter().map(|c| c.fired.unwrap_or(0.0)).sum();
        assert!((1.0 - 1e-9..=4.0 + 1e-9).contains(&total), "{total}");
    }
}

#[test]
fn controller_figures_render() {
    let train = episodes(ScenarioId::Train);
    let test = episodes(ScenarioId::Test);
    let (p_train, p_test) = (operating_points(&train), operating_points(&test));
    let visits = [
        OperatingPoints {
            label: "training",
            points: &p_train,
        },
        OperatingPoints {
            label: "testing",
            points: &p_test,
        },
    ];
    let g = some_genome();
    let input = controller_input(&g, "a fixed test genome", &visits);
    both("controller_membership", |f| render_membership(f, &input));
    both("controller_rules_surfaces", |f| {
        render_rules_surfaces(f, &input)
    });
    both("controller_sheet", |f| render_controller_sheet(f, &input));
    let neutral = Genome::neutral();
    let input = controller_input(&neutral, "the neutral genome", &[]);
    both("controller_sheet_neutral", |f| {
        render_controller_sheet(f, &input)
    });
}

#[test]
fn controller_bad_input_is_refused() {
    let g = some_genome();
    let bad = [[0.5, 1.5]];
    let visits = [OperatingPoints {
        label: "odd",
        points: &bad,
    }];
    let msg = error_of(render_controller_sheet(
        PlotFormat::Png,
        &controller_input(&g, "g", &visits),
    ));
    assert!(msg.contains("odd") && msg.contains("1.5"), "{msg}");
    let nan = [[f64::NAN, 0.0]];
    let visits = [OperatingPoints {
        label: "nan",
        points: &nan,
    }];
    let msg = error_of(render_membership(
        PlotFormat::Png,
        &controller_input(&g, "g", &visits),
    ));
    assert!(msg.contains("NaN"), "{msg}");
    let mut input = controller_input(&g, "g", &[]);
    input.gain_scale = 0.0;
    let msg = error_of(render_rules_surfaces(PlotFormat::Svg, &input));
    assert!(msg.contains("gain scale"), "{msg}");
}

/// The SVG of the one-episode figure of `e`'s GFS run.
fn episode_svg(e: &Episodes) -> String {
    let rows = e.gfs.trace.clone().unwrap_or_default();
    let input = PlotInput {
        scenario: &e.scenario,
        arm: &e.cfg.arm,
        rows: &rows,
        result: &e.gfs,
        genome: Some("some"),
        position_error_limit_m: e.cfg.fitness.position_error_limit_m,
    };
    both(
        &format!("episode_{}", e.scenario.name.replace(['/', ':'], "_")),
        |f| render(f, &input),
    );
    String::from_utf8(render(PlotFormat::Svg, &input).expect("svg")).expect("utf-8")
}

#[test]
fn conveyor_figures_draw_the_belt_for_both_cases() {
    use gfsclik_env::task::{Split, TaskName};
    use gfsclik_env::trajectory::BeltEnd;
    let mut seen = (false, false);
    for index in 0..12 {
        let e = episodes(ScenarioId::Instance {
            task: TaskName::Conveyor,
            split: Split::Heldout,
            index,
        });
        let belt = e
            .scenario
            .trajectory
            .belt
            .as_ref()
            .expect("a conveyor instance has a belt");
        let case = match belt.moving {
            BeltEnd::Pick => &mut seen.0,
            BeltEnd::Place => &mut seen.1,
        };
        if *case {
            continue;
        }
        *case = true;
        let svg = episode_svg(&e);
        for label in ["belt, ", "object on the belt", "meeting point (t = "] {
            assert!(
                svg.contains(label),
                "{}: no {label:?} in the figure",
                e.scenario.name
            );
        }
        let rows_c = e.clik.trace.clone().unwrap_or_default();
        let rows_g = e.gfs.trace.clone().unwrap_or_default();
        let input = comparison_input(&e, &rows_c, &rows_g);
        let name = format!("comparison_{}", e.scenario.name.replace(['/', ':'], "_"));
        both(&name, |f| render_comparison(f, &input));
        let svg = String::from_utf8(render_comparison(PlotFormat::Svg, &input).expect("svg"))
            .expect("utf-8");
        assert!(svg.contains("belt (its point over 0–T)"), "{name}");
    }
    assert_eq!(seen, (true, true), "12 held-out instances hold both cases");
    // A static scenario's figures have no belt.
    let e = episodes(ScenarioId::Test);
    assert!(!episode_svg(&e).contains("belt"));
}
