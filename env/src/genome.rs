//! The 62-gene genome of the genetic fuzzy system (σ1…σ62 of the paper; index `i = σ − 1`).
//!
//! | σ | meaning | range |
//! |---|---|---|
//! | 1, 2 | FIS1 input e: vertices a, b | [0, 0.5], [0.5, 1] |
//! | 3, 4 | FIS1 input ė: vertices a, b | [−1, 0], [0, 1] |
//! | 5, 6 | FIS1 output (K_p scale): vertices a, b | [0, 0.5], [0.5, 1] |
//! | 7–12 | the same six for FIS2 (K_d scale) | same |
//! | 13–37 | FIS1 rule outputs, σ = 13 + 5·i_e + i_ė | integer 1…5 (VS…VL) |
//! | 38–62 | FIS2 rule outputs, σ = 38 + 5·i_e + i_ė | integer 1…5 |
//!
//! Three views of the same genome, all lossless for valid genomes:
//!
//! * **raw** `[f64; 62]`: the values above, what the GA and other optimizers search
//!   ([`Genome::from_raw`], [`Genome::to_raw`]);
//! * **normalized** `[−1, 1]^62`: the gym action space, decoded by the one shared function
//!   [`decode_normalized`];
//! * **JSON**: a labelled, human-readable document ([`Genome::to_json`], [`Genome::from_json`]).
//!
//! Invalid values are always reported (naming the gene), never clamped.

use std::io;

use serde::{Deserialize, Serialize};

use crate::error::{EnvError, Result};
use crate::fuzzy::{Fis, Label, Partition5, EDOT_RANGE, E_RANGE, LABELS, OUT_RANGE};

/// Number of genes (σ1…σ62).
pub const GENOME_LEN: usize = 62;

/// Number of real genes (σ1…σ12, the free MF vertices); the remaining 50 are rule outputs.
pub const N_REAL_GENES: usize = 12;

/// Real genes per FIS: (a, b) for e, ė and the output.
const REALS_PER_FIS: usize = 6;
/// Rule genes per FIS.
const RULES_PER_FIS: usize = 25;
/// Index (σ − 1) of the first rule gene of each FIS.
const RULES_START: [usize; 2] = [N_REAL_GENES, N_REAL_GENES + RULES_PER_FIS];

/// Names of the two FIS as used in gene names: FIS1 schedules K_p, FIS2 schedules K_d.
const FIS_NAMES: [&str; 2] = ["FIS1 (Kp)", "FIS2 (Kd)"];
/// The three variables of each FIS, in gene order, with their fixed ranges.
const VARIABLES: [(&str, [f64; 2]); 3] =
    [("e", E_RANGE), ("edot", EDOT_RANGE), ("output", OUT_RANGE)];

/// Rule genes are the label numbers 1 (VS) … 5 (VL).
const RULE_LO: i64 = 1;
const RULE_HI: i64 = 5;

const EXPECTED_NORMALIZED: &str = "a finite number in [-1, 1] (normalized)";

/// The type and bounds of one gene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeneKind {
    /// A real number in the closed interval `[lo, hi]`.
    Real {
        /// Lower bound (inclusive).
        lo: f64,
        /// Upper bound (inclusive).
        hi: f64,
    },
    /// An integer in `lo..=hi` (stored as an integral `f64` in the raw genome).
    Integer {
        /// Lower bound (inclusive).
        lo: i64,
        /// Upper bound (inclusive).
        hi: i64,
    },
}

/// Description of one gene: its paper number, meaning and bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneSpec {
    /// Paper numbering, 1-based (σ1…σ62); the raw index is `sigma − 1`.
    pub sigma: usize,
    /// What the gene means, e.g. "FIS1 (Kp) e vertex a" or "FIS2 (Kd) rule e=S, edot=VL".
    pub name: String,
    /// Type and bounds.
    pub kind: GeneKind,
}

impl GeneSpec {
    /// What a valid value looks like, as used in error messages, e.g. "a finite number in
    /// [0, 0.5]" or "an integer in 1..=5 (VS..VL)".
    pub fn expected(&self) -> String {
        expected_text(self.kind)
    }
}

/// The spec of the gene at raw index `index` (σ = `index + 1`).
///
/// # Panics
/// If `index >= GENOME_LEN`.
pub fn gene_spec(index: usize) -> GeneSpec {
    assert!(
        index < GENOME_LEN,
        "gene index {index} out of range 0..{GENOME_LEN}"
    );
    GeneSpec {
        sigma: index + 1,
        name: gene_name(index),
        kind: gene_kind(index),
    }
}

/// The specs of all 62 genes, in σ order.
pub fn gene_specs() -> Vec<GeneSpec> {
    (0..GENOME_LEN).map(gene_spec).collect()
}

/// What a real gene at `index < N_REAL_GENES` encodes: (FIS 0/1, variable 0..3, vertex 0 = a /
/// 1 = b).
fn real_gene_role(index: usize) -> (usize, usize, usize) {
    (
        index / REALS_PER_FIS,
        (index % REALS_PER_FIS) / 2,
        index % 2,
    )
}

/// What a rule gene at `index ≥ N_REAL_GENES` encodes: (FIS 0/1, i_e, i_edot).
fn rule_gene_role(index: usize) -> (usize, usize, usize) {
    let r = index - N_REAL_GENES;
    let within = r % RULES_PER_FIS;
    (r / RULES_PER_FIS, within / 5, within % 5)
}

/// Raw index of the rule "IF e is i_e AND edot is i_edot" of FIS `fis` (0 = K_p, 1 = K_d).
fn rule_index(fis: usize, i_e: usize, i_edot: usize) -> usize {
    RULES_START[fis] + 5 * i_e + i_edot
}

fn gene_kind(index: usize) -> GeneKind {
    if index < N_REAL_GENES {
        let (_, var, vertex) = real_gene_role(index);
        let [lo, hi] = VARIABLES[var].1;
        let c = 0.5 * (lo + hi);
        // a lives in [lo, c], b in [c, hi].
        if vertex == 0 {
            GeneKind::Real { lo, hi: c }
        } else {
            GeneKind::Real { lo: c, hi }
        }
    } else {
        GeneKind::Integer {
            lo: RULE_LO,
            hi: RULE_HI,
        }
    }
}

