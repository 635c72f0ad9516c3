//! The Monte Carlo figure, like the paper's Fig. 7: every reference path in the workspace, and
//! per trajectory the ratio GFS-CLIK / plain CLIK of control effort and of RMSE against plain
//! CLIK's value.

use super::axis::{sci, Axis};
use super::{
    bounds, check_finite, check_finite_scalar, equal_aspect, padded, quiet_corner, render_figure,
    tick, workspace_chart, Figure, PlotFormat, C_BLUE, C_GREEN, C_GREY, C_GRID, C_GRID_BOLD,
    C_ORANGE, C_PURPLE, C_RED, FAMILY,
};
use crate::error::{bail, Result};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::cmp::Ordering;

const SIZE: (u32, u32) = (2000, 1100);
/// A path colour cycle (tableau).
const PATH_COLOURS: [RGBColor; 8] = [
    C_BLUE,
    C_ORANGE,
    C_GREEN,
    C_RED,
    C_PURPLE,
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
/// GFS better (below the diagonal).
const C_BETTER: RGBColor = RGBColor(44, 140, 44);
/// Plain CLIK better (above).
const C_WORSE: RGBColor = RGBColor(214, 39, 40);

/// What the Monte Carlo figure shows. The four metric slices are per trajectory, in the same
/// order, and equally long (at least one trajectory).
#[derive(Debug)]
pub struct MonteCarloPlotInput<'a> {
    /// The reference paths, each a polyline of (x, y) in m (any number, e.g. 200).
    pub paths: &'a [Vec<[f64; 2]>],
    /// The arm's reach l1 + l2 + l3 (m), drawn as a circle around the base.
    pub reach_m: f64,
    /// Plain CLIK's control effort per trajectory (N²·m²·s).
    pub clik_effort: &'a [f64],
    /// GFS-CLIK's control effort per trajectory.
    pub gfs_effort: &'a [f64],
    /// Plain CLIK's RMSE per trajectory (m).
    pub clik_rmse: &'a [f64],
    /// GFS-CLIK's RMSE per trajectory (m).
    pub gfs_rmse: &'a [f64],
}

/// Renders the Monte Carlo figure in `format`. Fails, naming the value, on mismatched lengths,
/// no trajectories or a non-finite number.
pub fn render_monte_carlo(format: PlotFormat, input: &MonteCarloPlotInput<'_>) -> Result<Vec<u8>> {
    validate(input)?;
    render_figure(format, SIZE, &MonteCarloFigure(input))
}

fn validate(input: &MonteCarloPlotInput<'_>) -> Result<()> {
    let n = input.clik_effort.len();
    let slices = [
        ("clik_effort", input.clik_effort),
        ("gfs_effort", input.gfs_effort),
        ("clik_rmse", input.clik_rmse),
        ("gfs_rmse", input.gfs_rmse),
    ];
    if n == 0 {
        bail!("cannot plot the Monte Carlo study: clik_effort is empty (no trajectories)");
    }
    for (name, s) in slices {
        if s.len() != n {
            bail!(
                "cannot plot the Monte Carlo study: {name} has {} values but clik_effort has \
                 {n}; every metric needs one value per trajectory",
                s.len()
            );
        }
        check_finite(name, s.iter().copied())?;
    }
    check_finite_scalar("reach_m", input.reach_m)?;
    if input.reach_m <= 0.0 {
        bail!(
            "cannot plot the Monte Carlo study: reach_m is {}; it must be positive",
            input.reach_m
        );
    }
    for (i, path) in input.paths.iter().enumerate() {
        for (j, p) in path.iter().enumerate() {
            for (c, v) in ["x", "y"].iter().zip(p) {
                if !v.is_finite() {
                    bail!(
                        "cannot plot the Monte Carlo study: paths[{i}][{j}].{c} is {v}; every \
                         value must be finite"
                    );
                }
            }
        }
    }
    Ok(())
}

struct MonteCarloFigure<'a, 'b>(&'a MonteCarloPlotInput<'b>);

impl Figure for MonteCarloFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw(root, self.0)
    }
}

