//! The `--plot` figure, like the paper's Fig. 3–6: the workspace (reference and actual paths,
//! arm poses, start/pick/place), then joint angles, torques, position error and gain
//! multipliers over time. Rendered in memory as SVG or PNG.

use crate::error::{bail, Result, StudyError};
use gfsclik_env::arm::ArmParams;
use gfsclik_env::episode::{EpisodeResult, TraceRow};
use gfsclik_env::scenario::Scenario;
use gfsclik_env::trajectory::Trajectory;
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use crate::text::num;

mod axis;
mod comparison;
mod controller;
mod convergence;
mod intervals;
mod monte_carlo;
mod profile;
mod task;

pub use comparison::{render_comparison, ComparisonPlotInput};
pub use controller::{
    controller_data, render_controller_sheet, render_membership, render_rules_surfaces,
    ControllerData, ControllerPlotInput, OperatingPoints, RuleCell, Surface, SURFACE_POINTS,
};
pub use convergence::{render_convergence, ConvergencePlotInput};
pub use intervals::{render_intervals, IntervalPlotInput, IntervalRow};
pub use monte_carlo::{render_monte_carlo, MonteCarloPlotInput};
pub use profile::{render_profile, ProfileCurve, ProfilePlotInput};
pub use task::{render_pareto, render_task, ParetoPlotInput, ParetoSeries, TaskPlotInput};

/// DejaVu Sans (see study/assets/fonts/DejaVu-LICENSE.txt), embedded so the figure needs no system font.
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
const SIZE: (u32, u32) = (2000, 1150);

/// Output format of the figure, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotFormat {
    /// Scalable vector graphics.
    Svg,
    /// Portable network graphics.
    Png,
}

impl PlotFormat {
    /// The format named by the extension of `path` (`.svg` or `.png`, any case).
    pub fn from_path(path: &Path) -> Result<Self> {
        match crate::files::extension(path).as_deref() {
            Some("svg") => Ok(Self::Svg),
            Some("png") => Ok(Self::Png),
            other => bail!(
                "plot file `{}` has {}: expected `.svg` or `.png`",
                path.display(),
                match other {
                    Some(e) => format!("the unsupported extension `.{e}`"),
                    None => "no extension".to_string(),
                }
            ),
        }
    }
}

/// What the figure shows.
#[derive(Debug)]
pub struct PlotInput<'a> {
    /// The scenario simulated.
    pub scenario: &'a Scenario,
    /// The plant's arm (for drawing poses and joint limits).
    pub arm: &'a ArmParams,
    /// The trace, one row per control step.
    pub rows: &'a [TraceRow],
    /// The episode's metrics (for the title).
    pub result: &'a EpisodeResult,
    /// Genome label for gfs (`neutral` or a file name); `None` for plain CLIK.
    pub genome: Option<&'a str>,
    /// Position error limit of the fitness (m), drawn when the error comes near it.
    pub position_error_limit_m: f64,
}

/// Renders the figure in `format`.
pub fn render(format: PlotFormat, input: &PlotInput<'_>) -> Result<Vec<u8>> {
    render_figure(format, SIZE, &EpisodeFigure(input))
}

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static;
}

/// The single-episode figure of [`render`].
struct EpisodeFigure<'a, 'b>(&'a PlotInput<'b>);

impl Figure for EpisodeFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw(root, self.0)
    }
}

/// Renders `figure` at `size` pixels as SVG or PNG, in memory.
fn render_figure(format: PlotFormat, size: (u32, u32), figure: &impl Figure) -> Result<Vec<u8>> {
    register_embedded_font()?;
    match format {
        PlotFormat::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                figure.draw(&root)?;
                root.present()
                    .map_err(|e| StudyError::Plot(format!("cannot finish the SVG: {e}")))?;
            }
            Ok(text.into_bytes())
        }
        PlotFormat::Png => {
            let (w, h) = size;
            let mut pixels = vec![0u8; w as usize * h as usize * 3];
            {
                let backend = BitMapBackend::<plotters::backend::RGBPixel>::with_buffer_and_format(
                    &mut pixels,
                    size,
                )
                .map_err(|e| StudyError::Plot(format!("cannot create the bitmap: {e}")))?;
                let root = backend.into_drawing_area();
                figure.draw(&root)?;
                root.present()
                    .map_err(|e| StudyError::Plot(format!("cannot finish the bitmap: {e}")))?;
            }
            let mut png = Vec::new();
            image::ImageEncoder::write_image(
                image::codecs::png::PngEncoder::new(&mut png),
                &pixels,
                w,
                h,
                image::ColorType::Rgb8,
            )
            .map_err(|e| StudyError::Plot(format!("cannot encode the PNG: {e}")))?;
            Ok(png)
        }
    }
}

