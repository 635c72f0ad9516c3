//! The records are the source of truth: `runs.jsonl` read line by line and checked against the
//! plan (`Study::open_records`, what running, resuming and `--report-only` open), the board
//! checked against its records (`leaderboard::check`, `gfsclik bench --check`), and a record
//! file written through a symlink. On a copy of the committed board (`studies/leaderboard.toml`,
//! `leaderboard/`), so the checks are those CI applies to it.

#![allow(clippy::unwrap_used)]

use gfsclik_study::record::{RecordFile, RunRecord};
use gfsclik_study::{leaderboard, Study};
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The committed study with its output in a fresh copy of the committed board.
fn board_copy() -> (tempfile::TempDir, Study) {
    let dir = tempfile::tempdir().unwrap();
    for name in [leaderboard::JSON_NAME, RecordFile::NAME] {
        fs::copy(root().join("leaderboard").join(name), dir.path().join(name)).unwrap();
    }
    let mut study = Study::load(&root().join("studies/leaderboard.toml")).unwrap();
    study.out = dir.path().to_path_buf();
    (dir, study)
}

fn lines(dir: &Path) -> Vec<String> {
    fs::read_to_string(dir.join(RecordFile::NAME))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn write_lines(dir: &Path, lines: &[String]) {
    let mut text = lines.join("\n");
    text.push('\n');
    fs::write(dir.join(RecordFile::NAME), text).unwrap();
}

fn check_error(study: &Study) -> String {
    leaderboard::check(study).unwrap_err().chain()
}

#[test]
fn check_passes_on_the_committed_board_and_reads_its_records() {
    let (_dir, study) = board_copy();
    let text = leaderboard::check(&study).unwrap();
    assert!(
        text.contains("is current") && text.contains("runs.jsonl"),
        "{text}"
    );
}

#[test]
fn check_refuses_a_missing_emptied_truncated_or_foreign_schema_record_file() {
    let (dir, study) = board_copy();
    let original = lines(dir.path());
    // Deleted.
    fs::remove_file(dir.path().join(RecordFile::NAME)).unwrap();
    let e = check_error(&study);
    assert!(e.contains("runs.jsonl") && e.contains("is missing"), "{e}");
    // Emptied.
    fs::write(dir.path().join(RecordFile::NAME), "").unwrap();
    let e = check_error(&study);
    assert!(
        e.contains(&format!(
            "{n} of the {n} planned runs have no record",
            n = original.len()
        )),
        "{e}"
    );
    // One record short (a file cut at a line end).
    write_lines(dir.path(), &original[..original.len() - 1]);
    let e = check_error(&study);
    assert!(
        e.contains(&format!(
            "1 of the {} planned runs have no record",
            original.len()
        )),
        "{e}"
    );
    // Truncated mid-line.
    let mut cut = original.clone();
    let last = cut.last_mut().unwrap();
    last.truncate(last.len() / 2);
    write_lines(dir.path(), &cut);
    let e = check_error(&study);
    assert!(
        e.contains(&format!("line {} is not a run record", original.len())),
        "{e}"
    );
    // A line of another schema.
    let mut other = original.clone();
    other[4] = other[4].replace(gfsclik_study::record::RECORD_SCHEMA, "gfsclik.study.run/1");
    write_lines(dir.path(), &other);
    let e = check_error(&study);
    assert!(
        e.contains("line 5 is not a valid run record") && e.contains("schema"),
        "{e}"
    );
    // Resuming and `--report-only` open the file the same way.
    let e = study.open_records().unwrap_err().chain();
    assert!(e.contains("line 5"), "{e}");
}

#[test]
fn two_records_of_one_run_key_are_refused_naming_both_lines() {
    let (dir, study) = board_copy();
    let mut merged = lines(dir.path());
    // Another folder's record of the same run (it disagrees: another wall time).
    let mut twin: RunRecord = serde_json::from_str(&merged[2]).unwrap();
    twin.timing.wall_s += 1.0;
    merged.push(serde_json::to_string(&twin).unwrap());
    write_lines(dir.path(), &merged);
    for e in [
        study.open_records().unwrap_err().chain(),
        check_error(&study),
    ] {
        assert!(
            e.contains(&format!(
                "line {} holds a second record of run {}",
                merged.len(),
                twin.run_key
            )) && e.contains("first on line 3"),
            "{e}"
        );
    }
    // Even an identical copy: one record per run key.
    merged.pop();
    merged.push(merged[2].clone());
    write_lines(dir.path(), &merged);
    assert!(check_error(&study).contains("holds a second record"));
}

#[test]
fn a_record_that_disagrees_with_the_plan_is_named_by_its_line() {
    let (dir, study) = board_copy();
    let original = lines(dir.path());
    for (field, value) in [
        ("seed", serde_json::json!(77)),
        ("budget", serde_json::json!(4000)),
        ("optimizer", serde_json::json!("cmaes")),
        ("env_version", serde_json::json!("0")),
    ] {
        let mut edited = original.clone();
        let mut v: serde_json::Value = serde_json::from_str(&edited[9]).unwrap();
        v[field] = value.clone();
        edited[9] = v.to_string();
        write_lines(dir.path(), &edited);
        let e = check_error(&study);
        assert!(
            e.contains("line 10 disagrees with the study")
                && e.contains(&format!("`{field}` = {value}")),
            "{field}: {e}"
        );
        // Resuming and `--report-only` refuse it the same way.
        let e = study.open_records().unwrap_err().chain();
        assert!(e.contains("line 10 disagrees with the study"), "{e}");
    }
}

#[test]
fn a_board_whose_rows_are_not_those_of_its_records_is_stale() {
    let (dir, study) = board_copy();
    let path = dir.path().join(leaderboard::JSON_NAME);
    let mut board: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    board["rows"][3]["seeds"][0]["heldout_j"] = serde_json::json!(0.125);
    fs::write(&path, serde_json::to_string(&board).unwrap()).unwrap();
    let e = check_error(&study);
    assert!(
        e.contains("the board's rows are not those its records give")
            && e.contains("--report-only"),
        "{e}"
    );
}

#[cfg(unix)]
#[test]
fn a_symlinked_record_file_is_written_through_and_stays_a_link() {
    let (dir, study) = board_copy();
    let elsewhere = tempfile::tempdir().unwrap();
    let target = elsewhere.path().join("kept.jsonl");
    let link = dir.path().join(RecordFile::NAME);
    fs::rename(&link, &target).unwrap();
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let mut file = study.open_records().unwrap();
    let mut record = file.records()[0].clone();
    record.timing.wall_s = 12345.5;
    file.append(record.clone()).unwrap();
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let again = RecordFile::open(dir.path()).unwrap();
    assert_eq!(again.get(&record.run_key).unwrap(), &record);
    assert!(fs::read_to_string(&target).unwrap().contains("12345.5"));
    // A link to nothing is named, not taken for an empty study.
    fs::remove_file(&target).unwrap();
    let e = RecordFile::open(dir.path()).unwrap_err().chain();
    assert!(e.contains("symlink to a missing file"), "{e}");
}
