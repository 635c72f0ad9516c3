//! Optimizers that break their side of the contract, through the bundled path (the same shims
//! as a loaded plugin): a panic becomes an error, not a crash; bad candidates are refused with a
//! message naming the candidate and coordinate; after a failure the instance refuses every call.

#![allow(clippy::unwrap_used)]

use gfsclik_optimizer::{
    parse_config, CreateError, Instance, Optimizer, OptimizerError, Plugin, SearchSpace, Variable,
};
use serde::Deserialize;

/// What to do wrong, from the configuration.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
enum Mode {
    #[default]
    Behave,
    PanicInNew,
    PanicInAsk,
    PanicInTell,
    PanicInStatus,
    ErrorInAsk,
    WrongLength,
    Nan,
    OutOfBounds,
    NotIntegral,
    BadStatus,
}

#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct Config {
    mode: Mode,
}

struct Misbehaving {
    mode: Mode,
    dimension: usize,
}

impl Optimizer for Misbehaving {
    fn new(space: &SearchSpace, _seed: u64, config_json: &str) -> Result<Self, CreateError> {
        let config: Config = parse_config(config_json)?;
        if config.mode == Mode::PanicInNew {
            panic!("boom in new");
        }
        Ok(Self {
            mode: config.mode,
            dimension: space.len(),
        })
    }

    fn default_config_json() -> String {
        r#"{"mode": "behave"}"#.into()
    }

    fn ask(&mut self) -> Result<Vec<Vec<f64>>, String> {
        let good = vec![0.0; self.dimension];
        let mut bad = good.clone();
        match self.mode {
            Mode::PanicInAsk => panic!("boom in ask"),
            Mode::ErrorInAsk => return Err("cannot continue: no more ideas".into()),
            Mode::WrongLength => bad.push(0.0),
            Mode::Nan => bad[1] = f64::NAN,
            Mode::OutOfBounds => bad[0] = 7.5,
            Mode::NotIntegral => bad[1] = 0.5,
            _ => {}
        }
        Ok(vec![good, bad])
    }

    fn tell(&mut self, _fitness: &[f64]) -> Result<(), String> {
        if self.mode == Mode::PanicInTell {
            panic!("boom in tell");
        }
        Ok(())
    }

    fn status_json(&self) -> String {
        match self.mode {
            Mode::PanicInStatus => panic!("boom in status"),
            Mode::BadStatus => "[1, 2]".into(),
            _ => r#"{"ok": true}"#.into(),
        }
    }
}

// The always-export form: this test binary's one entry symbol.
gfsclik_optimizer::export_optimizer!(
    Misbehaving,
    name = "misbehaving",
    description = "breaks the contract on purpose"
);

/// A second optimizer in the same crate with the feature-gated form: this crate has no
/// `plugin` feature, so no second `gfsclik_optimizer_entry` is emitted (otherwise this file
/// would not compile: duplicate symbol). The crates that use this form declare the feature;
/// this one does not, hence the `allow`.
#[allow(unexpected_cfgs)]
mod gated {
    pub struct Quiet;

    impl gfsclik_optimizer::Optimizer for Quiet {
        fn new(
            _space: &gfsclik_optimizer::SearchSpace,
            _seed: u64,
            _config_json: &str,
        ) -> Result<Self, gfsclik_optimizer::CreateError> {
            Err(gfsclik_optimizer::CreateError::Other(
                "quiet never runs".into(),
            ))
        }
        fn default_config_json() -> String {
            "{}".into()
        }
        fn ask(&mut self) -> Result<Vec<Vec<f64>>, String> {
            Ok(Vec::new())
        }
        fn tell(&mut self, _fitness: &[f64]) -> Result<(), String> {
            Ok(())
        }
    }

    gfsclik_optimizer::export_optimizer!(
        Quiet,
        name = "quiet",
        description = "feature-gated entry",
        entry_if_feature = "plugin"
    );
}

fn space() -> SearchSpace {
    SearchSpace::new(vec![
        Variable::Real {
            lower: -1.0,
            upper: 1.0,
        },
        Variable::Integer {
            lower: -3,
            upper: 3,
        },
    ])
    .unwrap()
}

