//! Reading input files (configuration, genome) and writing output files atomically.

use crate::error::{bail, Result, ResultExt, StudyError};
use gfsclik_env::config::Config;
use gfsclik_env::genome::Genome;
use serde::de::DeserializeOwned;
use std::ffi::OsStr;
use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The lower-cased extension of `path`, if any.
pub fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(OsStr::to_str)
        .map(str::to_ascii_lowercase)
}

/// The most bytes [`read_document`] reads from one file (4 MiB). Configuration files are a few
/// hundred bytes; the cap keeps a wrong path (a log, a device such as `/dev/zero`) from being
/// read whole into memory.
pub const MAX_DOCUMENT_BYTES: u64 = 4 << 20;

/// Reads the `.toml` or `.json` document at `path` (the format follows the extension) into `T`:
/// the one reader of configuration files, for the CLI and the Python package alike.
///
/// `what` names the file in every error (`config file`, `optimizer config`). Errors: an
/// extension other than `.toml`/`.json` ([`StudyError::UnsupportedExtension`]), a file that
/// cannot be read or is not UTF-8 ([`StudyError::Io`]), one larger than
/// [`MAX_DOCUMENT_BYTES`] ([`StudyError::TooLarge`], found before more than the cap is read),
/// and one that does not parse into `T` ([`StudyError::Parse`], with the parser's position and,
/// for JSON as for TOML, the offending line).
///
/// Generic rather than always a JSON value because deserializing the text straight into a
/// typed `T` keeps the position of an unknown key or a wrong type in the message.
pub fn read_document<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let parse: fn(&str) -> std::result::Result<T, String> = match extension(path).as_deref() {
        Some("toml") => |s| toml::from_str(s).map_err(|e| e.to_string()),
        Some("json") => |s| serde_json::from_str(s).map_err(|e| json_error(s, &e)),
        _ => {
            return Err(StudyError::UnsupportedExtension {
                what: what.into(),
                path: path.to_path_buf(),
            })
        }
    };
    let text = read_capped(path, what)?;
    parse(&text).map_err(|msg| StudyError::Parse {
        what: what.into(),
        path: path.to_path_buf(),
        message: msg.trim_end().replace('\n', "\n  "),
    })
}

/// The text of `path`, refused when longer than [`MAX_DOCUMENT_BYTES`]: a regular file by its
/// size, without reading it; anything else (a pipe, a device) after reading one byte past the
/// cap.
fn read_capped(path: &Path, what: &str) -> Result<String> {
    let io_error = |e| StudyError::io(format!("read {what}"), path, e);
    let too_large = || StudyError::TooLarge {
        what: what.into(),
        path: path.to_path_buf(),
        limit: MAX_DOCUMENT_BYTES,
    };
    let file = fs::File::open(path).map_err(io_error)?;
    if file
        .metadata()
        .is_ok_and(|m| m.is_file() && m.len() > MAX_DOCUMENT_BYTES)
    {
        return Err(too_large());
    }
    let mut bytes = Vec::new();
    file.take(MAX_DOCUMENT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io_error)?;
    if bytes.len() as u64 > MAX_DOCUMENT_BYTES {
        return Err(too_large());
    }
    // The same error, with the same text, as `fs::read_to_string` gives.
    String::from_utf8(bytes).map_err(|_| {
        io_error(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        ))
    })
}

/// Loads and validates a configuration file, or returns the defaults when `path` is `None`.
///
/// Read by [`read_document`] (the format follows the extension, `.toml` or `.json`, at most
/// [`MAX_DOCUMENT_BYTES`]); every key is optional, unknown keys and wrong types are errors
/// naming the file and the key, and the result must pass [`Config::validate`].
pub fn load_config(path: Option<&Path>) -> Result<Config> {
    let Some(path) = path else {
        return Ok(Config::default());
    };
    let cfg: Config = read_document(path, "config file")?;
    cfg.validate()
        .with_context(|| format!("invalid config file `{}`", path.display()))?;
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

    #[test]
    fn documents_larger_than_the_cap_are_refused_before_being_read() {
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.json");
        let file = fs::File::create(&big).unwrap();
        // Sparse: the size alone must refuse it.
        file.set_len(MAX_DOCUMENT_BYTES + 1).unwrap();
        let msg = read_document::<serde_json::Value>(&big, "optimizer config")
            .unwrap_err()
            .chain();
        assert!(
            msg.contains("big.json") && msg.contains(&MAX_DOCUMENT_BYTES.to_string()),
            "{msg}"
        );
        let exact = dir.path().join("exact.json");
        let mut text = vec![b' '; usize::try_from(MAX_DOCUMENT_BYTES).unwrap()];
        text[0] = b'1';
        fs::write(&exact, &text).unwrap();
        assert_eq!(
            read_document::<serde_json::Value>(&exact, "x").unwrap(),
            serde_json::json!(1)
        );
        #[cfg(unix)]
        {
            // A device has no size: the reader stops one byte past the cap.
            let zero = dir.path().join("z.toml");
            std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
            let msg = load_config(Some(&zero)).unwrap_err().chain();
            assert!(
                msg.contains("z.toml")
                    && msg.contains("too large")
                    && msg.contains(&MAX_DOCUMENT_BYTES.to_string()),
                "{msg}"
            );
        }
    }

    #[test]
    fn both_formats_report_the_file_and_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let toml_file = dir.path().join("o.toml");
        fs::write(&toml_file, "a = 1\nb = = 2\n").unwrap();
        let msg = read_document::<serde_json::Value>(&toml_file, "optimizer config")
            .unwrap_err()
            .chain();
        assert!(msg.starts_with("invalid optimizer config `"), "{msg}");
        assert!(msg.contains("o.toml") && msg.contains("line 2"), "{msg}");
        let json_file = dir.path().join("o.json");
        fs::write(&json_file, "{\n  \"a\": tx\n}").unwrap();
        let msg = read_document::<serde_json::Value>(&json_file, "optimizer config")
            .unwrap_err()
            .chain();
        assert!(msg.contains("o.json") && msg.contains("\"a\": tx"), "{msg}");
        let latin1 = dir.path().join("l.json");
        fs::write(&latin1, b"{\"a\": \"\xe9\"}").unwrap();
        let msg = read_document::<serde_json::Value>(&latin1, "config file")
            .unwrap_err()
            .chain();
        assert!(msg.contains("l.json") && msg.contains("UTF-8"), "{msg}");
    }
}
