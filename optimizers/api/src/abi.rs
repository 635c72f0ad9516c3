//! The versioned C ABI between the host and an optimizer: one entry function returning a static
//! function table, [`OptimizerVTable`].
//!
//! Only C types cross the boundary: integers, `f64`, raw pointers, NUL-terminated UTF-8 strings
//! and `extern "C"` function pointers. No Rust `String`, `Vec` or trait object crosses, and no
//! panic unwinds across it: every function returns a status code ([`STATUS_OK`] …
//! [`STATUS_PANIC`]) and the message of a failed call is read with
//! [`OptimizerVTable::last_error`]. `include/gfsclik_optimizer.h` is the same table for C, C++ or
//! Zig plugins; `docs/PLUGINS.md` is the guide.
//!
//! # Layout and versioning
//! The first field of the table is [`OptimizerVTable::abi_version`]. The host reads that `u32`
//! alone, compares it with [`ABI_VERSION`], and only if they are equal reads the rest of the
//! table. Any change to the layout of [`OptimizerVTable`] or [`CVariable`], to a function
//! signature, to a status code or to an ownership rule bumps [`ABI_VERSION`].
//!
//! # Ownership
//! - `name`, `description` and the string returned by `default_config` are static: owned by the
//!   plugin, valid for the life of the process (libraries are never unloaded).
//! - The handle written by `create` is owned by the host until it passes it to `destroy`, exactly
//!   once; the memory behind it belongs to the plugin.
//! - The candidate buffer written by `ask` and the string returned by `status_json` are owned by
//!   the plugin and valid until the next call on the same handle; the host copies them.
//! - The arguments the host passes (`vars`, `config_json`, `fitness`) are owned by the host and
//!   valid only for the duration of the call; the plugin copies what it keeps.
//! - The string returned by `last_error` is owned by the plugin, thread-local, and valid until the
//!   next call into the plugin on the same thread.
//!
//! # Threading
//! `default_config`, `create` and `last_error` may be called from any thread at any time. The
//! host calls one handle from one thread at a time, but may move a handle between threads, so
//! handles must not rely on thread-local state. Evaluation is the host's: the plugin never calls
//! back into it.

#![allow(unsafe_code)]

use std::ffi::{c_char, c_void};

/// The ABI version this host and [`crate::export_optimizer!`] implement. Bumped on any change to
/// the layout or meaning of [`OptimizerVTable`] or [`CVariable`].
pub const ABI_VERSION: u32 = 1;

/// The name of the entry function a plugin library exports, NUL-terminated (for `dlsym`). Its
/// type is [`EntryFn`].
pub const ENTRY_SYMBOL: &[u8] = b"gfsclik_optimizer_entry\0";

/// The call succeeded.
pub const STATUS_OK: i32 = 0;
/// `create` only: the configuration JSON is malformed or a field is out of range.
pub const STATUS_INVALID_CONFIG: i32 = 1;
/// The call failed; the message is in `last_error`.
pub const STATUS_ERROR: i32 = 2;
/// The plugin caught a panic (or a C++ exception); the message is in `last_error`. The handle, if
/// any, must not be used again except to `destroy` it.
pub const STATUS_PANIC: i32 = 3;

/// [`CVariable::kind`] of a real variable.
pub const VARIABLE_REAL: u32 = 0;
/// [`CVariable::kind`] of an integer variable (bounds are integral `f64`s).
pub const VARIABLE_INTEGER: u32 = 1;

/// The entry function a plugin exports under [`ENTRY_SYMBOL`]: returns a pointer to its static
/// [`OptimizerVTable`] (never freed), or null if it cannot provide one.
pub type EntryFn = unsafe extern "C" fn() -> *const OptimizerVTable;

/// One variable of the search space, as passed to `create`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CVariable {
    /// [`VARIABLE_REAL`] or [`VARIABLE_INTEGER`].
    pub kind: u32,
    /// Inclusive lower bound (integral for an integer variable).
    pub lower: f64,
    /// Inclusive upper bound (integral for an integer variable).
    pub upper: f64,
}