fn register_embedded_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        bail!("the embedded font DejaVuSans.ttf could not be loaded")
    }
}

// Tableau-like colours that stay distinct on white.
const C_BLUE: RGBColor = RGBColor(31, 119, 180);
const C_ORANGE: RGBColor = RGBColor(255, 127, 14);
const C_GREEN: RGBColor = RGBColor(44, 160, 44);
const C_RED: RGBColor = RGBColor(214, 39, 40);
const C_PURPLE: RGBColor = RGBColor(148, 103, 189);
const C_GREY: RGBColor = RGBColor(120, 120, 120);
const C_GRID: RGBColor = RGBColor(232, 232, 232);
const C_GRID_BOLD: RGBColor = RGBColor(200, 200, 200);
const JOINT_COLOURS: [RGBColor; 3] = [C_BLUE, C_ORANGE, C_GREEN];

/// At most this many points per time series (every k-th step, plus the last).
const MAX_POINTS: usize = 2500;

fn draw<DB>(root: &DrawingArea<DB, Shift>, input: &PlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let r = input.result;
    let controller = match input.genome {
        None => "plain CLIK (hand-tuned gains)".to_string(),
        Some("neutral") => "GFS (neutral genome)".to_string(),
        Some(g) => format!("GFS (genome {g})"),
    };
    let mut title = format!(
        "scenario {} · {} · effort {} N²·m²·s · RMSE {} m · J = {}",
        r.scenario,
        controller,
        num(r.effort),
        num(r.rmse),
        num(r.fitness)
    );
    if let Some(v) = &r.joint_limit {
        title.push_str(&format!(
            " · joint {} limit at {} s",
            v.joint,
            num(v.time_s)
        ));
    }
    if let Some(d) = &r.divergence {
        title.push_str(&format!(" · diverged at {} s", num(d.time_s)));
    }
    // Shrink the title font for long titles (long genome paths) so that it fits the width.
    let title_size = (30.0 * 120.0 / title.chars().count().max(1) as f64).clamp(16.0, 30.0);
    let body = root
        .margin(14, 0, 0, 0)
        .titled(&title, (FAMILY, title_size).into_font().color(&BLACK))?;
    let (w, _) = body.dim_in_pixel();
    let (left, right) = body.split_horizontally(w * 55 / 100);
    draw_workspace(&left, input)?;

    let panels = right.split_evenly((4, 1));
    let rows = decimate(input.rows);
    let t_end = input
        .scenario
        .trajectory
        .duration_s
        .max(r.duration_s)
        .max(rows.last().map_or(0.0, |row| row.t));
    let t_range = 0.0..t_end;

    // Joint angles with their limits.
    let limits = input.arm.joint_limits_rad;
    let q_series: Vec<Series> = (0..3)
        .map(|j| Series {
            label: format!("q{}", j + 1),
            colour: JOINT_COLOURS[j],
            points: rows.iter().map(|row| (row.t, row.q[j])).collect(),
            dashed: false,
            width: 2,
        })
        .collect();
    let mut limit_values: Vec<f64> = Vec::new();
    for &y in limits.iter().flatten() {
        if !limit_values.iter().any(|v| (v - y).abs() < 1e-12) {
            limit_values.push(y);
        }
    }
    let hlines: Vec<HLine> = limit_values
        .iter()
        .enumerate()
        .map(|(i, &y)| HLine {
            y,
            colour: C_GREY,
            label: (i == 0).then(|| "joint limits".to_string()),
            dashed: true,
        })
        .collect();
    let q_extra: Vec<f64> = limits.iter().flatten().copied().collect();
    time_panel(
        &panels[0],
        "joint angles",
        "q (rad)",
        t_range.clone(),
        &q_series,
        &hlines,
        &q_extra,
    )?;

    let tau_series: Vec<Series> = (0..3)
        .map(|j| Series {
            label: format!("τ{}", j + 1),
            colour: JOINT_COLOURS[j],
            points: rows.iter().map(|row| (row.t, row.tau[j])).collect(),
            dashed: false,
            width: 2,
        })
        .collect();
    time_panel(
        &panels[1],
        "joint torques",
        "τ (N·m)",
        t_range.clone(),
        &tau_series,
        &[],
        &[0.0],
    )?;

    let err_mm: Vec<(f64, f64)> = rows
        .iter()
        .map(|row| {
            let dx = row.xd[0] - row.x[0];
            let dy = row.xd[1] - row.x[1];
            (row.t, 1e3 * dx.hypot(dy))
        })
        .collect();
    let max_err = err_mm.iter().map(|p| p.1).fold(0.0, f64::max);
    let limit_mm = 1e3 * input.position_error_limit_m;
    let err_lines = if max_err > 0.5 * limit_mm {
        vec![HLine {
            y: limit_mm,
            colour: C_RED,
            label: Some("position limit".into()),
            dashed: true,
        }]
    } else {
        Vec::new()
    };
    time_panel(
        &panels[2],
        "end-effector position error",
        "‖x_d − x‖ (mm)",
        t_range.clone(),
        &[Series {
            label: "‖x_d − x‖".into(),
            colour: C_RED,
            points: err_mm,
            dashed: false,
            width: 2,
        }],
        &err_lines,
        &[0.0],
    )?;

    let gain_series = vec![
        Series {
            label: "K_p / K_p⁰".into(),
            colour: C_BLUE,
            points: rows.iter().map(|row| (row.t, row.kp)).collect(),
            dashed: false,
            width: 2,
        },
        Series {
            label: "K_d / K_d⁰".into(),
            colour: C_PURPLE,
            points: rows.iter().map(|row| (row.t, row.kd)).collect(),
            dashed: false,
            width: 2,
        },
    ];
    time_panel(
        &panels[3],
        "gain multipliers",
        "multiplier",
        t_range,
        &gain_series,
        &[],
        &[0.0, 2.0],
    )?;
    Ok(())
}

