//! The interval figure of a board's task (`leaderboard/intervals-<task>.svg`): per ranked entry
//! the IQM of its clean effort ratio over runs with its 95 % interval, and each run's value as a
//! dot (rliable's interval estimates, with the runs shown); plain CLIK at 1.

use super::{render_figure, Figure, PlotFormat, FAMILY};
use crate::error::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

const SIZE: (u32, u32) = (1500, 900);

/// One entry of the interval figure.
#[derive(Debug)]
pub struct IntervalRow {
    /// The entry's id (and its rank).
    pub label: String,
    /// (lower end, IQM, upper end) of its clean effort ratio.
    pub estimate: (f64, f64, f64),
    /// Each run's clean effort ratio.
    pub runs: Vec<f64>,
}

/// What the interval figure of a task shows.
#[derive(Debug)]
pub struct IntervalPlotInput<'a> {
    /// The run target (`paths/train`, `train`, …).
    pub target: &'a str,
    /// The ranked entries, best first.
    pub rows: &'a [IntervalRow],
}

/// Renders the interval figure. Fails, naming the entry, on a non-finite or non-positive value.
pub fn render_intervals(format: PlotFormat, input: &IntervalPlotInput<'_>) -> Result<Vec<u8>> {
    if input.rows.is_empty() {
        bail!(
            "cannot plot the interval figure of {}: no ranked entry",
            input.target
        );
    }
    for r in input.rows {
        let (lo, v, hi) = r.estimate;
        for x in [lo, v, hi].iter().chain(&r.runs) {
            if !(x.is_finite() && *x > 0.0) {
                bail!(
                    "cannot plot the interval figure of {}: entry `{}` has the ratio {}; ratios must be finite and > 0",
                    input.target,
                    r.label,
                    gfsclik_env::error::fmt_num(*x)
                );
            }
        }
    }
    render_figure(format, SIZE, &IntervalFigure(input))
}

struct IntervalFigure<'a, 'b>(&'a IntervalPlotInput<'b>);

impl Figure for IntervalFigure<'_, '_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let input = self.0;
        root.fill(&WHITE)?;
        let values: Vec<f64> = input
            .rows
            .iter()
            .flat_map(|r| {
                [r.estimate.0, r.estimate.2]
                    .into_iter()
                    .chain(r.runs.iter().copied())
            })
            .chain([1.0])
            .collect();
        let (min, max) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let pad = ((max - min) * 0.08).max(1e-4);
        let n = input.rows.len();
        let labels: Vec<String> = input.rows.iter().map(|r| r.label.clone()).collect();
        let mut chart = ChartBuilder::on(root)
            .margin(20)
            .caption(
                format!(
                    "{} · held-out clean effort ratio to plain CLIK: IQM over runs, 95 % interval, runs as dots",
                    input.target
                ),
                (FAMILY, 26),
            )
            .x_label_area_size(60)
            .y_label_area_size(260)
            .build_cartesian_2d((min - pad)..(max + pad), -0.5..(n as f64 - 0.5))?;
        chart
            .configure_mesh()
            .y_labels(n)
            .y_label_formatter(&|y| {
                let i = y.round();
                if (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                    labels[n - 1 - i as usize].clone()
                } else {
                    String::new()
                }
            })
            .x_desc("clean effort ratio (geometric mean over the instances where neither breaks a limit)")
            .label_style((FAMILY, 20))
            .draw()?;
        chart.draw_series(LineSeries::new(
            [(1.0, -0.5), (1.0, n as f64 - 0.5)],
            BLACK.stroke_width(2),
        ))?;
        for (i, r) in input.rows.iter().enumerate() {
            let y = (n - 1 - i) as f64;
            let (lo, v, hi) = r.estimate;
            let (colour, _) = super::task::pareto_style(i);
            chart.draw_series(LineSeries::new([(lo, y), (hi, y)], colour.stroke_width(5)))?;
            chart.draw_series(std::iter::once(Circle::new((v, y), 9, colour.filled())))?;
            let k = r.runs.len().max(1) as f64;
            chart.draw_series(r.runs.iter().enumerate().map(|(j, &x)| {
                // Spread the runs a little above and below the line, in a fixed order.
                let dy = 0.25 * ((j as f64 + 0.5) / k - 0.5);
                Circle::new((x, y + dy), 4, BLACK.mix(0.6).filled())
            }))?;
        }
        Ok(())
    }
}