/// How many trajectories GFS is lower (strictly) and tied in.
fn lower_and_ties(clik: &[f64], gfs: &[f64]) -> (usize, usize) {
    let lower = clik.iter().zip(gfs).filter(|(c, g)| g < c).count();
    let ties = clik
        .iter()
        .zip(gfs)
        .filter(|(c, g)| g.partial_cmp(c) == Some(Ordering::Equal))
        .count();
    (lower, ties)
}

fn draw<DB>(root: &DrawingArea<DB, Shift>, input: &MonteCarloPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let n = input.clik_effort.len();
    let title = format!(
        "Monte Carlo study: {n} trajectories, GFS-CLIK vs plain CLIK ({} reference paths drawn)",
        input.paths.len()
    );
    let body = root
        .margin(14, 0, 0, 0)
        .titled(&title, (FAMILY, 30).into_font().color(&BLACK))?;
    let (w, _) = body.dim_in_pixel();
    let (left, right) = body.split_horizontally(w * 50 / 100);
    draw_paths(&left, input)?;
    let (top, bottom) = right.split_vertically(right.dim_in_pixel().1 / 2);
    scatter(
        &top,
        "control effort",
        "N²·m²·s",
        input.clik_effort,
        input.gfs_effort,
    )?;
    scatter(&bottom, "RMSE", "m", input.clik_rmse, input.gfs_rmse)?;
    Ok(())
}

/// One metric per trajectory as the ratio GFS-CLIK / plain CLIK against plain CLIK's value:
/// differences of a fraction of a percent, invisible on a y = x plot of values spanning the
/// whole range, read directly off the ratio axis (1 = equal, below = GFS lower).
fn scatter<DB>(
    area: &DrawingArea<DB, Shift>,
    what: &str,
    unit: &str,
    clik: &[f64],
    gfs: &[f64],
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let n = clik.len();
    let (lower, ties) = lower_and_ties(clik, gfs);
    // A zero baseline has no ratio: such a trajectory is drawn at ratio 1 only if both are 0.
    let ratio = |c: f64, g: f64| {
        if c > 0.0 {
            g / c
        } else if g.partial_cmp(&c) == Some(Ordering::Equal) {
            1.0
        } else {
            f64::NAN
        }
    };
    let ratios: Vec<f64> = clik.iter().zip(gfs).map(|(&c, &g)| ratio(c, g)).collect();
    let x_axis = Axis::auto(clik, 2.0, 0.05);
    let y_axis = Axis::auto(
        &ratios.iter().copied().chain([1.0]).collect::<Vec<_>>(),
        2.0,
        0.08,
    );
    let scale = if x_axis.is_log() { ", log x axis" } else { "" };
    let mut sorted: Vec<f64> = ratios.iter().copied().filter(|r| r.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
    let tied = if ties > 0 {
        format!(" (tied in {ties})")
    } else {
        String::new()
    };
    let caption = format!(
        "{what}: GFS lower in {lower}/{n}{tied}; median ratio {}{scale}",
        crate::text::num(median)
    );
    // The legend goes in the corner with the fewest points (in the chart's own fractions).
    let fx = |v: f64| f64::from(x_axis.map(&x_axis.clamp(v), (0, 1000))) / 1000.0;
    let fy = |v: f64| f64::from(y_axis.map(&y_axis.clamp(v), (0, 1000))) / 1000.0;
    let corner = quiet_corner(
        clik.iter().zip(&ratios).map(|(&c, &r)| (fx(c), fy(r))),
        &(0.0..1.0),
        &(0.0..1.0),
        (0.42, 0.3),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 21))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x_axis.clone(), y_axis.clone())?;
    chart
        .configure_mesh()
        .x_desc(format!("plain CLIK {what} ({unit})"))
        .y_desc(format!("{what}: GFS-CLIK / plain CLIK"))
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .bold_line_style(C_GRID_BOLD)
        .light_line_style(C_GRID)
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&|v| sci(*v))
        .y_label_formatter(&|v| sci(*v))
        .draw()?;
    let (lo, hi) = (x_axis.lo(), x_axis.hi());
    chart
        .draw_series(DashedLineSeries::new(
            [(lo, 1.0), (hi, 1.0)],
            10,
            6,
            BLACK.stroke_width(1),
        ))?
        .label("ratio 1 (equal)")
        .legend(|(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 20, y)], 6, 4, BLACK.stroke_width(1))
        });
    let groups = [
        (C_BETTER, "GFS lower (ratio < 1)", 1i8),
        (C_WORSE, "plain CLIK lower (ratio > 1)", -1),
        (C_GREY, "equal", 0),
    ];
    for (colour, label, sign) in groups {
        let points: Vec<(f64, f64)> = clik
            .iter()
            .zip(gfs)
            .zip(&ratios)
            .filter(|((c, g), _)| match sign {
                1 => g < c,
                -1 => g > c,
                _ => g.partial_cmp(c) == Some(Ordering::Equal),
            })
            .map(|((&c, _), &r)| (x_axis.clamp(c), y_axis.clamp(r)))
            .collect();
        if points.is_empty() {
            continue;
        }
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 4, colour.mix(0.75).filled())),
            )?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
    }
    chart
        .configure_series_labels()
        .position(corner)
        .background_style(WHITE.mix(0.85))
        .border_style(C_GRID_BOLD)
        .label_font((FAMILY, 15))
        .draw()?;
    Ok(())
}

