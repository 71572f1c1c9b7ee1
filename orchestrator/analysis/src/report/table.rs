//! A table of formatted cells in the forms a report writes: Markdown, CSV, booktabs LaTeX and
//! the page's sortable HTML.

use super::findings::Table;
use crate::plots::esc;
use std::fmt::Write as _;

impl Table {
    /// As GitHub Markdown.
    pub fn to_markdown(&self) -> String {
        let mut s =
            format!("{}\n\n| {} |\n|{}\n", self.caption, self.header.join(" | "), "---|".repeat(self.header.len()));
        for r in &self.rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        s
    }

    /// As CSV.
    pub fn to_csv(&self) -> String {
        let cell = |c: &String| {
            if c.contains(',') || c.contains('"') { format!("\"{}\"", c.replace('"', "\"\"")) } else { c.clone() }
        };
        let mut s = self.header.iter().map(cell).collect::<Vec<_>>().join(",") + "\n";
        for r in &self.rows {
            s += &(r.iter().map(cell).collect::<Vec<_>>().join(",") + "\n");
        }
        s
    }

    /// As a LaTeX `table` with booktabs rules (`\usepackage{booktabs}`), every cell escaped.
    pub fn to_latex(&self) -> String {
        fn esc(s: &str) -> String {
            let mut out = String::new();
            for c in s.chars() {
                match c {
                    '\\' => out.push_str("\\textbackslash{}"),
                    '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                        out.push('\\');
                        out.push(c);
                    }
                    '~' => out.push_str("\\textasciitilde{}"),
                    '^' => out.push_str("\\textasciicircum{}"),
                    c => out.push(c),
                }
            }
            out
        }
        let cols = "l".to_string() + &"r".repeat(self.header.len().saturating_sub(1));
        let row = |cells: &[String]| cells.iter().map(|c| esc(c)).collect::<Vec<_>>().join(" & ") + " \\\\\n";
        let mut s = format!(
            "\\begin{{table}}[t]\n\\centering\n\\caption{{{}}}\n\\begin{{tabular}}{{{cols}}}\n\\toprule\n",
            esc(&self.caption)
        );
        s += &row(&self.header);
        s += "\\midrule\n";
        for r in &self.rows {
            s += &row(r);
        }
        s += "\\bottomrule\n\\end{tabular}\n\\end{table}\n";
        s
    }

    /// As the page's sortable HTML table.
    pub fn to_html(&self) -> String {
        html_table(&self.caption, &self.header, &self.rows)
    }
}

/// Whether a cell reads as a number (right-aligned, sorted numerically).
fn numeric(cell: &str) -> bool {
    let t = cell.trim_start_matches(['<', '>', ' ', '+', '-', '\u{2212}']);
    t.starts_with(|c: char| c.is_ascii_digit())
        || (t.starts_with('.') && t[1..].starts_with(|c: char| c.is_ascii_digit()))
}

/// A sortable table with its caption.
pub fn html_table(caption: &str, header: &[String], rows: &[Vec<String>]) -> String {
    let mut s = format!(
        "<div class=\"tbl\"><p class=\"cap\">{}</p><div class=\"scroll\"><table class=\"sortable\"><thead><tr>",
        esc(caption)
    );
    for h in header {
        let _ = write!(s, "<th scope=\"col\">{}</th>", esc(h));
    }
    s.push_str("</tr></thead><tbody>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let class = if numeric(c) { " class=\"num\"" } else { "" };
            let _ = write!(s, "<td{class}>{}</td>", esc(c));
        }
        s.push_str("</tr>");
    }
    s + "</tbody></table></div></div>\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_sort_numbers_and_escape_text() {
        let t = html_table(
            "a <caption>",
            &["name".into(), "score".into()],
            &[vec!["B1 & co".into(), "1.50".into()], vec!["B2".into(), "-".into()], vec!["x".into(), "< 0.8x".into()]],
        );
        assert!(
            t.contains("<p class=\"cap\">a &lt;caption&gt;</p>")
                && t.contains("B1 &amp; co")
                && t.contains("class=\"sortable\"")
        );
        assert_eq!(t.matches("class=\"num\"").count(), 2, "{t}");
        assert!(
            numeric("-0.12")
                && numeric("+1.5 [0.2, 3.1]")
                && numeric(".5")
                && !numeric("-")
                && !numeric("B2")
                && !numeric("n/a")
        );
    }

    #[test]
    fn a_table_as_booktabs_latex_escapes_its_cells() {
        let t = Table {
            caption: "Table II: 18.4 % of the min".into(),
            header: vec!["region".into(), "B2_score".into()],
            rows: vec![vec!["THdis & co".into(), "1.00 [0.9, 1.1]".into()]],
        };
        let tex = t.to_latex();
        assert!(
            tex.contains("\\begin{tabular}{lr}")
                && tex.contains("\\toprule")
                && tex.contains("\\midrule")
                && tex.contains("\\bottomrule"),
            "{tex}"
        );
        assert!(
            tex.contains("region & B2\\_score \\\\") && tex.contains("THdis \\& co & 1.00 [0.9, 1.1] \\\\"),
            "{tex}"
        );
        assert!(tex.contains("\\caption{Table II: 18.4 \\% of the min}"), "{tex}");
    }
}
