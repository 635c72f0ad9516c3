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

/// The most bytes [`read_document`] (and every reader of a hand-written input: genome, study
/// and optimizer-config files) reads from one file (4 MiB). Configuration files are a few
/// hundred bytes; the cap keeps a wrong path (a log, a device such as `/dev/zero`) from being
/// read whole into memory.
pub const MAX_DOCUMENT_BYTES: u64 = 4 << 20;

/// The most bytes read from a file the project writes itself and reads back (a study's
/// `runs.jsonl`, `leaderboard.json`): 256 MiB, about 100 000 run records of ~2.5 KB, 40× a
/// 2 500-run study; a larger file is refused with the cap in the message rather than read.
pub const MAX_RECORDS_BYTES: u64 = 256 << 20;

/// A document format, chosen by a file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.toml`.
    Toml,
    /// `.json` (also the format of a Python dict handed over as JSON text).
    Json,
}

impl Format {
    /// The format of `path` by its extension, if it is `.toml` or `.json`.
    pub fn of(path: &Path) -> Option<Self> {
        match extension(path).as_deref() {
            Some("toml") => Some(Self::Toml),
            Some("json") => Some(Self::Json),
            _ => None,
        }
    }
}

/// Why a document did not parse into its type: the same fields, and the same message, for TOML
/// and JSON text (and so for a Python dict, which arrives as JSON).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseFailure {
    /// The format of the text (`TOML`, `JSON`), for the message.
    pub format: &'static str,
    /// The dotted key of the offending value (`arm.masses_kg`, `optimizers[0].id`), when the
    /// failure is inside the document's structure rather than in its syntax.
    pub key: Option<String>,
    /// What is wrong, e.g. `invalid length 4, expected an array of length 3`.
    pub message: String,
    /// Line and column (1-based) of the failure, when the parser knows them.
    pub position: Option<(usize, usize)>,
    /// The offending line with a caret under the column.
    pub excerpt: Option<String>,
}

impl ParseFailure {
    /// The key and message alone, without the position (for text the user did not write as
    /// such, like a Python dict).
    pub fn short(&self) -> String {
        match &self.key {
            Some(key) => format!("`{key}`: {}", self.message),
            None => self.message.clone(),
        }
    }
}

impl std::fmt::Display for ParseFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} parse error", self.format)?;
        if let Some((line, column)) = self.position {
            write!(f, " at line {line}, column {column}")?;
        }
        write!(f, ": {}", self.short())?;
        if let Some(excerpt) = &self.excerpt {
            write!(f, "\n{excerpt}")?;
        }
        Ok(())
    }
}

/// Parses `text` in `format` into `T`: the one parser of every document the project reads
/// (configs, optimizer configs, study files), so that a TOML file, a JSON file and a Python dict
/// fail with the same message naming the same key ([`ParseFailure`]).
pub fn parse_document<T: DeserializeOwned>(
    text: &str,
    format: Format,
) -> std::result::Result<T, ParseFailure> {
    match format {
        Format::Toml => {
            serde_path_to_error::deserialize(toml::Deserializer::new(text)).map_err(|e| {
                let key = key_of(e.path());
                let inner = e.into_inner();
                let position = inner.span().map(|span| line_column(text, span.start));
                failure("TOML", text, key, inner.message().to_string(), position)
            })
        }
        Format::Json => {
            let json_failure = |key: Option<String>, inner: serde_json::Error| {
                let position = (inner.line() > 0).then(|| (inner.line(), inner.column()));
                let full = inner.to_string();
                let suffix = format!(" at line {} column {}", inner.line(), inner.column());
                let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
                failure("JSON", text, key, message, position)
            };
            let mut de = serde_json::Deserializer::from_str(text);
            let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
                let key = key_of(e.path());
                json_failure(key, e.into_inner())
            })?;
            de.end().map_err(|e| json_failure(None, e))?;
            Ok(value)
        }
    }
}

/// A JSON value read from a document, refusing the non-finite numbers TOML can spell (`nan`,
/// `inf`, `-inf`): JSON, in which a configuration reaches an optimizer, has none (serde would
/// turn them into `null`, and the optimizer would then complain of a `null` the user never
/// wrote). Read through [`parse_document`], the error names the file, the key and the line.
#[derive(Debug, Clone, PartialEq)]
pub struct FiniteValue(pub serde_json::Value);

impl<'de> serde::Deserialize<'de> for FiniteValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_any(FiniteVisitor).map(FiniteValue)
    }
}

struct FiniteVisitor;

