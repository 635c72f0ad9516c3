//! The host side of the ABI: [`Plugin`], an optimizer's function table (bundled or loaded from a
//! library with libloading), and [`Instance`], one running optimizer.
//!
//! The host trusts nothing it has not checked: it reads the table's leading version before the
//! rest, refuses null functions and non-UTF-8 names, copies every buffer the plugin lends it,
//! checks every candidate against the search space and every fitness before telling it, and
//! after any failure of the plugin refuses further calls on that instance instead of risking
//! undefined behaviour. Libraries are never unloaded (code and static strings of a plugin stay
//! valid for the life of the process).

#![allow(unsafe_code)]

use crate::limits::MAX_BATCH;
use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::abi::{
    CVariable, EntryFn, OptimizerVTable, ABI_VERSION, ENTRY_SYMBOL, STATUS_ERROR,
    STATUS_INVALID_CONFIG, STATUS_OK, STATUS_PANIC, VARIABLE_INTEGER, VARIABLE_REAL,
};
use crate::error::{fmt_num, OptimizerError};
use crate::space::{SearchSpace, Variable};

type Result<T, E = OptimizerError> = std::result::Result<T, E>;

/// A call into a plugin that has not returned yet ([`calls_in_progress`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CallInProgress {
    /// The optimizer's name.
    pub optimizer: String,
    /// The function called (`create`, `ask`, `tell`, `status_json`, `destroy`).
    pub call: &'static str,
    /// How long it has been running.
    pub elapsed: Duration,
}

/// Every plugin call in flight in this process: (token, optimizer, function, start).
static IN_FLIGHT: Mutex<Vec<(u64, String, &'static str, Instant)>> = Mutex::new(Vec::new());
static NEXT_CALL: AtomicU64 = AtomicU64::new(0);

/// The plugin calls of this process that have not returned, longest-running first: what a
/// front end reports when a run does not stop (a call running past
/// [`crate::limits::PLUGIN_CALL_LIMIT`] is not responding).
pub fn calls_in_progress() -> Vec<CallInProgress> {
    let now = Instant::now();
    let mut calls: Vec<CallInProgress> = IN_FLIGHT
        .lock()
        .map(|calls| {
            calls
                .iter()
                .map(|(_, optimizer, call, start)| CallInProgress {
                    optimizer: optimizer.clone(),
                    call,
                    elapsed: now.saturating_duration_since(*start),
                })
                .collect()
        })
        .unwrap_or_default();
    calls.sort_by_key(|c| std::cmp::Reverse(c.elapsed));
    calls
}

/// Marks one plugin call as in flight until dropped.
struct CallGuard(u64);

impl CallGuard {
    fn enter(optimizer: &str, call: &'static str) -> Self {
        let token = NEXT_CALL.fetch_add(1, Ordering::Relaxed);
        if let Ok(mut calls) = IN_FLIGHT.lock() {
            calls.push((token, optimizer.to_string(), call, Instant::now()));
        }
        Self(token)
    }
}

impl Drop for CallGuard {
    fn drop(&mut self) {
        if let Ok(mut calls) = IN_FLIGHT.lock() {
            calls.retain(|c| c.0 != self.0);
        }
    }
}

/// Where a [`Plugin`] comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PluginSource {
    /// Linked into this binary.
    Bundled,
    /// Loaded from this library file.
    File(PathBuf),
}

impl std::fmt::Display for PluginSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PluginSource::Bundled => f.write_str("bundled"),
            PluginSource::File(path) => write!(f, "{}", path.display()),
        }
    }
}

/// An optimizer's checked function table: its name, description and where it came from.
#[derive(Debug, Clone)]
pub struct Plugin {
    vtable: &'static OptimizerVTable,
    name: String,
    description: String,
    source: PluginSource,
    abi_version: u32,
}

fn load_error(path: &Path, message: impl Into<String>) -> OptimizerError {
    OptimizerError::PluginLoad {
        path: path.display().to_string(),
        message: message.into(),
    }
}