/// A line in a time panel.
struct Series {
    label: String,
    colour: RGBColor,
    points: Vec<(f64, f64)>,
    dashed: bool,
    width: u32,
}

/// A horizontal line across a time panel (1 px wide).
struct HLine {
    y: f64,
    colour: RGBColor,
    label: Option<String>,
    dashed: bool,
}

/// Every k-th row so that at most [`MAX_POINTS`] remain, always keeping the last.
fn decimate(rows: &[TraceRow]) -> Vec<TraceRow> {
    let stride = rows.len().div_ceil(MAX_POINTS).max(1);
    let mut out: Vec<TraceRow> = rows.iter().step_by(stride).copied().collect();
    if let Some(last) = rows.last() {
        if out.last().map(|r| r.t) != Some(last.t) {
            out.push(*last);
        }
    }
    out
}

/// The corner of the plot whose box of `(width, height)` (fractions of the ranges) covers the
/// fewest points, for the legend.
fn quiet_corner(
    points: impl Iterator<Item = (f64, f64)>,
    xr: &Range<f64>,
    yr: &Range<f64>,
    (fw, fh): (f64, f64),
) -> SeriesLabelPosition {
    let (dx, dy) = (xr.end - xr.start, yr.end - yr.start);
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let mut counts = [0usize; 4];
    for (x, y) in points {
        let u = (x - xr.start) / dx;
        let v = (y - yr.start) / dy;
        for (count, (_, right, top)) in counts.iter_mut().zip(&corners) {
            let in_x = if *right { u >= 1.0 - fw } else { u <= fw };
            let in_y = if *top { v >= 1.0 - fh } else { v <= fh };
            if in_x && in_y {
                *count += 1;
            }
        }
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    corners[best].0.clone()
}

/// An axis tick label: at most 3 decimals, no trailing zeros, no "-0".
fn tick(v: f64) -> String {
    if v.abs() < 5e-4 {
        return "0".into();
    }
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The min and max of `values`, if any, ignoring non-finite and absurd (> 10¹²) values so that
/// a diverging run still gets usable axes.
fn bounds(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite() && v.abs() <= 1e12)
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `[lo, hi]` widened by `frac` of its span on each side (and made non-empty).
fn padded(lo: f64, hi: f64, frac: f64) -> Range<f64> {
    let span = hi - lo;
    if span.abs() < 1e-12 {
        let d = (lo.abs() * 0.1).max(1e-3);
        return (lo - d)..(hi + d);
    }
    (lo - frac * span)..(hi + frac * span)
}

fn time_panel<DB>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    t_range: Range<f64>,
    series: &[Series],
    hlines: &[HLine],
    include: &[f64],
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    time_panel_with(
        area,
        &Panel {
            caption,
            y_desc,
            x_desc: Some("t (s)"),
            legend_inside: true,
        },
        t_range,
        series,
        hlines,
        include,
    )
}

/// Text and legend placement of a time panel.
struct Panel<'a> {
    caption: &'a str,
    y_desc: &'a str,
    /// The x-axis description; `None` leaves the axis undescribed (stacked panels).
    x_desc: Option<&'a str>,
    /// Whether to draw plotters' legend in the quietest corner (else the caller draws one).
    legend_inside: bool,
}

