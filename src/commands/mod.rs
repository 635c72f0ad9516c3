//! One module per subcommand; each returns the text for stdout.

pub mod bench;
pub mod config;
pub mod evaluate;
pub mod export;
pub mod genome;
pub mod optimizers;
pub mod reproduce;
pub mod scenarios;
pub mod simulate;
pub mod tasks;
pub mod train;
