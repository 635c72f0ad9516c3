//! Plain-text formatting of reports: numbers with a sensible precision and two-column tables.

/// `v` with about 6 significant digits: fixed notation for moderate magnitudes, scientific
/// otherwise (e.g. penalties of 10¹⁵).
pub fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor();
    if !(-4.0..6.0).contains(&mag) {
        return format!("{v:.5e}");
    }
    let decimals = (5.0 - mag).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_readable() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(73.012345678), "73.0123");
        assert_eq!(num(0.00721234567), "0.00721235");
        assert_eq!(num(4.0), "4");
        assert_eq!(num(1e15), "1.00000e15");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(123456.7), "123457");
    }
}