fn time_panel_with<DB>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel<'_>,
    t_range: Range<f64>,
    series: &[Series],
    hlines: &[HLine],
    include: &[f64],
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (lo, hi) = bounds(
        series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(hlines.iter().map(|h| h.y))
            .chain(include.iter().copied()),
    )
    .unwrap_or((0.0, 1.0));
    let t_range = if t_range.end > t_range.start {
        t_range
    } else {
        0.0..1.0
    };
    let y_range = padded(lo, hi, 0.06);
    let corner = quiet_corner(
        series.iter().flat_map(|s| s.points.iter().copied()),
        &t_range,
        &y_range,
        (0.2, 0.12 * (series.len() + hlines.len()) as f64 + 0.04),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(panel.caption, (FAMILY, 20))
        .margin_left(10)
        .margin_right(20)
        .margin_top(4)
        .margin_bottom(4)
        .x_label_area_size(if panel.x_desc.is_some() { 42 } else { 26 })
        .y_label_area_size(78)
        .build_cartesian_2d(t_range.clone(), y_range)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_desc.unwrap_or(""))
        .y_desc(panel.y_desc)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .bold_line_style(C_GRID_BOLD)
        .light_line_style(C_GRID)
        .x_labels(12)
        .y_labels(6)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()?;
    for h in hlines {
        let colour = h.colour;
        let ends = [(t_range.start, h.y), (t_range.end, h.y)];
        let anno = if h.dashed {
            chart.draw_series(DashedLineSeries::new(ends, 8, 5, colour.stroke_width(1)))?
        } else {
            chart.draw_series(LineSeries::new(ends, colour.stroke_width(1)))?
        };
        if let Some(label) = &h.label {
            let dashed = h.dashed;
            anno.label(label.as_str()).legend(move |(x, y)| {
                let style = colour.stroke_width(1);
                let dash = if dashed { 6 } else { 20 };
                DashedPathElement::new(vec![(x, y), (x + 20, y)], dash, 4, style)
            });
        }
    }
    for s in series {
        let style = s.colour.stroke_width(s.width);
        let anno = if s.dashed {
            chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 9, 6, style))?
        } else {
            chart.draw_series(LineSeries::new(s.points.iter().copied(), style))?
        };
        let dash = if s.dashed { 6 } else { 20 };
        anno.label(s.label.as_str()).legend(move |(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 20, y)], dash, 4, style)
        });
    }
    if panel.legend_inside {
        chart
            .configure_series_labels()
            .position(corner)
            .background_style(WHITE.mix(0.85))
            .border_style(C_GRID_BOLD)
            .label_font((FAMILY, 14))
            .draw()?;
    }
    Ok(())
}