/// Read a static string of a table.
///
/// # Safety
/// `ptr` is null or a NUL-terminated string valid for `'static`.
unsafe fn static_str(ptr: *const c_char, what: &str) -> Result<&'static str, String> {
    if ptr.is_null() {
        return Err(format!("its {what} is null"));
    }
    // SAFETY: non-null, and NUL-terminated and static by the ABI.
    let s = unsafe { CStr::from_ptr(ptr) };
    match s.to_str() {
        Ok("") => Err(format!("its {what} is empty")),
        Ok(s) => Ok(s),
        Err(e) => Err(format!("its {what} is not valid UTF-8: {e}")),
    }
}

impl Plugin {
    /// Take the table of an optimizer linked into this binary (from
    /// [`crate::export_optimizer!`]'s `optimizer_vtable()`).
    ///
    /// # Errors
    /// [`OptimizerError::PluginLoad`] (path `<bundled>`) if the table has another ABI version, a
    /// null function, or a null, empty or non-UTF-8 name or description.
    pub fn bundled(vtable: &'static OptimizerVTable) -> Result<Self> {
        Self::checked(vtable, PluginSource::Bundled)
            .map_err(|message| load_error(Path::new("<bundled>"), message))
    }

    /// Load a plugin library: `dlopen` it, look up [`ENTRY_SYMBOL`], call it, check the ABI
    /// version and the table. The library is never unloaded.
    ///
    /// # Errors
    /// [`OptimizerError::PluginLoad`] naming the file and the problem: it does not exist, is not
    /// a loadable library, lacks the entry symbol, its entry returns null, its ABI version differs
    /// from [`ABI_VERSION`] (both versions named), or its table is malformed.
    pub fn load(path: &Path) -> Result<Self> {
        if !path.exists() {
            return Err(load_error(path, "the file does not exist"));
        }
        if !path.is_file() {
            return Err(load_error(path, "not a file"));
        }
        // SAFETY: loading a library runs its initializers. That is the point of a plugin: the
        // user chose this file (by path or search path) as optimizer code to run.
        let library = unsafe { libloading::Library::new(path) }
            .map_err(|e| load_error(path, format!("not a loadable shared library ({e})")))?;
        // SAFETY: `EntryFn` is the documented type of the entry symbol; a library exporting the
        // name with another type breaks the ABI it claims.
        let entry: Result<EntryFn, _> =
            unsafe { library.get::<EntryFn>(ENTRY_SYMBOL) }.map(|symbol| *symbol);
        // Never unload: the table, its strings and its code must outlive every `Plugin` and
        // `Instance`, and unloading Rust libraries with thread-locals is unsound in general.
        std::mem::forget(library);
        let entry = entry.map_err(|e| {
            load_error(
                path,
                format!(
                    "the library lacks the entry symbol `gfsclik_optimizer_entry` ({e}); is it a \
                     gfsclik optimizer plugin (export_optimizer!, or for a bundled crate built \
                     with `--features plugin`)?"
                ),
            )
        })?;
        // SAFETY: the entry function takes no arguments and returns a pointer (ABI contract).
        let table = unsafe { entry() };
        if table.is_null() {
            return Err(load_error(path, "its entry function returned a null table"));
        }
        // Only the leading u32 is trusted before the version check: a table of another version
        // may have any layout after it.
        // SAFETY: every ABI version starts with a `u32` version; the pointer is non-null and
        // points into the (never unloaded) library.
        let version = unsafe { table.cast::<u32>().read_unaligned() };
        if version != ABI_VERSION {
            return Err(load_error(
                path,
                format!(
                    "ABI version mismatch: the plugin has ABI version {version}, this host \
                     supports ABI version {ABI_VERSION}; rebuild the plugin against this \
                     gfsclik-optimizer"
                ),
            ));
        }
        if !table.is_aligned() {
            return Err(load_error(path, "its function table is misaligned"));
        }
        // SAFETY: non-null, aligned, of the right version (so the right layout), static and
        // immutable by the ABI; the library is never unloaded.
        let vtable: &'static OptimizerVTable = unsafe { &*table };
        Self::checked(vtable, PluginSource::File(path.to_path_buf()))
            .map_err(|message| load_error(path, message))
    }

