//! A solution on a task's set against plain CLIK (`gfsclik evaluate --task … --plot`): per
//! instance the solution's control-effort ratio against its RMSE ratio to plain CLIK on the same
//! instance, plain CLIK at (1, 1), the medians marked, the quadrants counted.

use super::axis::{sci, Axis};
use super::{
    check_finite, check_finite_scalar, quiet_corner, render_figure, Figure, PlotFormat, C_BLUE,
    C_GREY, C_GRID, C_GRID_BOLD, C_ORANGE, C_PURPLE, FAMILY,
};
use crate::error::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

const SIZE: (u32, u32) = (1500, 1200);
/// Lower effort and lower RMSE than plain CLIK.
const C_BOTH: RGBColor = RGBColor(44, 140, 44);
/// Higher (or equal) effort and RMSE.
const C_NEITHER: RGBColor = RGBColor(214, 39, 40);

/// What the task figure shows. The per-instance slices are in the same order and equally long
/// (at least one instance); the ratios are the solution's value over plain CLIK's
/// ([`crate::task::ratio`]).
#[derive(Debug)]
pub struct TaskPlotInput<'a> {
    /// The task's name.
    pub task: &'a str,
    /// The set (`train` or `heldout`).
    pub split: &'a str,
    /// What the solution is (a genome file name).
    pub solution: &'a str,
    /// Effort ratio to plain CLIK per instance.
    pub effort_ratio: &'a [f64],
    /// RMSE ratio to plain CLIK per instance.
    pub rmse_ratio: &'a [f64],
    /// Whether the solution violated a limit on the instance.
    pub violated: &'a [bool],
    /// The median effort ratio over the instances.
    pub median_effort_ratio: f64,
    /// The median RMSE ratio over the instances.
    pub median_rmse_ratio: f64,
}

/// Renders the task figure in `format`. Fails, naming the value, on mismatched lengths, no
/// instances, or a non-finite or negative ratio.
pub fn render_task(format: PlotFormat, input: &TaskPlotInput<'_>) -> Result<Vec<u8>> {
    validate(input)?;
    render_figure(format, SIZE, &TaskFigure(input))
}

fn validate(input: &TaskPlotInput<'_>) -> Result<()> {
    let n = input.effort_ratio.len();
    if n == 0 {
        bail!("cannot plot the task's set: effort_ratio is empty (no instances)");
    }
    for (name, len) in [
        ("rmse_ratio", input.rmse_ratio.len()),
        ("violated", input.violated.len()),
    ] {
        if len != n {
            bail!(
                "cannot plot the task's set: {name} has {len} values but effort_ratio has {n}; \
                 every instance needs one of each"
            );
        }
    }
    for (name, s) in [
        ("effort_ratio", input.effort_ratio),
        ("rmse_ratio", input.rmse_ratio),
    ] {
        check_finite(name, s.iter().copied())?;
        if let Some(i) = s.iter().position(|&v| v < 0.0) {
            bail!(
                "cannot plot the task's set: {name}[{i}] is {}; a ratio of efforts or RMSEs is \
                 never negative",
                s[i]
            );
        }
    }
    check_finite_scalar("median_effort_ratio", input.median_effort_ratio)?;
    check_finite_scalar("median_rmse_ratio", input.median_rmse_ratio)?;
    Ok(())
}

struct TaskFigure<'a, 'b>(&'a TaskPlotInput<'b>);

impl Figure for TaskFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw(root, self.0)
    }
}

/// Which quadrant an instance is in: (effort lower, RMSE lower) than plain CLIK, strictly.
fn quadrant(e: f64, r: f64) -> (bool, bool) {
    (e < 1.0, r < 1.0)
}