fn draw_workspace<DB>(area: &DrawingArea<DB, Shift>, input: &PlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let traj = &input.scenario.trajectory;
    let reference: Vec<(f64, f64)> = (0..=400)
        .map(|k| {
            let p = traj.path(f64::from(k) / 400.0)[0];
            (p.x, p.y)
        })
        .collect();
    let rows = decimate(input.rows);
    let actual: Vec<(f64, f64)> = rows.iter().map(|r| (r.x[0], r.x[1])).collect();
    let n = input.rows.len();
    let pose_rows: Vec<&TraceRow> = if n == 0 {
        Vec::new()
    } else {
        let mut idx: Vec<usize> = (0..5).map(|i| i * (n - 1) / 4).collect();
        idx.dedup();
        idx.into_iter().map(|i| &input.rows[i]).collect()
    };
    let poses: Vec<(f64, Vec<(f64, f64)>)> = pose_rows
        .iter()
        .map(|row| {
            let r = input.arm.forward_kinematics(&Vector3::from(row.q));
            let mut pts = vec![(0.0, 0.0)];
            pts.extend(r.iter().map(|p| (p.x, p.y)));
            (row.t, pts)
        })
        .collect();
    let start = input.scenario.start_end_effector(input.arm);
    let (pick, place) = (traj.pick_point(), traj.place_point());
    let belt = belt_line(traj);

    let xs = reference
        .iter()
        .chain(&actual)
        .chain(poses.iter().flat_map(|p| p.1.iter()))
        .chain(&belt)
        .map(|p| p.0)
        .chain([0.0, start.x]);
    let ys = reference
        .iter()
        .chain(&actual)
        .chain(poses.iter().flat_map(|p| p.1.iter()))
        .chain(&belt)
        .map(|p| p.1)
        .chain([0.0, start.y]);
    let (x0, x1) = bounds(xs).unwrap_or((-1.0, 1.0));
    let (y0, y1) = bounds(ys).unwrap_or((-1.0, 1.0));

    let area = area.titled(
        "workspace: reference and actual end-effector paths, arm poses",
        (FAMILY, 20),
    )?;
    let (margin, x_label, y_label) = (12u32, 48u32, 68u32);
    let (xr, yr) = equal_aspect(
        area.dim_in_pixel(),
        (margin, x_label, y_label),
        padded(x0, x1, 0.06),
        padded(y0, y1, 0.06),
    );

    let corner = quiet_corner(
        reference
            .iter()
            .chain(&actual)
            .chain(poses.iter().flat_map(|p| p.1.iter()))
            .copied(),
        &xr,
        &yr,
        (0.3, 0.25),
    );
    let mut chart = workspace_chart(&area, (margin, x_label, y_label), xr, yr)?;
    let pose_times: Vec<f64> = poses.iter().map(|p| p.0).collect();
    draw_belt(&mut chart, traj, &pose_times, true)?;

    // Arm poses, lighter for earlier times.
    let count = poses.len();
    for (i, (t, pts)) in poses.iter().enumerate() {
        let shade = if count > 1 {
            0.35 + 0.65 * i as f64 / (count - 1) as f64
        } else {
            1.0
        };
        let grey = (200.0 - 160.0 * shade) as u8;
        let colour = RGBColor(grey, grey, grey);
        let anno = chart.draw_series(std::iter::once(PathElement::new(
            pts.clone(),
            colour.stroke_width(3),
        )))?;
        if i + 1 == count {
            anno.label("arm poses (darker = later)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                });
        }
        chart.draw_series(
            pts.iter()
                .skip(1)
                .take(2)
                .map(|&p| Circle::new(p, 5, colour.filled())),
        )?;
        if let Some(&ee) = pts.last() {
            chart.draw_series(std::iter::once(Circle::new(ee, 4, colour.stroke_width(2))))?;
            chart.draw_series(std::iter::once(
                EmptyElement::at(ee)
                    + Text::new(
                        format!("t = {t:.1} s"),
                        (8, 6),
                        (FAMILY, 14).into_font().color(&C_GREY),
                    ),
            ))?;
        }
    }
    chart
        .draw_series(std::iter::once(
            EmptyElement::at((0.0, 0.0)) + Rectangle::new([(-7, -7), (7, 7)], BLACK.filled()),
        ))?
        .label("base")
        .legend(|(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], BLACK.filled()));

    // The actual path first, so that the dashed reference stays visible on top of it.
    chart
        .draw_series(LineSeries::new(actual, C_RED.stroke_width(3)))?
        .label("actual end-effector path x")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], C_RED.stroke_width(3)));
    chart
        .draw_series(DashedLineSeries::new(
            reference.iter().copied(),
            10,
            6,
            BLACK.stroke_width(2),
        ))?
        .label("reference path x_d")
        .legend(|(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 20, y)], 6, 4, BLACK.stroke_width(2))
        });

    chart
        .draw_series(std::iter::once(Circle::new(
            (start.x, start.y),
            8,
            C_GREEN.filled(),
        )))?
        .label("start (end effector at q0)")
        .legend(|(x, y)| Circle::new((x + 10, y), 6, C_GREEN.filled()));
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (pick.x, pick.y),
            10,
            C_BLUE.filled(),
        )))?
        .label("pick point")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 7, C_BLUE.filled()));
    chart
        .draw_series(std::iter::once(Cross::new(
            (place.x, place.y),
            9,
            C_PURPLE.stroke_width(4),
        )))?
        .label("place point")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, C_PURPLE.stroke_width(3)));

    chart
        .configure_series_labels()
        .position(corner)
        .background_style(WHITE.mix(0.85))
        .border_style(C_GRID_BOLD)
        .label_font((FAMILY, 15))
        .draw()?;
    Ok(())
}

