//! The optimizers a host can use: the bundled ones, plugins found on the search path
//! ([`PLUGIN_PATH_ENV`]) and plugins named by path (`--optimizer path/to/libfoo.so`).

use std::ffi::OsStr;
use std::path::{Path, PathBuf, MAIN_SEPARATOR};

use crate::abi::OptimizerVTable;
use crate::error::OptimizerError;
use crate::host::{Plugin, PluginSource};

type Result<T, E = OptimizerError> = std::result::Result<T, E>;

/// The environment variable listing plugin directories, separated like `PATH` (`:` on Unix).
pub const PLUGIN_PATH_ENV: &str = "GFSCLIK_PLUGIN_PATH";

/// The registered optimizers, in registration order (bundled first). Names are unique except
/// for libraries loaded explicitly by path, which are registered even if their name is taken
/// (so `--optimizer target/release/libgfsclik_ga.so` runs the dynamic GA next to the bundled
/// one); a lookup by name finds the first registered.
#[derive(Debug, Clone, Default)]
pub struct Registry {
    plugins: Vec<Plugin>,
}

impl Registry {
    /// A registry of the bundled optimizers' tables.
    ///
    /// # Errors
    /// [`OptimizerError::PluginLoad`] if a table is malformed or two share a name (a bug).
    pub fn new(bundled: &[&'static OptimizerVTable]) -> Result<Self> {
        let mut registry = Self::default();
        for vtable in bundled {
            let plugin = Plugin::bundled(vtable)?;
            if registry.get(plugin.name()).is_some() {
                return Err(OptimizerError::PluginLoad {
                    path: "<bundled>".into(),
                    message: format!("two bundled optimizers are named `{}`", plugin.name()),
                });
            }
            registry.plugins.push(plugin);
        }
        Ok(registry)
    }

    /// Every registered optimizer, in registration order.
    pub fn plugins(&self) -> &[Plugin] {
        &self.plugins
    }

    /// The first registered optimizer named `name`.
    pub fn get(&self, name: &str) -> Option<&Plugin> {
        self.plugins.iter().find(|p| p.name() == name)
    }

    /// The registered names, for messages: "`ga`, `cmaes`, `random`".
    pub fn names(&self) -> String {
        if self.plugins.is_empty() {
            return "(none registered)".into();
        }
        let names: Vec<String> = self
            .plugins
            .iter()
            .map(|p| format!("`{}`", p.name()))
            .collect();
        names.join(", ")
    }

    /// Load every plugin library in the directories of [`PLUGIN_PATH_ENV`] (see
    /// [`Registry::scan_dirs`]). An unset or empty variable loads nothing.
    ///
    /// Failures are returned as warnings, not fatal: the registry keeps what did load.
    pub fn scan_search_path(&mut self) -> Vec<OptimizerError> {
        match std::env::var_os(PLUGIN_PATH_ENV) {
            Some(search_path) => self.scan_dirs(&search_path),
            None => Vec::new(),
        }
    }

    /// Load every file whose extension is the platform's library extension
    /// ([`std::env::consts::DLL_EXTENSION`]) in each directory of `search_path` (a `PATH`-like
    /// list split by [`std::env::split_paths`]; empty entries are skipped), in order of the
    /// directories and, within one, of file names. A library whose name is already registered is
    /// skipped with a warning.
    ///
    /// Returns the warnings: unreadable directories, libraries that fail to load, name clashes.
    pub fn scan_dirs(&mut self, search_path: &OsStr) -> Vec<OptimizerError> {
        let mut warnings = Vec::new();
        for dir in std::env::split_paths(search_path) {
            if dir.as_os_str().is_empty() {
                continue;
            }
            let entries = match std::fs::read_dir(&dir) {
                Ok(entries) => entries,
                Err(e) => {
                    warnings.push(OptimizerError::PluginLoad {
                        path: dir.display().to_string(),
                        message: format!(
                            "cannot read this directory of {PLUGIN_PATH_ENV} ({e}); skipped"
                        ),
                    });
                    continue;
                }
            };
            let mut files: Vec<PathBuf> = entries
                .filter_map(|entry| entry.ok().map(|entry| entry.path()))
                .filter(|path| {
                    path.is_file()
                        && path.extension() == Some(OsStr::new(std::env::consts::DLL_EXTENSION))
                })
                .collect();
            files.sort();
            for path in files {
                match Plugin::load(&path) {
                    Ok(plugin) => {
                        if let Some(existing) = self.get(plugin.name()) {
                            warnings.push(OptimizerError::PluginLoad {
                                path: path.display().to_string(),
                                message: format!(
                                    "an optimizer named `{}` is already registered ({}); skipped",
                                    plugin.name(),
                                    existing.source()
                                ),
                            });
                        } else {
                            self.plugins.push(plugin);
                        }
                    }
                    Err(e) => warnings.push(e),
                }
            }
        }
        warnings
    }

    /// Load the plugin library at `path` and register it, even if its name is already taken
    /// (see [`Registry`]); the same file loaded twice is registered once.
    ///
    /// # Errors
    /// As [`Plugin::load`].
    pub fn load_file(&mut self, path: &Path) -> Result<&Plugin> {
        let canonical = std::fs::canonicalize(path).ok();
        let same_file = |plugin: &Plugin| match (plugin.source(), &canonical) {
            (PluginSource::File(p), Some(c)) => std::fs::canonicalize(p).ok().as_ref() == Some(c),
            _ => false,
        };
        if let Some(i) = self.plugins.iter().position(same_file) {
            return Ok(&self.plugins[i]);
        }
        let plugin = Plugin::load(path)?;
        self.plugins.push(plugin);
        Ok(&self.plugins[self.plugins.len() - 1])
    }

    /// A registered optimizer by name; else, if `name_or_path` looks like a path (contains a
    /// path separator or ends with `.` + the library extension), the library loaded from it.
    ///
    /// # Errors
    /// [`OptimizerError::UnknownOptimizer`] listing the registered names; for a path, as
    /// [`Plugin::load`].
    pub fn resolve(&mut self, name_or_path: &str) -> Result<&Plugin> {
        if let Some(i) = self.plugins.iter().position(|p| p.name() == name_or_path) {
            return Ok(&self.plugins[i]);
        }
        let extension = format!(".{}", std::env::consts::DLL_EXTENSION);
        let looks_like_path = name_or_path.contains('/')
            || name_or_path.contains(MAIN_SEPARATOR)
            || name_or_path.ends_with(&extension);
        if looks_like_path {
            return self.load_file(Path::new(name_or_path));
        }
        Err(OptimizerError::UnknownOptimizer {
            name: name_or_path.to_string(),
            expected: self.names(),
        })
    }
}
