//! Export of a genome's two fuzzy systems as a fuzzylite FLL document.
//!
//! [FLL](https://fuzzylite.com/fll-fld/) is the text format of fuzzylite (C++ 6/7) and
//! pyfuzzylite (8); with it an evolved controller can be read by a person and opened, plotted and
//! evaluated by a second, independent FIS implementation. [`to_fll`] writes **one engine**:
//!
//! * two input variables `e` ∈ [0, 1] and `edot` ∈ [−1, 1] with `lock-range: true` (our FIS
//!   clamps its inputs). The two FIS of a genome partition the same inputs differently (genes
//!   σ1–4 for K_p, σ7–10 for K_d), so each input carries ten triangles: `kp_VS … kp_VL` from
//!   FIS1 and `kd_VS … kd_VL` from FIS2;
//! * two output variables `kp_scale` (u₁) and `kd_scale` (u₂) ∈ [0, 1] with terms `VS … VL`,
//!   `aggregation: Maximum`, `defuzzifier: Centroid <resolution>`, `default` the centre of the
//!   output range (what [`Fis::infer`](crate::fuzzy::Fis::infer) returns when no rule fires);
//! * two rule blocks `kp` and `kd` (`conjunction: Minimum`, `disjunction: Maximum`,
//!   `implication: Minimum`, `activation: General`), 25 rules each, for example
//!   `rule: if e is kp_VS and edot is kp_S then kp_scale is M`.
//!
//! `description:` lines (and a `#` comment header) record how the inputs are normalised and how
//! the outputs become gains, with the numbers of the [`SchedulerConfig`]. Every number is written
//! in Rust's shortest round-trip form, so the document describes the genome exactly.
//!
//! fuzzylite computes the centroid numerically (midpoint rule with `resolution` samples), ours is
//! exact; with the default resolution of 10 000 they agree to within a few 1e-6 (the largest
//! difference seen over four genomes on a 101 × 101 grid: 2.3e-6). The remaining differences are conventions at single points, documented in `docs/EXPORT.md`:
//! where two vertices of a partition coincide (a zero-width triangle) fuzzylite gives both
//! touching triangles membership 1 at that point, ours only one of them; and when only
//! zero-width output triangles fire, fuzzylite falls back to `default`, ours to the mean of
//! their peaks.

use std::fmt::Write as _;

use crate::control::SchedulerConfig;
use crate::fuzzy::{Fis, Partition5, EDOT_RANGE, E_RANGE, LABELS, OUT_RANGE};
use crate::genome::Genome;

/// Default number of samples of fuzzylite's numeric centroid (`defuzzifier: Centroid N`).
pub const DEFAULT_RESOLUTION: u32 = 10_000;

/// Options of [`to_fll_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FllOptions {
    /// Samples of fuzzylite's centroid over the output range (`defuzzifier: Centroid N`).
    pub resolution: u32,
    /// The hand-tuned gains `[K_p⁰, K_d⁰]` (`controller.kp0`, `controller.kd0`), recorded in the
    /// descriptions when known.
    pub base_gains: Option<[f64; 2]>,
}

impl Default for FllOptions {
    fn default() -> Self {
        Self {
            resolution: DEFAULT_RESOLUTION,
            base_gains: None,
        }
    }
}

/// The two FIS as they appear in the document: term prefix on the inputs, output variable,
/// rule block, and which gain they scale.
const FIS_PARTS: [FisPart; 2] = [
    FisPart {
        prefix: "kp",
        output: "kp_scale",
        block: "kp",
        fis_name: "FIS1",
        gain: "Kp",
        u: "u1",
        rule_genes: "sigma 13-37",
        unit: "1/s^2",
    },
    FisPart {
        prefix: "kd",
        output: "kd_scale",
        block: "kd",
        fis_name: "FIS2",
        gain: "Kd",
        u: "u2",
        rule_genes: "sigma 38-62",
        unit: "1/s",
    },
];