    fn checked(
        vtable: &'static OptimizerVTable,
        source: PluginSource,
    ) -> std::result::Result<Self, String> {
        if vtable.abi_version != ABI_VERSION {
            return Err(format!(
                "ABI version mismatch: the plugin has ABI version {}, this host supports ABI \
                 version {ABI_VERSION}",
                vtable.abi_version
            ));
        }
        // SAFETY: the ABI makes both strings static and NUL-terminated.
        let name = unsafe { static_str(vtable.name, "name") }?;
        // SAFETY: as above.
        let description = unsafe { static_str(vtable.description, "description") }?;
        let missing = [
            ("default_config", vtable.default_config.is_none()),
            ("create", vtable.create.is_none()),
            ("ask", vtable.ask.is_none()),
            ("tell", vtable.tell.is_none()),
            ("status_json", vtable.status_json.is_none()),
            ("destroy", vtable.destroy.is_none()),
            ("last_error", vtable.last_error.is_none()),
        ];
        if let Some((function, _)) = missing.iter().find(|(_, is_null)| *is_null) {
            return Err(format!(
                "the function `{function}` of optimizer `{name}` is null"
            ));
        }
        Ok(Self {
            vtable,
            name: name.to_string(),
            description: description.to_string(),
            source,
            abi_version: vtable.abi_version,
        })
    }

    /// The name users select it by.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// One-line description.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Bundled, or the library file it was loaded from.
    pub fn source(&self) -> &PluginSource {
        &self.source
    }

    /// The ABI version of its table (always [`ABI_VERSION`] once loaded).
    pub fn abi_version(&self) -> u32 {
        self.abi_version
    }

    /// The raw table (for hosts in other languages, e.g. the Python bindings).
    pub fn vtable(&self) -> &'static OptimizerVTable {
        self.vtable
    }

    /// The last error message of this plugin on this thread.
    fn last_error(&self) -> String {
        last_error_of(self.vtable)
    }

    /// Its default configuration, a JSON object with every field.
    ///
    /// # Errors
    /// [`OptimizerError::Failed`] if the plugin reports a failure or returns something that is
    /// not a UTF-8 JSON object.
    pub fn default_config_json(&self) -> Result<String> {
        let failed = |message: String| OptimizerError::Failed {
            optimizer: self.name.clone(),
            message,
        };
        let Some(default_config) = self.vtable.default_config else {
            return Err(failed("default_config is null".into()));
        };
        // SAFETY: no arguments; the result is null or a static NUL-terminated string (ABI).
        let ptr = unsafe { default_config() };
        if ptr.is_null() {
            return Err(failed(format!(
                "default_config failed: {}",
                self.last_error()
            )));
        }
        // SAFETY: non-null, static and NUL-terminated by the ABI.
        let config = unsafe { CStr::from_ptr(ptr) }
            .to_str()
            .map_err(|e| failed(format!("default_config is not valid UTF-8: {e}")))?
            .to_string();
        match serde_json::from_str::<serde_json::Value>(&config) {
            Ok(value) if value.is_object() => Ok(config),
            Ok(_) => Err(failed(format!(
                "default_config is not a JSON object: {config}"
            ))),
            Err(e) => Err(failed(format!(
                "default_config is not valid JSON ({e}): {config}"
            ))),
        }
    }

    /// Create a running optimizer over `space` with `seed` and `config_json` (empty or `{}` for
    /// the defaults).
    ///
    /// # Errors
    /// [`OptimizerError::InvalidConfig`] if the plugin rejects the configuration (or it contains
    /// a NUL byte); [`OptimizerError::Failed`] with the plugin's message for any other failure,
    /// prefixed `panicked: ` for a caught panic.
    pub fn create(&self, space: &SearchSpace, seed: u64, config_json: &str) -> Result<Instance> {
        let Some(create) = self.vtable.create else {
            return Err(self.failed("create is null".into()));
        };
        let vars: Vec<CVariable> = space.variables().iter().map(c_variable).collect();
        let config = CString::new(config_json).map_err(|_| OptimizerError::InvalidConfig {
            optimizer: self.name.clone(),
            message: "the configuration contains a NUL byte".into(),
        })?;
        let mut handle: *mut c_void = std::ptr::null_mut();
        let guard = CallGuard::enter(&self.name, "create");
        // SAFETY: `vars` holds `vars.len()` variables and `config` is NUL-terminated, both alive
        // for the call; `handle` is a writable pointer slot.
        let status = unsafe {
            create(
                vars.as_ptr(),
                vars.len(),
                seed,
                config.as_ptr(),
                &mut handle,
            )
        };
        drop(guard);
        match status {
            STATUS_OK => match NonNull::new(handle) {
                Some(handle) => Ok(Instance {
                    vtable: self.vtable,
                    handle,
                    name: self.name.clone(),
                    space: space.clone(),
                    pending: None,
                    poisoned: None,
                }),
                None => {
                    Err(self.failed("create reported success but returned a null handle".into()))
                }
            },
            STATUS_INVALID_CONFIG => Err(OptimizerError::InvalidConfig {
                optimizer: self.name.clone(),
                message: self.last_error(),
            }),
            status => Err(self.failed(status_message(self.vtable, "create", status))),
        }
    }

    fn failed(&self, message: String) -> OptimizerError {
        OptimizerError::Failed {
            optimizer: self.name.clone(),
            message,
        }
    }
}

