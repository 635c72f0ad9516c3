//! One module per subcommand; each returns the text for stdout.

pub mod config;
pub mod export;
pub mod genome;
pub mod scenarios;
pub mod simulate;