impl<'de> serde::de::Visitor<'de> for FiniteVisitor {
    type Value = serde_json::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a value")
    }

    fn visit_bool<E>(self, v: bool) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_i64<E>(self, v: i64) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_u64<E>(self, v: u64) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<Self::Value, E> {
        serde_json::Number::from_f64(v)
            .map(serde_json::Value::Number)
            .ok_or_else(|| {
                E::custom(format!(
                    "{} is not a finite number: expected a finite number",
                    gfsclik_env::error::fmt_num(v)
                ))
            })
    }

    fn visit_str<E>(self, v: &str) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_string<E>(self, v: String) -> std::result::Result<Self::Value, E> {
        Ok(v.into())
    }

    fn visit_unit<E>(self) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }

    fn visit_none<E>(self) -> std::result::Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }

    fn visit_some<D: serde::Deserializer<'de>>(
        self,
        d: D,
    ) -> std::result::Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(
        self,
        mut seq: A,
    ) -> std::result::Result<Self::Value, A::Error> {
        let mut items = Vec::new();
        while let Some(FiniteValue(v)) = seq.next_element()? {
            items.push(v);
        }
        Ok(serde_json::Value::Array(items))
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(
        self,
        mut map: A,
    ) -> std::result::Result<Self::Value, A::Error> {
        let mut object = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let FiniteValue(v) = map.next_value()?;
            object.insert(key, v);
        }
        Ok(serde_json::Value::Object(object))
    }
}

/// [`parse_document`] for an already parsed JSON value (a study handed over by Python).
pub fn parse_value<T: DeserializeOwned>(
    value: serde_json::Value,
) -> std::result::Result<T, ParseFailure> {
    serde_path_to_error::deserialize(value).map_err(|e| ParseFailure {
        format: "JSON",
        key: key_of(e.path()),
        message: e.into_inner().to_string(),
        position: None,
        excerpt: None,
    })
}

fn key_of(path: &serde_path_to_error::Path) -> Option<String> {
    let key = path.to_string();
    (key != "." && !key.is_empty()).then_some(key)
}

fn failure(
    format: &'static str,
    text: &str,
    key: Option<String>,
    message: String,
    position: Option<(usize, usize)>,
) -> ParseFailure {
    ParseFailure {
        format,
        key,
        message,
        position,
        excerpt: position.and_then(|(line, column)| excerpt(text, line, column)),
    }
}

/// Line and column (1-based, in characters) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The line `line` of `text` (at most 80 characters around `column`) with a caret under it.
fn excerpt(text: &str, line: usize, column: usize) -> Option<String> {
    let content = text.lines().nth(line.checked_sub(1)?)?;
    let chars: Vec<char> = content.chars().collect();
    let col = column.saturating_sub(1).min(chars.len());
    let start = col.saturating_sub(60);
    let end = (start + 80).min(chars.len());
    let shown: String = chars[start..end].iter().collect();
    Some(format!(
        "    |\n{line:>3} | {shown}\n    | {}^",
        " ".repeat(col - start)
    ))
}

/// Reads the `.toml` or `.json` document at `path` (the format follows the extension) into `T`:
/// the one reader of configuration files, for the CLI and the Python package alike.
///
/// `what` names the file in every error (`config file`, `optimizer config`). Errors: an
/// extension other than `.toml`/`.json` ([`StudyError::UnsupportedExtension`]), a file that
/// cannot be read or is not UTF-8 ([`StudyError::Io`]), one larger than
/// [`MAX_DOCUMENT_BYTES`] ([`StudyError::TooLarge`], found before more than the cap is read),
/// and one that does not parse into `T` ([`StudyError::Parse`]: [`ParseFailure`]'s key, message,
/// position and offending line, alike for both formats).
///
/// Generic rather than always a JSON value because deserializing the text straight into a
/// typed `T` keeps the position of an unknown key or a wrong type in the message.
pub fn read_document<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let Some(format) = Format::of(path) else {
        return Err(StudyError::UnsupportedExtension {
            what: what.into(),
            path: path.to_path_buf(),
        });
    };
    let text = read_capped(path, what, MAX_DOCUMENT_BYTES)?;
    parse_document(&text, format).map_err(|failure| StudyError::Parse {
        what: what.into(),
        path: path.to_path_buf(),
        message: failure.to_string().trim_end().replace('\n', "\n  "),
    })
}

/// What a file that is not a regular file is, for the message refusing it (`None` for a
/// regular file).
fn irregular_kind(file_type: &fs::FileType) -> Option<&'static str> {
    if file_type.is_file() {
        return None;
    }
    if file_type.is_dir() {
        return Some("a directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if file_type.is_socket() {
            return Some("a socket");
        }
        if file_type.is_char_device() {
            return Some("a character device");
        }
        if file_type.is_block_device() {
            return Some("a block device");
        }
    }
    Some("not a regular file")
}