fn gene_name(index: usize) -> String {
    if index < N_REAL_GENES {
        let (fis, var, vertex) = real_gene_role(index);
        let vertex = if vertex == 0 { "a" } else { "b" };
        format!("{} {} vertex {vertex}", FIS_NAMES[fis], VARIABLES[var].0)
    } else {
        let (fis, i_e, i_edot) = rule_gene_role(index);
        format!(
            "{} rule e={}, edot={}",
            FIS_NAMES[fis], LABELS[i_e], LABELS[i_edot]
        )
    }
}

fn expected_text(kind: GeneKind) -> String {
    match kind {
        GeneKind::Real { lo, hi } => format!("a finite number in [{lo}, {hi}]"),
        GeneKind::Integer { lo, hi } => {
            format!("an integer in {lo}..={hi} ({}..{})", LABELS[0], LABELS[4])
        }
    }
}

fn invalid_gene(index: usize, value: f64, expected: String) -> EnvError {
    EnvError::InvalidGene {
        sigma: index + 1,
        name: gene_name(index),
        value,
        expected,
    }
}

/// Checks one raw gene against its spec; no clamping, no tolerance.
fn check_gene(index: usize, value: f64) -> Result<()> {
    let kind = gene_kind(index);
    let ok = match kind {
        GeneKind::Real { lo, hi } => value.is_finite() && value >= lo && value <= hi,
        GeneKind::Integer { lo, hi } => {
            // Integral means exactly integral: truncation leaves the bits unchanged. (NaN and
            // infinities fail the range test first.)
            value >= lo as f64 && value <= hi as f64 && value.trunc().to_bits() == value.to_bits()
        }
    };
    if ok {
        Ok(())
    } else {
        Err(invalid_gene(index, value, expected_text(kind)))
    }
}

fn check_len(len: usize) -> Result<()> {
    if len == GENOME_LEN {
        Ok(())
    } else {
        Err(EnvError::GenomeLength {
            got: len,
            expected: GENOME_LEN,
        })
    }
}

/// Decodes a point of the normalized action space `Box(−1, 1, (62,))` into raw gene values.
///
/// This is the one decoder shared by the Python gym environment and every optimizer that works
/// in normalized coordinates. Component `i` (σ = i + 1) must be finite and in `[−1, 1]`;
/// otherwise the error is [`EnvError::InvalidGene`] naming σ, the value and "a finite number in
/// [-1, 1] (normalized)". Nothing is clamped: an agent must clip its own actions.
///
/// * **Real genes** (range `[lo, hi]`): affine, `lo + (x + 1)/2 · (hi − lo)`, so −1 ↦ lo,
///   0 ↦ the midpoint, 1 ↦ hi. (The result never leaves `[lo, hi]`: every step is monotone and
///   the endpoints are exact for these power-of-two ranges.)
/// * **Integer genes** (1…5 = VS…VL): five equal-width bins, `k = 1 + ⌊(x + 1)/2 · 5⌋`, with
///   `x = 1` put in the last bin. Bin `k` is `[−1 + 0.4(k−1), −1 + 0.4k)` (the last one closed):
///   edges at −0.6, −0.2, 0.2, 0.6, so −1 ↦ 1, −0.6 ↦ 2, 0 ↦ 3, 1 ↦ 5.
///
/// [`Genome::to_normalized`] is the inverse for real genes and maps integers to bin centres.
pub fn decode_normalized(x: &[f64]) -> Result<[f64; GENOME_LEN]> {
    check_len(x.len())?;
    let mut raw = [0.0; GENOME_LEN];
    for (i, (&xi, r)) in x.iter().zip(&mut raw).enumerate() {
        if !(xi.is_finite() && (-1.0..=1.0).contains(&xi)) {
            return Err(invalid_gene(i, xi, EXPECTED_NORMALIZED.to_string()));
        }
        let unit = (xi + 1.0) * 0.5; // in [0, 1]
        *r = match gene_kind(i) {
            GeneKind::Real { lo, hi } => lo + unit * (hi - lo),
            GeneKind::Integer { lo, hi } => {
                let bins = (hi - lo + 1) as f64;
                lo as f64 + (unit * bins).floor().min(bins - 1.0)
            }
        };
    }
    Ok(raw)
}

/// A validated genome: the raw gene values and the two FIS they describe.
///
/// FIS1 ([`fis_kp`](Self::fis_kp)) schedules K_p, FIS2 ([`fis_kd`](Self::fis_kd)) schedules
/// K_d. The raw values are kept so that [`to_raw`](Self::to_raw) returns exactly what was given.
#[derive(Debug, Clone, PartialEq)]
pub struct Genome {
    raw: [f64; GENOME_LEN],
    fis: [Fis; 2],
}

impl Default for Genome {
    /// The [neutral](Self::neutral) genome.
    fn default() -> Self {
        Self::neutral()
    }
}

impl Genome {
    /// Builds a genome from raw gene values (σ1…σ62 in order).
    ///
    /// Errors: [`EnvError::GenomeLength`] unless there are exactly 62 values;
    /// [`EnvError::InvalidGene`] (naming σ, the gene, the value and what was expected) for the
    /// first gene that is not finite, outside its closed range, or — for rule genes — not
    /// exactly an integer in 1..=5.
    pub fn from_raw(values: &[f64]) -> Result<Self> {
        check_len(values.len())?;
        let mut raw = [0.0; GENOME_LEN];
        raw.copy_from_slice(values);
        for (i, &value) in raw.iter().enumerate() {
            check_gene(i, value)?;
        }
        Ok(Self::from_checked(raw))
    }

    /// Builds the two FIS from raw values that have passed [`check_gene`].
    fn from_checked(raw: [f64; GENOME_LEN]) -> Self {
        let build = |fis: usize| {
            let part = |var: usize| {
                let [lo, hi] = VARIABLES[var].1;
                let base = REALS_PER_FIS * fis + 2 * var;
                Partition5::new(lo, hi, raw[base], raw[base + 1])
            };
            let mut rules = [[0_u8; 5]; 5];
            for (i_e, row) in rules.iter_mut().enumerate() {
                for (i_edot, cell) in row.iter_mut().enumerate() {
                    // Checked: an exact integer in 1..=5, so the cast is exact.
                    *cell = (raw[rule_index(fis, i_e, i_edot)] - 1.0) as u8;
                }
            }
            Fis {
                e: part(0),
                edot: part(1),
                out: part(2),
                rules,
            }
        };
        Self {
            raw,
            fis: [build(0), build(1)],
        }
    }