/// The belt's colour in the workspace figures.
const C_BELT: RGBColor = RGBColor(166, 118, 64);

/// A conveyor trajectory's belt as drawn: the segment its moving point covers over the episode
/// [0, T] (m); empty without a belt.
fn belt_line(traj: &Trajectory) -> Vec<(f64, f64)> {
    traj.belt_segment()
        .map_or_else(Vec::new, |s| s.iter().map(|p| (p.x, p.y)).collect())
}

/// Draws a conveyor trajectory's belt: the segment the moving point covers over the episode (an
/// arrowhead at its end shows the direction), the object on the belt at each of `times` while
/// the belt carries it (before the pick, or after the release), and the meeting point.
/// `legend`: label the three for the chart's series legend. Nothing without a belt.
fn draw_belt<DB>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    traj: &Trajectory,
    times: &[f64],
    legend: bool,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let Some(belt) = &traj.belt else {
        return Ok(());
    };
    let line = belt_line(traj);
    let anno = chart.draw_series(std::iter::once(PathElement::new(
        line.clone(),
        C_BELT.mix(0.55).stroke_width(9),
    )))?;
    if legend {
        anno.label(format!(
            "belt, {} m/s (its point over 0–T)",
            num(belt.speed_mps)
        ))
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], C_BELT.mix(0.55).stroke_width(7))
        });
    }
    if let Some(&end) = line.last() {
        chart.draw_series(std::iter::once(TriangleMarker::new(
            end,
            8,
            C_BELT.filled(),
        )))?;
    }
    let objects: Vec<(f64, f64)> = times
        .iter()
        .filter(|&&t| belt.carries_object_at(t))
        .map(|&t| {
            let p = belt.point_at(t);
            (p.x, p.y)
        })
        .collect();
    if !objects.is_empty() {
        let anno =
            chart.draw_series(objects.iter().map(|&p| {
                EmptyElement::at(p) + Rectangle::new([(-6, -6), (6, 6)], C_BELT.filled())
            }))?;
        if legend {
            anno.label("object on the belt (at the pose times)")
                .legend(|(x, y)| {
                    Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], C_BELT.filled())
                });
        }
    }
    let meet = belt.point_at(belt.meet_s);
    let anno = chart.draw_series(std::iter::once(Circle::new(
        (meet.x, meet.y),
        11,
        C_BELT.stroke_width(3),
    )))?;
    if legend {
        anno.label(format!("meeting point (t = {} s)", num(belt.meet_s)))
            .legend(|(x, y)| Circle::new((x + 10, y), 7, C_BELT.stroke_width(3)));
    }
    Ok(())
}

/// Equal aspect ratio for a chart of `dim` pixels with `(margin, x_label, y_label)` areas: widens
/// the range whose units-per-pixel is smaller, keeping both centred.
/// A chart of the workspace (x, y in m) with the common mesh, for the figures that draw paths.
fn workspace_chart<'a, DB>(
    area: &'a DrawingArea<DB, Shift>,
    (margin, x_label, y_label): (u32, u32, u32),
    xr: Range<f64>,
    yr: Range<f64>,
) -> Result<
    ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin(margin)
        .x_label_area_size(x_label)
        .y_label_area_size(y_label)
        .build_cartesian_2d(xr, yr)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .bold_line_style(C_GRID_BOLD)
        .light_line_style(C_GRID)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()?;
    Ok(chart)
}