fn draw<DB>(root: &DrawingArea<DB, Shift>, input: &TaskPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let n = input.effort_ratio.len();
    let title = format!(
        "task {} · {} set ({n} instances) · {} against plain CLIK",
        input.task,
        if input.split == "heldout" {
            "held-out"
        } else {
            input.split
        },
        input.solution
    );
    let title_size = (30.0 * 90.0 / title.chars().count().max(1) as f64).clamp(16.0, 30.0);
    let body = root
        .margin(14, 0, 0, 0)
        .titled(&title, (FAMILY, title_size).into_font().color(&BLACK))?;
    let with_one = |v: &[f64]| -> Vec<f64> { v.iter().copied().chain([1.0]).collect() };
    let xa = Axis::auto(&with_one(input.effort_ratio), 2.0, 0.06);
    let ya = Axis::auto(&with_one(input.rmse_ratio), 2.0, 0.06);
    let scale = match (xa.is_log(), ya.is_log()) {
        (true, true) => " (log axes)",
        (true, false) => " (log effort axis)",
        (false, true) => " (log RMSE axis)",
        (false, false) => "",
    };
    let violations = input.violated.iter().filter(|&&v| v).count();
    let caption = format!(
        "one point per instance · median ratios: effort {:.3}, RMSE {:.3} · a limit violated \
         on {violations}/{n}{scale}",
        input.median_effort_ratio, input.median_rmse_ratio
    );
    let frac = |a: &Axis, v: f64| f64::from(a.map(&a.clamp(v), (0, 1000))) / 1000.0;
    let corner = quiet_corner(
        input
            .effort_ratio
            .iter()
            .zip(input.rmse_ratio)
            .map(|(&e, &r)| (frac(&xa, e), frac(&ya, r))),
        &(0.0..1.0),
        &(0.0..1.0),
        (0.45, 0.32),
    );
    let mut chart = ratio_chart(
        &body,
        &caption,
        (&xa, &ya),
        (
            "control effort ÷ plain CLIK's on the same instance",
            "RMSE ÷ plain CLIK's on the same instance",
        ),
    )?;
    let groups = [
        ((true, true), C_BOTH, "lower effort, lower RMSE"),
        ((true, false), C_BLUE, "lower effort only"),
        ((false, true), C_ORANGE, "lower RMSE only"),
        ((false, false), C_NEITHER, "neither lower"),
    ];
    let points = || input.effort_ratio.iter().zip(input.rmse_ratio);
    for (q, colour, label) in groups {
        let pts: Vec<(f64, f64)> = points()
            .filter(|(&e, &r)| quadrant(e, r) == q)
            .map(|(&e, &r)| (xa.clamp(e), ya.clamp(r)))
            .collect();
        let count = pts.len();
        chart
            .draw_series(
                pts.into_iter()
                    .map(|p| Circle::new(p, 5, colour.mix(0.7).filled())),
            )?
            .label(format!("{label}: {count}/{n}"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, colour.filled()));
    }
    if violations > 0 {
        let pts: Vec<(f64, f64)> = points()
            .zip(input.violated)
            .filter(|(_, &v)| v)
            .map(|((&e, &r), _)| (xa.clamp(e), ya.clamp(r)))
            .collect();
        chart
            .draw_series(
                pts.into_iter()
                    .map(|p| Cross::new(p, 8, BLACK.stroke_width(2))),
            )?
            .label(format!("a limit violated: {violations}/{n}"))
            .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
    }
    chart
        .draw_series(std::iter::once(
            EmptyElement::at((1.0, 1.0)) + Rectangle::new([(-8, -8), (8, 8)], BLACK.filled()),
        ))?
        .label("plain CLIK (1, 1)")
        .legend(|(x, y)| Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], BLACK.filled()));
    let median = (
        xa.clamp(input.median_effort_ratio),
        ya.clamp(input.median_rmse_ratio),
    );
    chart.draw_series(std::iter::once(TriangleMarker::new(
        median,
        19,
        BLACK.filled(),
    )))?;
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            median,
            15,
            C_PURPLE.filled(),
        )))?
        .label(format!(
            "medians ({:.3}, {:.3})",
            input.median_effort_ratio, input.median_rmse_ratio
        ))
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 9, C_PURPLE.filled()));
    chart
        .configure_series_labels()
        .position(corner)
        .background_style(WHITE.mix(0.88))
        .border_style(C_GRID_BOLD)
        .label_font((FAMILY, 19))
        .draw()?;
    Ok(())
}

