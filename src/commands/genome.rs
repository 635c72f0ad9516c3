//! `gfsclik genome`: genomes as labelled JSON (template, seeded random, decoded normalized).

use crate::cli::GenomeArgs;
use anyhow::{bail, Context, Result};
use gfsclik_env::genome::{Genome, GENOME_LEN};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Runs the command and returns what goes to stdout.
pub fn run(args: &GenomeArgs) -> Result<String> {
    let genome = if let Some(seed) = args.random {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<f64> = (0..GENOME_LEN).map(|_| rng.gen_range(-1.0..=1.0)).collect();
        Genome::from_normalized(&x)?
    } else if let Some(path) = &args.normalized {
        let text = gfsclik_study::files::read_capped(
            path,
            "normalized genome",
            gfsclik_study::files::MAX_DOCUMENT_BYTES,
        )?;
        let values: Vec<f64> = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => bail!(
                "`{}` is not a JSON array of numbers: {e}; expected [x1, …, x{GENOME_LEN}] in [-1, 1]",
                path.display()
            ),
        };
        Genome::from_normalized(&values).with_context(|| format!("in `{}`", path.display()))?
    } else {
        Genome::neutral()
    };
    let mut text = genome.to_json();
    text.push('\n');
    Ok(text)
}