    /// Builds a genome from a point of the normalized action space; see [`decode_normalized`].
    pub fn from_normalized(x: &[f64]) -> Result<Self> {
        Self::from_raw(&decode_normalized(x)?)
    }

    /// The documented default genome: every vertex a at the midpoint of its range (e: 0.25,
    /// ė: −0.5, output: 0.25), every b at the midpoint of its range (0.75, 0.5, 0.75), every rule
    /// output M (3). The partitions are symmetric and every rule says M, so both FIS output
    /// exactly the centre 0.5 for every input, i.e. K_p = K_p⁰ and K_d = K_d⁰: plain CLIK.
    pub fn neutral() -> Self {
        let mut raw = [0.0; GENOME_LEN];
        for (i, r) in raw.iter_mut().enumerate() {
            *r = match gene_kind(i) {
                GeneKind::Real { lo, hi } => 0.5 * (lo + hi),
                GeneKind::Integer { .. } => (Label::M.index() + 1) as f64,
            };
        }
        Self::from_checked(raw)
    }

    /// The raw gene values, exactly as given to [`from_raw`](Self::from_raw) (or decoded).
    pub fn to_raw(&self) -> [f64; GENOME_LEN] {
        self.raw
    }

    /// The raw gene values by reference.
    pub fn raw(&self) -> &[f64; GENOME_LEN] {
        &self.raw
    }

    /// The genome as a point of the normalized action space `[−1, 1]^62`.
    ///
    /// Real genes: `2 (v − lo)/(hi − lo) − 1`, the inverse of [`decode_normalized`] (up to
    /// rounding: a few ulps). Integer genes: the centre of the value's bin,
    /// `2 (k − 0.5)/5 − 1` (−0.8, −0.4, 0, 0.4, 0.8 for VS…VL), which decodes back to `k`.
    pub fn to_normalized(&self) -> [f64; GENOME_LEN] {
        let mut x = [0.0; GENOME_LEN];
        for (i, (xi, &v)) in x.iter_mut().zip(&self.raw).enumerate() {
            *xi = match gene_kind(i) {
                GeneKind::Real { lo, hi } => 2.0 * (v - lo) / (hi - lo) - 1.0,
                GeneKind::Integer { lo, hi } => {
                    let bins = (hi - lo + 1) as f64;
                    2.0 * (v - lo as f64 + 0.5) / bins - 1.0
                }
            };
        }
        x
    }

    /// FIS1, whose output scales K_p (K_p = 2·u₁·K_p⁰).
    pub fn fis_kp(&self) -> &Fis {
        &self.fis[0]
    }

    /// FIS2, whose output scales K_d (K_d = 2·u₂·K_d⁰).
    pub fn fis_kd(&self) -> &Fis {
        &self.fis[1]
    }

    /// `[u₁, u₂]`: the outputs of FIS1 (K_p scale) and FIS2 (K_d scale) for the normalized
    /// inputs `e ∈ [0, 1]`, `edot ∈ [−1, 1]`; each in `[0, 1]`.
    #[inline]
    pub fn fis_outputs(&self, e: f64, edot: f64) -> [f64; 2] {
        [self.fis[0].infer(e, edot), self.fis[1].infer(e, edot)]
    }

    /// The genome as a pretty, labelled JSON document (format `"gfsclik-genome"`, version 1).
    ///
    /// Per FIS (`fis_kp`, `fis_kd`) and variable (`e`, `edot`, `output`): the fixed `range`,
    /// the genes `a`, `b`, and for reading convenience the five triangles `mf` they imply;
    /// then the rule table `rules`, one row per e label, each row the output labels for the
    /// ė labels VS…VL. Numbers are written in shortest round-trip form, so
    /// `from_json(&g.to_json())` reproduces `g` bit for bit (this relies on serde_json's
    /// `float_roundtrip` feature; its default parser can be off by one ulp).
    pub fn to_json(&self) -> String {
        let doc = GenomeDoc {
            format: FORMAT.to_string(),
            version: VERSION,
            fis_kp: FisDoc::from_fis(&self.fis[0]),
            fis_kd: FisDoc::from_fis(&self.fis[1]),
        };
        let mut buf = Vec::with_capacity(4096);
        let mut ser = serde_json::Serializer::with_formatter(&mut buf, InlineArrays::default());
        if let Err(err) = doc.serialize(&mut ser) {
            // Writing plain structs of finite numbers and strings to a Vec cannot fail.
            unreachable!("serializing a genome failed: {err}");
        }
        // serde_json only writes UTF-8; the lossy branch is never taken.
        String::from_utf8(buf)
            .unwrap_or_else(|err| String::from_utf8_lossy(err.as_bytes()).into_owned())
    }

