//! Errors at the top: the message chain on stderr and the exit code it stands for.

use std::fmt;
use std::process::ExitCode;

/// Exit code for bad input (a broken plan, a missing file, a store in use).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code when runs failed or a check did not pass.
pub const EXIT_FAILED: u8 = 1;
/// Exit code after Ctrl-C.
pub const EXIT_INTERRUPTED: u8 = 130;

/// An error the user can fix, carrying its exit code.
#[derive(Debug)]
pub struct Failure {
    /// Exit code.
    pub code: u8,
    /// Message (may span lines).
    pub message: String,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// A bad-input failure.
pub fn bad_input(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Failure { code: EXIT_BAD_INPUT, message: message.into() })
}

/// Print the error chain and pick the exit code.
pub fn report(err: &anyhow::Error) -> ExitCode {
    let code = err.chain().find_map(|e| e.downcast_ref::<Failure>()).map_or(EXIT_FAILED, |f| f.code);
    let mut text = format!("error: {err}");
    for cause in err.chain().skip(1) {
        text.push_str(&format!("\n  caused by: {cause}"));
    }
    eprintln!("{text}");
    ExitCode::from(code)
}