struct FisPart {
    prefix: &'static str,
    output: &'static str,
    block: &'static str,
    fis_name: &'static str,
    gain: &'static str,
    u: &'static str,
    rule_genes: &'static str,
    unit: &'static str,
}

/// The genome's two FIS as one fuzzylite FLL engine called `name`, with the default
/// [`FllOptions`] (centroid resolution [`DEFAULT_RESOLUTION`], base gains not recorded).
///
/// `scheduler` supplies the input normalisation (`e_norm_m`, `edot_norm_mps`) and the output
/// scaling (`gain_scale`) written into the descriptions. `name` is sanitised for FLL: characters
/// other than ASCII letters, digits, `_`, `-` and `.` become `_`; an empty name becomes
/// `gfsclik`.
pub fn to_fll(genome: &Genome, scheduler: &SchedulerConfig, name: &str) -> String {
    to_fll_with(genome, scheduler, name, &FllOptions::default())
}

/// [`to_fll`] with explicit [`FllOptions`].
pub fn to_fll_with(
    genome: &Genome,
    scheduler: &SchedulerConfig,
    name: &str,
    options: &FllOptions,
) -> String {
    let fis = [genome.fis_kp(), genome.fis_kd()];
    let s = scheduler;
    let scale = num(s.gain_scale);
    let gain_law = |i: usize| {
        let part = &FIS_PARTS[i];
        let base = match options.base_gains {
            Some(g) => format!(" with {}0 = {} {}", part.gain, num(g[i]), part.unit),
            None => format!(
                " ({}0: the hand-tuned gain controller.{}0)",
                part.gain, part.prefix
            ),
        };
        format!(
            "{g} = gain_scale*{u}*{g}0, gain_scale = {scale}{base}",
            g = part.gain,
            u = part.u,
        )
    };

    let mut doc = String::with_capacity(8192);
    // Writing to a String cannot fail; `line` hides the Result.
    let mut line = |text: &str| {
        doc.push_str(text);
        doc.push('\n');
    };

    line("# gfsclik gain scheduler: the two Mamdani FIS of a genome as one fuzzylite engine.");
    line("# Inputs (our FIS clamps them, hence lock-range: true):");
    line(&format!(
        "#   e    = |x_d - x| / e_norm clamped to [0, 1], e_norm = {} m",
        num(s.e_norm_m)
    ));
    line(&format!(
        "#   edot = (d/dt)|x_d - x| / edot_norm clamped to [-1, 1], edot_norm = {} m/s",
        num(s.edot_norm_mps)
    ));
    line("#   (x_d: desired end-effector position, x: actual, |.|: Euclidean norm)");
    line("# Outputs: kp_scale = u1 (FIS1, terms kp_* of the inputs, rule block kp),");
    line(
        "#          kd_scale = u2 (FIS2, terms kd_* of the inputs, rule block kd), both in [0, 1]:",
    );
    line(&format!("#   {}", gain_law(0)));
    line(&format!("#   {}", gain_law(1)));
    line("# Mamdani: and = Minimum, implication = Minimum, aggregation = Maximum, centroid.");
    line("# gfsclik integrates the centroid exactly; fuzzylite samples it (Centroid resolution).");

    line(&format!("Engine: {}", sanitize_name(name)));
    line(&format!(
        "  description: gfsclik GFS gain scheduler; inputs e = |x_d - x|/{} m and edot = \
         (d/dt)|x_d - x|/{} m/s, both clamped; outputs u1 = kp_scale, u2 = kd_scale; {}; {}",
        num(s.e_norm_m),
        num(s.edot_norm_mps),
        gain_law(0),
        gain_law(1)
    ));

    let inputs = [
        (
            "e",
            E_RANGE,
            format!(
                "normalised task-space tracking error: e = |x_d - x| / e_norm clamped to [0, 1], \
                 e_norm = {} m; terms kp_* belong to FIS1 (Kp), kd_* to FIS2 (Kd)",
                num(s.e_norm_m)
            ),
            [&fis[0].e, &fis[1].e],
        ),
        (
            "edot",
            EDOT_RANGE,
            format!(
                "normalised tracking-error rate: edot = (d/dt)|x_d - x| / edot_norm clamped to \
                 [-1, 1], edot_norm = {} m/s; terms kp_* belong to FIS1 (Kp), kd_* to FIS2 (Kd)",
                num(s.edot_norm_mps)
            ),
            [&fis[0].edot, &fis[1].edot],
        ),
    ];
    for (var, range, description, parts) in &inputs {
        line(&format!("InputVariable: {var}"));
        line(&format!("  description: {description}"));
        line("  enabled: true");
        line(&format!("  range: {} {}", num(range[0]), num(range[1])));
        line("  lock-range: true");
        for (part, partition) in FIS_PARTS.iter().zip(parts) {
            for (k, label) in LABELS.iter().enumerate() {
                line(&term(&format!("{}_{label}", part.prefix), partition, k));
            }
        }
    }

    for (i, (part, f)) in FIS_PARTS.iter().zip(fis).enumerate() {
        line(&format!("OutputVariable: {}", part.output));
        line(&format!(
            "  description: {u} = output of {fis} (rule block {block}); {law}",
            u = part.u,
            fis = part.fis_name,
            block = part.block,
            law = gain_law(i)
        ));
        line("  enabled: true");
        line(&format!(
            "  range: {} {}",
            num(OUT_RANGE[0]),
            num(OUT_RANGE[1])
        ));
        line("  lock-range: true");
        line("  aggregation: Maximum");
        line(&format!("  defuzzifier: Centroid {}", options.resolution));
        // Fis::infer's no-rule case: the centre of the output range.
        line(&format!("  default: {}", num(f.out.c())));
        line("  lock-previous: false");
        for (k, label) in LABELS.iter().enumerate() {
            line(&term(label, &f.out, k));
        }
    }

    for (part, f) in FIS_PARTS.iter().zip(fis) {
        line(&format!("RuleBlock: {}", part.block));
        line(&format!(
            "  description: {} ({} scale): rule genes {}, one rule per (e, edot) label pair",
            part.fis_name, part.gain, part.rule_genes
        ));
        line("  enabled: true");
        line("  conjunction: Minimum");
        line("  disjunction: Maximum");
        line("  implication: Minimum");
        line("  activation: General");
        for rule in rules(part, f) {
            line(&rule);
        }
    }
    doc
}

