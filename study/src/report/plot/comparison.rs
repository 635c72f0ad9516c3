//! Plain CLIK and GFS-CLIK on one scenario in one figure, like the paper's Fig. 3/4 (training)
//! and 5/6 (testing): the workspace with both paths and arm poses, then joint angles, torques,
//! position errors and the GFS gain multipliers over time.

use super::{
    belt_line, bounds, check_finite, check_finite_scalar, decimate, draw_belt, draw_legend,
    equal_aspect, padded, quiet_corner, render_figure, time_panel_with, tint, workspace_chart,
    Figure, HLine, LegendEntry, Panel, PlotFormat, Series, Swatch, C_BELT, C_BLUE, C_GREEN, C_GREY,
    C_GRID_BOLD, C_PURPLE, C_RED, FAMILY, JOINT_COLOURS,
};
use crate::error::{bail, Result};
use crate::text::num;
use gfsclik_env::arm::ArmParams;
use gfsclik_env::episode::{EpisodeResult, TraceRow};
use gfsclik_env::scenario::Scenario;
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;

const SIZE: (u32, u32) = (2200, 1400);
/// Width of the legend column right of each time panel.
const LEGEND_W: u32 = 190;

/// Plain CLIK's colour (paths, poses, error).
const C_CLIK: RGBColor = C_RED;
/// GFS-CLIK's colour.
const C_GFS: RGBColor = C_PURPLE;
const C_KP: RGBColor = RGBColor(140, 86, 75);
const C_KD: RGBColor = RGBColor(23, 150, 160);
const C_REF: RGBColor = BLACK;

/// What the comparison figure shows: one scenario under both controllers.
#[derive(Debug)]
pub struct ComparisonPlotInput<'a> {
    /// The scenario simulated (both episodes ran on it).
    pub scenario: &'a Scenario,
    /// The plant's arm (poses; its `joint_limits_rad` are drawn on the joint-angle panel).
    pub arm: &'a ArmParams,
    /// Plain CLIK's trace, one row per control step (must not be empty).
    pub clik_rows: &'a [TraceRow],
    /// GFS-CLIK's trace (must not be empty).
    pub gfs_rows: &'a [TraceRow],
    /// Plain CLIK's metrics (for the title).
    pub clik: &'a EpisodeResult,
    /// GFS-CLIK's metrics (for the title).
    pub gfs: &'a EpisodeResult,
    /// Position error limit of the fitness (m), drawn when an error comes near it.
    pub position_error_limit_m: f64,
}

/// Renders the comparison figure in `format`. Fails, naming the value, on an empty trace or a
/// non-finite number.
pub fn render_comparison(format: PlotFormat, input: &ComparisonPlotInput<'_>) -> Result<Vec<u8>> {
    validate(input)?;
    render_figure(format, SIZE, &ComparisonFigure(input))
}

fn validate(input: &ComparisonPlotInput<'_>) -> Result<()> {
    for (name, rows) in [("clik_rows", input.clik_rows), ("gfs_rows", input.gfs_rows)] {
        if rows.is_empty() {
            bail!(
                "cannot plot the comparison: {name} is empty (record the episode's trace to \
                 plot it)"
            );
        }
        for (i, row) in rows.iter().enumerate() {
            let names = gfsclik_env::episode::TRACE_HEADER.split(',');
            for (col, v) in names.zip(row.values()) {
                if !v.is_finite() {
                    bail!(
                        "cannot plot the comparison: {name}[{i}].{col} is {v}; every value must \
                         be finite"
                    );
                }
            }
        }
    }
    for (name, r) in [("clik", input.clik), ("gfs", input.gfs)] {
        check_finite_scalar(&format!("{name}.effort"), r.effort)?;
        check_finite_scalar(&format!("{name}.rmse"), r.rmse)?;
        check_finite_scalar(&format!("{name}.fitness"), r.fitness)?;
    }
    check_finite_scalar("position_error_limit_m", input.position_error_limit_m)?;
    check_finite("scenario.q0_rad", input.scenario.q0_rad)?;
    check_finite(
        "scenario.trajectory.waypoints_m",
        input
            .scenario
            .trajectory
            .waypoints_m
            .iter()
            .flatten()
            .copied(),
    )?;
    check_finite_scalar(
        "scenario.trajectory.duration_s",
        input.scenario.trajectory.duration_s,
    )?;
    check_finite(
        "arm.joint_limits_rad",
        input.arm.joint_limits_rad.iter().flatten().copied(),
    )?;
    Ok(())
}