fn c_variable(v: &Variable) -> CVariable {
    CVariable {
        kind: if v.is_integer() {
            VARIABLE_INTEGER
        } else {
            VARIABLE_REAL
        },
        lower: v.lower(),
        upper: v.upper(),
    }
}

fn last_error_of(vtable: &OptimizerVTable) -> String {
    let Some(last_error) = vtable.last_error else {
        return "(no message: last_error is null)".into();
    };
    // SAFETY: no arguments; the result is null or a NUL-terminated string valid until the next
    // call into the plugin on this thread, and it is copied at once.
    let ptr = unsafe { last_error() };
    if ptr.is_null() {
        return "(no message)".into();
    }
    // SAFETY: non-null and NUL-terminated by the ABI.
    let message = unsafe { CStr::from_ptr(ptr) }
        .to_string_lossy()
        .into_owned();
    if message.is_empty() {
        "(no message)".into()
    } else {
        message
    }
}

/// The message of a failed call with status `status`.
fn status_message(vtable: &OptimizerVTable, call: &str, status: i32) -> String {
    let message = last_error_of(vtable);
    match status {
        STATUS_PANIC => format!("panicked: {message}"),
        STATUS_ERROR | STATUS_INVALID_CONFIG => message,
        other => format!("{call} returned the unknown status code {other}: {message}"),
    }
}

/// One running optimizer created by [`Plugin::create`]: ask for candidates, tell their fitness.
///
/// The host side of the protocol is enforced here (ask, then tell exactly the asked count of
/// finite values), and so is the plugin's (every candidate inside the space). After any failure
/// of the plugin the instance refuses further calls with [`OptimizerError::Failed`]. Dropping it
/// destroys the plugin's handle.
pub struct Instance {
    vtable: &'static OptimizerVTable,
    /// Owned: passed to `destroy` exactly once, in `Drop`.
    handle: NonNull<c_void>,
    name: String,
    space: SearchSpace,
    /// Number of candidates of the last non-empty ask, not yet told.
    pending: Option<usize>,
    /// Why the instance is unusable, after a failure of the plugin.
    poisoned: Option<String>,
}

// SAFETY: the ABI requires that a handle may be moved between threads as long as one thread at
// a time uses it (`export_optimizer!` requires the optimizer type to be `Send` for this). Every
// call through the handle takes `&mut self` or `&self` of this non-`Sync` type, so no two
// threads ever call it at once.
unsafe impl Send for Instance {}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .field("dimension", &self.space.len())
            .field("pending", &self.pending)
            .field("poisoned", &self.poisoned)
            .finish_non_exhaustive()
    }
}

impl Instance {
    /// The size of the last batch asked for and not yet told (the count the plugin reported,
    /// even when [`Instance::ask_at_most`] copied fewer).
    pub fn pending(&self) -> Option<usize> {
        self.pending
    }

