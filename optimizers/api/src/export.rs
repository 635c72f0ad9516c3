//! Turning an [`Optimizer`] into an [`OptimizerVTable`](crate::abi::OptimizerVTable): the
//! generic `extern "C"` shims and the [`crate::export_optimizer!`] macro.
//!
//! Every shim wraps its body in [`catch_unwind`], so no panic unwinds into the host; validates
//! every pointer it is given (null, UTF-8, sizes) instead of trusting it; stores the message of a
//! failure in a thread-local string read through [`last_error`]; and returns a status code from
//! [`crate::abi`]. A handle is a `Box` holding the optimizer, the flat buffer of its last batch
//! and the string of its last status; after a caught panic the handle refuses every call except
//! `destroy`, since the optimizer may be half-updated.
//!
//! The shims are public only so that the macro can name them from another crate; call them
//! through the vtable.

#![allow(unsafe_code)]

use std::any::Any;
use std::cell::RefCell;
use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;

use crate::abi::{
    CVariable, STATUS_ERROR, STATUS_INVALID_CONFIG, STATUS_OK, STATUS_PANIC, VARIABLE_INTEGER,
    VARIABLE_REAL,
};
use crate::optimizer::{CreateError, Optimizer};
use crate::space::{SearchSpace, Variable};

/// Export an [`Optimizer`](crate::Optimizer) through the C ABI.
///
/// ```ignore
/// gfsclik_optimizer::export_optimizer!(HillClimb, name = "hill_climb",
///     description = "(1+λ) hill climber");
/// ```
///
/// generates, in the calling module:
/// - `pub fn optimizer_vtable() -> &'static gfsclik_optimizer::abi::OptimizerVTable`, a static
///   table built from the shims of this module, with `name` and `description` NUL-terminated by
///   `concat!`; the host takes it with `Plugin::bundled(optimizer_vtable())`;
/// - `#[no_mangle] pub extern "C" fn gfsclik_optimizer_entry() -> *const OptimizerVTable`, the
///   entry symbol a plugin library must export (build the crate as a `cdylib`).
///
/// The type must be [`Send`]: the host may move an instance between threads (never using it
/// from two at once).
///
/// # Bundled optimizers: `entry_if_feature`
/// ```ignore
/// gfsclik_optimizer::export_optimizer!(Ga, name = "ga", description = "…",
///     entry_if_feature = "plugin");
/// ```
/// emits the entry symbol only under `#[cfg(feature = "plugin")]` **of the calling crate** (the
/// vtable function is always emitted). Use it in a crate that is both linked statically into a
/// binary and built as a plugin: the entry symbol is `#[no_mangle]`, so two optimizer crates
/// linked into one binary, each exporting it, fail at link time with the linker's "multiple
/// definition of `gfsclik_optimizer_entry`". The bundled crates (ga, cmaes, random) declare a
/// `plugin = []` feature and are built as loadable plugins with
/// `cargo build -p gfsclik-ga --features plugin`. The same rule applies inside one crate: a crate
/// can export at most one entry symbol, so only one always-export invocation per crate.
#[macro_export]
macro_rules! export_optimizer {
    ($ty:ty, name = $name:literal, description = $description:literal $(,)?) => {
        $crate::export_optimizer!(@vtable $ty, $name, $description);
        $crate::export_optimizer!(@entry);
    };
    ($ty:ty, name = $name:literal, description = $description:literal,
     entry_if_feature = $feature:literal $(,)?) => {
        $crate::export_optimizer!(@vtable $ty, $name, $description);
        #[cfg(feature = $feature)]
        $crate::export_optimizer!(@entry);
    };
    (@vtable $ty:ty, $name:literal, $description:literal) => {
        #[doc = ::core::concat!(
            "The C ABI function table of the `", $name, "` optimizer (`", ::core::stringify!($ty),
            "`), for `Plugin::bundled`."
        )]
        pub fn optimizer_vtable() -> &'static $crate::abi::OptimizerVTable {
            extern "C" fn default_config() -> *const ::std::ffi::c_char {
                static CONFIG: ::std::sync::OnceLock<::std::ffi::CString> =
                    ::std::sync::OnceLock::new();
                $crate::export::default_config::<$ty>(&CONFIG)
            }
            static VTABLE: $crate::abi::OptimizerVTable = $crate::abi::OptimizerVTable {
                abi_version: $crate::abi::ABI_VERSION,
                name: ::core::concat!($name, "\0").as_ptr().cast(),
                description: ::core::concat!($description, "\0").as_ptr().cast(),
                default_config: ::core::option::Option::Some(default_config),
                create: ::core::option::Option::Some($crate::export::create::<$ty>),
                ask: ::core::option::Option::Some($crate::export::ask::<$ty>),
                tell: ::core::option::Option::Some($crate::export::tell::<$ty>),
                status_json: ::core::option::Option::Some($crate::export::status_json::<$ty>),
                destroy: ::core::option::Option::Some($crate::export::destroy::<$ty>),
                last_error: ::core::option::Option::Some($crate::export::last_error),
            };
            &VTABLE
        }
    };
    (@entry) => {
        /// The plugin entry point: returns this library's optimizer function table (static,
        /// never freed).
        #[allow(unsafe_code)]
        #[unsafe(no_mangle)]
        pub extern "C" fn gfsclik_optimizer_entry() -> *const $crate::abi::OptimizerVTable {
            optimizer_vtable()
        }
    };
}

