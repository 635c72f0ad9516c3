//! The training convergence figure: best fitness J so far against evaluations, for one or more
//! optimizer runs, with plain CLIK's J as a reference line. When early penalised values (10¹⁵)
//! dwarf the converged ones (~60), a second panel zooms on the converged range.

use super::axis::{clip_polyline, sci, Axis};
use super::{
    check_finite_scalar, draw_legend, render_figure, Figure, LegendEntry, PlotFormat, C_BLUE,
    C_GREEN, C_GREY, C_GRID, C_GRID_BOLD, C_ORANGE, C_PURPLE, C_RED, FAMILY,
};
use crate::error::{bail, Result};
use crate::text::num;
use plotters::coord::Shift;
use plotters::prelude::*;

const SIZE: (u32, u32) = (1800, 1100);
/// Width of the legend column.
const LEGEND_W: u32 = 330;
const CURVE_COLOURS: [RGBColor; 8] = [
    C_BLUE,
    C_ORANGE,
    C_GREEN,
    C_PURPLE,
    C_RED,
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// What the convergence figure shows.
#[derive(Debug)]
pub struct ConvergencePlotInput<'a> {
    /// One curve per run: a label and (evaluations so far, J) points in any order (sorted by
    /// evaluations; the best-so-far envelope is drawn, so raw per-evaluation J also works). At
    /// least one curve, each with at least one point.
    pub curves: &'a [(&'a str, &'a [(u64, f64)])],
    /// A horizontal reference line, e.g. `("plain CLIK", 67.69)`.
    pub baseline: Option<(&'a str, f64)>,
    /// The title (default: "training convergence: best J so far[, k runs]").
    pub title: Option<&'a str>,
}

/// Renders the convergence figure in `format`. Fails, naming the curve, on no curves, an empty
/// curve or a non-finite J.
pub fn render_convergence(format: PlotFormat, input: &ConvergencePlotInput<'_>) -> Result<Vec<u8>> {
    let curves = prepare(input)?;
    render_figure(
        format,
        SIZE,
        &ConvergenceFigure {
            curves,
            baseline: input.baseline,
            title: input.title,
        },
    )
}

/// A run's best-so-far curve.
struct Curve {
    label: String,
    /// (evaluations, best J so far), evaluations increasing.
    points: Vec<(f64, f64)>,
}

impl Curve {
    fn best(&self) -> f64 {
        self.points.last().map_or(f64::NAN, |p| p.1)
    }

    /// The step polyline: J holds until the next improvement.
    fn steps(&self, x_end: f64) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(2 * self.points.len() + 1);
        for (i, &(x, y)) in self.points.iter().enumerate() {
            if i > 0 {
                out.push((x, self.points[i - 1].1));
            }
            out.push((x, y));
        }
        if let Some(&(x, y)) = self.points.last() {
            if x_end > x {
                out.push((x_end, y));
            }
        }
        out
    }
}

fn prepare(input: &ConvergencePlotInput<'_>) -> Result<Vec<Curve>> {
    if input.curves.is_empty() {
        bail!("cannot plot the convergence: no curves were given (expected at least one run)");
    }
    if let Some((label, j)) = input.baseline {
        check_finite_scalar(&format!("the baseline `{label}`"), j)?;
    }
    let mut out = Vec::with_capacity(input.curves.len());
    for (c, &(label, points)) in input.curves.iter().enumerate() {
        if points.is_empty() {
            bail!("cannot plot the convergence: curve {c} (`{label}`) has no points");
        }
        for (i, &(e, j)) in points.iter().enumerate() {
            if !j.is_finite() {
                bail!(
                    "cannot plot the convergence: curve {c} (`{label}`) point {i} (after {e} \
                     evaluations) has J = {j}; every J must be finite"
                );
            }
        }
        let mut sorted: Vec<(u64, f64)> = points.to_vec();
        sorted.sort_by_key(|p| p.0);
        let mut best = f64::INFINITY;
        let mut env: Vec<(u64, f64)> = Vec::with_capacity(sorted.len());
        for (e, j) in sorted {
            best = best.min(j);
            // Keep only improvements (and the first point) so that the steps stay exact.
            match env.last_mut() {
                Some(last) if last.1 <= best => {}
                Some(last) if last.0 == e => last.1 = best,
                _ => env.push((e, best)),
            }
        }
        // The last evaluation, even without improvement, so the curve runs to its end.
        if let (Some(&(e_last, _)), Some(&(e, j))) = (points.iter().max_by_key(|p| p.0), env.last())
        {
            if e_last > e {
                env.push((e_last, j));
            }
        }
        let env: Vec<(f64, f64)> = env.into_iter().map(|(e, j)| (e as f64, j)).collect();
        out.push(Curve {
            label: label.to_string(),
            points: env,
        });
    }
    Ok(out)
}

struct ConvergenceFigure<'a> {
    curves: Vec<Curve>,
    baseline: Option<(&'a str, f64)>,
    title: Option<&'a str>,
}

impl Figure for ConvergenceFigure<'_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw(root, self)
    }
}