    /// Reads a genome written by [`to_json`](Self::to_json) (or by hand in the same format).
    ///
    /// Checks (the first failure is reported): JSON syntax and shape, with unknown fields rejected
    /// ([`EnvError::GenomeJson`] with serde's message, including line and column); `format` and
    /// `version`; each `range` equal to the variable's fixed range; `rules_layout`, if present,
    /// equal to the text written by `to_json` (a different layout would be misread); each rule
    /// label one of VS, S, M, L, VL ([`EnvError::GenomeJson`] naming σ and the label: a label
    /// is not a number, so it cannot be an `InvalidGene`); `a`, `b` exactly as in
    /// [`from_raw`](Self::from_raw) ([`EnvError::InvalidGene`] naming σ); finally `mf`, which is
    /// optional, but if present must agree with the triangles implied by `a`, `b` to 1e-12.
    pub fn from_json(text: &str) -> Result<Self> {
        // The key path of a failure inside the document (`fis_kp.e.mf.VS`), as the readers of
        // configuration files name it, and a document followed by anything is refused.
        let mut de = serde_json::Deserializer::from_str(text);
        let doc: GenomeDoc = serde_path_to_error::deserialize(&mut de).map_err(|err| {
            let path = err.path().to_string();
            let inner = err.into_inner();
            EnvError::GenomeJson(if path.is_empty() || path == "." {
                inner.to_string()
            } else {
                format!("`{path}`: {inner}")
            })
        })?;
        de.end()
            .map_err(|err| EnvError::GenomeJson(err.to_string()))?;
        if doc.format != FORMAT {
            return Err(EnvError::GenomeJson(format!(
                "`format` is {:?}, expected {FORMAT:?}",
                doc.format
            )));
        }
        if doc.version != VERSION {
            return Err(EnvError::GenomeJson(format!(
                "unsupported `version` {}, expected {VERSION}",
                doc.version
            )));
        }
        let fis_docs = [("fis_kp", &doc.fis_kp), ("fis_kd", &doc.fis_kd)];
        let mut raw = [0.0; GENOME_LEN];
        for (fis, &(key, fd)) in fis_docs.iter().enumerate() {
            if let Some(layout) = &fd.rules_layout {
                if layout != RULES_LAYOUT {
                    return Err(EnvError::GenomeJson(format!(
                        "`{key}.rules_layout` is {layout:?}, expected {RULES_LAYOUT:?}"
                    )));
                }
            }
            for (var, vd) in fd.variables().into_iter().enumerate() {
                let (var_key, range) = VARIABLES[var];
                if !same_range(vd.range, range) {
                    return Err(EnvError::GenomeJson(format!(
                        "`{key}.{var_key}.range` is [{}, {}], expected the fixed range [{}, {}]",
                        crate::error::fmt_num(vd.range[0]),
                        crate::error::fmt_num(vd.range[1]),
                        crate::error::fmt_num(range[0]),
                        crate::error::fmt_num(range[1])
                    )));
                }
                let base = REALS_PER_FIS * fis + 2 * var;
                raw[base] = vd.a;
                raw[base + 1] = vd.b;
            }
            for (i_e, row) in fd.rules.rows().into_iter().enumerate() {
                for (i_edot, name) in row.iter().enumerate() {
                    let index = rule_index(fis, i_e, i_edot);
                    let label = Label::from_name(name).ok_or_else(|| {
                        EnvError::GenomeJson(format!(
                            "gene σ{} ({}) at `{key}.rules.{}[{i_edot}]` is {name:?}, expected one of {}",
                            index + 1,
                            gene_name(index),
                            LABELS[i_e],
                            LABELS.join(", ")
                        ))
                    })?;
                    raw[index] = (label.index() + 1) as f64;
                }
            }
        }
        let genome = Self::from_raw(&raw)?;
        // The triangles are only well defined once a, b are known to be valid.
        for (fis, &(key, fd)) in fis_docs.iter().enumerate() {
            let f = &genome.fis[fis];
            let parts = [&f.e, &f.edot, &f.out];
            for (var, vd) in fd.variables().into_iter().enumerate() {
                if let Some(mf) = &vd.mf {
                    check_mf(
                        mf,
                        parts[var],
                        key,
                        VARIABLES[var].0,
                        REALS_PER_FIS * fis + 2 * var,
                    )?;
                }
            }
        }
        Ok(genome)
    }
}

// ---------------------------------------------------------------------------------------------
// JSON document
// ---------------------------------------------------------------------------------------------

const FORMAT: &str = "gfsclik-genome";
const VERSION: u32 = 1;
const RULES_LAYOUT: &str =
    "rows: e label (VS..VL); columns: edot label (VS..VL); cell: output label";