/// The chart both ratio figures draw on: effort ratio against RMSE ratio to plain CLIK, the
/// mesh, and the dashed lines ratio = 1 (plain CLIK's effort and RMSE).
fn ratio_chart<'a, DB>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    (xa, ya): (&Axis, &Axis),
    (x_desc, y_desc): (&str, &str),
) -> Result<ChartContext<'a, DB, Cartesian2d<Axis, Axis>>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 22))
        .margin(16)
        .margin_right(36)
        .x_label_area_size(64)
        .y_label_area_size(100)
        .build_cartesian_2d(xa.clone(), ya.clone())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FAMILY, 18))
        .axis_desc_style((FAMILY, 21))
        .bold_line_style(C_GRID_BOLD)
        .light_line_style(C_GRID)
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&|v| sci(*v))
        .y_label_formatter(&|v| sci(*v))
        .draw()?;
    for (a, b) in [
        ((1.0, ya.lo()), (1.0, ya.hi())),
        ((xa.lo(), 1.0), (xa.hi(), 1.0)),
    ] {
        chart.draw_series(DashedLineSeries::new([a, b], 10, 6, C_GREY.stroke_width(2)))?;
    }
    Ok(chart)
}

/// One entry's runs on the Pareto figure of a task: per run (seed) the median held-out effort
/// and RMSE ratios to plain CLIK.
#[derive(Debug)]
pub struct ParetoSeries<'a> {
    /// The entry's id.
    pub label: &'a str,
    /// (median effort ratio, median RMSE ratio) of each run.
    pub points: &'a [(f64, f64)],
}

/// What the Pareto figure of a task shows (`leaderboard/pareto-<task>.svg`).
#[derive(Debug)]
pub struct ParetoPlotInput<'a> {
    /// The run target (`paths/train`, `train`, …).
    pub target: &'a str,
    /// Every entry with runs.
    pub series: &'a [ParetoSeries<'a>],
}

/// Twelve distinct colours (tab10, then navy and olive-brown): one per entry of the committed
/// board; the markers ([`PARETO_MARKERS`]) cycle with another period, so no two of its twelve
/// entries share both, and a grey print still tells neighbours apart.
const PARETO_COLOURS: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(31, 31, 120),
    RGBColor(120, 90, 20),
];

/// The markers of the Pareto figure: circle, triangle, cross, diamond, in turn.
const PARETO_MARKERS: usize = 4;

/// Entry `i`'s colour and marker in the Pareto figure.
pub fn pareto_style(i: usize) -> (RGBColor, usize) {
    (
        PARETO_COLOURS[i % PARETO_COLOURS.len()],
        (i + i / PARETO_COLOURS.len()) % PARETO_MARKERS,
    )
}

/// Renders the Pareto figure: one point per run, one colour per entry, plain CLIK at (1, 1).
/// Fails, naming the entry, on no points or a non-finite or negative ratio.
pub fn render_pareto(format: PlotFormat, input: &ParetoPlotInput<'_>) -> Result<Vec<u8>> {
    if input.series.iter().all(|s| s.points.is_empty()) {
        bail!(
            "cannot plot the Pareto figure of {}: no run has a point",
            input.target
        );
    }
    for s in input.series {
        for &(e, r) in s.points {
            if !(e.is_finite() && r.is_finite() && e >= 0.0 && r >= 0.0) {
                bail!(
                    "cannot plot the Pareto figure of {}: entry `{}` has the point ({}, {}); \
                     ratios must be finite and >= 0",
                    input.target,
                    s.label,
                    gfsclik_env::error::fmt_num(e),
                    gfsclik_env::error::fmt_num(r)
                );
            }
        }
    }
    render_figure(format, SIZE, &ParetoFigure(input))
}

struct ParetoFigure<'a, 'b>(&'a ParetoPlotInput<'b>);

impl Figure for ParetoFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw_pareto(root, self.0)
    }
}