    /// The optimizer's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The search space it was created over.
    pub fn space(&self) -> &SearchSpace {
        &self.space
    }

    fn failed(&self, message: String) -> OptimizerError {
        OptimizerError::Failed {
            optimizer: self.name.clone(),
            message,
        }
    }

    fn check_usable(&self) -> Result<()> {
        match &self.poisoned {
            Some(reason) => Err(self.failed(format!(
                "the instance is unusable after an earlier error: {reason}"
            ))),
            None => Ok(()),
        }
    }

    /// Record a failure of the plugin and return it.
    fn poison(&mut self, error: OptimizerError) -> OptimizerError {
        self.poisoned = Some(error.to_string());
        error
    }

    /// The next batch of candidates, copied out of the plugin and checked; empty when the
    /// optimizer has finished.
    ///
    /// # Errors
    /// [`OptimizerError::Protocol`] if the previous batch has not been told;
    /// [`OptimizerError::InvalidCandidate`] naming the candidate and coordinate if one is not in
    /// the space, or when the plugin reports more than [`MAX_BATCH`] candidates (refused before
    /// anything is read); [`OptimizerError::Failed`] if the plugin fails or the instance is
    /// unusable.
    pub fn ask(&mut self) -> Result<Vec<Vec<f64>>, OptimizerError> {
        self.ask_at_most(MAX_BATCH)
    }

    /// [`Instance::ask`], copying at most the first `limit` candidates of the batch (the
    /// driver passes the remaining budget): the host never reads more of the plugin's buffer
    /// than it will use. The count the plugin reported is still checked against
    /// [`MAX_BATCH`], and `tell` still expects that full count.
    ///
    /// # Errors
    /// Those of [`Instance::ask`].
    pub fn ask_at_most(&mut self, limit: usize) -> Result<Vec<Vec<f64>>, OptimizerError> {
        self.check_usable()?;
        if let Some(count) = self.pending {
            return Err(OptimizerError::Protocol(format!(
                "ask called again before tell: the {count} candidates of the last ask of \
                 optimizer `{}` have not been told",
                self.name
            )));
        }
        let Some(ask) = self.vtable.ask else {
            return Err(self.failed("ask is null".into()));
        };
        let mut values: *const f64 = std::ptr::null();
        let mut count: usize = 0;
        let guard = CallGuard::enter(&self.name, "ask");
        // SAFETY: the handle is live and used by this thread only (`&mut self`); both out
        // pointers are writable locals.
        let status = unsafe { ask(self.handle.as_ptr(), &mut values, &mut count) };
        drop(guard);
        if status != STATUS_OK {
            let error = self.failed(status_message(self.vtable, "ask", status));
            return Err(self.poison(error));
        }
        if count == 0 {
            return Ok(Vec::new());
        }
        let n = self.space.len();
        // The ABI cannot show how large the plugin's buffer is: a count is trusted only up to
        // MAX_BATCH (a negative count cast to size_t is huge, and refused here too), and only
        // the rows the caller will use are read.
        if count > MAX_BATCH {
            let error = OptimizerError::InvalidCandidate(format!(
                "optimizer `{}` returned {count} candidates of {n} values: more than the \
                 maximum batch of {MAX_BATCH} candidates (docs/LIMITS.md); nothing was read",
                self.name
            ));
            return Err(self.poison(error));
        }
        let rows = count.min(limit.max(1));
        // At most MAX_BATCH × MAX_DIMENSION = 2³² values: no overflow.
        let total = rows * n;
        if values.is_null() || !values.is_aligned() {
            let error = self.failed(format!(
                "ask returned {count} candidates but a null or misaligned buffer"
            ));
            return Err(self.poison(error));
        }
        // SAFETY: the plugin lends `count × n` f64s at `values` (non-null, aligned, count at most
        // MAX_BATCH) until the next call on the handle; the first `rows ≤ count` are copied
        // before any such call.
        let flat = unsafe { std::slice::from_raw_parts(values, total) };
        let batch: Vec<Vec<f64>> = flat.chunks_exact(n).map(<[f64]>::to_vec).collect();
        for (i, candidate) in batch.iter().enumerate() {
            if let Err(e) = self.space.check(candidate) {
                let detail = match e {
                    OptimizerError::InvalidCandidate(detail) => detail,
                    other => other.to_string(),
                };
                let error = OptimizerError::InvalidCandidate(format!(
                    "optimizer `{}`, candidate {i} of {count}: {detail}",
                    self.name
                ));
                return Err(self.poison(error));
            }
        }
        self.pending = Some(count);
        Ok(batch)
    }