/// Tolerance for `mf` against the triangles implied by `a`, `b` (the document is redundant
/// there; a hand-edited `mf` that disagrees is a mistake worth reporting).
const MF_TOLERANCE: f64 = 1e-12;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GenomeDoc {
    format: String,
    version: u32,
    fis_kp: FisDoc,
    fis_kd: FisDoc,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FisDoc {
    e: VariableDoc,
    edot: VariableDoc,
    output: VariableDoc,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rules_layout: Option<String>,
    rules: RulesDoc,
}

impl FisDoc {
    fn from_fis(fis: &Fis) -> Self {
        let label = |k: u8| LABELS[usize::from(k)].to_string();
        let row = |i_e: usize| fis.rules[i_e].map(label);
        Self {
            e: VariableDoc::from_partition(&fis.e),
            edot: VariableDoc::from_partition(&fis.edot),
            output: VariableDoc::from_partition(&fis.out),
            rules_layout: Some(RULES_LAYOUT.to_string()),
            rules: RulesDoc {
                vs: row(0),
                s: row(1),
                m: row(2),
                l: row(3),
                vl: row(4),
            },
        }
    }

    /// The variables in gene order (e, edot, output).
    fn variables(&self) -> [&VariableDoc; 3] {
        [&self.e, &self.edot, &self.output]
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariableDoc {
    #[serde(deserialize_with = "crate::limits::strict_array")]
    range: [f64; 2],
    a: f64,
    b: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mf: Option<MfDoc>,
}

impl VariableDoc {
    fn from_partition(p: &Partition5) -> Self {
        Self {
            range: [p.lo(), p.hi()],
            a: p.a(),
            b: p.b(),
            mf: Some(MfDoc {
                vs: p.triangle(0),
                s: p.triangle(1),
                m: p.triangle(2),
                l: p.triangle(3),
                vl: p.triangle(4),
            }),
        }
    }
}

/// The five triangles `[left foot, peak, right foot]`, keyed by label.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MfDoc {
    #[serde(rename = "VS")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    vs: [f64; 3],
    #[serde(rename = "S")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    s: [f64; 3],
    #[serde(rename = "M")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    m: [f64; 3],
    #[serde(rename = "L")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    l: [f64; 3],
    #[serde(rename = "VL")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    vl: [f64; 3],
}

/// Rule rows keyed by e label; each row lists the output labels for ė = VS…VL. Labels are read
/// as strings so that a bad one is reported with its σ rather than as a serde type error.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RulesDoc {
    #[serde(rename = "VS")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    vs: [String; 5],
    #[serde(rename = "S")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    s: [String; 5],
    #[serde(rename = "M")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    m: [String; 5],
    #[serde(rename = "L")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    l: [String; 5],
    #[serde(rename = "VL")]
    #[serde(deserialize_with = "crate::limits::strict_array")]
    vl: [String; 5],
}

impl RulesDoc {
    fn rows(&self) -> [&[String; 5]; 5] {
        [&self.vs, &self.s, &self.m, &self.l, &self.vl]
    }
}

/// Exact comparison of a document's range with the fixed one (`-0.0` equals `0.0`).
#[allow(clippy::float_cmp)] // exact equality is the point: the ranges are fixed constants
fn same_range(got: [f64; 2], want: [f64; 2]) -> bool {
    got == want
}

fn check_mf(
    mf: &MfDoc,
    part: &Partition5,
    fis_key: &str,
    var_key: &str,
    a_index: usize,
) -> Result<()> {
    let given = [mf.vs, mf.s, mf.m, mf.l, mf.vl];
    for (k, tri) in given.iter().enumerate() {
        let want = part.triangle(k);
        let agrees = tri
            .iter()
            .zip(&want)
            .all(|(g, w)| (g - w).abs() <= MF_TOLERANCE);
        if !agrees {
            let list = |v: &[f64]| {
                let items: Vec<String> = v.iter().map(|&x| crate::error::fmt_num(x)).collect();
                format!("[{}]", items.join(", "))
            };
            return Err(EnvError::GenomeJson(format!(
                "`{fis_key}.{var_key}.mf.{}` is {}, but a = {}, b = {} (σ{}, σ{}) imply {}",
                LABELS[k],
                list(tri),
                crate::error::fmt_num(part.a()),
                crate::error::fmt_num(part.b()),
                a_index + 1,
                a_index + 2,
                list(&want)
            )));
        }
    }
    Ok(())
}

/// serde_json pretty-printing, except that arrays (all of ours hold only numbers or strings)
/// stay on one line, so that triangles and rule rows read like the table they are.
#[derive(Default)]
struct InlineArrays {
    indent: usize,
    /// Whether the current object has at least one member (mirrors `PrettyFormatter`).
    has_value: bool,
}

impl InlineArrays {
    fn newline_indent<W: ?Sized + io::Write>(&self, writer: &mut W) -> io::Result<()> {
        writer.write_all(b"\n")?;
        for _ in 0..self.indent {
            writer.write_all(b"  ")?;
        }
        Ok(())
    }
}

impl serde_json::ser::Formatter for InlineArrays {
    fn begin_array_value<W: ?Sized + io::Write>(
        &mut self,
        writer: &mut W,
        first: bool,
    ) -> io::Result<()> {
        if first {
            Ok(())
        } else {
            writer.write_all(b", ")
        }
    }

    fn begin_object<W: ?Sized + io::Write>(&mut self, writer: &mut W) -> io::Result<()> {
        self.indent += 1;
        self.has_value = false;
        writer.write_all(b"{")
    }

    fn end_object<W: ?Sized + io::Write>(&mut self, writer: &mut W) -> io::Result<()> {
        self.indent -= 1;
        if self.has_value {
            self.newline_indent(writer)?;
        }
        writer.write_all(b"}")
    }

    fn begin_object_key<W: ?Sized + io::Write>(
        &mut self,
        writer: &mut W,
        first: bool,
    ) -> io::Result<()> {
        if !first {
            writer.write_all(b",")?;
        }
        self.newline_indent(writer)
    }

    fn begin_object_value<W: ?Sized + io::Write>(&mut self, writer: &mut W) -> io::Result<()> {
        writer.write_all(b": ")
    }

    fn end_object_value<W: ?Sized + io::Write>(&mut self, _writer: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_raw(rng: &mut ChaCha8Rng) -> [f64; GENOME_LEN] {
        std::array::from_fn(|i| match gene_kind(i) {
            GeneKind::Real { lo, hi } => match rng.gen_range(0..6) {
                0 => lo,
                1 => hi,
                _ => rng.gen_range(lo..=hi),
            },
            GeneKind::Integer { lo, hi } => rng.gen_range(lo..=hi) as f64,
        })
    }

    fn genome(raw: &[f64]) -> Genome {
        Genome::from_raw(raw).expect("valid genome")
    }

    fn next_up(x: f64) -> f64 {
        if x.is_nan() || x == f64::INFINITY {
            x
        } else if x.to_bits() == 0 || x.to_bits() == (-0.0_f64).to_bits() {
            f64::from_bits(1)
        } else if x > 0.0 {
            f64::from_bits(x.to_bits() + 1)
        } else {
            f64::from_bits(x.to_bits() - 1)
        }
    }

    fn next_down(x: f64) -> f64 {
        -next_up(-x)
    }

    /// Asserts `result` is `InvalidGene` for σ = `sigma` and returns its message.
    fn expect_invalid_gene<T: std::fmt::Debug>(result: Result<T>, sigma: usize) -> String {
        match result {
            Err(err @ EnvError::InvalidGene { sigma: got, .. }) => {
                assert_eq!(got, sigma, "{err}");
                let msg = err.to_string();
                assert!(msg.contains(&format!("σ{sigma} ")), "{msg}");
                msg
            }
            other => panic!("expected InvalidGene for σ{sigma}, got {other:?}"),
        }
    }

    fn expect_json_error<T: std::fmt::Debug>(result: Result<T>, needles: &[&str]) -> String {
        match result {
            Err(err @ EnvError::GenomeJson(_)) => {
                let msg = err.to_string();
                for needle in needles {
                    assert!(msg.contains(needle), "{msg:?} should mention {needle:?}");
                }
                msg
            }
            other => panic!("expected GenomeJson, got {other:?}"),
        }
    }

    #[test]
    fn specs_follow_the_table() {
        let specs = gene_specs();
        assert_eq!(specs.len(), GENOME_LEN);
        for (i, spec) in specs.iter().enumerate() {
            assert_eq!(spec.sigma, i + 1);
            assert_eq!(spec, &gene_spec(i));
        }
        let real = |lo: f64, hi: f64| GeneKind::Real { lo, hi };
        let half_ranges = [
            real(0.0, 0.5),
            real(0.5, 1.0),
            real(-1.0, 0.0),
            real(0.0, 1.0),
            real(0.0, 0.5),
            real(0.5, 1.0),
        ];
        for (i, want) in half_ranges.iter().enumerate() {
            assert_eq!(&specs[i].kind, want, "σ{}", i + 1);
            assert_eq!(&specs[i + 6].kind, want, "σ{}", i + 7);
        }
        for spec in &specs[N_REAL_GENES..] {
            assert_eq!(spec.kind, GeneKind::Integer { lo: 1, hi: 5 });
            assert_eq!(spec.expected(), "an integer in 1..=5 (VS..VL)");
        }
        assert_eq!(specs[0].name, "FIS1 (Kp) e vertex a");
        assert_eq!(specs[3].name, "FIS1 (Kp) edot vertex b");
        assert_eq!(specs[4].name, "FIS1 (Kp) output vertex a");
        assert_eq!(specs[11].name, "FIS2 (Kd) output vertex b");
        assert_eq!(specs[12].name, "FIS1 (Kp) rule e=VS, edot=VS");
        assert_eq!(specs[13].name, "FIS1 (Kp) rule e=VS, edot=S");
        assert_eq!(specs[17].name, "FIS1 (Kp) rule e=S, edot=VS");
        assert_eq!(specs[36].name, "FIS1 (Kp) rule e=VL, edot=VL");
        assert_eq!(specs[37].name, "FIS2 (Kd) rule e=VS, edot=VS");
        assert_eq!(specs[38 + 5 + 4 - 1].name, "FIS2 (Kd) rule e=S, edot=VL");
        assert_eq!(specs[61].name, "FIS2 (Kd) rule e=VL, edot=VL");
        assert_eq!(specs[0].expected(), "a finite number in [0, 0.5]");
        assert_eq!(specs[2].expected(), "a finite number in [-1, 0]");
        let n_real = specs
            .iter()
            .filter(|s| matches!(s.kind, GeneKind::Real { .. }))
            .count();
        assert_eq!(n_real, N_REAL_GENES);
    }

    #[test]
    fn layout_maps_rules_and_vertices() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for _ in 0..100 {
            let raw = random_raw(&mut rng);
            let g = genome(&raw);
            for i_e in 0..5 {
                for i_edot in 0..5 {
                    let kp = f64::from(g.fis_kp().rules[i_e][i_edot]);
                    let kd = f64::from(g.fis_kd().rules[i_e][i_edot]);
                    assert_eq!(kp.to_bits(), (raw[12 + 5 * i_e + i_edot] - 1.0).to_bits());
                    assert_eq!(kd.to_bits(), (raw[37 + 5 * i_e + i_edot] - 1.0).to_bits());
                }
            }
            for (f, fis) in [g.fis_kp(), g.fis_kd()].into_iter().enumerate() {
                let parts = [
                    (fis.e, E_RANGE),
                    (fis.edot, EDOT_RANGE),
                    (fis.out, OUT_RANGE),
                ];
                for (v, (p, range)) in parts.iter().enumerate() {
                    let base = 6 * f + 2 * v;
                    assert_eq!(p.a().to_bits(), raw[base].to_bits());
                    assert_eq!(p.b().to_bits(), raw[base + 1].to_bits());
                    assert_eq!([p.lo(), p.hi()].map(f64::to_bits), range.map(f64::to_bits));
                }
            }
        }
    }

    #[test]
    fn raw_round_trip_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..500 {
            let raw = random_raw(&mut rng);
            let g = genome(&raw);
            assert_eq!(g.to_raw().map(f64::to_bits), raw.map(f64::to_bits));
            assert_eq!(g.raw().map(f64::to_bits), raw.map(f64::to_bits));
            assert_eq!(genome(&g.to_raw()), g);
        }
    }

    #[test]
    fn raw_to_normalized_to_raw() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..500 {
            let raw = random_raw(&mut rng);
            let x = genome(&raw).to_normalized();
            assert!(x.iter().all(|xi| (-1.0..=1.0).contains(xi)), "{x:?}");
            let back = decode_normalized(&x).expect("decodes");
            for i in 0..GENOME_LEN {
                match gene_kind(i) {
                    GeneKind::Real { .. } => {
                        assert!(
                            (back[i] - raw[i]).abs() <= 1e-12,
                            "σ{}: {} vs {}",
                            i + 1,
                            back[i],
                            raw[i]
                        );
                    }
                    GeneKind::Integer { .. } => {
                        assert_eq!(back[i].to_bits(), raw[i].to_bits(), "σ{}", i + 1)
                    }
                }
            }
            // The decoded genome is valid too.
            assert!(Genome::from_normalized(&x).is_ok());
        }
    }

    #[test]
    fn normalized_to_raw_to_normalized() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for case in 0..500 {
            let x: [f64; GENOME_LEN] =
                std::array::from_fn(|_| match (case % 5, rng.gen_range(0..8)) {
                    (0, 0) => -1.0,
                    (0, 1) => 1.0,
                    _ => rng.gen_range(-1.0..=1.0),
                });
            let g = Genome::from_normalized(&x).expect("valid action");
            let y = g.to_normalized();
            for i in 0..GENOME_LEN {
                match gene_kind(i) {
                    GeneKind::Real { .. } => {
                        assert!(
                            (y[i] - x[i]).abs() <= 1e-12,
                            "σ{}: {} vs {}",
                            i + 1,
                            y[i],
                            x[i]
                        );
                    }
                    GeneKind::Integer { .. } => {
                        let k = g.to_raw()[i];
                        let centre = (k - 0.5) / 5.0 * 2.0 - 1.0;
                        assert!(
                            (y[i] - centre).abs() <= 1e-15,
                            "σ{}: {} vs {centre}",
                            i + 1,
                            y[i]
                        );
                        // The bin centre lies in the same bin as the original component.
                        assert!((y[i] - x[i]).abs() <= 0.2 + 1e-12, "σ{}", i + 1);
                    }
                }
            }
        }
    }

    #[test]
    fn normalized_endpoints_map_to_range_ends() {
        let lo = decode_normalized(&[-1.0; GENOME_LEN]).expect("decodes");
        let hi = decode_normalized(&[1.0; GENOME_LEN]).expect("decodes");
        let mid = decode_normalized(&[0.0; GENOME_LEN]).expect("decodes");
        for i in 0..GENOME_LEN {
            let (want_lo, want_hi, want_mid) = match gene_kind(i) {
                GeneKind::Real { lo, hi } => (lo, hi, 0.5 * (lo + hi)),
                GeneKind::Integer { .. } => (1.0, 5.0, 3.0),
            };
            assert_eq!(lo[i].to_bits(), want_lo.to_bits(), "σ{}", i + 1);
            assert_eq!(hi[i].to_bits(), want_hi.to_bits(), "σ{}", i + 1);
            assert_eq!(mid[i].to_bits(), want_mid.to_bits(), "σ{}", i + 1);
        }
        // The all-zero action is the neutral genome.
        assert_eq!(
            Genome::from_normalized(&[0.0; GENOME_LEN]).expect("valid"),
            Genome::neutral()
        );
    }

    #[test]
    fn integer_bins_at_edges() {
        let eps = 1e-9;
        let cases = [
            (-1.0, 1.0),
            (-0.6 - eps, 1.0),
            (-0.6, 2.0),
            (-0.6 + eps, 2.0),
            (-0.2 - eps, 2.0),
            (-0.2 + eps, 3.0),
            (0.0, 3.0),
            (0.2 - eps, 3.0),
            (0.2 + eps, 4.0),
            (0.6 - eps, 4.0),
            (0.6 + eps, 5.0),
            (1.0 - eps, 5.0),
            (1.0, 5.0),
        ];
        let index = 20; // a rule gene (σ21)
        for (x, want) in cases {
            let mut v = [0.0; GENOME_LEN];
            v[index] = x;
            let raw = decode_normalized(&v).expect("decodes");
            assert_eq!(raw[index].to_bits(), f64::to_bits(want), "x = {x}");
        }
    }

    #[test]
    fn every_gene_bound_is_accepted_and_just_beyond_rejected() {
        let neutral = Genome::neutral().to_raw();
        for i in 0..GENOME_LEN {
            let (lo, hi) = match gene_kind(i) {
                GeneKind::Real { lo, hi } => (lo, hi),
                GeneKind::Integer { lo, hi } => (lo as f64, hi as f64),
            };
            let with = |value: f64| {
                let mut raw = neutral;
                raw[i] = value;
                Genome::from_raw(&raw)
            };
            for ok in [lo, hi] {
                let g = with(ok).expect("bound accepted");
                assert_eq!(g.to_raw()[i].to_bits(), ok.to_bits());
            }
            let mut bad = vec![next_down(lo), next_up(hi)];
            if matches!(gene_kind(i), GeneKind::Integer { .. }) {
                bad.extend([lo - 1.0, hi + 1.0, next_up(lo), next_down(hi)]);
            }
            for value in bad {
                let msg = expect_invalid_gene(with(value), i + 1);
                assert!(msg.contains(&gene_name(i)), "{msg}");
                assert!(msg.contains(&expected_text(gene_kind(i))), "{msg}");
            }
        }
    }

    #[test]
    fn wrong_lengths_are_rejected() {
        for len in [0, 61, 63] {
            let v = vec![0.0; len];
            for result in [Genome::from_raw(&v), Genome::from_normalized(&v)] {
                assert_eq!(
                    result.err(),
                    Some(EnvError::GenomeLength {
                        got: len,
                        expected: GENOME_LEN
                    })
                );
            }
            assert!(
                matches!(decode_normalized(&v), Err(EnvError::GenomeLength { got, .. }) if got == len)
            );
        }
    }

    #[test]
    fn non_finite_genes_are_rejected() {
        let neutral = Genome::neutral().to_raw();
        for i in [0, 3, 11, 12, 40, 61] {
            for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut raw = neutral;
                raw[i] = value;
                expect_invalid_gene(Genome::from_raw(&raw), i + 1);
                let mut x = [0.0; GENOME_LEN];
                x[i] = value;
                let msg = expect_invalid_gene(Genome::from_normalized(&x), i + 1);
                assert!(msg.contains(EXPECTED_NORMALIZED), "{msg}");
            }
        }
    }

    #[test]
    fn normalized_out_of_box_is_rejected() {
        for (i, value) in [
            (0, next_up(1.0)),
            (5, next_down(-1.0)),
            (30, 1.5),
            (61, -2.0),
        ] {
            let mut x = [0.0; GENOME_LEN];
            x[i] = value;
            let msg = expect_invalid_gene(decode_normalized(&x), i + 1);
            assert!(msg.contains("[-1, 1] (normalized)"), "{msg}");
        }
    }

    #[test]
    fn non_integer_rule_gene_is_rejected() {
        let mut raw = Genome::neutral().to_raw();
        raw[12] = 2.5;
        let msg = expect_invalid_gene(Genome::from_raw(&raw), 13);
        assert!(
            msg.contains("2.5") && msg.contains("an integer in 1..=5"),
            "{msg}"
        );
    }

    #[test]
    fn neutral_genome_outputs_the_centre() {
        let g = Genome::neutral();
        assert_eq!(g, Genome::default());
        assert_eq!(genome(&g.to_raw()), g);
        let raw = g.to_raw();
        for f in 0..2 {
            let want: [f64; 6] = [0.25, 0.75, -0.5, 0.5, 0.25, 0.75];
            for (k, w) in want.iter().enumerate() {
                assert_eq!(raw[6 * f + k].to_bits(), w.to_bits());
            }
        }
        assert!(raw[N_REAL_GENES..]
            .iter()
            .all(|v| v.to_bits() == 3.0_f64.to_bits()));
        for i in 0..=40 {
            for j in 0..=40 {
                let e = f64::from(i) / 40.0;
                let edot = -1.0 + f64::from(j) / 20.0;
                for u in g.fis_outputs(e, edot) {
                    assert!(
                        (u - 0.5).abs() <= 1e-12,
                        "u = {u} at e = {e}, edot = {edot}"
                    );
                }
            }
        }
    }

    #[test]
    fn fis_outputs_are_the_two_fis() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let g = genome(&random_raw(&mut rng));
        for _ in 0..100 {
            let (e, edot) = (rng.gen_range(0.0..=1.0), rng.gen_range(-1.0..=1.0));
            let [u1, u2] = g.fis_outputs(e, edot);
            assert_eq!(u1.to_bits(), g.fis_kp().infer(e, edot).to_bits());
            assert_eq!(u2.to_bits(), g.fis_kd().infer(e, edot).to_bits());
        }
    }

    #[test]
    fn json_round_trip_is_bit_identical() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        for _ in 0..500 {
            let raw = random_raw(&mut rng);
            let g = genome(&raw);
            let text = g.to_json();
            let back = Genome::from_json(&text).expect("own JSON reads back");
            assert_eq!(
                back.to_raw().map(f64::to_bits),
                raw.map(f64::to_bits),
                "{text}"
            );
            assert_eq!(back, g);
        }
    }

    #[test]
    fn json_is_labelled_and_readable() {
        let text = Genome::neutral().to_json();
        let value: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
        assert_eq!(value["format"], "gfsclik-genome");
        assert_eq!(value["version"], 1);
        assert_eq!(value["fis_kp"]["e"]["a"], 0.25);
        assert_eq!(
            value["fis_kd"]["edot"]["range"],
            serde_json::json!([-1.0, 1.0])
        );
        assert_eq!(
            value["fis_kp"]["e"]["mf"]["S"],
            serde_json::json!([0.0, 0.25, 0.5])
        );
        assert_eq!(
            value["fis_kd"]["rules"]["VL"],
            serde_json::json!(["M", "M", "M", "M", "M"])
        );
        assert_eq!(value["fis_kp"]["rules_layout"], RULES_LAYOUT);
        // Rows and triangles stay on one line.
        assert!(
            text.contains(r#""VS": ["M", "M", "M", "M", "M"]"#),
            "{text}"
        );
        assert!(text.contains(r#""M": [0.25, 0.5, 0.75]"#), "{text}");
        // mf and rules_layout are optional on read.
        let mut minimal = value.clone();
        for fis in ["fis_kp", "fis_kd"] {
            let fis = minimal[fis].as_object_mut().expect("object");
            fis.remove("rules_layout");
            for var in ["e", "edot", "output"] {
                fis[var].as_object_mut().expect("object").remove("mf");
            }
        }
        let back = Genome::from_json(&minimal.to_string()).expect("minimal document reads");
        assert_eq!(back, Genome::neutral());
    }

    /// The neutral document with one edit applied.
    fn edited(edit: impl FnOnce(&mut serde_json::Value)) -> String {
        let mut value: serde_json::Value =
            serde_json::from_str(&Genome::neutral().to_json()).expect("valid JSON");
        edit(&mut value);
        value.to_string()
    }

    #[test]
    fn json_bad_label_names_sigma() {
        let text = edited(|v| v["fis_kd"]["rules"]["S"][4] = "XL".into());
        // FIS2, e = S (1), edot = VL (4): σ = 38 + 5 + 4 = 47.
        expect_json_error(
            Genome::from_json(&text),
            &["σ47", "XL", "fis_kd.rules.S[4]", "VS, S, M, L, VL"],
        );
    }

    #[test]
    fn json_bad_vertex_names_sigma() {
        let text = edited(|v| v["fis_kp"]["edot"]["b"] = (-0.25).into());
        let msg = expect_invalid_gene(Genome::from_json(&text), 4);
        assert!(msg.contains("-0.25") && msg.contains("[0, 1]"), "{msg}");
    }

    #[test]
    fn json_wrong_range() {
        let text = edited(|v| v["fis_kp"]["edot"]["range"] = serde_json::json!([0.0, 1.0]));
        expect_json_error(Genome::from_json(&text), &["fis_kp.edot.range", "[-1, 1]"]);
    }

    #[test]
    fn json_inconsistent_mf() {
        let text =
            edited(|v| v["fis_kd"]["output"]["mf"]["L"] = serde_json::json!([0.5, 0.7, 1.0]));
        expect_json_error(
            Genome::from_json(&text),
            &["fis_kd.output.mf.L", "σ11", "σ12", "0.75"],
        );
        // Within 1e-12 is fine.
        let text = edited(|v| {
            v["fis_kd"]["output"]["mf"]["L"] = serde_json::json!([0.5, 0.75 + 1e-13, 1.0])
        });
        assert!(Genome::from_json(&text).is_ok());
    }

    #[test]
    fn json_unknown_field() {
        let text = edited(|v| v["fis_kp"]["e"]["c"] = 0.5.into());
        expect_json_error(Genome::from_json(&text), &["unknown field `c`"]);
        let text = edited(|v| v["comment"] = "hi".into());
        expect_json_error(Genome::from_json(&text), &["unknown field `comment`"]);
    }

    #[test]
    fn json_wrong_format_version_layout() {
        let text = edited(|v| v["format"] = "something-else".into());
        expect_json_error(
            Genome::from_json(&text),
            &["format", "something-else", "gfsclik-genome"],
        );
        let text = edited(|v| v["version"] = 2.into());
        expect_json_error(Genome::from_json(&text), &["version", "2"]);
        let text = edited(|v| v["fis_kd"]["rules_layout"] = "rows: edot".into());
        expect_json_error(Genome::from_json(&text), &["fis_kd.rules_layout"]);
        let text = edited(|v| v["fis_kp"]["rules"]["M"] = serde_json::json!(["M", "M", "M", "M"]));
        expect_json_error(Genome::from_json(&text), &["invalid length 4"]);
    }

    #[test]
    fn json_arrays_of_the_wrong_length_name_the_key_and_both_lengths() {
        // One element too long, as too short: the key path and the lengths, never "trailing
        // characters".
        for (len, given) in [(4, "invalid length 4"), (2, "invalid length 2")] {
            let mut tri = vec![0.0, 0.5, 1.0];
            tri.resize(len, 1.0);
            let text = edited(|v| v["fis_kp"]["e"]["mf"]["VS"] = serde_json::json!(tri));
            let msg = expect_json_error(
                Genome::from_json(&text),
                &["`fis_kp.e.mf.VS`", given, "expected an array of length 3"],
            );
            assert!(!msg.contains("trailing"), "{msg}");
        }
        let text = edited(|v| {
            v["fis_kd"]["rules"]["VL"] = serde_json::json!(["M", "M", "M", "M", "M", "M"])
        });
        expect_json_error(
            Genome::from_json(&text),
            &["`fis_kd.rules.VL`", "invalid length 6", "length 5"],
        );
        let text = edited(|v| v["fis_kp"]["output"]["range"] = serde_json::json!([0.0, 1.0, 2.0]));
        expect_json_error(
            Genome::from_json(&text),
            &["`fis_kp.output.range`", "invalid length 3", "length 2"],
        );
        // A document followed by more text is still refused.
        let text = format!("{}{{}}", Genome::neutral().to_json());
        expect_json_error(Genome::from_json(&text), &["trailing characters"]);
    }

    #[test]
    fn json_messages_print_huge_numbers_compactly() {
        let text =
            edited(|v| v["fis_kd"]["output"]["mf"]["L"] = serde_json::json!([1e300, 0.7, 1.0]));
        let msg = expect_json_error(Genome::from_json(&text), &["fis_kd.output.mf.L", "1e300"]);
        assert!(!msg.contains("000000000"), "{msg}");
        let text = edited(|v| v["fis_kp"]["edot"]["range"] = serde_json::json!([-1e300, 1.0]));
        let msg = expect_json_error(Genome::from_json(&text), &["fis_kp.edot.range", "-1e300"]);
        assert!(!msg.contains("000000000"), "{msg}");
    }

    #[test]
    fn json_syntax_errors_carry_position() {
        let text = Genome::neutral().to_json();
        let truncated = &text[..text.len() / 2];
        expect_json_error(Genome::from_json(truncated), &["EOF", "line", "column"]);
        expect_json_error(Genome::from_json(""), &["EOF"]);
        expect_json_error(Genome::from_json("{\"format\": }"), &["line 1", "column"]);
    }
}