fn draw_pareto<DB>(root: &DrawingArea<DB, Shift>, input: &ParetoPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let title = format!(
        "{} · held-out set · one point per run (median over the instances)",
        input.target
    );
    let body = root
        .margin(14, 0, 0, 0)
        .titled(&title, (FAMILY, 28).into_font().color(&BLACK))?;
    let all = || input.series.iter().flat_map(|s| s.points.iter());
    let xs: Vec<f64> = all().map(|p| p.0).chain([1.0]).collect();
    let ys: Vec<f64> = all().map(|p| p.1).chain([1.0]).collect();
    let xa = Axis::auto(&xs, 2.0, 0.08);
    let ya = Axis::auto(&ys, 2.0, 0.08);
    let frac = |a: &Axis, v: f64| f64::from(a.map(&a.clamp(v), (0, 1000))) / 1000.0;
    let corner = quiet_corner(
        all().map(|&(e, r)| (frac(&xa, e), frac(&ya, r))),
        &(0.0..1.0),
        &(0.0..1.0),
        (0.4, 0.3),
    );
    let mut chart = ratio_chart(
        &body,
        "below 1 on an axis: better than plain CLIK (hand-tuned gains) on the same instances",
        (&xa, &ya),
        (
            "median held-out effort ÷ plain CLIK's",
            "median held-out RMSE ÷ plain CLIK's",
        ),
    )?;
    for (i, s) in input.series.iter().enumerate() {
        if s.points.is_empty() {
            continue;
        }
        let (colour, marker) = pareto_style(i);
        let label = format!("{} ({} runs)", s.label, s.points.len());
        let at = s
            .points
            .iter()
            .map(|&(e, r)| (xa.clamp(e), ya.clamp(r)))
            .collect::<Vec<_>>();
        let style = colour.mix(0.8).filled();
        let solid = colour.filled();
        let edge = colour.stroke_width(3);
        match marker {
            0 => chart
                .draw_series(at.iter().map(|&p| Circle::new(p, 8, style)))?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 7, solid)),
            1 => chart
                .draw_series(at.iter().map(|&p| TriangleMarker::new(p, 10, style)))?
                .label(label)
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 9, solid)),
            2 => chart
                .draw_series(at.iter().map(|&p| Cross::new(p, 8, edge)))?
                .label(label)
                .legend(move |(x, y)| Cross::new((x + 10, y), 7, edge)),
            _ => chart
                .draw_series(at.iter().map(|&p| {
                    EmptyElement::at(p)
                        + Polygon::new(vec![(0, -10), (10, 0), (0, 10), (-10, 0)], style)
                }))?
                .label(label)
                .legend(move |(x, y)| {
                    Polygon::new(
                        vec![(x + 10, y - 8), (x + 18, y), (x + 10, y + 8), (x + 2, y)],
                        solid,
                    )
                }),
        };
    }
    chart
        .draw_series(std::iter::once(
            EmptyElement::at((1.0, 1.0)) + Rectangle::new([(-9, -9), (9, 9)], BLACK.filled()),
        ))?
        .label("plain CLIK (1, 1)")
        .legend(|(x, y)| Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], BLACK.filled()));
    chart
        .configure_series_labels()
        .position(corner)
        .background_style(WHITE.mix(0.88))
        .border_style(C_GRID_BOLD)
        .label_font((FAMILY, 19))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input<'a>(e: &'a [f64], r: &'a [f64], v: &'a [bool]) -> TaskPlotInput<'a> {
        TaskPlotInput {
            task: "paths",
            split: "heldout",
            solution: "genome g.json",
            effort_ratio: e,
            rmse_ratio: r,
            violated: v,
            median_effort_ratio: 1.0,
            median_rmse_ratio: 1.0,
        }
    }

    fn render(format: PlotFormat, input: &TaskPlotInput<'_>) -> Vec<u8> {
        let bytes = render_task(format, input).unwrap_or_else(|e| panic!("{e:#}"));
        match format {
            PlotFormat::Png => assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n"),
            PlotFormat::Svg => assert!(bytes.starts_with(b"<svg")),
        }
        bytes
    }

    #[test]
    fn renders_normal_wide_and_single_sets() {
        let n = 201;
        let e: Vec<f64> = (0..n)
            .map(|i| 0.9 + 0.2 * ((i * 37) % n) as f64 / n as f64)
            .collect();
        let r: Vec<f64> = (0..n)
            .map(|i| 0.8 + 0.5 * ((i * 11) % n) as f64 / n as f64)
            .collect();
        let v: Vec<bool> = (0..n).map(|i| i % 50 == 7).collect();
        for format in [PlotFormat::Svg, PlotFormat::Png] {
            let svg = render(format, &input(&e, &r, &v));
            if format == PlotFormat::Svg {
                let text = String::from_utf8(svg).unwrap_or_default();
                for needle in [
                    "plain CLIK (1, 1)",
                    "a limit violated: 4/201",
                    "held-out set",
                ] {
                    assert!(text.contains(needle), "no `{needle}` in the SVG");
                }
            }
        }
        // Three decades of RMSE ratio (a diverging run) → log axis; a zero ratio; one point.
        let mut wide = r.clone();
        wide[3] = 2e3;
        wide[4] = 0.0;
        render(PlotFormat::Png, &input(&e, &wide, &v));
        render(PlotFormat::Svg, &input(&[1.0], &[1.0], &[false]));
    }

    #[test]
    fn bad_input_is_refused_with_the_value() {
        let err = |e: &[f64], r: &[f64], v: &[bool]| {
            format!(
                "{:#}",
                render_task(PlotFormat::Svg, &input(e, r, v)).unwrap_err()
            )
        };
        assert!(err(&[], &[], &[]).contains("empty"));
        let msg = err(&[1.0, 2.0], &[1.0], &[false, false]);
        assert!(
            msg.contains("rmse_ratio has 1 values but effort_ratio has 2"),
            "{msg}"
        );
        let msg = err(&[1.0, f64::NAN], &[1.0, 1.0], &[false, false]);
        assert!(msg.contains("effort_ratio[1] is NaN"), "{msg}");
        let msg = err(&[1.0], &[-0.5], &[false]);
        assert!(msg.contains("rmse_ratio[0] is -0.5"), "{msg}");
        let mut i = input(&[1.0], &[1.0], &[false]);
        i.median_rmse_ratio = f64::INFINITY;
        let msg = format!("{:#}", render_task(PlotFormat::Svg, &i).unwrap_err());
        assert!(msg.contains("median_rmse_ratio"), "{msg}");
    }

    #[test]
    fn pareto_renders_one_point_per_run_and_refuses_bad_points() {
        let a = [(0.99, 1.4), (0.98, 1.6)];
        let b = [(1.0, 1.0)];
        let series = [
            ParetoSeries {
                label: "ga",
                points: &a,
            },
            ParetoSeries {
                label: "cmaes",
                points: &b,
            },
            ParetoSeries {
                label: "empty",
                points: &[],
            },
        ];
        let input = ParetoPlotInput {
            target: "paths/train",
            series: &series,
        };
        let png = render_pareto(PlotFormat::Png, &input).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
        let svg = render_pareto(PlotFormat::Svg, &input).unwrap();
        assert!(String::from_utf8(svg).unwrap().contains("ga (2 runs)"));
        // Every point at (1, 1): a degenerate range still renders.
        let one = [ParetoSeries {
            label: "x",
            points: &b,
        }];
        render_pareto(
            PlotFormat::Png,
            &ParetoPlotInput {
                target: "t",
                series: &one,
            },
        )
        .unwrap();
        let bad = [(f64::NAN, 1.0)];
        let err = render_pareto(
            PlotFormat::Png,
            &ParetoPlotInput {
                target: "t",
                series: &[ParetoSeries {
                    label: "nan",
                    points: &bad,
                }],
            },
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("`nan`") && err.contains("NaN"), "{err}");
        // A huge coordinate in the compact number format, not 300 digits.
        let huge = [(-1e300, 1.0)];
        let err = render_pareto(
            PlotFormat::Png,
            &ParetoPlotInput {
                target: "t",
                series: &[ParetoSeries {
                    label: "huge",
                    points: &huge,
                }],
            },
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("(-1e300, 1)"), "{err}");
        let err = render_pareto(
            PlotFormat::Png,
            &ParetoPlotInput {
                target: "t",
                series: &[ParetoSeries {
                    label: "e",
                    points: &[],
                }],
            },
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("no run"), "{err}");
    }
}
