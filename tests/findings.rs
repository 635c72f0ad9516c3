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
fn findings_say_when_an_entry_beats_plain_clik_on_every_seed() {
    let mut board: Leaderboard =
        serde_json::from_str(&read("leaderboard/leaderboard.json")).unwrap();
    let task = board.plain_clik[1].task;
    let text = findings::block(&board);
    let line = text
        .lines()
        .find(|l| l.contains(&format!("**`{task}`**")))
        .unwrap();
    let row = board.rows.iter_mut().find(|r| r.task == task).unwrap();
    let id = row.id.clone();
    for s in &mut row.seeds {
        s.heldout_effort_ratio = 0.9;
        s.heldout_rmse_ratio = 0.95;
        s.heldout_violations = 0;
    }
    let changed = findings::block(&board);
    let new_line = changed
        .lines()
        .find(|l| l.contains(&format!("**`{task}`**")))
        .unwrap();
    assert_ne!(line, new_line);
    assert!(
        new_line.contains(&format!("on every seed: `{id}`")),
        "{new_line}"
    );
    assert!(
        new_line.contains(&format!(
            "Largest effort saving: `{id}`, effort ratio 0.9000 "
        )),
        "{new_line}"
    );
}
