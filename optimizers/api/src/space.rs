//! Search spaces: a fixed-length vector of bounded real and bounded integer variables.
//!
//! Candidates always travel as `f64` vectors: a real variable is any finite value in
//! `[lower, upper]`, an integer variable an integral value in `lower..=upper` stored as `f64`.

use serde::{Deserialize, Serialize};

use crate::error::{fmt_num, OptimizerError};

/// One coordinate of a search space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Variable {
    /// A real number in `[lower, upper]` (both finite, `lower < upper`).
    Real {
        /// Inclusive lower bound.
        lower: f64,
        /// Inclusive upper bound.
        upper: f64,
    },
    /// An integer in `lower..=upper` (`lower <= upper`), carried as an integral `f64`.
    Integer {
        /// Inclusive lower bound.
        lower: i64,
        /// Inclusive upper bound.
        upper: i64,
    },
}

impl Variable {
    /// Lower bound as `f64`.
    pub fn lower(&self) -> f64 {
        match *self {
            Variable::Real { lower, .. } => lower,
            Variable::Integer { lower, .. } => lower as f64,
        }
    }

    /// Upper bound as `f64`.
    pub fn upper(&self) -> f64 {
        match *self {
            Variable::Real { upper, .. } => upper,
            Variable::Integer { upper, .. } => upper as f64,
        }
    }

    /// Whether this is an integer variable.
    pub fn is_integer(&self) -> bool {
        matches!(self, Variable::Integer { .. })
    }

    /// Whether `x` is a valid value of this variable.
    pub fn contains(&self, x: f64) -> bool {
        match *self {
            Variable::Real { lower, upper } => x.is_finite() && x >= lower && x <= upper,
            Variable::Integer { lower, upper } => {
                x.is_finite() && x.fract() == 0.0 && x >= lower as f64 && x <= upper as f64
            }
        }
    }

    /// Human-readable description of the valid values, for error messages.
    pub fn expected(&self) -> String {
        match *self {
            Variable::Real { lower, upper } => {
                format!(
                    "a finite number in [{}, {}]",
                    fmt_num(lower),
                    fmt_num(upper)
                )
            }
            Variable::Integer { lower, upper } => format!("an integer in {lower}..={upper}"),
        }
    }
}

/// A validated search space: at least one variable, every bound finite and ordered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Variable>", into = "Vec<Variable>")]
pub struct SearchSpace {
    variables: Vec<Variable>,
}

/// Integers beyond this magnitude are not exactly representable as `f64` candidates.
const MAX_INTEGER_BOUND: i64 = 1 << 53;

