//! Property-based tests of the optimization loop's count handling (class "plugin counts",
//! docs/LIMITS.md): whatever batch sizes an optimizer reports, the driver refuses one above
//! `MAX_BATCH`, never evaluates more than the budget, and counts every evaluation once.
//!
//! 64 cases in the test command; `PROPTEST_CASES=5000 cargo test -p gfsclik-optimizer --test
//! properties` for a long run.

#![allow(clippy::unwrap_used)]

use gfsclik_optimizer::driver::{self, AskTell};
use gfsclik_optimizer::{OptimizerError, MAX_BATCH};
use proptest::prelude::*;
use std::sync::atomic::AtomicBool;

/// Reports the sizes of `sizes` in turn (a size above `MAX_BATCH` as the size only: the
/// rows are never built), then finishes.
struct Sizes {
    sizes: Vec<usize>,
    next: usize,
}

impl AskTell for Sizes {
    fn ask(&mut self) -> Result<Vec<Vec<f64>>, OptimizerError> {
        unreachable!("the driver asks with a limit")
    }
    fn ask_at_most(&mut self, limit: usize) -> Result<(Vec<Vec<f64>>, usize), OptimizerError> {
        let Some(&size) = self.sizes.get(self.next) else {
            return Ok((Vec::new(), 0));
        };
        self.next += 1;
        let rows = size.min(limit).min(MAX_BATCH);
        Ok((vec![vec![0.0]; rows], size))
    }
    fn tell(&mut self, _fitness: &[f64]) -> Result<(), OptimizerError> {
        Ok(())
    }
}

fn cases(default: u32) -> ProptestConfig {
    let mut config = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = default;
    }
    config
}

proptest! {
    #![proptest_config(cases(64))]

    #[test]
    fn prop_plugin_counts_are_bounded(
        sizes in prop::collection::vec(
            prop_oneof![1usize..50, Just(MAX_BATCH), Just(MAX_BATCH + 1), Just(usize::MAX)],
            1..6,
        ),
        budget in 1u64..200,
    ) {
        let mut opt = Sizes { sizes: sizes.clone(), next: 0 };
        let stop = AtomicBool::new(false);
        let mut evaluated = 0u64;
        let result = driver::run(
            &mut opt,
            budget,
            |b| {
                evaluated += b.len() as u64;
                Ok::<_, String>(vec![1.0; b.len()])
            },
            |_| {},
            &stop,
        );
        prop_assert!(evaluated <= budget);
        // The sizes the driver saw before it stopped.
        let mut spent = 0u64;
        let mut refused = false;
        for &s in &sizes {
            if spent >= budget {
                break;
            }
            if s > MAX_BATCH {
                refused = true;
                break;
            }
            spent += (s as u64).min(budget - spent);
        }
        match result {
            Ok(outcome) => {
                prop_assert!(!refused);
                prop_assert_eq!(outcome.evaluations, spent);
                prop_assert_eq!(outcome.evaluations, evaluated);
            }
            Err(e) => {
                prop_assert!(refused || spent == 0, "{}", e);
                if refused {
                    prop_assert!(e.to_string().contains("maximum batch"), "{}", e);
                }
            }
        }
    }
}
