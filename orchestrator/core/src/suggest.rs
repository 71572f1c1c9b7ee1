//! "Did you mean" suggestions for misspelt names.

/// The candidate closest to `word` (case-insensitive Jaro-Winkler), if it is close enough to help.
pub fn did_you_mean<'a, I>(word: &str, candidates: I) -> Option<&'a str>
where
    I: IntoIterator<Item = &'a str>,
{
    let lower = word.to_ascii_lowercase();
    candidates
        .into_iter()
        .map(|c| (strsim::jaro_winkler(&lower, &c.to_ascii_lowercase()), c))
        .filter(|(score, _)| *score >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}

/// ", did you mean `x`?" or the empty string.
pub fn hint<'a, I>(word: &str, candidates: I) -> String
where
    I: IntoIterator<Item = &'a str>,
{
    match did_you_mean(word, candidates) {
        Some(c) => format!(" (did you mean `{c}`?)"),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_close_names_only() {
        let names = ["FFdis", "MFdis", "THpalm"];
        assert_eq!(did_you_mean("FFdist", names), Some("FFdis"));
        assert_eq!(did_you_mean("thpalm", names), Some("THpalm"));
        assert_eq!(did_you_mean("banana", names), None);
    }
}