impl SearchSpace {
    /// Validate and build a search space.
    ///
    /// # Errors
    /// [`OptimizerError::InvalidSpace`] if it is empty, a real bound is not finite, a lower bound
    /// is not below its upper bound (integers: not at most), an integer bound exceeds 2⁵³, or it
    /// has more than [`crate::limits::MAX_DIMENSION`] variables.
    pub fn new(variables: Vec<Variable>) -> Result<Self, OptimizerError> {
        if variables.is_empty() {
            return Err(OptimizerError::InvalidSpace(
                "the search space has no variables; expected at least one".into(),
            ));
        }
        if variables.len() > crate::limits::MAX_DIMENSION {
            return Err(OptimizerError::InvalidSpace(format!(
                "the search space has {} variables; expected at most {} (docs/LIMITS.md)",
                variables.len(),
                crate::limits::MAX_DIMENSION
            )));
        }
        for (i, v) in variables.iter().enumerate() {
            match *v {
                Variable::Real { lower, upper } => {
                    if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                        return Err(OptimizerError::InvalidSpace(format!(
                            "variable {i}: real bounds [{}, {}] invalid; expected finite lower < upper",
                            fmt_num(lower),
                            fmt_num(upper)
                        )));
                    }
                }
                Variable::Integer { lower, upper } => {
                    if lower > upper
                        || lower.abs() > MAX_INTEGER_BOUND
                        || upper.abs() > MAX_INTEGER_BOUND
                    {
                        return Err(OptimizerError::InvalidSpace(format!(
                            "variable {i}: integer bounds {lower}..={upper} invalid; expected lower <= upper, both within ±2^53"
                        )));
                    }
                }
            }
        }
        Ok(Self { variables })
    }

    /// A space of `n` real variables, all in `[lower, upper]`.
    ///
    /// # Errors
    /// As [`SearchSpace::new`].
    pub fn uniform_real(n: usize, lower: f64, upper: f64) -> Result<Self, OptimizerError> {
        Self::new(vec![Variable::Real { lower, upper }; n])
    }

    /// Number of variables (the dimension).
    pub fn len(&self) -> usize {
        self.variables.len()
    }

    /// Always false: a valid space has at least one variable.
    pub fn is_empty(&self) -> bool {
        self.variables.is_empty()
    }

    /// The variables in order.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// Check one candidate: right length, every coordinate valid for its variable.
    ///
    /// # Errors
    /// [`OptimizerError::InvalidCandidate`] naming the first bad coordinate.
    pub fn check(&self, candidate: &[f64]) -> Result<(), OptimizerError> {
        if candidate.len() != self.len() {
            return Err(OptimizerError::InvalidCandidate(format!(
                "candidate has {} values, expected {}",
                candidate.len(),
                self.len()
            )));
        }
        for (i, (x, v)) in candidate.iter().zip(&self.variables).enumerate() {
            if !v.contains(*x) {
                return Err(OptimizerError::InvalidCandidate(format!(
                    "coordinate {i} = {} is invalid: expected {}",
                    fmt_num(*x),
                    v.expected()
                )));
            }
        }
        Ok(())
    }

    /// Project `x` into the space: clamp each coordinate into its bounds and round integer
    /// coordinates to the nearest integer (ties away from zero). Non-finite values map to the
    /// lower bound. Optimizers that search a continuous relaxation use this to emit candidates.
    pub fn project(&self, x: &mut [f64]) {
        for (xi, v) in x.iter_mut().zip(&self.variables) {
            let (lo, hi) = (v.lower(), v.upper());
            let mut y = if xi.is_nan() { lo } else { xi.clamp(lo, hi) };
            if v.is_integer() {
                y = y.round().clamp(lo, hi);
            }
            *xi = y;
        }
    }
}

impl TryFrom<Vec<Variable>> for SearchSpace {
    type Error = OptimizerError;

    fn try_from(variables: Vec<Variable>) -> Result<Self, Self::Error> {
        Self::new(variables)
    }
}

impl From<SearchSpace> for Vec<Variable> {
    fn from(space: SearchSpace) -> Self {
        space.variables
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values are the point of these tests
mod tests {
    use super::*;

    #[test]
    fn candidate_messages_print_numbers_compactly() {
        let space = SearchSpace::uniform_real(2, 0.0, 1.0).unwrap();
        let msg = space.check(&[0.5, 1e300]).unwrap_err().to_string();
        assert!(msg.contains("1e300") && !msg.contains("000000000"), "{msg}");
        assert_eq!(fmt_num(1e300), "1e300");
        assert_eq!(fmt_num(-2.5e-7), "-2.5e-7");
        assert_eq!(fmt_num(0.25), "0.25");
        assert_eq!(fmt_num(f64::NAN), "NaN");
        assert_eq!(fmt_num(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn rejects_bad_bounds() {
        assert!(SearchSpace::new(vec![]).is_err());
        assert!(SearchSpace::uniform_real(2, 1.0, 1.0).is_err());
        assert!(SearchSpace::uniform_real(2, f64::NAN, 1.0).is_err());
        assert!(SearchSpace::new(vec![Variable::Integer { lower: 3, upper: 2 }]).is_err());
        assert!(SearchSpace::new(vec![Variable::Integer { lower: 2, upper: 2 }]).is_ok());
    }

    #[test]
    fn check_and_project() {
        let s = SearchSpace::new(vec![
            Variable::Real {
                lower: -1.0,
                upper: 1.0,
            },
            Variable::Integer { lower: 1, upper: 5 },
        ])
        .unwrap();
        assert!(s.check(&[0.5, 3.0]).is_ok());
        assert!(s.check(&[0.5, 3.5]).is_err());
        assert!(s.check(&[1.5, 3.0]).is_err());
        assert!(s.check(&[f64::NAN, 3.0]).is_err());
        assert!(s.check(&[0.5]).is_err());
        let mut x = [2.0, 4.6];
        s.project(&mut x);
        assert_eq!(x, [1.0, 5.0]);
        let mut x = [f64::NAN, -7.0];
        s.project(&mut x);
        assert_eq!(x, [-1.0, 1.0]);
    }
}