struct ComparisonFigure<'a, 'b>(&'a ComparisonPlotInput<'b>);

impl Figure for ComparisonFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw(root, self.0)
    }
}

/// "effort …, RMSE … m, J = …" plus any violation.
fn summary(r: &EpisodeResult) -> String {
    let mut s = format!(
        "effort {} N²·m²·s, RMSE {} m, J = {}",
        num(r.effort),
        num(r.rmse),
        num(r.fitness)
    );
    if let Some(v) = &r.joint_limit {
        s.push_str(&format!(", joint {} limit at {} s", v.joint, num(v.time_s)));
    }
    if let Some(t) = r.position_violation_time_s {
        s.push_str(&format!(", position limit at {} s", num(t)));
    }
    if let Some(d) = &r.divergence {
        s.push_str(&format!(", diverged at {} s", num(d.time_s)));
    }
    s
}

fn draw<DB>(root: &DrawingArea<DB, Shift>, input: &ComparisonPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let title = format!("scenario {}: plain CLIK vs GFS-CLIK", input.scenario.name);
    let subtitle = format!(
        "CLIK: {}     GFS: {}",
        summary(input.clik),
        summary(input.gfs)
    );
    let sub_size = (20.0 * 170.0 / subtitle.chars().count().max(1) as f64).clamp(13.0, 20.0);
    let body = root
        .margin(12, 0, 0, 0)
        .titled(&title, (FAMILY, 30).into_font().color(&BLACK))?;
    let body = body.titled(
        &subtitle,
        (FAMILY, sub_size).into_font().color(&RGBColor(50, 50, 50)),
    )?;
    let (w, _) = body.dim_in_pixel();
    let (left, right) = body.split_horizontally(w * 44 / 100);
    draw_workspace(&left, input)?;

    let clik = decimate(input.clik_rows);
    let gfs = decimate(input.gfs_rows);
    let t_end = input
        .scenario
        .trajectory
        .duration_s
        .max(input.clik.duration_s)
        .max(input.gfs.duration_s)
        .max(clik.last().map_or(0.0, |row| row.t))
        .max(gfs.last().map_or(0.0, |row| row.t));
    let t_range = 0.0..t_end;
    let panels = right.split_evenly((5, 1));
    let both = [(&clik, false), (&gfs, true)];
    let style_entries = || {
        vec![
            LegendEntry::line("plain CLIK", BLACK, 2, false),
            LegendEntry::line("GFS-CLIK", BLACK, 2, true),
        ]
    };

    // Joint angles with their limits.
    let mut q_series = Vec::new();
    let mut entries = Vec::new();
    for (j, &colour) in JOINT_COLOURS.iter().enumerate() {
        for (rows, dashed) in both {
            q_series.push(Series {
                label: String::new(),
                colour,
                points: rows.iter().map(|row| (row.t, row.q[j])).collect(),
                dashed,
                width: 2,
            });
        }
        entries.push(LegendEntry::line(format!("θ{}", j + 1), colour, 3, false));
    }
    entries.extend(style_entries());
    entries.push(LegendEntry::line("joint limits", C_GREY, 1, false));
    let mut limit_values: Vec<f64> = Vec::new();
    for &y in input.arm.joint_limits_rad.iter().flatten() {
        if !limit_values.iter().any(|v| (v - y).abs() < 1e-12) {
            limit_values.push(y);
        }
    }
    let hlines: Vec<HLine> = limit_values
        .iter()
        .map(|&y| HLine {
            y,
            colour: C_GREY,
            label: None,
            dashed: false,
        })
        .collect();
    stacked_panel(
        &panels[0],
        "joint angles",
        "θ (rad)",
        t_range.clone(),
        &q_series,
        &hlines,
        &[],
        &entries,
        false,
    )?;

    // Torques.
    let mut tau_series = Vec::new();
    let mut entries = Vec::new();
    for (j, &colour) in JOINT_COLOURS.iter().enumerate() {
        for (rows, dashed) in both {
            tau_series.push(Series {
                label: String::new(),
                colour,
                points: rows.iter().map(|row| (row.t, row.tau[j])).collect(),
                dashed,
                width: 2,
            });
        }
        entries.push(LegendEntry::line(format!("τ{}", j + 1), colour, 3, false));
    }
    entries.extend(style_entries());
    stacked_panel(
        &panels[1],
        "joint torques",
        "τ (N·m)",
        t_range.clone(),
        &tau_series,
        &[],
        &[0.0],
        &entries,
        false,
    )?;

    // Position error.
    let err_mm = |rows: &[TraceRow]| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|row| {
                let dx = row.xd[0] - row.x[0];
                let dy = row.xd[1] - row.x[1];
                (row.t, 1e3 * dx.hypot(dy))
            })
            .collect()
    };
    let err_series = vec![
        Series {
            label: String::new(),
            colour: C_CLIK,
            points: err_mm(&clik),
            dashed: false,
            width: 2,
        },
        Series {
            label: String::new(),
            colour: C_GFS,
            points: err_mm(&gfs),
            dashed: true,
            width: 2,
        },
    ];
    let max_err =
        bounds(err_series.iter().flat_map(|s| s.points.iter().map(|p| p.1))).map_or(0.0, |b| b.1);
    let limit_mm = 1e3 * input.position_error_limit_m;
    let mut entries = vec![
        LegendEntry::line("plain CLIK", C_CLIK, 2, false),
        LegendEntry::line("GFS-CLIK", C_GFS, 2, true),
    ];
    let (err_lines, err_caption) = if max_err > 0.5 * limit_mm {
        entries.push(LegendEntry::line("position limit", C_GREY, 1, false));
        (
            vec![HLine {
                y: limit_mm,
                colour: C_GREY,
                label: None,
                dashed: false,
            }],
            "end-effector position error".to_string(),
        )
    } else {
        (
            Vec::new(),
            format!(
                "end-effector position error (limit {} mm, off scale)",
                num(limit_mm)
            ),
        )
    };
    stacked_panel(
        &panels[2],
        &err_caption,
        "‖x_d − x‖ (mm)",
        t_range.clone(),
        &err_series,
        &err_lines,
        &[0.0],
        &entries,
        false,
    )?;

    // Gain multipliers of the GFS (plain CLIK's are 1).
    let gain_series = vec![
        Series {
            label: String::new(),
            colour: C_KP,
            points: gfs.iter().map(|row| (row.t, row.kp)).collect(),
            dashed: false,
            width: 2,
        },
        Series {
            label: String::new(),
            colour: C_KD,
            points: gfs.iter().map(|row| (row.t, row.kd)).collect(),
            dashed: false,
            width: 2,
        },
    ];
    let one = [HLine {
        y: 1.0,
        colour: C_GREY,
        label: None,
        dashed: true,
    }];
    let entries = vec![
        LegendEntry::line("GFS K_p / K_p⁰", C_KP, 2, false),
        LegendEntry::line("GFS K_d / K_d⁰", C_KD, 2, false),
        LegendEntry::line("plain CLIK (1)", C_GREY, 1, true),
    ];
    stacked_panel(
        &panels[3],
        "GFS gain multipliers",
        "multiplier",
        t_range.clone(),
        &gain_series,
        &one,
        &[0.0],
        &entries,
        false,
    )?;
    // Last, the running effort ∫ τᵀτ dt, the term of J that the GFS mostly reduces.
    effort_panel(&panels[4], input, t_range)?;
    Ok(())
}