fn draw<DB>(root: &DrawingArea<DB, Shift>, fig: &ConvergenceFigure<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let title = match (fig.title, fig.curves.len()) {
        (Some(t), _) => t.to_string(),
        (None, 1) => "training convergence: best J so far".to_string(),
        (None, k) => format!("training convergence: best J so far, {k} runs"),
    };
    let body = root
        .margin(14, 0, 0, 0)
        .titled(&title, (FAMILY, 30).into_font().color(&BLACK))?;
    let (w, _) = body.dim_in_pixel();
    let (charts, side) = body.split_horizontally(w.saturating_sub(LEGEND_W));

    let x_max = fig
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .fold(0.0, f64::max);
    // Evaluations count from 0.
    let x_axis = Axis::linear(0.0, (x_max * 1.02).max(1.0));
    let mut values: Vec<f64> = fig
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .collect();
    values.extend(fig.baseline.map(|b| b.1));
    let full = y_axis(&values);

    // The converged range: from the lowest value to a bit above the worst final value and the
    // baseline; worth its own panel when the full range is far wider.
    let lowest = values.iter().copied().fold(f64::INFINITY, f64::min);
    let top = fig
        .curves
        .iter()
        .map(Curve::best)
        .chain(fig.baseline.map(|b| b.1))
        .fold(f64::NEG_INFINITY, f64::max);
    let highest = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = (top - lowest).max(top.abs() * 0.02).max(1e-9);
    let zoom_hi = top + 0.6 * span;
    let zoomed = highest > zoom_hi && lowest.is_finite() && top.is_finite() && {
        let ratio = if lowest > 0.0 {
            (highest / lowest).log10() / (zoom_hi / lowest).log10().max(1e-9)
        } else {
            f64::INFINITY
        };
        ratio > 3.0
    };
    if zoomed {
        let (_, h) = charts.dim_in_pixel();
        let (upper, lower) = charts.split_vertically(h * 45 / 100);
        let full_caption = if full.is_log() {
            "all evaluations (log scale)"
        } else {
            "all evaluations"
        };
        panel(&upper, fig, &x_axis, &full, full_caption)?;
        let zoom_values = [lowest - 0.1 * span, zoom_hi];
        let zoom = y_axis(&zoom_values);
        panel(
            &lower,
            fig,
            &x_axis,
            &zoom,
            &format!("zoom: J ≤ {}", sci(zoom_hi)),
        )?;
    } else {
        let caption = if full.is_log() { "log scale" } else { "" };
        panel(&charts, fig, &x_axis, &full, caption)?;
    }

    let mut entries: Vec<LegendEntry> = fig
        .curves
        .iter()
        .enumerate()
        .map(|(i, c)| {
            LegendEntry::line(
                format!("{} (best {})", c.label, num(c.best())),
                CURVE_COLOURS[i % CURVE_COLOURS.len()],
                3,
                false,
            )
        })
        .collect();
    if let Some((label, j)) = fig.baseline {
        entries.push(LegendEntry::line(
            format!("{label} (J = {})", num(j)),
            BLACK,
            2,
            true,
        ));
    }
    entries.push(LegendEntry::dot("a run's last point", C_GREY));
    draw_legend(&side, &entries, 70, 16)
}

/// A y axis for J: log when every value is positive and they span more than a decade, padded.
fn y_axis(values: &[f64]) -> Axis {
    Axis::auto(values, 1.0, 0.06)
}

fn panel<DB>(
    area: &DrawingArea<DB, Shift>,
    fig: &ConvergenceFigure<'_>,
    x_axis: &Axis,
    y: &Axis,
    caption: &str,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 20))
        .margin(12)
        .margin_right(24)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x_axis.clone(), y.clone())?;
    chart
        .configure_mesh()
        .x_desc("evaluations (closed-loop episodes)")
        .y_desc("best J so far")
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .bold_line_style(C_GRID_BOLD)
        .light_line_style(C_GRID)
        .x_labels(10)
        .y_labels(8)
        .x_label_formatter(&|v| sci(*v))
        .y_label_formatter(&|v| sci(*v))
        .draw()?;
    if let Some((_, j)) = fig.baseline {
        for piece in clip_polyline(&[(x_axis.lo(), j), (x_axis.hi(), j)], x_axis, y) {
            chart.draw_series(DashedLineSeries::new(piece, 10, 6, BLACK.stroke_width(2)))?;
        }
    }
    for (i, c) in fig.curves.iter().enumerate() {
        let colour = CURVE_COLOURS[i % CURVE_COLOURS.len()];
        for piece in clip_polyline(&c.steps(c.points.last().map_or(0.0, |p| p.0)), x_axis, y) {
            if piece.len() == 1 {
                continue;
            }
            chart.draw_series(LineSeries::new(piece, colour.stroke_width(3)))?;
        }
        if let Some(&(x, j)) = c.points.last() {
            let p = (x_axis.clamp(x), y.clamp(j));
            if (y.lo()..=y.hi()).contains(&j) {
                chart.draw_series(std::iter::once(Circle::new(p, 6, colour.filled())))?;
            }
        }
    }
    Ok(())
}
