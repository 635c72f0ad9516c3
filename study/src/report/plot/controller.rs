//! The controller a genome describes, drawn three ways:
//!
//! * [`render_membership`]: the paper's Fig. 2, the five triangles VS…VL of e, ė and the output
//!   of FIS1 (→ K_p, top row) and FIS2 (→ K_d, bottom row), the neutral genome's faint behind;
//! * [`render_rules_surfaces`]: each FIS's 25 rules as Table 1's grid (rows ė, columns e, as in
//!   the paper), coloured by output label, and its control surface K_p/K_p⁰ resp. K_d/K_d⁰
//!   over (e, ė) as a heat map with contours, with the operating points the controller visited
//!   (from episode traces) drawn over it;
//! * [`render_controller_sheet`]: both on one page (`gfsclik export --plot`, the leaderboard's
//!   controller sheets).
//!
//! Every number drawn comes from [`controller_data`], which evaluates the genome's own FIS
//! ([`Genome::fis_outputs`], the code the controller runs) and its partitions; nothing here
//! re-implements inference.

use super::{
    check_finite, check_finite_scalar, render_figure, tick, Figure, PlotFormat, C_GRID, FAMILY,
};
use crate::error::{bail, Result};
use crate::text::num;
use gfsclik_env::fuzzy::{Fis, Label, Partition5, LABELS};
use gfsclik_env::genome::{Genome, N_REAL_GENES};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width of every controller figure (px).
const WIDTH: u32 = 1800;
/// Height of the membership figure.
const MEMBERSHIP_H: u32 = 860;
/// Height of the rules-and-surfaces figure.
const SURFACES_H: u32 = 1440;
/// Grid points per axis of the control surfaces (both ranges with their ends).
pub const SURFACE_POINTS: usize = 101;
/// At most this many points of an operating-point path are drawn (every k-th, plus the last).
const MAX_PATH_POINTS: usize = 1500;

/// Colours of the five labels VS…VL, for lines on white (blue = small, red = large, the colours
/// of the surfaces' low and high gains).
const LABEL_LINE: [RGBColor; 5] = [
    RGBColor(33, 102, 172),
    RGBColor(67, 170, 210),
    RGBColor(70, 70, 70),
    RGBColor(235, 120, 60),
    RGBColor(178, 24, 43),
];
/// Fills of the rule cells by output label.
const LABEL_FILL: [RGBColor; 5] = [
    RGBColor(33, 102, 172),
    RGBColor(146, 197, 222),
    RGBColor(235, 235, 235),
    RGBColor(244, 165, 130),
    RGBColor(178, 24, 43),
];
/// Colours of the operating-point paths (training, testing, others).
const PATH_COLOURS: [RGBColor; 4] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 150, 60),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
/// The neutral genome's triangles.
const C_NEUTRAL: RGBColor = RGBColor(185, 185, 185);

/// Operating points `[e, ė]` (the FIS inputs at every control step of one episode, e.g. from
/// `PreparedScenario::fis_inputs_of_trace`), under a label such as `"training"`.
#[derive(Debug, Clone, Copy)]
pub struct OperatingPoints<'a> {
    /// Legend label.
    pub label: &'a str,
    /// One `[e, ė]` per control step, `e ∈ [0, 1]`, `ė ∈ [−1, 1]`.
    pub points: &'a [[f64; 2]],
}

/// What the controller figures show.
#[derive(Debug, Clone, Copy)]
pub struct ControllerPlotInput<'a> {
    /// The genome drawn.
    pub genome: &'a Genome,
    /// The factor from FIS output to gain multiplier (`scheduler.gain_scale`, paper: 2).
    pub gain_scale: f64,
    /// What the genome is, for the titles (e.g. "evolved by the GA, seed 1" or a file name).
    pub name: &'a str,
    /// Operating points overlaid on the surfaces and counted in the rule grids (at most 4
    /// sets; may be empty).
    pub visits: &'a [OperatingPoints<'a>],
}

