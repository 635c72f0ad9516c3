//! Rendering (feature `report`): the board as Markdown ([`markdown`]), for a terminal
//! ([`terminal`]), its figures ([`figures`], drawn by [`plot`], which has the plotting code of
//! every figure the CLI draws), writing a board's files together ([`write`]), and the git
//! provenance of a board ([`provenance`], which runs `git`). The default build of the crate has
//! none of this: no plotters, no embedded font, no subprocess.

pub mod controllers;
pub mod figures;
pub mod findings;
mod format;
pub mod markdown;
pub mod plot;
pub mod provenance;
pub mod terminal;

pub use crate::text::num;
pub use figures::{
    convergence_figure, figure_stem, interval_figure, pareto_figure, profile_figure,
};
pub use markdown::markdown;
pub use provenance::{git_provenance, git_state};
pub use terminal::board_text;

use crate::error::Result;
use crate::files;
use crate::leaderboard::{regenerate_command, Leaderboard, JSON_NAME, MD_NAME};
use crate::spec::Study;
use plot::PlotFormat;
use std::path::Path;

/// Writes the board's files into the study's output directory, atomically together:
/// `leaderboard.json`, `LEADERBOARD.md`, each run target's convergence figure and the
/// controller sheets (`controllers/<entry>.png`, see [`controllers::board_sheets`]).
pub fn write(study: &Study, board: &Leaderboard) -> Result<()> {
    let regenerate = regenerate_command(study);
    let mut json = serde_json::to_string_pretty(board)?;
    json.push('\n');
    let mut md = markdown(board, &regenerate);
    let records = study.open_records()?;
    let sheets = controllers::board_sheets(study, &records)?;
    md.push_str(&controllers::sheets_markdown(&sheets));
    if !sheets.is_empty() {
        let dir = study.out.join(controllers::CONTROLLERS_DIR);
        std::fs::create_dir_all(&dir)
            .map_err(|e| crate::StudyError::io("create directory", &dir, e))?;
    }
    let mut files_out: Vec<(std::path::PathBuf, Vec<u8>)> = vec![
        (study.out.join(JSON_NAME), json.into_bytes()),
        (study.out.join(MD_NAME), md.into_bytes()),
    ];
    for clik in &board.plain_clik {
        let stem = figure_stem(board, &clik.scenario, clik.task);
        for (format, ext) in [(PlotFormat::Svg, "svg"), (PlotFormat::Png, "png")] {
            if let Some(bytes) = convergence_figure(board, clik, format)? {
                files_out.push((study.out.join(format!("convergence-{stem}.{ext}")), bytes));
            }
            if let Some(bytes) = pareto_figure(board, clik, format)? {
                files_out.push((study.out.join(format!("pareto-{stem}.{ext}")), bytes));
            }
            if let Some(bytes) = interval_figure(board, clik, format)? {
                files_out.push((study.out.join(format!("intervals-{stem}.{ext}")), bytes));
            }
            if let Some(bytes) = profile_figure(study, &records, clik, format)? {
                files_out.push((study.out.join(format!("profile-{stem}.{ext}")), bytes));
            }
        }
    }
    for sheet in sheets {
        files_out.push((study.out.join(&sheet.path), sheet.png));
    }
    let list: Vec<(&Path, &[u8])> = files_out
        .iter()
        .map(|(p, b)| (p.as_path(), b.as_slice()))
        .collect();
    files::write_all_atomic(&list)
}