/// Opens `path` for reading without blocking on it: on Unix with `O_NONBLOCK`, so that a FIFO
/// without a writer opens at once (and is then refused by its type) instead of waiting for one.
fn open_for_reading(path: &Path) -> std::io::Result<fs::File> {
    let mut options = fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // The flag bits are a C `int`: the cast is lossless.
        #[allow(clippy::cast_possible_wrap)]
        options.custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32);
    }
    options.open(path)
}

/// The text of `path`, refused when longer than `limit` bytes, found by its size without
/// reading it. Only a regular file (also through a symlink) is read: a FIFO, a socket, a device
/// such as `/dev/zero` or a directory is refused by its type before anything is read
/// ([`StudyError::NotARegularFile`]) — a pipe without a writer, or with one that never closes,
/// would block the reader forever. The one way the project reads a file: `what` names it in the
/// errors ([`StudyError::TooLarge`] carries the limit).
pub fn read_capped(path: &Path, what: &str, limit: u64) -> Result<String> {
    let io_error = |e| StudyError::io(format!("read {what}"), path, e);
    let not_regular = |kind: &'static str| StudyError::NotARegularFile {
        what: what.into(),
        path: path.to_path_buf(),
        kind,
    };
    // By its type first (`stat` does not block on a FIFO), then again on the opened file, in
    // case the path was replaced in between.
    if let Some(kind) = fs::metadata(path)
        .ok()
        .and_then(|m| irregular_kind(&m.file_type()))
    {
        return Err(not_regular(kind));
    }
    let file = open_for_reading(path).map_err(io_error)?;
    let metadata = file.metadata().map_err(io_error)?;
    if let Some(kind) = irregular_kind(&metadata.file_type()) {
        return Err(not_regular(kind));
    }
    if metadata.len() > limit {
        return Err(StudyError::TooLarge {
            what: what.into(),
            path: path.to_path_buf(),
            limit,
        });
    }
    let mut bytes = Vec::new();
    // A regular file that grows while it is read stops one byte past the cap.
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(io_error)?;
    if bytes.len() as u64 > limit {
        return Err(StudyError::TooLarge {
            what: what.into(),
            path: path.to_path_buf(),
            limit,
        });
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

/// Loads a genome JSON file (at most [`MAX_DOCUMENT_BYTES`]).
pub fn load_genome(path: &Path) -> Result<Genome> {
    let shown = path.display();
    let text = read_capped(path, "genome file", MAX_DOCUMENT_BYTES)?;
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

/// The file a write to `path` replaces: `path` itself, or for a symlink the file it points to
/// (followed to the end), so that an atomic rewrite replaces the link's target and keeps the
/// link (a rename over the link would replace the link with a regular file and leave its
/// target silently stale). A symlink whose target does not exist is refused, named.
pub fn write_target(path: &Path) -> Result<PathBuf> {
    let is_link = path
        .symlink_metadata()
        .is_ok_and(|m| m.file_type().is_symlink());
    if !is_link {
        return Ok(path.to_path_buf());
    }
    fs::canonicalize(path).map_err(|e| {
        StudyError::io(
            "follow the symlink (expected it to point to an existing file)",
            path,
            e,
        )
    })
}

/// Writes `bytes` to a temporary file in the directory of `target` (of its target, for a
/// symlink: [`write_target`]) and syncs it; nothing visible changes until [`Staged::commit`].
pub fn stage(target: &Path, bytes: &[u8]) -> Result<Staged> {
    let target = &write_target(target)?;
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

/// Replaces a set of files together, the last of `files` being the set's marker (the file that
/// says the set is complete, e.g. `reproduce.json`): every file is staged first (a failure
/// leaves every target untouched); then the old marker and the files in `stale` (an earlier
/// set's files that this set does not have) are removed, the other files renamed over their
/// targets, and the marker renamed last. A kill at any point leaves either the old set whole,
/// or a folder without its marker (never a marker beside another set's files).
pub fn replace_set_atomic(files: &[(&Path, &[u8])], stale: &[&Path]) -> Result<()> {
    let mut staged = files
        .iter()
        .map(|(path, bytes)| stage(path, bytes))
        .collect::<Result<Vec<_>>>()?;
    let Some(marker) = staged.pop() else {
        return Ok(());
    };
    let remove = |path: &Path| match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(StudyError::io("remove the earlier", path, e))
        }
        _ => Ok(()),
    };
    remove(&marker.target)?;
    for path in stale {
        remove(path)?;
    }
    for s in staged {
        s.commit()?;
    }
    marker.commit()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn non_finite_numbers_are_refused_naming_the_file_and_key() {
        let dir = tempfile::tempdir().unwrap();
        for (value, shown) in [("nan", "NaN"), ("inf", "inf"), ("-inf", "-inf")] {
            let path = dir.path().join("opt.toml");
            fs::write(
                &path,
                format!("population_size = 20\n[nested]\nsigma0 = {value}\n"),
            )
            .unwrap();
            let msg = crate::optimizers::load_optimizer_config(&path)
                .unwrap_err()
                .chain();
            for needle in [
                "opt.toml",
                "`nested.sigma0`",
                shown,
                "not a finite number",
                "line 3",
            ] {
                assert!(msg.contains(needle), "{msg:?} should mention {needle:?}");
            }
            assert!(!msg.contains("null"), "{msg}");
        }
        // Finite numbers, tables and arrays read as before.
        let path = dir.path().join("ok.toml");
        fs::write(&path, "a = 1.5\nb = [1, 2]\nc = { d = \"x\" }\n").unwrap();
        assert_eq!(
            crate::optimizers::load_optimizer_config(&path).unwrap(),
            serde_json::json!({"a": 1.5, "b": [1, 2], "c": {"d": "x"}})
        );
    }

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
            // A device is refused by its type, before anything is read.
            let zero = dir.path().join("z.toml");
            std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
            let msg = load_config(Some(&zero)).unwrap_err().chain();
            assert!(
                msg.contains("z.toml") && msg.contains("a character device"),
                "{msg}"
            );
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_without_a_writer_a_socket_and_a_directory_are_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.toml");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let socket = dir.path().join("s.json");
        let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&fifo, &link).unwrap();
        let cases = [
            (fifo.clone(), "a FIFO (named pipe)"),
            (link, "a FIFO (named pipe)"),
            (socket, "a socket"),
            (dir.path().to_path_buf(), "a directory"),
        ];
        for (path, kind) in cases {
            // On another thread, so that a reader that blocks fails the test instead of
            // hanging it.
            let (send, receive) = std::sync::mpsc::channel();
            let p = path.clone();
            std::thread::spawn(move || {
                let _ = send.send(read_capped(&p, "config file", MAX_DOCUMENT_BYTES));
            });
            let result = receive
                .recv_timeout(std::time::Duration::from_secs(10))
                .unwrap_or_else(|_| panic!("reading `{}` blocked", path.display()));
            let msg = result.unwrap_err().chain();
            assert!(
                msg.contains(&format!("is {kind}: expected a regular file"))
                    && msg.contains(&path.display().to_string()),
                "{msg}"
            );
        }
        // Every document reader goes through it.
        let msg = load_config(Some(&fifo)).unwrap_err().chain();
        assert!(msg.contains("a FIFO"), "{msg}");
        let msg = load_genome(&fifo).unwrap_err().chain();
        assert!(msg.contains("a FIFO"), "{msg}");
    }

    #[cfg(unix)]
    #[test]
    fn an_atomic_write_through_a_symlink_replaces_its_target_and_keeps_the_link() {
        let dir = tempfile::tempdir().unwrap();
        let other = tempfile::tempdir().unwrap();
        let target = other.path().join("real.json");
        fs::write(&target, "old").unwrap();
        let link = dir.path().join("out.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_all_atomic(&[(&link, b"new")]).unwrap();
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        // No temporary file left beside either.
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        assert_eq!(fs::read_dir(other.path()).unwrap().count(), 1);
        let dangling = dir.path().join("gone.json");
        std::os::unix::fs::symlink(other.path().join("missing.json"), &dangling).unwrap();
        let msg = write_all_atomic(&[(&dangling, b"x")]).unwrap_err().chain();
        assert!(
            msg.contains("gone.json") && msg.contains("symlink"),
            "{msg}"
        );
    }

    #[test]
    fn a_set_is_replaced_with_its_marker_last_and_the_stale_files_removed() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, marker) = (
            dir.path().join("a.txt"),
            dir.path().join("old-figure.png"),
            dir.path().join("report.json"),
        );
        for p in [&a, &b, &marker] {
            fs::write(p, "old").unwrap();
        }
        replace_set_atomic(&[(&a, b"new"), (&marker, b"new")], &[&b]).unwrap();
        assert_eq!(fs::read_to_string(&a).unwrap(), "new");
        assert_eq!(fs::read_to_string(&marker).unwrap(), "new");
        assert!(!b.exists());
        // A set that cannot be staged changes nothing.
        let bad = dir.path().join("missing").join("x");
        assert!(replace_set_atomic(&[(&bad, b"x"), (&marker, b"newer")], &[]).is_err());
        assert_eq!(fs::read_to_string(&marker).unwrap(), "new");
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
