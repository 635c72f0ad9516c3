//! Plain-text formatting of reports: numbers with a sensible precision (the study crate's
//! [`num`]) and two-column tables.

pub use gfsclik_study::text::num;

/// A two-column table: label, value.
#[derive(Debug, Default)]
pub struct Table {
    rows: Vec<(String, String)>,
}

impl Table {
    /// Adds a row.
    pub fn row(&mut self, label: &str, value: &str) {
        self.rows.push((label.to_string(), value.to_string()));
    }

    /// The table with the labels padded to one width, one row per line.
    pub fn render(&self) -> String {
        let width = self
            .rows
            .iter()
            .map(|(l, _)| l.chars().count())
            .max()
            .unwrap_or(0);
        let mut out = String::new();
        for (label, value) in &self.rows {
            let pad = width - label.chars().count();
            out.push_str(label);
            out.push_str(&" ".repeat(pad + 2));
            out.push_str(value);
            out.push('\n');
        }
        out
    }
}
