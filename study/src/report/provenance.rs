//! The git provenance of a board (which runs `git`): the commit of the tree holding the study
//! file, and whether it has changes outside the study's output directory.

use crate::files;
use crate::leaderboard::Provenance;
use crate::spec::Study;
use std::path::Path;

/// The provenance of a board made from `study` now: the commit of the tree holding the study
/// file, dirty when it has changes outside the study's output directory.
pub fn git_provenance(study: &Study) -> Provenance {
    let (commit, dirty) = git_state(&files::parent_dir(&study.path), &study.out);
    Provenance { commit, dirty }
}

/// Git commit and dirtiness of the tree holding `dir` (None outside a repository). Changes
/// inside `out` (the study's own output) do not count as dirty.
pub fn git_state(dir: &Path, out: &Path) -> (Option<String>, Option<bool>) {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(dir)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(commit) = git(&["rev-parse", "HEAD"]) else {
        return (None, None);
    };
    let out_abs = std::fs::canonicalize(out).ok();
    let top = git(&["rev-parse", "--show-toplevel"]).map(std::path::PathBuf::from);
    let dirty = git(&["status", "--porcelain"]).map(|s| {
        s.lines().any(|line| {
            let path = line.get(3..).unwrap_or("").trim_matches('"');
            match (&top, &out_abs) {
                (Some(top), Some(out)) => !top.join(path).starts_with(out),
                _ => true,
            }
        })
    });
    (Some(commit), dirty)
}