thread_local! {
    /// Message of the last failed call on this thread; see [`last_error`].
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    // A NUL inside the message would truncate it: spell it out instead.
    let message = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
    // `try_with`: during thread teardown the slot may be gone; the status code still reports.
    let _ = LAST_ERROR.try_with(|slot| *slot.borrow_mut() = message);
}

/// A failure to report: the status code it maps to and its message.
enum Failure {
    Config(String),
    Error(String),
}

fn panic_message(payload: Box<dyn Any + Send>) -> String {
    let message = if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".to_string()
    };
    // A payload whose destructor panics must not escape either.
    let _ = catch_unwind(AssertUnwindSafe(move || drop(payload)));
    message
}

/// Run `body`, catching panics, and turn the outcome into a status code.
fn guard(body: impl FnOnce() -> Result<(), Failure>) -> i32 {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => STATUS_OK,
        Ok(Err(Failure::Config(message))) => {
            set_last_error(&message);
            STATUS_INVALID_CONFIG
        }
        Ok(Err(Failure::Error(message))) => {
            set_last_error(&message);
            STATUS_ERROR
        }
        Err(payload) => {
            set_last_error(&panic_message(payload));
            STATUS_PANIC
        }
    }
}

/// What a handle points to.
struct Handle<T> {
    optimizer: T,
    /// Number of variables: the row length of every candidate.
    dimension: usize,
    /// The last batch, row-major; `ask` hands out a pointer into it.
    ask_buffer: Vec<f64>,
    /// Candidates of the last non-empty `ask` not yet told.
    pending: Option<usize>,
    /// The last `status_json`; the pointer handed out points into it.
    status: CString,
    /// Set after a caught panic: the optimizer may be inconsistent.
    poisoned: Option<String>,
}

/// # Safety
/// `h` is null or a live handle created by [`create::<T>`] and not used by another thread.
unsafe fn handle_mut<'a, T>(h: *mut c_void) -> Result<&'a mut Handle<T>, Failure> {
    if h.is_null() {
        return Err(Failure::Error("the handle is null".into()));
    }
    // SAFETY: non-null, and by the caller's contract a live, exclusively used `Handle<T>`.
    let handle = unsafe { &mut *h.cast::<Handle<T>>() };
    match &handle.poisoned {
        Some(message) => Err(Failure::Error(format!(
            "the optimizer is unusable after an earlier panic: {message}"
        ))),
        None => Ok(handle),
    }
}

/// Mark a handle unusable after `message` (a caught panic).
///
/// # Safety
/// As [`handle_mut`].
unsafe fn poison<T>(h: *mut c_void) {
    if !h.is_null() {
        // SAFETY: as `handle_mut`; no other reference to the handle is alive here.
        let handle = unsafe { &mut *h.cast::<Handle<T>>() };
        let message = LAST_ERROR
            .try_with(|slot| slot.borrow().to_string_lossy().into_owned())
            .unwrap_or_default();
        handle.poisoned.get_or_insert(message);
    }
}

