use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    #[error("invalid learner parameter {name} = {value}: {why}")]
    InvalidParam {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("unknown policy {0:?}; expected one of {choices}", choices = crate::PolicyKind::names())]
    UnknownPolicy(String),
    #[error(transparent)]
    World(#[from] sim_world::Error),
    #[error("not a kohonav learner state file (no {expected:?} header)")]
    NotAStateFile { expected: &'static str },
    #[error(
        "learner state format version {found} is not supported (this build reads version {supported})"
    )]
    StateVersion { found: u32, supported: u32 },
    #[error("unknown {switch} {value:?}; expected one of {choices}")]
    UnknownSwitchValue {
        switch: &'static str,
        value: String,
        choices: String,
    },
    #[error("cannot read the state file {}: {reason}", path.display())]
    StateRead {
        path: std::path::PathBuf,
        reason: String,
    },
    #[error("{} is not a usable learner state: {reason}", path.display())]
    StateUnusable {
        path: std::path::PathBuf,
        reason: Box<Error>,
    },
    #[error("{} holds a {found} learner, not {expected}", path.display())]
    StateKind {
        path: std::path::PathBuf,
        found: crate::PolicyKind,
        expected: crate::PolicyKind,
    },
    #[error("learner state is corrupt: {0}")]
    CorruptState(String),
    #[error("rules file, line {line}: {message}")]
    RulesFile { line: usize, message: String },
    #[error("invalid rules: {0}")]
    InvalidRules(String),
    #[error("the rules policy needs its rules file: --policy rules:FILE")]
    RulesNeedFile,
}

pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and within `lo..=hi`.
pub(crate) fn check(name: &'static str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::InvalidParam {
            name,
            value,
            why: "must be a finite number",
        });
    }
    if value < lo || value > hi {
        let why = if value < 0.0 && lo >= 0.0 {
            "must not be negative"
        } else {
            "out of range"
        };
        return Err(Error::InvalidParam { name, value, why });
    }
    Ok(())
}