/// A time panel with its legend in a column on the right.
#[allow(clippy::too_many_arguments)]
fn stacked_panel<DB>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    t_range: std::ops::Range<f64>,
    series: &[Series],
    hlines: &[HLine],
    include: &[f64],
    legend: &[LegendEntry],
    x_desc: bool,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (w, _) = area.dim_in_pixel();
    let (chart, side) = area.split_horizontally(w.saturating_sub(LEGEND_W));
    time_panel_with(
        &chart,
        &Panel {
            caption,
            y_desc,
            x_desc: x_desc.then_some("t (s)"),
            legend_inside: false,
        },
        t_range,
        series,
        hlines,
        include,
    )?;
    draw_legend(&side, legend, 30, 15)
}

/// Cumulative effort ∫ τᵀτ dt of both controllers over time (the J term being minimised).
fn effort_panel<DB>(
    area: &DrawingArea<DB, Shift>,
    input: &ComparisonPlotInput<'_>,
    t_range: std::ops::Range<f64>,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let cumulative = |rows: &[TraceRow]| -> Vec<(f64, f64)> {
        let mut acc = 0.0;
        let mut out = Vec::with_capacity(rows.len());
        for (k, row) in rows.iter().enumerate() {
            let dt = rows.get(k + 1).map_or(0.0, |next| next.t - row.t);
            out.push((row.t, acc));
            acc += row.tau.iter().map(|t| t * t).sum::<f64>() * dt;
        }
        out
    };
    let clik = decimate_points(cumulative(input.clik_rows));
    let gfs = decimate_points(cumulative(input.gfs_rows));
    let series = vec![
        Series {
            label: String::new(),
            colour: C_CLIK,
            points: clik,
            dashed: false,
            width: 2,
        },
        Series {
            label: String::new(),
            colour: C_GFS,
            points: gfs,
            dashed: true,
            width: 2,
        },
    ];
    let entries = vec![
        LegendEntry::line("plain CLIK", C_CLIK, 2, false),
        LegendEntry::line("GFS-CLIK", C_GFS, 2, true),
    ];
    stacked_panel(
        area,
        "cumulative control effort ∫ τᵀτ dt",
        "N²·m²·s",
        t_range,
        &series,
        &[],
        &[0.0],
        &entries,
        true,
    )
}