/// A control surface: a gain multiplier on a grid of FIS inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// The e grid, [`SURFACE_POINTS`] values from 0 to 1.
    pub e: Vec<f64>,
    /// The ė grid, [`SURFACE_POINTS`] values from −1 to 1.
    pub edot: Vec<f64>,
    /// `values[j][i]`: the multiplier at `(e[i], edot[j])`, `gain_scale · u(e, ė)`.
    pub values: Vec<Vec<f64>>,
}

impl Surface {
    /// The smallest and largest value.
    pub fn range(&self) -> (f64, f64) {
        self.values
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }
}

/// One cell of a rule grid, laid out as the paper's Table 1: row = the ė label, column = the
/// e label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuleCell {
    /// Row: the ė label's index (0 = VS, top … 4 = VL).
    pub row: usize,
    /// Column: the e label's index (0 = VS, left … 4 = VL).
    pub col: usize,
    /// The gene holding the rule's output (σ13…σ37 for FIS1, σ38…σ62 for FIS2).
    pub sigma: usize,
    /// The rule's output label.
    pub label: Label,
    /// The share of the visited operating points at which the rule fired (strength > 0);
    /// `None` without operating points.
    pub fired: Option<f64>,
}

/// Everything the rules-and-surfaces figure draws, per FIS (0 = FIS1 → K_p, 1 = FIS2 → K_d).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerData {
    /// K_p/K_p⁰ and K_d/K_d⁰ over (e, ė).
    pub surfaces: [Surface; 2],
    /// The 25 cells of each rule grid, row by row.
    pub rules: [Vec<RuleCell>; 2],
}

/// The FIS of `genome`: 0 = FIS1 (K_p), 1 = FIS2 (K_d).
fn fis_of(genome: &Genome, f: usize) -> &Fis {
    if f == 0 {
        genome.fis_kp()
    } else {
        genome.fis_kd()
    }
}

fn check_input(input: &ControllerPlotInput<'_>) -> Result<()> {
    check_finite_scalar("the gain scale", input.gain_scale)?;
    if input.gain_scale <= 0.0 {
        bail!(
            "cannot plot the controller: the gain scale is {}; expected a positive number",
            input.gain_scale
        );
    }
    if input.visits.len() > PATH_COLOURS.len() {
        bail!(
            "cannot plot the controller: {} sets of operating points; expected at most {}",
            input.visits.len(),
            PATH_COLOURS.len()
        );
    }
    for v in input.visits {
        check_finite(
            &format!("the operating points `{}`", v.label),
            v.points.iter().flatten().copied(),
        )?;
        if let Some((i, p)) = v
            .points
            .iter()
            .enumerate()
            .find(|(_, p)| !((0.0..=1.0).contains(&p[0]) && (-1.0..=1.0).contains(&p[1])))
        {
            bail!(
                "cannot plot the controller: operating point {i} of `{}` is (e, ė) = ({}, {}); \
                 expected e in [0, 1] and ė in [-1, 1] (the FIS inputs)",
                v.label,
                p[0],
                p[1]
            );
        }
    }
    Ok(())
}

