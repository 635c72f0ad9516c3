//! The findings at the top of the committed board and of README.md are generated from
//! `leaderboard/leaderboard.json` (`gfsclik_study::report::findings`), never written by hand:
//! both copies must equal what the code makes of the committed board's data.

#![allow(clippy::unwrap_used)]

use gfsclik_study::report::findings;
use gfsclik_study::Leaderboard;
use std::fs;
use std::path::Path;

fn read(rel: &str) -> String {
    fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

#[test]
fn the_board_and_readme_show_the_findings_of_the_committed_board() {
    let board: Leaderboard = serde_json::from_str(&read("leaderboard/leaderboard.json")).unwrap();
    let block = findings::block(&board);
    assert!(
        block.lines().count() <= 12,
        "findings must stay short:\n{block}"
    );
    assert_eq!(
        findings::extract(&read("leaderboard/LEADERBOARD.md")),
        Some(block.as_str()),
        "leaderboard/LEADERBOARD.md: re-render the board (`bash scripts/leaderboard.sh --report-only`)"
    );
    assert_eq!(
        findings::extract(&read("README.md")),
        Some(block.as_str()),
        "README.md: its findings block must be the board's (`bash scripts/leaderboard.sh --report-only` copies it)"
    );
}

#[test]
fn findings_name_the_entries_strictly_better_than_plain_clik() {
    let mut board: Leaderboard =
        serde_json::from_str(&read("leaderboard/leaderboard.json")).unwrap();
    let scenario = board.plain_clik[1].scenario.clone();
    let task = board.plain_clik[1].task;
    let line_of = |b: &Leaderboard| {
        findings::block(b)
            .lines()
            .find(|l| l.contains(&format!("**`{task}`**")))
            .unwrap()
            .to_string()
    };
    let ranking = board
        .rankings
        .iter_mut()
        .find(|r| r.scenario == scenario)
        .unwrap();
    for p in &mut ranking.placed {
        p.better_than_clik = false;
    }
    let id = ranking
        .placed
        .iter()
        .find(|p| p.id != "plain CLIK")
        .unwrap()
        .id
        .clone();
    let none = line_of(&board);
    assert!(
        none.contains("No entry is strictly better than plain CLIK"),
        "{none}"
    );
    let ranking = board
        .rankings
        .iter_mut()
        .find(|r| r.scenario == scenario)
        .unwrap();
    ranking
        .placed
        .iter_mut()
        .find(|p| p.id == id)
        .unwrap()
        .better_than_clik = true;
    let one = line_of(&board);
    assert!(
        one.contains(&format!(
            "Strictly better than plain CLIK (feasibility, then performance): `{id}` (Δ violations "
        )),
        "{one}"
    );
}