/// At most 2500 points, keeping the last.
fn decimate_points(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let stride = points.len().div_ceil(2500).max(1);
    if stride == 1 {
        return points;
    }
    let last = points.last().copied();
    let mut out: Vec<(f64, f64)> = points.into_iter().step_by(stride).collect();
    if let Some(last) = last {
        if out.last().map(|p| p.0) != Some(last.0) {
            out.push(last);
        }
    }
    out
}

/// One arm pose as the polyline base, elbow 1, elbow 2, end effector.
fn pose(arm: &ArmParams, q: [f64; 3]) -> Vec<(f64, f64)> {
    let r = arm.forward_kinematics(&Vector3::from(q));
    let mut pts = vec![(0.0, 0.0)];
    pts.extend(r.iter().map(|p| (p.x, p.y)));
    pts
}

/// The rows at 1/4, 1/2, 3/4 and the end of `rows` (the start pose is drawn once, shared).
fn pose_rows(rows: &[TraceRow]) -> Vec<&TraceRow> {
    let n = rows.len();
    if n == 0 {
        return Vec::new();
    }
    let mut idx: Vec<usize> = (1..5).map(|i| i * (n - 1) / 4).collect();
    idx.dedup();
    idx.retain(|&i| i > 0);
    idx.into_iter().filter_map(|i| rows.get(i)).collect()
}

