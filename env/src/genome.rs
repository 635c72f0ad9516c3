//! TEMPORARY STUB
#![allow(missing_docs)]
#[derive(Debug, Clone, PartialEq)]
pub struct Genome;
impl Genome {
    pub fn neutral() -> Self {
        Genome
    }
    pub fn fis_outputs(&self, _e: f64, _edot: f64) -> [f64; 2] {
        [0.5, 0.5]
    }
}
impl Genome {
    pub fn from_json(_s: &str) -> crate::Result<Self> {
        Err(crate::EnvError::GenomeJson("stub".into()))
    }
    pub fn to_json(&self) -> String {
        "{}".into()
    }
    pub fn from_raw(_v: &[f64]) -> crate::Result<Self> {
        Ok(Genome)
    }
    pub fn from_normalized(_v: &[f64]) -> crate::Result<Self> {
        Ok(Genome)
    }
}
pub const GENOME_LEN: usize = 62;
