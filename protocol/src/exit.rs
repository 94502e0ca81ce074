//! How every kohonav binary ends on an error, written once for the nodes, the tools and the
//! offline CLI (this is the lowest crate they all share, and it is DDS-free):
//!
//! * one line on stderr, `error: what failed: why: why ...` (the error and its `source()`
//!   chain), the shape of clap's own `error: ...`;
//! * exit status 1 for an error the binary reports after parsing its command line (a value
//!   out of range, a missing file, a failure at run time), 2 for a command line that does
//!   not parse (clap's status for its own usage errors).
//!
//! The line is never the error's `Debug`: that is what `fn main() -> anyhow::Result<()>`
//! prints, and an `anyhow::Error`'s `Debug` adds a stack backtrace whenever RUST_BACKTRACE or
//! RUST_LIB_BACKTRACE is set. A user's mistake is not a bug; a panic still prints its trace.

use std::error::Error;
use std::fmt::Write as _;
use std::process::ExitCode;

/// `error: msg: cause: cause`: `e` and its sources, on one line. A source whose error's own
/// message already ends with it (thiserror's `#[error("{what}: {source}")]`) is not repeated.
pub fn message(e: &(dyn Error + 'static)) -> String {
    let mut line = format!("error: {e}");
    let mut shown = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !shown.ends_with(&text) {
            let _ = write!(line, ": {text}");
        }
        shown = text;
        cause = c.source();
    }
    line
}

/// Prints the [`message`] of `e` (an `anyhow::Error`, any `std::error::Error`) on stderr and
/// gives exit status 1.
pub fn failed(e: impl Into<Box<dyn Error>>) -> ExitCode {
    eprintln!("{}", message(&*e.into()));
    ExitCode::FAILURE
}

/// Prints the [`message`] of `e` and gives exit status 2: for a command line the binary parses
/// itself and cannot (clap exits with 2 on the ones it parses).
pub fn bad_arguments(e: impl Into<Box<dyn Error>>) -> ExitCode {
    eprintln!("{}", message(&*e.into()));
    ExitCode::from(2)
}

/// The end of a `main`: status 0 for `Ok`, else [`failed`].
pub fn status(result: Result<(), impl Into<Box<dyn Error>>>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => failed(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Layer(&'static str, Option<Box<Layer>>);

    impl std::fmt::Display for Layer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(self.0)
        }
    }

    impl Error for Layer {
        fn source(&self) -> Option<&(dyn Error + 'static)> {
            self.1.as_deref().map(|l| l as &(dyn Error + 'static))
        }
    }

    #[test]
    fn the_chain_is_one_line() {
        let e = Layer(
            "--state",
            Some(Box::new(Layer(
                "reading /nope",
                Some(Box::new(Layer("No such file or directory", None))),
            ))),
        );
        assert_eq!(
            message(&e),
            "error: --state: reading /nope: No such file or directory"
        );
        assert_eq!(message(&Layer("alone", None)), "error: alone");
        let quoted = Layer(
            "--summary",
            Some(Box::new(Layer(
                "the directory of /x/y: no such directory",
                Some(Box::new(Layer("no such directory", None))),
            ))),
        );
        assert_eq!(
            message(&quoted),
            "error: --summary: the directory of /x/y: no such directory"
        );
    }
}