fn draw_workspace<DB>(area: &DrawingArea<DB, Shift>, input: &ComparisonPlotInput<'_>) -> Result<()>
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
    let path = |rows: &[TraceRow]| -> Vec<(f64, f64)> {
        decimate(rows).iter().map(|r| (r.x[0], r.x[1])).collect()
    };
    let clik_path = path(input.clik_rows);
    let gfs_path = path(input.gfs_rows);
    let start_pose = pose(input.arm, input.scenario.q0_rad);
    let clik_poses: Vec<(f64, Vec<(f64, f64)>)> = pose_rows(input.clik_rows)
        .into_iter()
        .map(|r| (r.t, pose(input.arm, r.q)))
        .collect();
    let gfs_poses: Vec<(f64, Vec<(f64, f64)>)> = pose_rows(input.gfs_rows)
        .into_iter()
        .map(|r| (r.t, pose(input.arm, r.q)))
        .collect();
    let start = input.scenario.start_end_effector(input.arm);
    let (pick, place) = (traj.pick_point(), traj.place_point());
    let belt = belt_line(traj);

    let all = || {
        reference
            .iter()
            .chain(&clik_path)
            .chain(&gfs_path)
            .chain(&start_pose)
            .chain(clik_poses.iter().flat_map(|p| p.1.iter()))
            .chain(gfs_poses.iter().flat_map(|p| p.1.iter()))
            .chain(&belt)
            .copied()
    };
    let (x0, x1) = bounds(all().map(|p| p.0).chain([0.0])).unwrap_or((-1.0, 1.0));
    let (y0, y1) = bounds(all().map(|p| p.1).chain([0.0])).unwrap_or((-1.0, 1.0));
    let (xr, yr) = (padded(x0, x1, 0.06), padded(y0, y1, 0.06));

    let area = area.titled(
        "workspace: reference and end-effector paths, arm poses",
        (FAMILY, 20),
    )?;
    let (margin, x_label, y_label) = (12u32, 48u32, 68u32);
    // A wide workspace leaves room below an equal-aspect chart: the legend and a metrics
    // table go there; otherwise the legend goes inside the chart.
    let (w, h) = area.dim_in_pixel();
    let pw = f64::from(w.saturating_sub(2 * margin + y_label).max(1));
    let needed = pw * (yr.end - yr.start) / (xr.end - xr.start) + f64::from(2 * margin + x_label);
    let chart_h = (needed.ceil() as u32).max(h * 45 / 100);
    let (chart_area, below) = if h > chart_h + 330 {
        let (c, b) = area.split_vertically(chart_h);
        (c, Some(b))
    } else {
        (area.clone(), None)
    };
    let (xr, yr) = equal_aspect(
        chart_area.dim_in_pixel(),
        (margin, x_label, y_label),
        xr,
        yr,
    );
    let corner = quiet_corner(all(), &xr, &yr, (0.34, 0.34));
    let mut chart = workspace_chart(&chart_area, (margin, x_label, y_label), xr, yr)?;
    let pose_times: Vec<f64> = gfs_poses.iter().map(|p| p.0).collect();
    draw_belt(&mut chart, traj, &pose_times, false)?;

    // Poses of each controller, light; CLIK's wider so that both show where they coincide.
    // The time is written at CLIK's end effector (once per time).
    let (clik_pose_c, gfs_pose_c) = (tint(C_CLIK, 0.6), tint(C_GFS, 0.35));
    for (poses, colour, width, with_time) in [
        (&clik_poses, clik_pose_c, 7u32, true),
        (&gfs_poses, gfs_pose_c, 2, false),
    ] {
        for (t, pts) in poses.iter() {
            chart.draw_series(std::iter::once(PathElement::new(
                pts.clone(),
                colour.stroke_width(width),
            )))?;
            chart.draw_series(
                pts.iter()
                    .skip(1)
                    .take(2)
                    .map(|&p| Circle::new(p, width + 2, colour.filled())),
            )?;
            if let (true, Some(&ee)) = (with_time, pts.last()) {
                chart.draw_series(std::iter::once(
                    EmptyElement::at(ee)
                        + Text::new(
                            format!("t = {t:.1} s"),
                            (10, 8),
                            (FAMILY, 14).into_font().color(&C_GREY),
                        ),
                ))?;
            }
        }
    }
    let dark = RGBColor(60, 60, 60);
    chart.draw_series(std::iter::once(PathElement::new(
        start_pose.clone(),
        dark.stroke_width(3),
    )))?;
    chart.draw_series(
        start_pose
            .iter()
            .skip(1)
            .take(2)
            .map(|&p| Circle::new(p, 5, dark.filled())),
    )?;
    chart.draw_series(std::iter::once(
        EmptyElement::at((0.0, 0.0)) + Rectangle::new([(-7, -7), (7, 7)], BLACK.filled()),
    ))?;
    chart.draw_series(LineSeries::new(clik_path, C_CLIK.stroke_width(3)))?;
    chart.draw_series(DashedLineSeries::new(
        gfs_path,
        12,
        6,
        C_GFS.stroke_width(3),
    ))?;
    chart.draw_series(LineSeries::new(reference, C_REF.stroke_width(1)))?;
    chart.draw_series(std::iter::once(Circle::new(
        (start.x, start.y),
        8,
        C_GREEN.filled(),
    )))?;
    chart.draw_series(std::iter::once(TriangleMarker::new(
        (pick.x, pick.y),
        10,
        C_BLUE.filled(),
    )))?;
    chart.draw_series(std::iter::once(Cross::new(
        (place.x, place.y),
        9,
        BLACK.stroke_width(3),
    )))?;

    let mut entries = vec![
        LegendEntry::line("reference path x_d", C_REF, 1, false),
        LegendEntry::line("plain CLIK end-effector path", C_CLIK, 3, false),
        LegendEntry::line("GFS-CLIK end-effector path", C_GFS, 3, true),
        LegendEntry::line("plain CLIK arm poses", clik_pose_c, 7, false),
        LegendEntry::line("GFS-CLIK arm poses", gfs_pose_c, 2, false),
        LegendEntry::line("start pose q0", dark, 3, false),
        LegendEntry::marker("base", Swatch::Square(BLACK)),
        LegendEntry::marker("start (end effector at q0)", Swatch::Dot(C_GREEN)),
        LegendEntry::marker("pick point", Swatch::Triangle(C_BLUE)),
        LegendEntry::marker("place point", Swatch::Cross(BLACK)),
    ];
    if traj.belt.is_some() {
        entries.push(LegendEntry::line(
            "belt (its point over 0–T)",
            C_BELT,
            7,
            false,
        ));
        entries.push(LegendEntry::marker(
            "object on the belt; meeting point (circle)",
            Swatch::Square(C_BELT),
        ));
    }
    match below {
        Some(below) => {
            let (bw, _) = below.dim_in_pixel();
            let (legends, table) = below.split_vertically(150);
            let legends = legends.margin(0, 0, y_label as i32 - 30, 0);
            let (legend_l, legend_r) = legends.split_horizontally(bw * 45 / 100);
            draw_legend(&legend_l, &entries[..5], 6, 15)?;
            draw_legend(&legend_r, &entries[5..], 6, 15)?;
            metrics_table(&table.margin(10, 0, y_label as i32, 10), input)?;
        }
        None => {
            // Inside the chart, in its quietest corner.
            let (cw, ch) = chart.plotting_area().dim_in_pixel();
            let (lw, lh) = (300u32, 24 * entries.len() as u32 + 10);
            let (x, y) = match corner {
                SeriesLabelPosition::UpperLeft => (10, 10),
                SeriesLabelPosition::LowerLeft => (10, ch.saturating_sub(lh + 10)),
                SeriesLabelPosition::LowerRight => {
                    (cw.saturating_sub(lw + 10), ch.saturating_sub(lh + 10))
                }
                _ => (cw.saturating_sub(lw + 10), 10),
            };
            let plot = chart.plotting_area().strip_coord_spec();
            let (x, y) = (x as i32, y as i32);
            plot.draw(&Rectangle::new(
                [(x, y), (x + lw as i32, y + lh as i32)],
                WHITE.mix(0.85).filled(),
            ))?;
            plot.draw(&Rectangle::new(
                [(x, y), (x + lw as i32, y + lh as i32)],
                C_GRID_BOLD.stroke_width(1),
            ))?;
            let inner = plot.shrink((x as u32, y as u32), (lw, lh));
            draw_legend(&inner, &entries, 4, 15)?;
        }
    }
    Ok(())
}