/// The data of the rules-and-surfaces figure: both surfaces from the genome's FIS, both rule
/// grids with the share of the operating points at which each rule fired.
pub fn controller_data(input: &ControllerPlotInput<'_>) -> Result<ControllerData> {
    check_input(input)?;
    let n = SURFACE_POINTS;
    let e: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let edot: Vec<f64> = (0..n)
        .map(|j| -1.0 + 2.0 * j as f64 / (n - 1) as f64)
        .collect();
    let mut values = [vec![vec![0.0; n]; n], vec![vec![0.0; n]; n]];
    for (j, &d) in edot.iter().enumerate() {
        for (i, &x) in e.iter().enumerate() {
            let u = input.genome.fis_outputs(x, d);
            for f in 0..2 {
                values[f][j][i] = input.gain_scale * u[f];
            }
        }
    }
    let [kp, kd] = values;
    let surfaces = [
        Surface {
            e: e.clone(),
            edot: edot.clone(),
            values: kp,
        },
        Surface {
            e,
            edot,
            values: kd,
        },
    ];
    let total: usize = input.visits.iter().map(|v| v.points.len()).sum();
    let rules = [0, 1].map(|f| {
        let fis = fis_of(input.genome, f);
        let mut counts = [[0usize; 5]; 5];
        for p in input.visits.iter().flat_map(|v| v.points) {
            let mu_e = fis.e.memberships(p[0]);
            let mu_d = fis.edot.memberships(p[1]);
            for (i_e, &me) in mu_e.iter().enumerate() {
                for (i_d, &md) in mu_d.iter().enumerate() {
                    if me.min(md) > 0.0 {
                        counts[i_e][i_d] += 1;
                    }
                }
            }
        }
        // Row by row: row = the ė label, column = the e label (Table 1).
        (0..5)
            .flat_map(|row| (0..5).map(move |col| (row, col)))
            .map(|(row, col)| RuleCell {
                row,
                col,
                sigma: N_REAL_GENES + 1 + 25 * f + 5 * col + row,
                // A genome's rule entries are label indices 0..=4.
                label: Label::ALL[usize::from(fis.rules[col][row])],
                fired: (total > 0).then(|| counts[col][row] as f64 / total as f64),
            })
            .collect::<Vec<_>>()
    });
    Ok(ControllerData { surfaces, rules })
}

/// Renders the paper's Fig. 2 for the genome (the neutral genome faint behind).
pub fn render_membership(format: PlotFormat, input: &ControllerPlotInput<'_>) -> Result<Vec<u8>> {
    check_input(input)?;
    render_figure(
        format,
        (WIDTH, MEMBERSHIP_H),
        &Sheet {
            input,
            data: None,
            parts: Parts::Membership,
        },
    )
}

/// Renders the rule grids and control surfaces of the genome.
pub fn render_rules_surfaces(
    format: PlotFormat,
    input: &ControllerPlotInput<'_>,
) -> Result<Vec<u8>> {
    let data = controller_data(input)?;
    render_figure(
        format,
        (WIDTH, SURFACES_H),
        &Sheet {
            input,
            data: Some(&data),
            parts: Parts::Surfaces,
        },
    )
}

/// Renders both figures on one page (membership functions above, rules and surfaces below).
pub fn render_controller_sheet(
    format: PlotFormat,
    input: &ControllerPlotInput<'_>,
) -> Result<Vec<u8>> {
    let data = controller_data(input)?;
    render_figure(
        format,
        (WIDTH, MEMBERSHIP_H + SURFACES_H),
        &Sheet {
            input,
            data: Some(&data),
            parts: Parts::Both,
        },
    )
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Parts {
    Membership,
    Surfaces,
    Both,
}

struct Sheet<'a, 'b> {
    input: &'a ControllerPlotInput<'b>,
    data: Option<&'a ControllerData>,
    parts: Parts,
}

impl Figure for Sheet<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        match (self.parts, self.data) {
            (Parts::Membership, _) => draw_membership(root, self.input),
            (Parts::Surfaces, Some(data)) => draw_surfaces(root, self.input, data),
            (Parts::Both, Some(data)) => {
                let (top, bottom) = root.split_vertically(MEMBERSHIP_H);
                draw_membership(&top, self.input)?;
                draw_surfaces(&bottom, self.input, data)
            }
            (_, None) => bail!("the controller figure has no data (a bug)"),
        }
    }
}

// ------------------------------------------------------------------------------------------
// Fig. 2: membership functions
// ------------------------------------------------------------------------------------------

/// The variables of a FIS in Fig. 2's column order, with their axis texts.
fn variables(fis: &Fis, f: usize, gain_scale: f64) -> [(Partition5, String); 3] {
    let (u, gain) = if f == 0 {
        ("u₁", "K_p / K_p⁰")
    } else {
        ("u₂", "K_d / K_d⁰")
    };
    [
        (fis.e, "e = ‖x_d − x‖ / e_norm".to_string()),
        (fis.edot, "ė = (d/dt)‖x_d − x‖ / ė_norm".to_string()),
        (
            fis.out,
            format!("output {u}   ({gain} = {} · {u})", num(gain_scale)),
        ),
    ]
}

