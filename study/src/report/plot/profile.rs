//! The performance profile of a board's task (`leaderboard/profile-<task>.svg`): per entry, the
//! fraction of its held-out (run, instance) pairs on which it keeps every limit and its effort
//! is at most τ × plain CLIK's, against τ (COCO's and rliable's empirical distributions); plain
//! CLIK's own curve steps at τ = 1 to the share of instances on which it keeps every limit.

use super::{render_figure, Figure, PlotFormat, FAMILY};
use crate::error::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

const SIZE: (u32, u32) = (1500, 1000);
/// Points of each curve.
const GRID: usize = 200;

/// One curve of the profile.
#[derive(Debug)]
pub struct ProfileCurve {
    /// The entry's id.
    pub label: String,
    /// The effort ratio of every (run, instance) pair on which it keeps every limit.
    pub feasible_ratios: Vec<f64>,
    /// Every (run, instance) pair, feasible or not.
    pub pairs: usize,
}

/// What the profile of a task shows.
#[derive(Debug)]
pub struct ProfilePlotInput<'a> {
    /// The run target.
    pub target: &'a str,
    /// The entries, in board order; the first colour is the first entry's.
    pub curves: &'a [ProfileCurve],
    /// Plain CLIK's share of held-out instances on which it keeps every limit.
    pub clik_feasible: f64,
}

/// The fraction of `c`'s pairs solved within `tau`.
fn fraction(c: &ProfileCurve, tau: f64) -> f64 {
    c.feasible_ratios.iter().filter(|&&r| r <= tau).count() as f64 / c.pairs.max(1) as f64
}

/// Renders the profile. Fails, naming the entry, on a non-finite or negative ratio.
pub fn render_profile(format: PlotFormat, input: &ProfilePlotInput<'_>) -> Result<Vec<u8>> {
    if input.curves.is_empty() {
        bail!("cannot plot the profile of {}: no entry", input.target);
    }
    for c in input.curves {
        if let Some(r) = c
            .feasible_ratios
            .iter()
            .find(|r| !(r.is_finite() && **r >= 0.0))
        {
            bail!(
                "cannot plot the profile of {}: entry `{}` has the ratio {}; ratios must be finite and >= 0",
                input.target,
                c.label,
                gfsclik_env::error::fmt_num(*r)
            );
        }
    }
    render_figure(format, SIZE, &ProfileFigure(input))
}

struct ProfileFigure<'a, 'b>(&'a ProfilePlotInput<'b>);

impl Figure for ProfileFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let input = self.0;
        root.fill(&WHITE)?;
        // τ from the 2nd to the 98th percentile of every ratio (and 1), so outliers do not
        // squeeze the curves.
        let mut all: Vec<f64> = input
            .curves
            .iter()
            .flat_map(|c| c.feasible_ratios.iter().copied())
            .collect();
        all.sort_by(f64::total_cmp);
        let q = |p: f64| crate::stats::quantile_sorted(&all, p);
        let (lo, hi) = if all.is_empty() {
            (0.9, 1.1)
        } else {
            (q(0.02).min(1.0), q(0.98).max(1.0))
        };
        let pad = ((hi - lo) * 0.05).max(1e-4);
        let (lo, hi) = (lo - pad, hi + pad);
        let mut chart = ChartBuilder::on(root)
            .margin(20)
            .caption(
                format!(
                    "{} · held-out performance profile: share of (run, instance) pairs within every limit and effort ≤ τ × plain CLIK's",
                    input.target
                ),
                (FAMILY, 24),
            )
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(lo..hi, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("τ (effort ratio to plain CLIK on the instance)")
            .y_desc("share of (run, instance) pairs")
            .label_style((FAMILY, 20))
            .draw()?;
        let taus: Vec<f64> = (0..=GRID)
            .map(|k| lo + (hi - lo) * k as f64 / GRID as f64)
            .collect();
        for (i, c) in input.curves.iter().enumerate() {
            let (colour, _) = super::task::pareto_style(i);
            chart
                .draw_series(LineSeries::new(
                    taus.iter().map(|&t| (t, fraction(c, t))),
                    colour.stroke_width(3),
                ))?
                .label(format!("{} ({} pairs)", c.label, c.pairs))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                });
        }
        let f = input.clik_feasible;
        chart
            .draw_series(DashedLineSeries::new(
                [(lo, 0.0), (1.0, 0.0), (1.0, f), (hi, f)],
                10,
                6,
                BLACK.stroke_width(2),
            ))?
            .label("plain CLIK")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.88))
            .label_font((FAMILY, 18))
            .draw()?;
        Ok(())
    }
}