/// The two controllers' metrics side by side, with GFS's change relative to plain CLIK.
fn metrics_table<DB>(area: &DrawingArea<DB, Shift>, input: &ComparisonPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (c, g) = (input.clik, input.gfs);
    let change = |a: f64, b: f64| {
        if a.abs() > 0.0 {
            format!("{:+.1} %", 100.0 * (b - a) / a.abs())
        } else {
            "–".to_string()
        }
    };
    let limit = |r: &EpisodeResult| match &r.joint_limit {
        Some(v) => format!("joint {} at {} s", v.joint, num(v.time_s)),
        None if r.joint_limit_violated => "violated".into(),
        None => "respected".into(),
    };
    let rows: Vec<[String; 4]> = vec![
        [
            String::new(),
            "plain CLIK".into(),
            "GFS-CLIK".into(),
            "GFS vs CLIK".into(),
        ],
        [
            "effort (N²·m²·s)".into(),
            num(c.effort),
            num(g.effort),
            change(c.effort, g.effort),
        ],
        [
            "RMSE (mm)".into(),
            num(1e3 * c.rmse),
            num(1e3 * g.rmse),
            change(c.rmse, g.rmse),
        ],
        [
            "max error (mm)".into(),
            num(1e3 * c.max_position_error),
            num(1e3 * g.max_position_error),
            change(c.max_position_error, g.max_position_error),
        ],
        [
            "J (eq. 15)".into(),
            num(c.fitness),
            num(g.fitness),
            change(c.fitness, g.fitness),
        ],
        ["joint limits".into(), limit(c), limit(g), String::new()],
    ];
    let (w, _) = area.dim_in_pixel();
    let w = w as i32;
    let cols = [0, w * 27 / 100, w * 51 / 100, w * 75 / 100];
    area.draw(&Text::new(
        format!("scenario {}", input.scenario.name),
        (0, 0),
        (FAMILY, 18).into_font().color(&BLACK),
    ))?;
    area.draw(&PathElement::new(
        vec![(0, 62), (w - 10, 62)],
        C_GRID_BOLD.stroke_width(1),
    ))?;
    for (i, row) in rows.iter().enumerate() {
        let y = 36 + 30 * i as i32;
        for (j, cell) in row.iter().enumerate() {
            let font = if i == 0 || j == 0 {
                (FAMILY, 17).into_font().color(&RGBColor(70, 70, 70))
            } else {
                (FAMILY, 17).into_font().color(&BLACK)
            };
            area.draw(&Text::new(cell.as_str(), (cols[j], y), font))?;
        }
    }
    Ok(())
}