/// # Safety
/// `ptr` is null or a NUL-terminated string valid for the call.
unsafe fn str_from_raw<'a>(ptr: *const c_char, what: &str) -> Result<&'a str, Failure> {
    if ptr.is_null() {
        return Err(Failure::Error(format!("`{what}` is null")));
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    let bytes = unsafe { CStr::from_ptr(ptr) };
    bytes
        .to_str()
        .map_err(|e| Failure::Error(format!("`{what}` is not valid UTF-8: {e}")))
}

/// # Safety
/// `vars` is null or points to `n` readable `CVariable`s.
unsafe fn space_from_raw(vars: *const CVariable, n: usize) -> Result<SearchSpace, Failure> {
    let raw: &[CVariable] = if n == 0 {
        &[]
    } else if vars.is_null() {
        return Err(Failure::Error(format!("`vars` is null but n = {n}")));
    } else if !vars.is_aligned() || n > isize::MAX as usize / std::mem::size_of::<CVariable>() {
        return Err(Failure::Error(format!(
            "`vars` is misaligned or n = {n} is too large"
        )));
    } else {
        // SAFETY: non-null, aligned, size checked, and `n` readable elements by contract.
        unsafe { std::slice::from_raw_parts(vars, n) }
    };
    let integral = |x: f64| x.is_finite() && x.fract() == 0.0 && x.abs() <= (1u64 << 53) as f64;
    let mut variables = Vec::with_capacity(raw.len());
    for (i, v) in raw.iter().enumerate() {
        variables.push(match v.kind {
            VARIABLE_REAL => Variable::Real {
                lower: v.lower,
                upper: v.upper,
            },
            VARIABLE_INTEGER if integral(v.lower) && integral(v.upper) => Variable::Integer {
                lower: v.lower as i64,
                upper: v.upper as i64,
            },
            VARIABLE_INTEGER => {
                return Err(Failure::Error(format!(
                    "variable {i}: integer bounds [{}, {}] are not integers within ±2^53",
                    crate::error::fmt_num(v.lower),
                    crate::error::fmt_num(v.upper)
                )))
            }
            kind => {
                return Err(Failure::Error(format!(
                    "variable {i}: unknown kind {kind}; expected 0 (real) or 1 (integer)"
                )))
            }
        });
    }
    SearchSpace::new(variables).map_err(|e| Failure::Error(e.to_string()))
}

/// The `default_config` entry: `T::default_config_json()`, cached in `cell` for the life of the
/// process. Returns null on failure (message in [`last_error`]). Called by the function the
/// macro generates, which owns the `static` cell (a generic function cannot).
pub fn default_config<T: Optimizer>(cell: &'static OnceLock<CString>) -> *const c_char {
    let result = catch_unwind(|| -> Result<*const c_char, String> {
        if let Some(config) = cell.get() {
            return Ok(config.as_ptr());
        }
        let config = CString::new(T::default_config_json())
            .map_err(|_| "the default configuration contains a NUL byte".to_string())?;
        Ok(cell.get_or_init(|| config).as_ptr())
    });
    match result {
        Ok(Ok(ptr)) => ptr,
        Ok(Err(message)) => {
            set_last_error(&message);
            std::ptr::null()
        }
        Err(payload) => {
            set_last_error(&panic_message(payload));
            std::ptr::null()
        }
    }
}

/// The `create` entry for `T`: see [`crate::abi::OptimizerVTable::create`].
///
/// # Safety
/// `vars` is null or points to `n` readable [`CVariable`]s; `config_json` is null or a
/// NUL-terminated string; `out` is null or writable. All are borrowed for the call only. On
/// success the caller owns the handle written to `*out` and must pass it to [`destroy::<T>`]
/// exactly once.
pub unsafe extern "C" fn create<T: Optimizer + Send>(
    vars: *const CVariable,
    n: usize,
    seed: u64,
    config_json: *const c_char,
    out: *mut *mut c_void,
) -> i32 {
    guard(|| {
        if out.is_null() {
            return Err(Failure::Error("`out` is null".into()));
        }
        // SAFETY: `out` is non-null and writable by contract.
        unsafe { out.write(std::ptr::null_mut()) };
        // SAFETY: forwarded contracts of `vars`/`n` and `config_json`.
        let space = unsafe { space_from_raw(vars, n) }?;
        // SAFETY: as above.
        let config = unsafe { str_from_raw(config_json, "config_json") }?;
        let optimizer = T::new(&space, seed, config).map_err(|e| match e {
            CreateError::Config(message) => Failure::Config(message),
            CreateError::Other(message) => Failure::Error(message),
        })?;
        let handle = Box::new(Handle {
            optimizer,
            dimension: space.len(),
            ask_buffer: Vec::new(),
            pending: None,
            status: CString::default(),
            poisoned: None,
        });
        // SAFETY: as above. Ownership of the box passes to the caller.
        unsafe { out.write(Box::into_raw(handle).cast()) };
        Ok(())
    })
}

/// The `ask` entry for `T`: see [`crate::abi::OptimizerVTable::ask`].
///
/// # Safety
/// `h` is a live handle from [`create::<T>`] not used concurrently; `out_values` and `out_count`
/// are null or writable. The buffer written to `*out_values` is owned by the handle and valid
/// until the next call on `h`.
pub unsafe extern "C" fn ask<T: Optimizer + Send>(
    h: *mut c_void,
    out_values: *mut *const f64,
    out_count: *mut usize,
) -> i32 {
    let status = guard(|| {
        // SAFETY: forwarded contract of `h`.
        let handle = unsafe { handle_mut::<T>(h) }?;
        if out_values.is_null() || out_count.is_null() {
            return Err(Failure::Error("`out_values` or `out_count` is null".into()));
        }
        // SAFETY: both non-null and writable by contract.
        unsafe {
            out_values.write(std::ptr::null());
            out_count.write(0);
        }
        if let Some(count) = handle.pending {
            return Err(Failure::Error(format!(
                "ask called again before the {count} candidates of the last ask were told"
            )));
        }
        let batch = handle.optimizer.ask().map_err(Failure::Error)?;
        handle.ask_buffer.clear();
        for (i, candidate) in batch.iter().enumerate() {
            if candidate.len() != handle.dimension {
                return Err(Failure::Error(format!(
                    "ask returned candidate {i} with {} values, expected {} (one per variable)",
                    candidate.len(),
                    handle.dimension
                )));
            }
            handle.ask_buffer.extend_from_slice(candidate);
        }
        handle.pending = (!batch.is_empty()).then_some(batch.len());
        // SAFETY: as above; the buffer lives in the handle until the next call.
        unsafe {
            out_values.write(handle.ask_buffer.as_ptr());
            out_count.write(batch.len());
        }
        Ok(())
    });
    if status == STATUS_PANIC {
        // SAFETY: forwarded contract of `h`.
        unsafe { poison::<T>(h) };
    }
    status
}

/// The `tell` entry for `T`: see [`crate::abi::OptimizerVTable::tell`].
///
/// # Safety
/// `h` is a live handle from [`create::<T>`] not used concurrently; `fitness` is null or points
/// to `count` readable `f64`s, borrowed for the call.
pub unsafe extern "C" fn tell<T: Optimizer + Send>(
    h: *mut c_void,
    fitness: *const f64,
    count: usize,
) -> i32 {
    let status = guard(|| {
        // SAFETY: forwarded contract of `h`.
        let handle = unsafe { handle_mut::<T>(h) }?;
        let Some(expected) = handle.pending else {
            return Err(Failure::Error("tell called without a pending ask".into()));
        };
        if count != expected {
            return Err(Failure::Error(format!(
                "tell got {count} fitness values, expected {expected} (one per candidate of the last ask)"
            )));
        }
        if fitness.is_null() || !fitness.is_aligned() {
            return Err(Failure::Error("`fitness` is null or misaligned".into()));
        }
        // SAFETY: non-null, aligned, `count` readable values by contract; `count` equals the
        // length of a batch this handle allocated, so the size fits in `isize`.
        let values = unsafe { std::slice::from_raw_parts(fitness, count) };
        handle.optimizer.tell(values).map_err(Failure::Error)?;
        handle.pending = None;
        Ok(())
    });
    if status == STATUS_PANIC {
        // SAFETY: forwarded contract of `h`.
        unsafe { poison::<T>(h) };
    }
    status
}

/// The `status_json` entry for `T`: see [`crate::abi::OptimizerVTable::status_json`].
///
/// # Safety
/// `h` is a live handle from [`create::<T>`] not used concurrently. The returned string is owned
/// by the handle and valid until the next call on `h`.
pub unsafe extern "C" fn status_json<T: Optimizer + Send>(h: *mut c_void) -> *const c_char {
    let mut result = std::ptr::null();
    let status = guard(|| {
        // SAFETY: forwarded contract of `h`.
        let handle = unsafe { handle_mut::<T>(h) }?;
        handle.status = CString::new(handle.optimizer.status_json())
            .map_err(|_| Failure::Error("status_json contains a NUL byte".into()))?;
        result = handle.status.as_ptr();
        Ok(())
    });
    if status == STATUS_PANIC {
        // SAFETY: forwarded contract of `h`.
        unsafe { poison::<T>(h) };
    }
    if status == STATUS_OK {
        result
    } else {
        std::ptr::null()
    }
}

/// The `destroy` entry for `T`: see [`crate::abi::OptimizerVTable::destroy`]. A null handle is
/// ignored; a panic in the optimizer's destructor is caught (message in [`last_error`]).
///
/// # Safety
/// `h` is null or a live handle from [`create::<T>`], not used afterwards.
pub unsafe extern "C" fn destroy<T: Optimizer + Send>(h: *mut c_void) {
    if h.is_null() {
        return;
    }
    // SAFETY: `h` came from `Box::into_raw` in `create::<T>` and ownership returns here.
    let handle = unsafe { Box::from_raw(h.cast::<Handle<T>>()) };
    if let Err(payload) = catch_unwind(AssertUnwindSafe(move || drop(handle))) {
        set_last_error(&panic_message(payload));
    }
}

/// The `last_error` entry: the message of the last failed call on this thread (empty if none).
/// The string is owned by this thread's slot and valid until the next call on this thread.
pub extern "C" fn last_error() -> *const c_char {
    LAST_ERROR
        .try_with(|slot| slot.borrow().as_ptr())
        .unwrap_or(c"".as_ptr())
}