fn equal_aspect(
    (w, h): (u32, u32),
    (margin, x_label, y_label): (u32, u32, u32),
    xr: Range<f64>,
    yr: Range<f64>,
) -> (Range<f64>, Range<f64>) {
    let pw = f64::from(w.saturating_sub(2 * margin + y_label).max(1));
    let ph = f64::from(h.saturating_sub(2 * margin + x_label).max(1));
    let (dx, dy) = (xr.end - xr.start, yr.end - yr.start);
    let scale = (dx / pw).max(dy / ph);
    let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
    (
        (cx - 0.5 * scale * pw)..(cx + 0.5 * scale * pw),
        (cy - 0.5 * scale * ph)..(cy + 0.5 * scale * ph),
    )
}

/// `c` mixed with white: `f = 0` is `c`, `f = 1` is white.
fn tint(c: RGBColor, f: f64) -> RGBColor {
    let mix = |v: u8| {
        (f64::from(v) * (1.0 - f) + 255.0 * f)
            .round()
            .clamp(0.0, 255.0) as u8
    };
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// An error naming the first non-finite value of `values`, called `name[i]`.
fn check_finite(name: &str, values: impl IntoIterator<Item = f64>) -> Result<()> {
    for (i, v) in values.into_iter().enumerate() {
        if !v.is_finite() {
            bail!("cannot plot: {name}[{i}] is {v}; every value must be finite");
        }
    }
    Ok(())
}

/// An error if the scalar `name` is not finite.
fn check_finite_scalar(name: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        bail!("cannot plot: {name} is {v}; it must be finite")
    }
}

/// What a legend entry shows beside its label.
#[derive(Debug, Clone, Copy)]
enum Swatch {
    /// A line segment, solid or dashed.
    Line {
        colour: RGBColor,
        width: u32,
        dashed: bool,
    },
    /// A filled dot.
    Dot(RGBColor),
    /// A filled square.
    Square(RGBColor),
    /// A filled triangle.
    Triangle(RGBColor),
    /// A cross.
    Cross(RGBColor),
}

/// One legend entry.
struct LegendEntry {
    label: String,
    swatch: Swatch,
}

impl LegendEntry {
    fn line(label: impl Into<String>, colour: RGBColor, width: u32, dashed: bool) -> Self {
        Self {
            label: label.into(),
            swatch: Swatch::Line {
                colour,
                width,
                dashed,
            },
        }
    }

    fn dot(label: impl Into<String>, colour: RGBColor) -> Self {
        Self::marker(label, Swatch::Dot(colour))
    }

    fn marker(label: impl Into<String>, swatch: Swatch) -> Self {
        Self {
            label: label.into(),
            swatch,
        }
    }
}

/// Draws `entries` as a column from the top left of `area` (a legend outside the chart), starting
/// `top` pixels down.
fn draw_legend<DB>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    top: i32,
    font_size: u32,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let line_h = (font_size as i32 * 3) / 2;
    let font = (FAMILY, font_size).into_font().color(&BLACK);
    for (i, e) in entries.iter().enumerate() {
        let y = top + line_h * i as i32 + line_h / 2;
        let (x0, x1) = (6, 38);
        match e.swatch {
            Swatch::Line {
                colour,
                width,
                dashed,
            } => {
                let style = colour.stroke_width(width);
                if dashed {
                    area.draw(&DashedPathElement::new(vec![(x0, y), (x1, y)], 9, 5, style))?;
                } else {
                    area.draw(&PathElement::new(vec![(x0, y), (x1, y)], style))?;
                }
            }
            Swatch::Dot(colour) => {
                area.draw(&Circle::new(((x0 + x1) / 2, y), 6, colour.filled()))?;
            }
            Swatch::Square(colour) => {
                let c = (x0 + x1) / 2;
                area.draw(&Rectangle::new(
                    [(c - 6, y - 6), (c + 6, y + 6)],
                    colour.filled(),
                ))?;
            }
            Swatch::Triangle(colour) => {
                area.draw(&TriangleMarker::new(((x0 + x1) / 2, y), 8, colour.filled()))?;
            }
            Swatch::Cross(colour) => {
                area.draw(&Cross::new(((x0 + x1) / 2, y), 6, colour.stroke_width(3)))?;
            }
        }
        area.draw(&Text::new(
            e.label.as_str(),
            (x1 + 8, y - font_size as i32 / 2 - 1),
            font.clone(),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
