//! Plan errors with their place in the file.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

// ---------------------------------------------------------------------------------------------
// Errors.

/// A plan error with its place in the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct PlanError {
    /// The plan file.
    pub file: PathBuf,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column, if known.
    pub column: Option<usize>,
    /// What is wrong and what was expected.
    pub message: String,
    /// The offending line of the file.
    pub snippet: Option<String>,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{}:{l}:{c}: {}", self.file.display(), self.message)?,
            _ => write!(f, "{}: {}", self.file.display(), self.message)?,
        }
        if let (Some(s), Some(l), Some(c)) = (&self.snippet, self.line, self.column) {
            let gutter = l.to_string().len();
            write!(f, "\n{:gutter$} |\n{l} | {s}\n{:gutter$} | {:>c$}", "", "", "^")?;
        }
        Ok(())
    }
}

pub(crate) struct Ctx<'a> {
    pub(crate) file: &'a Path,
    pub(crate) text: &'a str,
}

impl Ctx<'_> {
    pub(crate) fn err(&self, span: Option<Range<usize>>, message: impl Into<String>) -> PlanError {
        let (line, column, snippet) = match span {
            Some(s) => {
                let start = s.start.min(self.text.len());
                let before = &self.text[..start];
                let line = before.matches('\n').count() + 1;
                let line_start = before.rfind('\n').map_or(0, |i| i + 1);
                let column = self.text[line_start..start].chars().count() + 1;
                let snippet = self.text[line_start..].lines().next().unwrap_or("").to_string();
                (Some(line), Some(column), Some(snippet))
            }
            None => (None, None, None),
        };
        PlanError { file: self.file.to_path_buf(), line, column, message: message.into(), snippet }
    }

    pub(crate) fn at<T>(&self, v: &Spanned<T>, message: impl Into<String>) -> PlanError {
        self.err(Some(v.span()), message)
    }
}