    /// Tell the fitness of every candidate of the last ask, in order.
    ///
    /// # Errors
    /// [`OptimizerError::Protocol`] without a pending ask; [`OptimizerError::InvalidFitness`] if
    /// the count differs from the last ask's or a value is not finite (the batch stays pending:
    /// tell again with correct values); [`OptimizerError::Failed`] if the plugin fails or the
    /// instance is unusable.
    pub fn tell(&mut self, fitness: &[f64]) -> Result<()> {
        self.check_usable()?;
        let Some(expected) = self.pending else {
            return Err(OptimizerError::Protocol(format!(
                "tell called without a pending ask on optimizer `{}`",
                self.name
            )));
        };
        if fitness.len() != expected {
            return Err(OptimizerError::InvalidFitness(format!(
                "got {} fitness values, expected {expected} (one per candidate of the last ask)",
                fitness.len()
            )));
        }
        if let Some((i, x)) = fitness.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(OptimizerError::InvalidFitness(format!(
                "fitness {i} = {} is not finite; expected a finite number (tell failed \
                 evaluations as a large finite penalty)",
                fmt_num(*x)
            )));
        }
        let Some(tell) = self.vtable.tell else {
            return Err(self.failed("tell is null".into()));
        };
        let guard = CallGuard::enter(&self.name, "tell");
        // SAFETY: the handle is live and used by this thread only; `fitness` holds `len` values
        // alive for the call.
        let status = unsafe { tell(self.handle.as_ptr(), fitness.as_ptr(), fitness.len()) };
        drop(guard);
        if status != STATUS_OK {
            let error = self.failed(status_message(self.vtable, "tell", status));
            return Err(self.poison(error));
        }
        self.pending = None;
        Ok(())
    }

    /// The optimizer's internal state for logs, a JSON object (`{}` if it reports none).
    ///
    /// # Errors
    /// [`OptimizerError::Failed`] if the plugin fails, returns something that is not a UTF-8
    /// JSON object, or the instance is unusable.
    pub fn status_json(&self) -> Result<serde_json::Value> {
        self.check_usable()?;
        let Some(status_json) = self.vtable.status_json else {
            return Err(self.failed("status_json is null".into()));
        };
        let guard = CallGuard::enter(&self.name, "status_json");
        // SAFETY: the handle is live; `Instance` is not `Sync`, so `&self` means this thread is
        // the only one calling it. The result is copied before the next call.
        let ptr = unsafe { status_json(self.handle.as_ptr()) };
        drop(guard);
        if ptr.is_null() {
            return Err(self.failed(format!(
                "status_json failed: {}",
                last_error_of(self.vtable)
            )));
        }
        // SAFETY: non-null and NUL-terminated by the ABI, valid until the next call on the handle.
        let text = unsafe { CStr::from_ptr(ptr) }
            .to_str()
            .map_err(|e| self.failed(format!("status_json is not valid UTF-8: {e}")))?;
        match serde_json::from_str::<serde_json::Value>(text) {
            Ok(value) if value.is_object() => Ok(value),
            Ok(_) => Err(self.failed(format!("status_json is not a JSON object: {text}"))),
            Err(e) => Err(self.failed(format!("status_json is not valid JSON ({e}): {text}"))),
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if let Some(destroy) = self.vtable.destroy {
            let _guard = CallGuard::enter(&self.name, "destroy");
            // SAFETY: the handle came from `create` and is destroyed exactly once, here.
            unsafe { destroy(self.handle.as_ptr()) };
        }
    }
}
