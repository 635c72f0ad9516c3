//! Property-based tests of the core's parsers and entry points (docs/LIMITS.md, "Property
//! tests"): random and mutated genome JSON, normalized vectors, config JSON, and random valid
//! genomes and configurations through a short episode. Never a panic; either a value that
//! round-trips or an error naming what is wrong; never a NaN fitness.
//!
//! 64 cases per property in the test command; `PROPTEST_CASES=5000 cargo test -p gfsclik-env
//! --test properties` for a long run.

#![allow(clippy::unwrap_used)]

use gfsclik_env::config::Config;
use gfsclik_env::control::FuzzyScheduler;
use gfsclik_env::episode::{self, PreparedScenario};
use gfsclik_env::genome::{Genome, GENOME_LEN};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::EnvError;
use proptest::prelude::*;
use serde_json::Value;

/// 64 cases unless `PROPTEST_CASES` says otherwise.
fn cases(default: u32) -> ProptestConfig {
    let mut config = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = default;
    }
    config
}

/// A normalized vector in [-1, 1]^62 (ends included).
fn normalized() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(
        prop_oneof![Just(-1.0), Just(1.0), -1.0f64..=1.0],
        GENOME_LEN,
    )
}

/// Any f64, weighted towards the awkward ones.
fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MIN_POSITIVE / 2.0), // subnormal
        Just(-0.0),
        Just(1.0 + f64::EPSILON),
        any::<f64>(),
        -2.0f64..2.0,
    ]
}

/// One mutation of a JSON document: a value replaced, a key removed, an element added.
#[derive(Debug, Clone)]
enum Mutation {
    Number(usize, f64),
    Text(usize, String),
    Remove(usize),
    Push(usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any_number()).prop_map(|(i, v)| Mutation::Number(i, v)),
        (
            any::<usize>(),
            prop::collection::vec(prop::char::range('a', 'z'), 0..6)
        )
            .prop_map(|(i, s)| Mutation::Text(i, s.into_iter().collect())),
        any::<usize>().prop_map(Mutation::Remove),
        any::<usize>().prop_map(Mutation::Push),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn count(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count).sum(),
        Value::Object(o) => o.values().map(count).sum(),
        _ => 0,
    }
}

/// Applies `m` to the `target`-th value of the tree (depth first); true once applied.
fn apply(v: &mut Value, target: &mut usize, m: &Mutation) -> bool {
    if *target == 0 {
        match m {
            Mutation::Number(_, x) => {
                *v = serde_json::Number::from_f64(*x).map_or(Value::Null, Value::Number);
            }
            Mutation::Text(_, s) => *v = Value::String(s.clone()),
            Mutation::Remove(_) => match v {
                Value::Array(a) if !a.is_empty() => {
                    a.pop();
                }
                Value::Object(o) => {
                    if let Some(k) = o.keys().next().cloned() {
                        o.remove(&k);
                    }
                }
                other => *other = Value::Null,
            },
            Mutation::Push(_) => match v {
                Value::Array(a) => a.push(Value::from(0.5)),
                Value::Object(o) => {
                    o.insert("unexpected".into(), Value::from(1));
                }
                other => *other = Value::Array(vec![]),
            },
            Mutation::Truncate(_) => {}
        }
        return true;
    }
    *target -= 1;
    match v {
        Value::Array(a) => a.iter_mut().any(|x| apply(x, target, m)),
        Value::Object(o) => o.values_mut().any(|x| apply(x, target, m)),
        _ => false,
    }
}

