//! **The one controller rule** of every front end that simulates (`gfsclik simulate
//! --controller`, Python's `gfsclik.simulate(controller=)`): which gain scheduler drives CLIK,
//! and which genome goes with it.
//!
//! - `clik`: plain CLIK, the hand-tuned gains K_p⁰, K_d⁰ at every step; no genome.
//! - `gfs`: the genetic fuzzy system scheduling the gains from a genome; without one, the
//!   neutral genome (every membership function symmetric, every rule "M"), which gives the
//!   hand-tuned gains through the fuzzy systems.
//! - `neutral`: `gfs` with the neutral genome, by name; no genome.

use gfsclik_env::genome::Genome;

/// A simulation's gain scheduler, by its front-end name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// Plain CLIK (hand-tuned gains).
    Clik,
    /// Fuzzy gain scheduling from a genome (the neutral one when none is given).
    Gfs,
    /// Fuzzy gain scheduling from the neutral genome.
    Neutral,
}

/// The controllers, as an error message lists them.
pub const CONTROLLER_NAMES: &str =
    "`clik` (hand-tuned gains), `gfs` (a genome; without one, the neutral genome) or `neutral`";

impl Controller {
    /// Every controller, in the order the help texts list them.
    pub const ALL: [Self; 3] = [Self::Clik, Self::Gfs, Self::Neutral];

    /// Its name on the command line, in Python and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Clik => "clik",
            Self::Gfs => "gfs",
            Self::Neutral => "neutral",
        }
    }

    /// The controller named `name`, if any.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Whether a genome may be given with it (only `gfs`).
    pub fn takes_genome(self) -> bool {
        self == Self::Gfs
    }

    /// The genome that schedules the gains: `None` for plain CLIK. `given` is the user's
    /// genome; `Err` (the reason, for the front end to prefix with its argument's name) when
    /// one is given to a controller that takes none.
    pub fn genome(self, given: Option<Genome>) -> Result<Option<Genome>, String> {
        match (self, given) {
            (Self::Gfs, Some(g)) => Ok(Some(g)),
            (Self::Gfs | Self::Neutral, None) => Ok(Some(Genome::neutral())),
            (Self::Clik, None) => Ok(None),
            (other, Some(_)) => Err(format!(
                "was given with controller `{}`: a genome only applies to `gfs` (`clik` and `neutral` use the hand-tuned gains)",
                other.name()
            )),
        }
    }

    /// How a report names the controller of a run: `clik (hand-tuned gains)`, `gfs (neutral
    /// genome: the hand-tuned gains)` or `gfs (genome `<source>`)`.
    pub fn describe(self, genome_source: Option<&str>) -> String {
        match (self, genome_source) {
            (Self::Clik, _) => "clik (hand-tuned gains)".to_string(),
            (Self::Gfs, Some(source)) => format!("gfs (genome `{source}`)"),
            (Self::Gfs | Self::Neutral, _) => {
                "gfs (neutral genome: the hand-tuned gains)".to_string()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_rule_for_every_front_end() {
        for c in Controller::ALL {
            assert_eq!(Controller::parse(c.name()), Some(c));
            assert!(CONTROLLER_NAMES.contains(&format!("`{}`", c.name())));
        }
        assert_eq!(Controller::parse("pid"), None);
        let neutral = Genome::neutral();
        assert_eq!(Controller::Clik.genome(None), Ok(None));
        assert_eq!(Controller::Gfs.genome(None), Ok(Some(neutral.clone())));
        assert_eq!(Controller::Neutral.genome(None), Ok(Some(neutral.clone())));
        for c in [Controller::Clik, Controller::Neutral] {
            let e = c.genome(Some(neutral.clone())).unwrap_err();
            assert!(e.contains("only applies to `gfs`"), "{e}");
        }
        assert_eq!(
            Controller::Gfs.describe(Some("best.json")),
            "gfs (genome `best.json`)"
        );
        assert_eq!(
            Controller::Neutral.describe(None),
            Controller::Gfs.describe(None)
        );
    }
}