/// `term: <name> Triangle <left> <peak> <right>` for MF `k` of `partition`. Coincident vertices
/// (e.g. `a = lo`) give a triangle with equal vertices, which fuzzylite accepts.
fn term(name: &str, partition: &Partition5, k: usize) -> String {
    let [l, p, r] = partition.triangle(k);
    format!("  term: {name} Triangle {} {} {}", num(l), num(p), num(r))
}

/// The 25 rules of one FIS, in gene order (e label major, edot label minor).
fn rules(part: &FisPart, fis: &Fis) -> Vec<String> {
    let mut out = Vec::with_capacity(25);
    for (i_e, row) in fis.rules.iter().enumerate() {
        for (i_edot, &k) in row.iter().enumerate() {
            let mut rule = String::new();
            let _ = write!(
                rule,
                "  rule: if e is {p}_{} and edot is {p}_{} then {} is {}",
                LABELS[i_e],
                LABELS[i_edot],
                part.output,
                LABELS[usize::from(k)],
                p = part.prefix,
            );
            out.push(rule);
        }
    }
    out
}

/// Shortest representation that parses back to the same `f64` (Rust's `Debug` format, e.g.
/// `0.25`, `1.0`, `1e-7`), which C++ `strtod` and Python `float` both read.
fn num(x: f64) -> String {
    format!("{x:?}")
}

/// An engine name that FLL reads back unchanged: no `#` (comment), no line breaks, no spaces.
fn sanitize_name(name: &str) -> String {
    let clean: String = name
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() {
        "gfsclik".to_string()
    } else {
        clean
    }
}