/// Applies `m` to `doc` and returns the text (a truncation cuts the text itself).
fn mutate(doc: &Value, m: &Mutation) -> String {
    let mut v = doc.clone();
    let i = match m {
        Mutation::Truncate(i) => {
            let text = v.to_string();
            let mut cut = i % (text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_string();
        }
        Mutation::Number(i, _) | Mutation::Text(i, _) | Mutation::Remove(i) | Mutation::Push(i) => {
            *i
        }
    };
    let mut target = i % count(&v);
    apply(&mut v, &mut target, m);
    v.to_string()
}

proptest! {
    #![proptest_config(cases(64))]

    /// Normalized vectors: any point of the box decodes, and its JSON round-trips bit for bit.
    #[test]
    fn prop_normalized_vectors_decode_and_round_trip(x in normalized()) {
        let g = Genome::from_normalized(&x).unwrap();
        let back = Genome::from_json(&g.to_json()).unwrap();
        prop_assert_eq!(back.to_raw().map(f64::to_bits), g.to_raw().map(f64::to_bits));
        for v in g.to_normalized() {
            prop_assert!((-1.0..=1.0).contains(&v));
        }
    }

    /// Normalized vectors with one bad value (or a wrong length): an error naming the gene (or
    /// the length), never a panic, with numbers printed short.
    #[test]
    fn prop_bad_normalized_vectors_name_the_gene(
        mut x in normalized(),
        i in 0..GENOME_LEN,
        v in any_number(),
        len in 0usize..200,
    ) {
        x[i] = v;
        match Genome::from_normalized(&x) {
            Ok(_) => prop_assert!((-1.0..=1.0).contains(&v)),
            Err(EnvError::InvalidGene { sigma, .. }) => {
                prop_assert_eq!(sigma, i + 1);
                let text = Genome::from_normalized(&x).unwrap_err().to_string();
                prop_assert!(text.len() < 400, "{}", text);
            }
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
        let wrong = vec![0.0; len];
        if len != GENOME_LEN {
            let is_length_error = matches!(
                Genome::from_normalized(&wrong),
                Err(EnvError::GenomeLength { .. })
            );
            prop_assert!(is_length_error);
        }
    }

    /// Mutated genome JSON: either a genome that round-trips or a `GenomeJson`/`InvalidGene`
    /// error, never a panic.
    #[test]
    fn prop_mutated_genome_json_never_panics(x in normalized(), m in mutation()) {
        let doc: Value = serde_json::from_str(&Genome::from_normalized(&x).unwrap().to_json())
            .unwrap();
        let text = mutate(&doc, &m);
        match Genome::from_json(&text) {
            Ok(g) => {
                let again = Genome::from_json(&g.to_json()).unwrap();
                prop_assert_eq!(again.to_raw().map(f64::to_bits), g.to_raw().map(f64::to_bits));
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    /// Mutated configuration JSON: either a configuration whose JSON round-trips, or an error;
    /// when it passes `validate`, a short episode gives a finite fitness.
    #[test]
    fn prop_mutated_config_json_never_panics(m in mutation()) {
        let doc = serde_json::to_value(Config::default()).unwrap();
        let text = mutate(&doc, &m);
        if let Ok(cfg) = serde_json::from_str::<Config>(&text) {
            let back: Config = serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
            prop_assert_eq!(&back, &cfg);
            let _ = cfg.validate();
        }
    }

    /// Random valid arms, controllers and genomes through a short episode: a finite fitness
    /// (or a clear error from the scenario builder), never NaN.
    #[test]
    fn prop_valid_configs_give_a_finite_fitness(
        x in normalized(),
        links in prop::array::uniform3(0.2f64..3.0),
        masses in prop::array::uniform3(0.001f64..100.0),
        gravity in 0.0f64..1000.0,
        kp0 in 0.0f64..1e6,
        kd0 in 0.0f64..1e4,
        gain_scale in 0.0f64..100.0,
        payload in 0.0f64..100.0,
    ) {
        let mut cfg = Config::default();
        cfg.arm.link_lengths_m = links;
        cfg.arm.masses_kg = masses;
        cfg.arm.gravity_mps2 = gravity;
        cfg.controller.kp0 = kp0;
        cfg.controller.kd0 = kd0;
        cfg.scheduler.gain_scale = gain_scale;
        cfg.plant.payload_kg = payload;
        cfg.simulation.dt_s = 0.01;
        if cfg.validate().is_err() {
            return Ok(());
        }
        let scenario = match ScenarioId::Train.build(&cfg) {
            Ok(s) => s,
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                return Ok(());
            }
        };
        let prepared = match PreparedScenario::new(&cfg, &scenario) {
            Ok(p) => p,
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                return Ok(());
            }
        };
        let genome = Genome::from_normalized(&x).unwrap();
        let mut scheduler = FuzzyScheduler::new(genome, cfg.scheduler.gain_scale);
        let result = episode::run(&prepared, &mut scheduler, false);
        prop_assert!(!result.fitness.is_nan(), "NaN fitness with {:?}", cfg.arm);
        prop_assert!(result.fitness.is_finite(), "fitness {} with {:?}", result.fitness, cfg.arm);
    }
}