fn instance(mode: &str) -> Instance {
    Plugin::bundled(optimizer_vtable())
        .unwrap()
        .create(&space(), 0, &format!(r#"{{"mode": "{mode}"}}"#))
        .unwrap()
}

fn failed_message(e: OptimizerError) -> String {
    match e {
        OptimizerError::Failed { optimizer, message } => {
            assert_eq!(optimizer, "misbehaving");
            message
        }
        other => panic!("expected Failed, got {other:?}"),
    }
}

/// After a failure, every call is refused with a message saying why.
fn assert_unusable(instance: &mut Instance) {
    let e = instance.ask().unwrap_err();
    assert!(
        e.to_string().contains("unusable after an earlier error"),
        "{e}"
    );
    let e = instance.tell(&[0.0, 0.0]).unwrap_err();
    assert!(e.to_string().contains("unusable"), "{e}");
    assert!(instance.status_json().is_err());
}

#[test]
fn behaving_mode_works() {
    let mut i = instance("behave");
    assert_eq!(i.ask().unwrap(), vec![vec![0.0, 0.0]; 2]);
    i.tell(&[1.0, 2.0]).unwrap();
    assert_eq!(i.status_json().unwrap(), serde_json::json!({"ok": true}));
}

#[test]
fn panic_in_new_is_failed_not_a_crash() {
    let plugin = Plugin::bundled(optimizer_vtable()).unwrap();
    let e = plugin
        .create(&space(), 0, r#"{"mode": "panic_in_new"}"#)
        .unwrap_err();
    assert_eq!(failed_message(e), "panicked: boom in new");
}

#[test]
fn panic_in_ask_is_failed_and_poisons() {
    let mut i = instance("panic_in_ask");
    let e = i.ask().unwrap_err();
    assert_eq!(failed_message(e), "panicked: boom in ask");
    assert_unusable(&mut i);
}

#[test]
fn panic_in_tell_is_failed_and_poisons() {
    let mut i = instance("panic_in_tell");
    i.ask().unwrap();
    let e = i.tell(&[1.0, 2.0]).unwrap_err();
    assert_eq!(failed_message(e), "panicked: boom in tell");
    assert_unusable(&mut i);
}

#[test]
fn panic_in_status_is_failed() {
    let i = instance("panic_in_status");
    let e = i.status_json().unwrap_err();
    assert!(failed_message(e).contains("boom in status"));
    // The plugin side poisoned the handle: later calls fail with that reason.
    let mut i = i;
    let e = i.ask().unwrap_err();
    assert!(
        e.to_string()
            .contains("unusable after an earlier panic: boom in status"),
        "{e}"
    );
}

#[test]
fn error_in_ask_carries_the_message() {
    let mut i = instance("error_in_ask");
    let e = i.ask().unwrap_err();
    assert_eq!(failed_message(e), "cannot continue: no more ideas");
    assert_unusable(&mut i);
}

#[test]
fn wrong_number_of_values_is_refused() {
    let mut i = instance("wrong_length");
    let message = failed_message(i.ask().unwrap_err());
    assert!(
        message.contains("candidate 1 with 3 values, expected 2"),
        "{message}"
    );
    assert_unusable(&mut i);
}

fn assert_invalid_candidate(mode: &str, needles: &[&str]) {
    let mut i = instance(mode);
    match i.ask() {
        Err(OptimizerError::InvalidCandidate(message)) => {
            for needle in needles {
                assert!(
                    message.contains(needle),
                    "{mode}: `{needle}` not in: {message}"
                );
            }
        }
        other => panic!("{mode}: expected InvalidCandidate, got {other:?}"),
    }
    assert_unusable(&mut i);
}

#[test]
fn nan_candidate_is_refused() {
    assert_invalid_candidate(
        "nan",
        &["misbehaving", "candidate 1 of 2", "coordinate 1 = NaN"],
    );
}

#[test]
fn out_of_bounds_candidate_is_refused() {
    assert_invalid_candidate(
        "out_of_bounds",
        &["candidate 1", "coordinate 0 = 7.5", "[-1, 1]"],
    );
}

#[test]
fn non_integral_integer_is_refused() {
    assert_invalid_candidate(
        "not_integral",
        &["candidate 1", "coordinate 1 = 0.5", "integer in -3..=3"],
    );
}

#[test]
fn status_that_is_not_an_object_is_refused() {
    let i = instance("bad_status");
    let message = failed_message(i.status_json().unwrap_err());
    assert!(message.contains("not a JSON object"), "{message}");
}

#[test]
fn unknown_mode_is_invalid_config() {
    let plugin = Plugin::bundled(optimizer_vtable()).unwrap();
    let e = plugin
        .create(&space(), 0, r#"{"mode": "sulk"}"#)
        .unwrap_err();
    assert!(matches!(e, OptimizerError::InvalidConfig { .. }), "{e}");
    assert!(e.to_string().contains("sulk"), "{e}");
}

#[test]
fn feature_gated_form_still_builds_the_vtable() {
    let plugin = Plugin::bundled(gated::optimizer_vtable()).unwrap();
    assert_eq!(plugin.name(), "quiet");
    let e = plugin.create(&space(), 0, "").unwrap_err();
    assert!(e.to_string().contains("quiet never runs"), "{e}");
}

/// The raw shims refuse null pointers instead of dereferencing them.
#[test]
#[allow(unsafe_code)]
fn shims_refuse_null_pointers() {
    use gfsclik_optimizer::abi::{STATUS_ERROR, STATUS_OK};
    use std::ffi::CStr;
    let vtable = optimizer_vtable();
    let last_error = || {
        // SAFETY: returns a NUL-terminated thread-local string, read at once.
        unsafe { CStr::from_ptr(vtable.last_error.unwrap()()) }
            .to_string_lossy()
            .into_owned()
    };
    let mut handle = std::ptr::null_mut();
    // SAFETY: null pointers are what is being tested; the shims must check them.
    unsafe {
        let create = vtable.create.unwrap();
        assert_eq!(
            create(std::ptr::null(), 2, 0, c"".as_ptr(), &mut handle),
            STATUS_ERROR
        );
        assert!(last_error().contains("`vars` is null"));
        assert_eq!(
            create(std::ptr::null(), 0, 0, c"".as_ptr(), &mut handle),
            STATUS_ERROR
        );
        assert!(last_error().contains("no variables"));
        let vars = [gfsclik_optimizer::abi::CVariable {
            kind: 7,
            lower: 0.0,
            upper: 1.0,
        }];
        assert_eq!(
            create(vars.as_ptr(), 1, 0, c"".as_ptr(), &mut handle),
            STATUS_ERROR
        );
        assert!(last_error().contains("unknown kind 7"));
        let vars = [gfsclik_optimizer::abi::CVariable {
            kind: 0,
            lower: 0.0,
            upper: 1.0,
        }];
        assert_eq!(
            create(vars.as_ptr(), 1, 0, std::ptr::null(), &mut handle),
            STATUS_ERROR
        );
        assert!(last_error().contains("`config_json` is null"));
        assert_eq!(
            create(vars.as_ptr(), 1, 0, c"".as_ptr(), std::ptr::null_mut()),
            STATUS_ERROR
        );
        assert_eq!(
            create(vars.as_ptr(), 1, 0, c"".as_ptr(), &mut handle),
            STATUS_OK
        );
        assert!(!handle.is_null());

        let mut values = std::ptr::null();
        let mut count = 0;
        let ask = vtable.ask.unwrap();
        assert_eq!(
            ask(std::ptr::null_mut(), &mut values, &mut count),
            STATUS_ERROR
        );
        assert!(last_error().contains("handle is null"));
        assert_eq!(ask(handle, std::ptr::null_mut(), &mut count), STATUS_ERROR);
        let tell = vtable.tell.unwrap();
        assert_eq!(tell(handle, std::ptr::null(), 0), STATUS_ERROR);
        assert!(last_error().contains("without a pending ask"));
        assert_eq!(ask(handle, &mut values, &mut count), STATUS_OK);
        assert_eq!(count, 2);
        assert_eq!(ask(handle, &mut values, &mut count), STATUS_ERROR);
        assert!(last_error().contains("ask called again"));
        assert_eq!(tell(handle, std::ptr::null(), 2), STATUS_ERROR);
        assert!(vtable.status_json.unwrap()(std::ptr::null_mut()).is_null());
        vtable.destroy.unwrap()(std::ptr::null_mut());
        vtable.destroy.unwrap()(handle);
    }
}