/// The FIS outputs on an `n × n` grid of inputs: rows `[e, edot, u1, u2]` with
/// `e = i/(n−1)` and `edot = −1 + 2j/(n−1)` for `i, j ∈ 0..n` (e major), both ranges including
/// their ends, and `[u1, u2] = genome.fis_outputs(e, edot)`. Used to check an exported document
/// against fuzzylite.
///
/// # Panics
/// If `n < 2`.
pub fn sample_grid(genome: &Genome, n: usize) -> Vec<[f64; 4]> {
    assert!(n >= 2, "sample_grid needs n >= 2, got {n}");
    let step = |range: [f64; 2], i: usize| {
        if i == n - 1 {
            range[1]
        } else {
            range[0] + (range[1] - range[0]) * i as f64 / (n - 1) as f64
        }
    };
    let mut rows = Vec::with_capacity(n * n);
    for i in 0..n {
        let e = step(E_RANGE, i);
        for j in 0..n {
            let edot = step(EDOT_RANGE, j);
            let [u1, u2] = genome.fis_outputs(e, edot);
            rows.push([e, edot, u1, u2]);
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::genome::GENOME_LEN;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;

    fn random_genome(seed: u64) -> Genome {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<f64> = (0..GENOME_LEN).map(|_| rng.gen_range(-1.0..=1.0)).collect();
        Genome::from_normalized(&x).unwrap()
    }

    /// A genome with every kind of coincident vertex: a = lo, b = hi, a = c, b = c.
    fn degenerate_genome() -> Genome {
        let mut raw = Genome::neutral().to_raw();
        raw[0] = 0.0; // FIS1 e: a = lo
        raw[1] = 1.0; //          b = hi
        raw[2] = 0.0; // FIS1 edot: a = c
        raw[3] = 0.0; //            b = c
        raw[10] = 0.0; // FIS2 output: a = lo
        raw[11] = 1.0; //              b = hi
        for (i, r) in raw.iter_mut().enumerate().skip(12) {
            *r = (1 + i % 5) as f64;
        }
        Genome::from_raw(&raw).unwrap()
    }

    /// A minimal FLL reader: the parts of the document that fuzzylite uses, parsed the way
    /// pyfuzzylite does (`key: value`, `#` starts a comment, blocks start at `Engine`,
    /// `InputVariable`, `OutputVariable`, `RuleBlock`).
    #[derive(Debug, Default)]
    struct Doc {
        engine: Vec<(String, String)>,
        inputs: Vec<Var>,
        outputs: Vec<Var>,
        blocks: Vec<Block>,
    }

    #[derive(Debug, Default)]
    struct Var {
        name: String,
        props: HashMap<String, String>,
        descriptions: usize,
        /// name → (vertices as written, parsed)
        terms: Vec<(String, [String; 3], [f64; 3])>,
    }

    #[derive(Debug, Default)]
    struct Block {
        name: String,
        props: HashMap<String, String>,
        /// (e term, edot term, output variable, output term)
        rules: Vec<[String; 4]>,
    }

    fn parse(doc: &str) -> Doc {
        let mut out = Doc::default();
        let mut current = "";
        for raw_line in doc.lines() {
            let line = raw_line.split('#').next().unwrap().trim();
            if line.is_empty() {
                continue;
            }
            let (key, value) = line.split_once(':').unwrap();
            let value = value.trim().to_string();
            match key {
                "Engine" => {
                    current = "engine";
                    out.engine.push(("name".into(), value));
                }
                "InputVariable" | "OutputVariable" => {
                    current = if key == "InputVariable" { "in" } else { "out" };
                    let var = Var {
                        name: value,
                        ..Var::default()
                    };
                    if current == "in" {
                        out.inputs.push(var);
                    } else {
                        out.outputs.push(var);
                    }
                }
                "RuleBlock" => {
                    current = "block";
                    out.blocks.push(Block {
                        name: value,
                        ..Block::default()
                    });
                }
                _ => match current {
                    "engine" => out.engine.push((key.into(), value)),
                    "in" | "out" => {
                        let var = if current == "in" {
                            out.inputs.last_mut().unwrap()
                        } else {
                            out.outputs.last_mut().unwrap()
                        };
                        if key == "term" {
                            let parts: Vec<&str> = value.split_whitespace().collect();
                            assert_eq!(parts.len(), 5, "term line {raw_line:?}");
                            assert_eq!(parts[1], "Triangle", "term line {raw_line:?}");
                            let text = [parts[2], parts[3], parts[4]].map(str::to_string);
                            let v = text.clone().map(|t| t.parse::<f64>().unwrap());
                            var.terms.push((parts[0].to_string(), text, v));
                        } else {
                            if key == "description" {
                                var.descriptions += 1;
                            }
                            assert!(
                                var.props.insert(key.into(), value).is_none(),
                                "duplicate {key} in {}",
                                var.name
                            );
                        }
                    }
                    "block" => {
                        let block = out.blocks.last_mut().unwrap();
                        if key == "rule" {
                            let w: Vec<&str> = value.split_whitespace().collect();
                            assert_eq!(w.len(), 12, "rule {raw_line:?}");
                            assert_eq!(
                                [w[0], w[1], w[2], w[4], w[5], w[6], w[8], w[10]],
                                ["if", "e", "is", "and", "edot", "is", "then", "is"],
                                "rule {raw_line:?}"
                            );
                            block
                                .rules
                                .push([w[3], w[7], w[9], w[11]].map(str::to_string));
                        } else {
                            block.props.insert(key.into(), value);
                        }
                    }
                    _ => panic!("line before Engine: {raw_line:?}"),
                },
            }
        }
        out
    }

    fn check_structure(genome: &Genome) -> Doc {
        let text = to_fll(genome, &SchedulerConfig::default(), "test");
        let doc = parse(&text);
        assert_eq!(doc.engine[0], ("name".to_string(), "test".to_string()));
        assert_eq!(doc.inputs.len(), 2);
        assert_eq!(doc.outputs.len(), 2);
        assert_eq!(doc.blocks.len(), 2);
        let names: Vec<&str> = doc.inputs.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["e", "edot"]);
        let names: Vec<&str> = doc.outputs.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["kp_scale", "kd_scale"]);
        let total: usize = doc.blocks.iter().map(|b| b.rules.len()).sum();
        assert_eq!(total, 50);
        for v in &doc.inputs {
            assert_eq!(v.props["lock-range"], "true");
            assert_eq!(v.props["enabled"], "true");
            assert_eq!(v.descriptions, 1);
            assert_eq!(v.terms.len(), 10);
        }
        for v in &doc.outputs {
            assert_eq!(v.props["range"], "0.0 1.0");
            assert_eq!(v.props["aggregation"], "Maximum");
            assert_eq!(v.props["defuzzifier"], "Centroid 10000");
            assert_eq!(v.props["default"], "0.5");
            assert_eq!(v.props["lock-previous"], "false");
            assert_eq!(v.terms.len(), 5);
        }
        for b in &doc.blocks {
            assert_eq!(b.props["conjunction"], "Minimum");
            assert_eq!(b.props["disjunction"], "Maximum");
            assert_eq!(b.props["implication"], "Minimum");
            assert_eq!(b.props["activation"], "General");
            assert_eq!(b.rules.len(), 25);
        }
        assert_eq!(doc.inputs[0].props["range"], "0.0 1.0");
        assert_eq!(doc.inputs[1].props["range"], "-1.0 1.0");
        doc
    }

    #[test]
    fn document_has_two_inputs_two_outputs_and_fifty_rules() {
        check_structure(&Genome::neutral());
        check_structure(&random_genome(1));
        check_structure(&degenerate_genome());
    }

    #[test]
    fn rules_match_the_genome_table() {
        for genome in [Genome::neutral(), random_genome(2), degenerate_genome()] {
            let doc = check_structure(&genome);
            for ((block, part), fis) in doc
                .blocks
                .iter()
                .zip(&FIS_PARTS)
                .zip([genome.fis_kp(), genome.fis_kd()])
            {
                assert_eq!(block.name, part.block);
                for (n, rule) in block.rules.iter().enumerate() {
                    let (i_e, i_edot) = (n / 5, n % 5);
                    let want = [
                        format!("{}_{}", part.prefix, LABELS[i_e]),
                        format!("{}_{}", part.prefix, LABELS[i_edot]),
                        part.output.to_string(),
                        LABELS[usize::from(fis.rules[i_e][i_edot])].to_string(),
                    ];
                    assert_eq!(rule, &want, "rule {n} of block {}", block.name);
                    // And through the raw genes: σ = 13 + 25·fis + 5·i_e + i_ė, 1 = VS.
                    let fis_index = usize::from(part.block == "kd");
                    let gene = genome.raw()[12 + 25 * fis_index + n];
                    assert_eq!(LABELS[gene as usize - 1], rule[3]);
                }
            }
        }
    }

    #[test]
    fn numbers_round_trip_bit_for_bit() {
        for genome in [Genome::neutral(), random_genome(3), degenerate_genome()] {
            let doc = check_structure(&genome);
            let fis = [genome.fis_kp(), genome.fis_kd()];
            for (v, parts) in doc
                .inputs
                .iter()
                .zip([[&fis[0].e, &fis[1].e], [&fis[0].edot, &fis[1].edot]])
            {
                for (n, (name, text, vertices)) in v.terms.iter().enumerate() {
                    let (fi, k) = (n / 5, n % 5);
                    assert_eq!(name, &format!("{}_{}", FIS_PARTS[fi].prefix, LABELS[k]));
                    let want = parts[fi].triangle(k);
                    assert_eq!(
                        vertices.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "{text:?}"
                    );
                }
            }
            for (v, f) in doc.outputs.iter().zip(fis) {
                for (k, (name, text, vertices)) in v.terms.iter().enumerate() {
                    assert_eq!(name, LABELS[k]);
                    let want = f.out.triangle(k);
                    assert_eq!(
                        vertices.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "{text:?}"
                    );
                }
            }
        }
        // Numbers that need all 17 digits, or an exponent, survive too.
        for x in [0.1 + 0.2, 1e-7, 0.123_456_789_012_345_67, -0.0, 5e-324] {
            assert_eq!(num(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
        }
    }

    #[test]
    fn descriptions_record_the_normalisation_and_gain_law() {
        let scheduler = SchedulerConfig {
            e_norm_m: 0.15,
            edot_norm_mps: 0.8,
            gain_scale: 2.5,
        };
        let options = FllOptions {
            resolution: 500,
            base_gains: Some([120.0, 12.5]),
        };
        let text = to_fll_with(&Genome::neutral(), &scheduler, "x", &options);
        let doc = parse(&text);
        let e = &doc.inputs[0].props["description"];
        assert!(e.contains("e_norm = 0.15 m"), "{e}");
        let edot = &doc.inputs[1].props["description"];
        assert!(edot.contains("edot_norm = 0.8 m/s"), "{edot}");
        let kp = &doc.outputs[0].props["description"];
        assert!(
            kp.contains("Kp = gain_scale*u1*Kp0, gain_scale = 2.5 with Kp0 = 120.0"),
            "{kp}"
        );
        let kd = &doc.outputs[1].props["description"];
        assert!(
            kd.contains("Kd = gain_scale*u2*Kd0, gain_scale = 2.5 with Kd0 = 12.5"),
            "{kd}"
        );
        assert_eq!(doc.outputs[0].props["defuzzifier"], "Centroid 500");
        // One description per block, on one line, with nothing FLL would cut off.
        for line in text.lines().filter(|l| l.contains("description:")) {
            assert!(!line.contains('#'), "{line}");
            assert!(line.is_ascii(), "{line}");
        }
    }

    #[test]
    fn engine_names_are_sanitised() {
        assert_eq!(sanitize_name("best run #3\n"), "best_run__3");
        assert_eq!(sanitize_name("  "), "gfsclik");
        assert_eq!(sanitize_name("ga-seed.7_best"), "ga-seed.7_best");
        assert_eq!(sanitize_name("génome"), "g_nome");
    }

    /// fuzzylite's semantics, re-implemented from the parsed document: pyfuzzylite's Triangle
    /// and the midpoint-rule centroid. The document must reproduce our FIS to the accuracy of
    /// the numeric centroid.
    #[test]
    fn document_evaluated_like_fuzzylite_matches_the_fis() {
        #[allow(clippy::float_cmp)] // pyfuzzylite compares x == peak exactly
        fn tri(x: f64, [a, b, c]: [f64; 3]) -> f64 {
            if x < a || x > c {
                0.0
            } else if x == b {
                1.0
            } else if x < b {
                (x - a) / (b - a)
            } else {
                (c - x) / (c - b)
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut worst = 0.0_f64;
        for seed in 0..4 {
            let genome = random_genome(100 + seed);
            let doc = parse(&to_fll_with(
                &genome,
                &SchedulerConfig::default(),
                "t",
                &FllOptions {
                    resolution: 2000,
                    base_gains: None,
                },
            ));
            let find = |v: &Var, name: &str| v.terms.iter().find(|t| t.0 == name).unwrap().2;
            for _ in 0..50 {
                let e: f64 = rng.gen_range(-0.2..1.2);
                let edot: f64 = rng.gen_range(-1.2..1.2);
                let (ec, dc) = (e.clamp(0.0, 1.0), edot.clamp(-1.0, 1.0));
                let ours = genome.fis_outputs(e, edot);
                for (o, (block, out)) in doc.blocks.iter().zip(&doc.outputs).enumerate() {
                    let mut w: HashMap<&str, f64> = HashMap::new();
                    for r in &block.rules {
                        let s = tri(ec, find(&doc.inputs[0], &r[0]))
                            .min(tri(dc, find(&doc.inputs[1], &r[1])));
                        let entry = w.entry(r[3].as_str()).or_insert(0.0);
                        *entry = entry.max(s);
                    }
                    let n = 2000;
                    let (mut area, mut moment) = (0.0, 0.0);
                    for i in 0..n {
                        let x = (i as f64 + 0.5) / n as f64;
                        let y = out
                            .terms
                            .iter()
                            .map(|t| w.get(t.0.as_str()).copied().unwrap_or(0.0).min(tri(x, t.2)))
                            .fold(0.0, f64::max);
                        area += y;
                        moment += x * y;
                    }
                    let theirs = moment / area;
                    worst = worst.max((theirs - ours[o]).abs());
                    assert!(
                        (theirs - ours[o]).abs() < 1e-4,
                        "{} at ({e}, {edot}): fuzzylite-like {theirs}, ours {}",
                        out.name,
                        ours[o]
                    );
                }
            }
        }
        eprintln!("worst |fll - fis| = {worst:e}");
    }

    #[test]
    fn sample_grid_covers_both_ranges() {
        let g = random_genome(5);
        let rows = sample_grid(&g, 3);
        assert_eq!(rows.len(), 9);
        let es: Vec<f64> = rows.iter().step_by(3).map(|r| r[0]).collect();
        assert_eq!(es.map_bits(), [0.0, 0.5, 1.0].map(f64::to_bits).to_vec());
        let ds: Vec<f64> = rows[..3].iter().map(|r| r[1]).collect();
        assert_eq!(ds.map_bits(), [-1.0, 0.0, 1.0].map(f64::to_bits).to_vec());
        for r in &rows {
            let [u1, u2] = g.fis_outputs(r[0], r[1]);
            assert_eq!([r[2], r[3]].map(f64::to_bits), [u1, u2].map(f64::to_bits));
        }
    }

    trait MapBits {
        fn map_bits(&self) -> Vec<u64>;
    }
    impl MapBits for Vec<f64> {
        fn map_bits(&self) -> Vec<u64> {
            self.iter().map(|x| x.to_bits()).collect()
        }
    }
}
