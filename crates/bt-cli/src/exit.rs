//! The exit status every mmbt binary ends with, and how an error is reported.

use std::process::ExitCode;

/// How a command that ran to its end went. Errors (bad usage, unreadable input) are exit 2,
/// reported by [`finish`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// 0: everything was done and found as asked (every tree valid, every line scored, the goal
    /// reached).
    Success,
    /// 1: the command finished, and its result says something failed (a finding, a skipped line,
    /// a goal not reached); what failed is on standard error.
    Failure,
    /// 2: some input was malformed or unreadable (each already reported).
    Error,
}

impl From<Exit> for ExitCode {
    fn from(exit: Exit) -> ExitCode {
        ExitCode::from(match exit {
            Exit::Success => 0,
            Exit::Failure => 1,
            Exit::Error => 2,
        })
    }
}

/// The exit status of a binary called `name`: the command's [`Exit`], or, on an error, the error
/// and its causes on standard error (`NAME: error: …`) and exit 2.
pub fn finish(name: &str, result: anyhow::Result<Exit>) -> ExitCode {
    match result {
        Ok(exit) => exit.into(),
        Err(error) => {
            eprintln!("{name}: error: {error:#}");
            ExitCode::from(2)
        }
    }
}
