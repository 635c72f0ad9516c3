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
