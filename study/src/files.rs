//! Reading input files (configuration, genome) and writing output files atomically.

use crate::error::{bail, Result, ResultExt, StudyError};
use gfsclik_env::config::Config;
use gfsclik_env::genome::Genome;
use std::ffi::OsStr;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lower-cased extension of `path`, if any.
pub fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(OsStr::to_str)
        .map(str::to_ascii_lowercase)
}

/// Loads and validates a configuration file, or returns the defaults when `path` is `None`.
///
/// The format follows the extension (`.toml` or `.json`); every key is optional, unknown keys
/// and wrong types are errors naming the file and the key, and the result must pass
/// [`Config::validate`].
pub fn load_config(path: Option<&Path>) -> Result<Config> {
    let Some(path) = path else {
        return Ok(Config::default());
    };
    let shown = path.display();
    let parse: fn(&str) -> std::result::Result<Config, String> = match extension(path).as_deref() {
        Some("toml") => |s| toml::from_str(s).map_err(|e| e.to_string()),
        Some("json") => |s| serde_json::from_str(s).map_err(|e| json_error(s, &e)),
        _ => {
            bail!("config file `{shown}` has an unsupported extension: expected `.toml` or `.json`")
        }
    };
    let text = fs::read_to_string(path).map_err(|e| StudyError::io("read config file", path, e))?;
    let cfg = parse(&text).map_err(|msg| StudyError::Parse {
        what: "config file".into(),
        path: path.to_path_buf(),
        message: msg.trim_end().replace('\n', "\n  "),
    })?;
    cfg.validate()
        .with_context(|| format!("invalid config file `{shown}`"))?;
    Ok(cfg)
}

/// serde_json's message, followed (like toml's) by the offending line with a caret under the
/// position, so that the key is visible even for type errors.
fn json_error(text: &str, e: &serde_json::Error) -> String {
    let msg = e.to_string();
    let Some(line) = e.line().checked_sub(1).and_then(|i| text.lines().nth(i)) else {
        return msg;
    };
    let chars: Vec<char> = line.chars().collect();
    let col = e.column().saturating_sub(1).min(chars.len());
    // At most 80 characters of the line, around the position.
    let start = col.saturating_sub(60);
    let end = (start + 80).min(chars.len());
    let shown: String = chars[start..end].iter().collect();
    let caret = col.saturating_sub(1).max(start) - start;
    format!(
        "{msg}\n    |\n{:>3} | {shown}\n    | {}^",
        e.line(),
        " ".repeat(caret)
    )
}

/// Loads a genome JSON file.
pub fn load_genome(path: &Path) -> Result<Genome> {
    let shown = path.display();
    let text = fs::read_to_string(path).map_err(|e| StudyError::io("read genome file", path, e))?;
    Genome::from_json(&text).with_context(|| format!("invalid genome file `{shown}`"))
}

/// Checks, before any work is done, that `path` can be an output file: not a directory, in a
/// directory that exists.
pub fn check_output_path(path: &Path, what: &str) -> Result<()> {
    let shown = path.display();
    if path.as_os_str().is_empty() {
        bail!("{what} file name is empty: expected a file path");
    }
    if path.is_dir() {
        bail!("{what} file `{shown}` is a directory: expected a file path");
    }
    let dir = parent_dir(path);
    if !dir.is_dir() {
        bail!(
            "cannot write {what} file `{shown}`: directory `{}` does not exist",
            dir.display()
        );
    }
    Ok(())
}

/// The directory a file is written in (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A file fully written to a temporary file beside its target, waiting to be renamed over it.
/// Dropping it without [`Staged::commit`] deletes the temporary file.
#[derive(Debug)]
pub struct Staged {
    tmp: tempfile::NamedTempFile,
    target: PathBuf,
}

impl Staged {
    /// Renames the temporary file to the target, replacing any existing file.
    pub fn commit(self) -> Result<()> {
        let target = self.target;
        self.tmp
            .persist(&target)
            .map_err(|e| StudyError::io("write", &target, e.error))?;
        Ok(())
    }
}

/// Writes `bytes` to a temporary file in the directory of `target` and syncs it; nothing
/// visible changes until [`Staged::commit`].
pub fn stage(target: &Path, bytes: &[u8]) -> Result<Staged> {
    let dir = parent_dir(target);
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // Like a plain `File::create`: 0o666 masked by the umask, not tempfile's 0o600.
        builder.permissions(fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(&dir)
        .map_err(|e| StudyError::io("create a temporary file for", target, e))?;
    tmp.write_all(bytes)
        .and_then(|()| tmp.as_file().sync_all())
        .map_err(|e| StudyError::io("write", target, e))?;
    Ok(Staged {
        tmp,
        target: target.to_path_buf(),
    })
}

/// Writes every `(path, bytes)` pair atomically: all are staged first, so a failure while
/// writing (full disk, permissions) leaves no file behind and every existing target untouched;
/// then each is renamed over its target.
pub fn write_all_atomic(files: &[(&Path, &[u8])]) -> Result<()> {
    let staged = files
        .iter()
        .map(|(path, bytes)| stage(path, bytes))
        .collect::<Result<Vec<_>>>()?;
    for s in staged {
        s.commit()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn atomic_write_replaces_and_cleans_up() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.txt");
        fs::write(&target, "old").unwrap();
        write_all_atomic(&[(&target, b"new")]).unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);

        let staged = stage(&target, b"never").unwrap();
        drop(staged);
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn failure_to_stage_one_file_writes_none() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("a.csv");
        let bad = dir.path().join("missing").join("b.svg");
        assert!(write_all_atomic(&[(&good, b"x"), (&bad, b"y")]).is_err());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn config_extension_is_checked() {
        let err = load_config(Some(Path::new("x.yaml"))).unwrap_err();
        let msg = err.chain();
        assert!(msg.contains("x.yaml") && msg.contains(".toml"), "{msg}");
    }
}
