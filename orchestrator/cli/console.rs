//! Text for a terminal: what `tactile` prints is wrapped to [`WIDTH`] columns.

/// The widest line the console output is made for.
pub const WIDTH: usize = 100;

/// `text` word-wrapped to [`WIDTH`] columns, lines after the first indented by two spaces (a
/// word longer than a line stands on its own).
pub fn paragraph(text: &str) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let indent = if out.is_empty() { 0 } else { 2 };
        if !line.is_empty() && indent + line.len() + 1 + word.len() > WIDTH {
            if !out.is_empty() {
                out.push_str("\n  ");
            }
            out.push_str(&line);
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        if !out.is_empty() {
            out.push_str("\n  ");
        }
        out.push_str(&line);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paragraphs_fit_the_width_and_keep_every_word() {
        let text = "tennis: B2 (fingertips) - B1 (no touch): -0.26 on the score (tail); not significant at this \
            budget: with 1 seed(s) of B2 and 1 of B1 there is no interval over seeds, and the difference cannot be told from seed-to-seed variation (add seeds)";
        let p = paragraph(text);
        assert!(p.lines().all(|l| l.len() <= WIDTH), "{p}");
        assert!(p.lines().count() >= 3 && p.lines().skip(1).all(|l| l.starts_with("  ")), "{p}");
        assert_eq!(p.split_whitespace().collect::<Vec<_>>(), text.split_whitespace().collect::<Vec<_>>());
        assert_eq!(paragraph("short"), "short");
    }
}