fn draw_membership<DB>(area: &DrawingArea<DB, Shift>, input: &ControllerPlotInput<'_>) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let title = format!(
        "Fig. 2 · membership functions of the two FIS · {}",
        input.name
    );
    let body = area
        .margin(12, 0, 0, 0)
        .titled(&title, (FAMILY, fit(&title, 28.0, 110)).into_font())?;
    let body = body.titled(
        "solid: this genome (the free vertices σ marked); faint dashed: the neutral genome, which is plain CLIK",
        (FAMILY, 18).into_font().color(&RGBColor(70, 70, 70)),
    )?;
    let rows = body.split_evenly((2, 1));
    let neutral = Genome::neutral();
    for (f, row) in rows.iter().enumerate() {
        let (label, panels) = row.split_horizontally(46);
        let name = if f == 0 {
            "FIS₁ → K_p"
        } else {
            "FIS₂ → K_d"
        };
        let (_, lh) = label.dim_in_pixel();
        label.draw(&Text::new(
            name,
            (14, lh as i32 / 2),
            (FAMILY, 24)
                .into_font()
                .color(&BLACK)
                .transform(FontTransform::Rotate270)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        let panels = panels.split_evenly((1, 3));
        let ours = variables(fis_of(input.genome, f), f, input.gain_scale);
        let theirs = variables(fis_of(&neutral, f), f, input.gain_scale);
        for (v, panel) in panels.iter().enumerate() {
            let first_sigma = 6 * f + 2 * v + 1;
            membership_panel(panel, &ours[v].0, &theirs[v].0, &ours[v].1, first_sigma)?;
        }
    }
    Ok(())
}

/// The font size that fits `text` in about `chars` characters at `size`.
fn fit(text: &str, size: f64, chars: usize) -> f64 {
    (size * chars as f64 / text.chars().count().max(1) as f64).clamp(14.0, size)
}

/// The three points of MF `k` as a polyline (foot, peak, foot).
/// A foot that coincides with a peak on the range's end (VS's left, VL's right, or a
/// zero-width MF there) is left out, so that no vertical line is drawn over the axis; inside
/// the range a coincident foot is a real jump of the partition and is drawn.
fn triangle_path(p: &Partition5, k: usize) -> Vec<(f64, f64)> {
    let [l, m, r] = p.triangle(k);
    let at_end = |x: f64| x <= p.lo() || x >= p.hi();
    let mut out = Vec::with_capacity(3);
    if !(l >= m && at_end(m)) {
        out.push((l, 0.0));
    }
    out.push((m, 1.0));
    if !(r <= m && at_end(m)) {
        out.push((r, 0.0));
    }
    out
}

fn membership_panel<DB>(
    area: &DrawingArea<DB, Shift>,
    ours: &Partition5,
    neutral: &Partition5,
    x_desc: &str,
    first_sigma: usize,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (lo, hi) = (ours.lo(), ours.hi());
    let span = hi - lo;
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .margin_right(22)
        .x_label_area_size(64)
        .y_label_area_size(52)
        .build_cartesian_2d((lo - 0.01 * span)..(hi + 0.01 * span), 0.0..1.32)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("μ")
        .label_style((FAMILY, 16))
        .axis_desc_style((FAMILY, 18))
        .bold_line_style(C_GRID)
        .light_line_style(WHITE.mix(0.0))
        .disable_y_mesh()
        .x_labels(6)
        .y_labels(3)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| if *v <= 1.0 { tick(*v) } else { String::new() })
        .draw()?;
    for k in 0..5 {
        chart.draw_series(DashedLineSeries::new(
            triangle_path(neutral, k),
            8,
            6,
            C_NEUTRAL.stroke_width(2),
        ))?;
    }
    // The free vertices a (σ odd) and b (σ even), dotted, with their values on top.
    for x in [ours.a(), ours.b()] {
        chart.draw_series(DashedLineSeries::new(
            [(x, 0.0), (x, 1.0)],
            3,
            4,
            RGBColor(110, 110, 110).stroke_width(1),
        ))?;
    }
    for (k, colour) in LABEL_LINE.iter().enumerate() {
        chart.draw_series(LineSeries::new(
            triangle_path(ours, k),
            colour.stroke_width(3),
        ))?;
    }
    // Data units per pixel, to keep the σ boxes inside the panel and apart from each other.
    let (plot_w, plot_h) = chart.plotting_area().dim_in_pixel();
    let per_px = 1.02 * span / f64::from(plot_w.max(1));
    let per_py = 1.32 / f64::from(plot_h.max(1));
    let boxes: Vec<(String, i32, f64)> = [ours.a(), ours.b()]
        .into_iter()
        .enumerate()
        .map(|(i, x)| {
            let text = format!("σ{} = {}", first_sigma + i, tick(x));
            let half = 5 * text.chars().count() as i32;
            let margin = f64::from(half + 4) * per_px;
            (text, half, x.clamp(lo + margin, hi - margin))
        })
        .collect();
    // The second box (22 px tall) sits 28 px above the first when they would overlap
    // horizontally, else at a fixed height.
    let apart = (boxes[0].2 - boxes[1].2).abs() > f64::from(boxes[0].1 + boxes[1].1 + 8) * per_px;
    let heights = [0.08, if apart { 0.2 } else { 0.08 + 28.0 * per_py }];
    for ((text, half, at), y) in boxes.into_iter().zip(heights) {
        chart.draw_series(std::iter::once(
            EmptyElement::at((at, y))
                + Rectangle::new([(-half, -11), (half, 11)], WHITE.mix(0.9).filled())
                + Text::new(
                    text,
                    (0, 0),
                    (FAMILY, 16)
                        .into_font()
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                ),
        ))?;
    }
    // Labels above the peaks; peaks closer than 8 % of the range are stacked.
    let peaks = ours.vertices();
    let mut level = 0;
    for k in 0..5 {
        level = if k > 0 && peaks[k] - peaks[k - 1] < 0.08 * span {
            level + 1
        } else {
            0
        };
        let x = peaks[k].clamp(lo + 0.025 * span, hi - 0.025 * span);
        chart.draw_series(std::iter::once(Text::new(
            LABELS[k],
            (x, 1.08 + (24.0 * per_py).max(0.1) * f64::from(level)),
            (FAMILY, 19)
                .into_font()
                .color(&LABEL_LINE[k])
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------
// Rule grids and control surfaces
// ------------------------------------------------------------------------------------------

fn draw_surfaces<DB>(
    area: &DrawingArea<DB, Shift>,
    input: &ControllerPlotInput<'_>,
    data: &ControllerData,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let title = format!(
        "rules (Table 1 layout) and control surfaces · {}",
        input.name
    );
    let body = area
        .margin(12, 0, 0, 0)
        .titled(&title, (FAMILY, fit(&title, 28.0, 110)).into_font())?;
    let subtitle = if input.visits.is_empty() {
        "cells: output label of each rule; surfaces: the gain multiplier the controller applies at each FIS input (exact centroid)".to_string()
    } else {
        let names: Vec<&str> = input.visits.iter().map(|v| v.label).collect();
        let names = if names.len() == 1 {
            names.concat()
        } else {
            format!("the {} episodes ({})", names.len(), names.join(", "))
        };
        format!(
            "cells: output label, and the share of the control steps of {} together at which the rule fired; surfaces: the multiplier applied, with the visited inputs",
            names
        )
    };
    let body = body.titled(
        &subtitle,
        (FAMILY, fit(&subtitle, 18.0, 160))
            .into_font()
            .color(&RGBColor(70, 70, 70)),
    )?;
    let rows = body.split_evenly((2, 1));
    for (f, row) in rows.iter().enumerate() {
        let (_, h) = row.dim_in_pixel();
        let (grid, rest) = row.split_horizontally(h.saturating_sub(10).min(640));
        rule_grid(&grid, f, &data.rules[f])?;
        surface_panel(&rest, f, &data.surfaces[f], input)?;
    }
    Ok(())
}

/// Black or white text, whichever reads on `fill`.
fn text_on(fill: RGBColor) -> RGBColor {
    let luma = 0.299 * f64::from(fill.0) + 0.587 * f64::from(fill.1) + 0.114 * f64::from(fill.2);
    if luma < 140.0 {
        WHITE
    } else {
        BLACK
    }
}

/// A share as a short percentage: "0 %", "<0.1 %", "3.2 %", "41 %".
fn share_text(s: f64) -> String {
    let p = 100.0 * s;
    if s <= 0.0 {
        "never".into()
    } else if p < 0.1 {
        "<0.1 %".into()
    } else if p < 10.0 {
        format!("{p:.1} %")
    } else {
        format!("{p:.0} %")
    }
}

fn rule_grid<DB>(area: &DrawingArea<DB, Shift>, f: usize, cells: &[RuleCell]) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let caption = if f == 0 {
        "FIS₁ rules → K_p"
    } else {
        "FIS₂ rules → K_d"
    };
    area.draw(&Text::new(
        caption,
        (w as i32 / 2, 22),
        (FAMILY, 22)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    let (left, top) = (96i32, 100i32);
    let cell = ((w as i32 - left - 16).min(h as i32 - top - 16) / 5).max(20);
    let header = (FAMILY, 18).into_font().color(&BLACK);
    area.draw(&Text::new(
        "e (columns)",
        (left + 5 * cell / 2, top - 48),
        header.pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    area.draw(&Text::new(
        "ė (rows)",
        (22, top + 5 * cell / 2),
        header
            .transform(FontTransform::Rotate270)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    for (k, name) in LABELS.iter().enumerate() {
        let c = k as i32 * cell + cell / 2;
        area.draw(&Text::new(
            *name,
            (left + c, top - 18),
            header.pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        area.draw(&Text::new(
            *name,
            (left - 24, top + c),
            header.pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
    }
    for c in cells {
        let (x0, y0) = (left + c.col as i32 * cell, top + c.row as i32 * cell);
        let fill = LABEL_FILL[c.label.index()];
        let ink = text_on(fill);
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + cell, y0 + cell)],
            fill.filled(),
        ))?;
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + cell, y0 + cell)],
            WHITE.stroke_width(2),
        ))?;
        if c.fired.is_some_and(|s| s > 0.0) {
            // Rules that fired get a dark frame.
            area.draw(&Rectangle::new(
                [(x0 + 3, y0 + 3), (x0 + cell - 3, y0 + cell - 3)],
                RGBColor(20, 20, 20).stroke_width(2),
            ))?;
        }
        area.draw(&Text::new(
            c.label.as_str(),
            (x0 + cell / 2, y0 + cell / 2 - 4),
            (FAMILY, 26)
                .into_font()
                .color(&ink)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        area.draw(&Text::new(
            format!("σ{}", c.sigma),
            (x0 + 8, y0 + 7),
            (FAMILY, 14)
                .into_font()
                .color(&ink)
                .pos(Pos::new(HPos::Left, VPos::Top)),
        ))?;
        if let Some(s) = c.fired {
            area.draw(&Text::new(
                share_text(s),
                (x0 + cell / 2, y0 + cell - 6),
                (FAMILY, 15)
                    .into_font()
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Bottom)),
            ))?;
        }
    }
    Ok(())
}

/// The diverging colour of multiplier `m` on `[0, max]`: blue below the centre (softer than
/// the hand-tuned gain), white at it (`max / 2` = the hand-tuned gain), red above.
fn diverging(m: f64, max: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [33.0, 102.0, 172.0]),
        (0.25, [103.0, 169.0, 207.0]),
        (0.5, [247.0, 247.0, 247.0]),
        (0.75, [239.0, 138.0, 98.0]),
        (1.0, [178.0, 24.0, 43.0]),
    ];
    let t = (m / max).clamp(0.0, 1.0);
    let i = STOPS
        .iter()
        .rposition(|s| s.0 <= t)
        .unwrap_or(0)
        .min(STOPS.len() - 2);
    let (t0, c0) = STOPS[i];
    let (t1, c1) = STOPS[i + 1];
    let s = (t - t0) / (t1 - t0);
    let mix = |k: usize| (c0[k] + s * (c1[k] - c0[k])).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// The contour segments of `s` at `level` (marching squares; a value counts as above only when
/// it exceeds the level by more than 1e-9, so that rounding noise on a plateau draws nothing).
fn contour(s: &Surface, level: f64) -> Vec<[(f64, f64); 2]> {
    let above = |v: f64| v > level + 1e-9;
    let mut out = Vec::new();
    let n = s.e.len();
    for j in 0..n.saturating_sub(1) {
        for i in 0..n.saturating_sub(1) {
            // Corners counter-clockwise from (i, j).
            let corners = [
                (s.e[i], s.edot[j], s.values[j][i]),
                (s.e[i + 1], s.edot[j], s.values[j][i + 1]),
                (s.e[i + 1], s.edot[j + 1], s.values[j + 1][i + 1]),
                (s.e[i], s.edot[j + 1], s.values[j + 1][i]),
            ];
            let mut crossings = Vec::with_capacity(4);
            for k in 0..4 {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                if above(a.2) != above(b.2) {
                    let t = ((level - a.2) / (b.2 - a.2)).clamp(0.0, 1.0);
                    crossings.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                }
            }
            match crossings.len() {
                2 => out.push([crossings[0], crossings[1]]),
                // A saddle: pair the crossings along the edges in order.
                4 => {
                    out.push([crossings[0], crossings[1]]);
                    out.push([crossings[2], crossings[3]]);
                }
                _ => {}
            }
        }
    }
    out
}

/// Every k-th point so that at most [`MAX_PATH_POINTS`] remain, always keeping the last.
fn decimate_points(points: &[[f64; 2]]) -> Vec<(f64, f64)> {
    let stride = points.len().div_ceil(MAX_PATH_POINTS).max(1);
    let mut out: Vec<(f64, f64)> = points
        .iter()
        .step_by(stride)
        .map(|p| (p[0], p[1]))
        .collect();
    if let Some(last) = points.last() {
        if out.last() != Some(&(last[0], last[1])) {
            out.push((last[0], last[1]));
        }
    }
    out
}

fn surface_panel<DB>(
    area: &DrawingArea<DB, Shift>,
    f: usize,
    s: &Surface,
    input: &ControllerPlotInput<'_>,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let max = input.gain_scale;
    let (lo, hi) = s.range();
    let gain = if f == 0 {
        "K_p / K_p⁰"
    } else {
        "K_d / K_d⁰"
    };
    let caption = if hi - lo < 1e-9 {
        format!("{gain}: flat at {:.3} everywhere", 0.5 * (lo + hi))
    } else {
        format!("{gain} over (e, ė): from {lo:.3} to {hi:.3}")
    };
    let (w, _) = area.dim_in_pixel();
    let (plot, side) = area.split_horizontally(w.saturating_sub(330));
    let mut chart = ChartBuilder::on(&plot)
        .caption(&caption, (FAMILY, 22))
        .margin(10)
        .margin_top(10)
        .x_label_area_size(64)
        .y_label_area_size(76)
        .build_cartesian_2d(0.0..1.0, -1.0..1.0)?;
    let n = s.e.len();
    chart.draw_series((0..n - 1).flat_map(|j| {
        (0..n - 1).map(move |i| {
            let m = 0.25
                * (s.values[j][i]
                    + s.values[j][i + 1]
                    + s.values[j + 1][i]
                    + s.values[j + 1][i + 1]);
            Rectangle::new(
                [(s.e[i], s.edot[j]), (s.e[i + 1], s.edot[j + 1])],
                diverging(m, max).filled(),
            )
        })
    }))?;
    chart
        .configure_mesh()
        .x_desc("e (normalised tracking error)")
        .y_desc("ė (normalised error rate)")
        .label_style((FAMILY, 16))
        .axis_desc_style((FAMILY, 18))
        .disable_mesh()
        .x_labels(6)
        .y_labels(9)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()?;
    // Contours every 0.25 of the multiplier, grey; the hand-tuned gain (1) darker.
    let steps = (max / 0.25).round() as i64;
    for k in 1..steps {
        let level = 0.25 * k as f64;
        let segments = contour(s, level);
        if segments.is_empty() {
            continue;
        }
        let neutral = (level - 0.5 * max).abs() < 1e-12;
        let style = if neutral {
            RGBColor(70, 70, 70).stroke_width(2)
        } else {
            RGBColor(120, 120, 120).stroke_width(1)
        };
        chart.draw_series(
            segments
                .iter()
                .map(|seg| PathElement::new(seg.to_vec(), style)),
        )?;
        // Label the level once, at the middle segment.
        let seg = segments[segments.len() / 2];
        let at = (0.5 * (seg[0].0 + seg[1].0), 0.5 * (seg[0].1 + seg[1].1));
        chart.draw_series(std::iter::once(
            EmptyElement::at(at)
                + Rectangle::new([(-17, -10), (17, 10)], WHITE.mix(0.8).filled())
                + Text::new(
                    tick(level),
                    (0, 0),
                    (FAMILY, 15)
                        .into_font()
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                ),
        ))?;
    }
    // The operating points: the path of each episode, its start marked.
    for (v, colour) in input.visits.iter().zip(PATH_COLOURS) {
        let path = decimate_points(v.points);
        chart.draw_series(LineSeries::new(
            path.iter().copied(),
            colour.stroke_width(3),
        ))?;
        if let Some(&start) = path.first() {
            chart.draw_series(std::iter::once(Circle::new(start, 7, colour.filled())))?;
        }
    }
    // Colour bar and legend, the bar as tall as the plotting area.
    let (_, rows) = chart.plotting_area().get_pixel_range();
    let base = side.get_base_pixel();
    let (bar_x, bar_w) = (10i32, 28i32);
    let (y0, y1) = (rows.start - base.1, rows.end - base.1);
    let bar_h = (y1 - y0).max(10);
    let slices = 100;
    for k in 0..slices {
        let m = max * (k as f64 + 0.5) / slices as f64;
        let ya = y1 - bar_h * (k + 1) / slices;
        let yb = y1 - bar_h * k / slices;
        side.draw(&Rectangle::new(
            [(bar_x, ya), (bar_x + bar_w, yb)],
            diverging(m, max).filled(),
        ))?;
    }
    side.draw(&Rectangle::new(
        [(bar_x, y0), (bar_x + bar_w, y1)],
        BLACK.stroke_width(1),
    ))?;
    let ticks = (max / 0.5).round() as i64;
    for k in 0..=ticks {
        let m = 0.5 * k as f64;
        let y = y1 - ((m / max) * f64::from(bar_h)).round() as i32;
        side.draw(&PathElement::new(
            vec![(bar_x + bar_w, y), (bar_x + bar_w + 6, y)],
            BLACK.stroke_width(1),
        ))?;
        side.draw(&Text::new(
            tick(m),
            (bar_x + bar_w + 10, y),
            (FAMILY, 16)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    side.draw(&Text::new(
        gain,
        (bar_x + bar_w + 52, y0 + 30),
        (FAMILY, 17)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    side.draw(&Text::new(
        "1 = hand-tuned",
        (bar_x + bar_w + 52, y0 + 54),
        (FAMILY, 15)
            .into_font()
            .color(&RGBColor(70, 70, 70))
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    let mut y = y0 + 110;
    for (v, colour) in input.visits.iter().zip(PATH_COLOURS) {
        let x = bar_x + bar_w + 50;
        side.draw(&PathElement::new(
            vec![(x, y), (x + 22, y)],
            colour.stroke_width(3),
        ))?;
        side.draw(&Circle::new((x, y), 6, colour.filled()))?;
        side.draw(&Text::new(
            v.label,
            (x + 28, y),
            (FAMILY, 15)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        y += 28;
    }
    if !input.visits.is_empty() {
        side.draw(&Text::new(
            "(● = start)",
            (bar_x + bar_w + 52, y),
            (FAMILY, 15)
                .into_font()
                .color(&RGBColor(70, 70, 70))
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    Ok(())
}