/// The function table of one optimizer. A plugin returns a pointer to a static instance from its
/// entry function; the bundled optimizers hand the same table to the host directly.
///
/// Every function pointer is an `Option` so that a table written in C with a missing (NULL)
/// function is refused by the host instead of being undefined behaviour; the layout is that of a
/// plain C function pointer. `h` below is the handle written by `create`.
#[repr(C)]
#[derive(Debug)]
pub struct OptimizerVTable {
    /// Must be the first field: the [`ABI_VERSION`] the plugin was built for.
    pub abi_version: u32,
    /// Static NUL-terminated UTF-8, non-empty: the name users select the optimizer by (`ga`).
    pub name: *const c_char,
    /// Static NUL-terminated UTF-8, non-empty: a one-line description.
    pub description: *const c_char,
    /// The default configuration as a static NUL-terminated UTF-8 JSON object, valid forever; null
    /// on failure (message in `last_error`).
    pub default_config: Option<unsafe extern "C" fn() -> *const c_char>,
    /// Build an optimizer over `n` variables at `vars` (host-owned, valid during the call) with
    /// `seed` and the NUL-terminated UTF-8 JSON `config_json` (empty means defaults). On
    /// [`STATUS_OK`] writes a non-null handle to `*out`, owned by the host until `destroy`.
    /// Returns [`STATUS_INVALID_CONFIG`] for a bad configuration, [`STATUS_ERROR`] or
    /// [`STATUS_PANIC`] otherwise.
    pub create: Option<
        unsafe extern "C" fn(
            vars: *const CVariable,
            n: usize,
            seed: u64,
            config_json: *const c_char,
            out: *mut *mut c_void,
        ) -> i32,
    >,
    /// Ask for the next batch: writes the number of candidates to `*out_count` and a pointer to
    /// `count × n` `f64`s, row-major, to `*out_values`. The buffer is owned by the plugin and
    /// valid until the next call on `h`. A count of zero means the optimizer has finished.
    pub ask: Option<
        unsafe extern "C" fn(
            h: *mut c_void,
            out_values: *mut *const f64,
            out_count: *mut usize,
        ) -> i32,
    >,
    /// Tell the `count` fitness values (host-owned, valid during the call) of the last batch, in
    /// the order asked; `count` equals the last ask's count and every value is finite.
    pub tell:
        Option<unsafe extern "C" fn(h: *mut c_void, fitness: *const f64, count: usize) -> i32>,
    /// The optimizer's state as a NUL-terminated UTF-8 JSON object, owned by the plugin and valid
    /// until the next call on `h`; null on failure (message in `last_error`).
    pub status_json: Option<unsafe extern "C" fn(h: *mut c_void) -> *const c_char>,
    /// Free the handle. Called exactly once per handle; `h` is invalid afterwards.
    pub destroy: Option<unsafe extern "C" fn(h: *mut c_void)>,
    /// The NUL-terminated UTF-8 message of the last failed call on the calling thread (empty if
    /// none), owned by the plugin and valid until the next call into the plugin on this thread.
    pub last_error: Option<unsafe extern "C" fn() -> *const c_char>,
}

// SAFETY: a table is immutable after construction. Its raw pointers point to static, immutable,
// NUL-terminated strings (documented above as valid for the life of the process), and its
// function pointers are plain code addresses whose thread-safety rules are part of the ABI
// (see the module docs). Sharing `&OptimizerVTable` between threads therefore only shares
// read-only data.
unsafe impl Sync for OptimizerVTable {}

// SAFETY: as for `Sync`: nothing in the table is tied to a thread.
unsafe impl Send for OptimizerVTable {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn version_is_the_first_field() {
        assert_eq!(offset_of!(OptimizerVTable, abi_version), 0);
        assert_eq!(ENTRY_SYMBOL.last(), Some(&0));
    }

    #[test]
    fn function_pointers_are_pointer_sized() {
        // `Option<fn>` uses the null niche: the same layout as a C function pointer.
        assert_eq!(
            size_of::<Option<unsafe extern "C" fn(h: *mut c_void)>>(),
            size_of::<*const c_void>()
        );
        assert_eq!(size_of::<CVariable>(), 24);
        assert_eq!(align_of::<CVariable>(), align_of::<f64>());
    }
}
