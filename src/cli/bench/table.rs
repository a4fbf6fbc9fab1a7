//! The benchmark's text tables: each column's header, width and alignment
//! given once, so that a header and its rows cannot drift apart.

/// One column: its header, width, and whether it is left-aligned (labels)
/// or right-aligned (numbers). A column named `|` is a separator.
#[derive(Clone, Copy)]
pub struct Col {
    name: &'static str,
    width: usize,
    left: bool,
}

/// A right-aligned column (numbers).
pub const fn num(name: &'static str, width: usize) -> Col {
    Col {
        name,
        width,
        left: false,
    }
}

/// A left-aligned column (labels).
pub const fn label(name: &'static str, width: usize) -> Col {
    Col {
        name,
        width,
        left: true,
    }
}

/// A separator between groups of columns.
pub const SEP: Col = Col {
    name: "|",
    width: 1,
    left: true,
};

/// A table of `cols`, printed to stdout.
pub struct Table {
    cols: Vec<Col>,
}

impl Table {
    /// Prints the header line.
    pub fn new(cols: &[Col]) -> Table {
        let t = Table {
            cols: cols.to_vec(),
        };
        t.print(&cols.iter().map(|c| c.name.to_string()).collect::<Vec<_>>());
        t
    }

    /// Prints one row: a cell per column that is not a separator.
    pub fn row(&self, cells: &[String]) {
        let mut it = cells.iter();
        let full: Vec<String> = self
            .cols
            .iter()
            .map(|c| {
                if c.name == SEP.name {
                    SEP.name.to_string()
                } else {
                    it.next().cloned().unwrap_or_default()
                }
            })
            .collect();
        self.print(&full);
    }

    fn print(&self, cells: &[String]) {
        let line: Vec<String> = self
            .cols
            .iter()
            .zip(cells)
            .map(|(c, s)| {
                if c.left {
                    format!("{s:<w$}", w = c.width)
                } else {
                    format!("{s:>w$}", w = c.width)
                }
            })
            .collect();
        println!("{}", line.join(" ").trim_end());
    }
}

/// `v` with `d` decimals.
pub fn f(v: f64, d: usize) -> String {
    format!("{v:.d$}")
}

/// A share as a percentage with `d` decimals and a `%`.
pub fn pct(share: f64, d: usize) -> String {
    format!("{:.d$}%", 100.0 * share)
}

/// A ratio with two decimals and an `x`.
pub fn times(v: f64) -> String {
    format!("{v:.2}x")
}

/// An optional value with `d` decimals (empty if `None`).
pub fn opt(v: Option<f64>, d: usize) -> String {
    v.map(|v| f(v, d)).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The formatting helpers' output, which the tables align.
    #[test]
    fn cells_format_as_the_tables_print_them() {
        assert_eq!(f(1.2345, 2), "1.23");
        assert_eq!(pct(0.99991, 3), "99.991%");
        assert_eq!(times(1.5), "1.50x");
        assert_eq!(opt(None, 1), "");
        assert_eq!(opt(Some(2.0), 1), "2.0");
    }
}
