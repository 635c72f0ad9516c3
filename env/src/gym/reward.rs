//! The rewards of the envs: [`RewardTransform`] and [`signed_log`].

use crate::error::{EnvError, Result};
use serde::{Deserialize, Serialize};

/// How an environment's reward is made from its untransformed reward r: r = −J in
/// [`GenomeEnv`] (one step is one episode of fitness J), r = −(effort + penalty) of each
/// decision interval in [`ScheduleEnv`] (so the undiscounted return of a whole episode is −J).
/// The transforms only reshape what an agent learns from; rankings are always by J.
///
/// | name         | reward                 | in [`GenomeEnv`]  | in [`ScheduleEnv`]            |
/// |--------------|------------------------|-------------------|-------------------------------|
/// | `neg_j`      | r (default)            | −J                | −(effort + penalty)           |
/// | `neg_log_j`  | −ln max(J, 1)          | −ln max(J, 1)     | refused (needs a whole J)     |
/// | `signed_log` | sign(r)·ln(1 + \|r\|)  | −ln(1 + J)        | −ln(1 + effort + penalty)     |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardTransform {
    /// reward = r: −J, or per decision −(effort + penalty) (default).
    #[default]
    NegJ,
    /// reward = −ln J, which compresses the 10¹⁰–10¹⁵ penalties (J ≥ 1 is floored at 1).
    /// Defined on a whole episode's J, so [`GenomeEnv`] only.
    NegLogJ,
    /// reward = [`signed_log`]\(r) = sign(r)·ln(1 + |r|): the 10¹⁰–10¹⁶ penalties become
    /// ~23–37 while small rewards stay nearly as they are, so they do not wreck value learning.
    SignedLog,
}

/// sign(r)·ln(1 + |r|), the [`RewardTransform::SignedLog`] reward (ln(1 + x) computed as
/// `ln_1p`, exact for small |r|; the sign of a zero is kept).
pub fn signed_log(r: f64) -> f64 {
    r.abs().ln_1p().copysign(r)
}

impl RewardTransform {
    /// Every transform, in the order of the table above.
    pub const ALL: [Self; 3] = [Self::NegJ, Self::NegLogJ, Self::SignedLog];

    /// The transform's name (`neg_j`, `neg_log_j`, `signed_log`), as in the table above and
    /// in serialized configs.
    pub fn name(self) -> &'static str {
        match self {
            Self::NegJ => "neg_j",
            Self::NegLogJ => "neg_log_j",
            Self::SignedLog => "signed_log",
        }
    }

    /// The reward of an episode of fitness J (the [`GenomeEnv`] reward).
    pub fn apply(&self, j: f64) -> f64 {
        match self {
            Self::NegJ => -j,
            Self::NegLogJ => -j.max(1.0).ln(),
            Self::SignedLog => signed_log(-j),
        }
    }

    /// Whether the transform applies to a [`ScheduleEnv`] step's reward (not only to a whole
    /// episode's J).
    pub fn is_per_step(&self) -> bool {
        !matches!(self, Self::NegLogJ)
    }
}

impl std::str::FromStr for RewardTransform {
    type Err = EnvError;

    fn from_str(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == name)
            .ok_or_else(|| EnvError::InvalidParameter {
                name: "reward".into(),
                value: format!("{name:?}"),
                expected: "\"neg_j\" (reward −J), \"neg_log_j\" (reward −ln max(J, 1)) or \
                           \"signed_log\" (reward sign(r)·ln(1 + |r|) of r = −J)"
                    .into(),
            })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn signed_log_is_the_formula_and_keeps_signs() {
        assert_eq!(signed_log(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(signed_log(-0.0).to_bits(), (-0.0f64).to_bits());
        for r in [-1e15f64, -2.5, -1e-12, 3.0] {
            let expected = r.abs().ln_1p() * r.signum();
            assert_eq!(signed_log(r).to_bits(), expected.to_bits(), "{r}");
        }
        assert!((signed_log(-1e15) + 34.538776394910684).abs() < 1e-12);
        let j = 21.5;
        assert_eq!(
            RewardTransform::SignedLog.apply(j).to_bits(),
            (-(1.0 + j).ln()).to_bits()
        );
    }

    #[test]
    fn reward_transforms_parse_by_name() {
        for t in RewardTransform::ALL {
            assert_eq!(t.name().parse::<RewardTransform>().unwrap(), t);
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("{:?}", t.name()));
        }
        let err = "-J".parse::<RewardTransform>().unwrap_err().to_string();
        assert!(
            err.starts_with("invalid parameter `reward` = \"-J\": expected"),
            "{err}"
        );
        assert!(
            err.contains("signed_log") && err.contains("neg_log_j"),
            "{err}"
        );
    }
}
