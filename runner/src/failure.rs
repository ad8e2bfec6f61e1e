//! What the command-line programs report when a command fails: a message and its exit code.

use std::io::Write;
use std::process::ExitCode;

/// An error and the exit code it maps to.
pub struct Failure {
    pub code: u8,
    pub message: String,
}

impl Failure {
    pub fn usage(message: impl Into<String>) -> Self {
        Failure {
            code: 2,
            message: message.into(),
        }
    }
    pub fn runtime(message: impl Into<String>) -> Self {
        Failure {
            code: 1,
            message: message.into(),
        }
    }
}

impl Failure {
    /// The exit code of a command's result, its message (if any) printed first.
    pub fn exit(result: Result<(), Failure>) -> ExitCode {
        match result {
            Ok(()) => ExitCode::SUCCESS,
            Err(f) => {
                // not eprintln!: after SIGHUP the terminal may be gone, and a failed write
                // must not turn the exit code into a panic's
                let _ = writeln!(std::io::stderr(), "error: {}", f.message);
                ExitCode::from(f.code)
            }
        }
    }
}