fn draw_paths<DB>(area: &DrawingArea<DB, Shift>, input: &MonteCarloPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let reach = input.reach_m;
    let circle: Vec<(f64, f64)> = (0..=360)
        .map(|k| {
            let a = f64::from(k).to_radians();
            (reach * a.cos(), reach * a.sin())
        })
        .collect();
    let pts = || input.paths.iter().flatten().map(|p| (p[0], p[1]));
    let (x0, x1) = bounds(pts().map(|p| p.0).chain([-reach, reach])).unwrap_or((-1.0, 1.0));
    let (y0, y1) = bounds(pts().map(|p| p.1).chain([-reach, reach])).unwrap_or((-1.0, 1.0));
    let area = area.titled(
        &format!(
            "workspace: {} Monte Carlo reference paths",
            input.paths.len()
        ),
        (FAMILY, 21),
    )?;
    let (margin, x_label, y_label) = (12u32, 48u32, 68u32);
    let (xr, yr) = equal_aspect(
        area.dim_in_pixel(),
        (margin, x_label, y_label),
        padded(x0, x1, 0.04),
        padded(y0, y1, 0.04),
    );
    let corner = quiet_corner(pts().chain(circle.iter().copied()), &xr, &yr, (0.3, 0.16));
    let mut chart = workspace_chart(&area, (margin, x_label, y_label), xr, yr)?;
    chart
        .draw_series(DashedLineSeries::new(circle, 10, 6, C_GREY.stroke_width(2)))?
        .label(format!("reach {} m", tick(reach)))
        .legend(|(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 20, y)], 6, 4, C_GREY.stroke_width(2))
        });
    for (i, path) in input.paths.iter().enumerate() {
        let colour = PATH_COLOURS[i % PATH_COLOURS.len()].mix(0.6);
        let line: Vec<(f64, f64)> = path.iter().map(|p| (p[0], p[1])).collect();
        let anno = match line.len() {
            0 => continue,
            1 => chart.draw_series(line.iter().map(|&p| Circle::new(p, 2, colour.filled())))?,
            _ => chart.draw_series(LineSeries::new(line, colour.stroke_width(1)))?,
        };
        if i == 0 {
            anno.label("reference paths").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], C_BLUE.stroke_width(2))
            });
        }
    }
    chart
        .draw_series(std::iter::once(
            EmptyElement::at((0.0, 0.0)) + Rectangle::new([(-7, -7), (7, 7)], BLACK.filled()),
        ))?
        .label("base")
        .legend(|(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], BLACK.filled()));
    chart
        .configure_series_labels()
        .position(corner)
        .background_style(WHITE.mix(0.85))
        .border_style(C_GRID_BOLD)
        .label_font((FAMILY, 15))
        .draw()?;
    Ok(())
}
