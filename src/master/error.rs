//! What can go wrong in a system's run, by kind.

use crate::importer::ImportError;

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error(transparent)]
    Import(#[from] ImportError),
    #[error("system file: {0}")]
    System(String),
    /// A run asked for is beyond what a run may take (steps, rows): refused before it starts.
    #[error("{0}")]
    TooLarge(String),
    #[error("algebraic loop through {0}")]
    AlgebraicLoop(String),
    /// A component returned fmi2Discard from fmi2DoStep: the run ends there.
    #[error("{0}")]
    Discarded(String),
    /// A run failed part way: where, and why (its rows up to there were delivered).
    #[error("stopped at t = {time_s} s: {cause}")]
    Stopped { time_s: f64, cause: Box<MasterError> },
    /// The rows could not be written where they go.
    #[error("cannot write the rows: {0}")]
    Rows(String),
    /// The user asked the run to stop (Ctrl-C, SIGTERM).
    #[error("interrupted at t = {0} s")]
    Interrupted(f64),
}

pub type Result<T> = std::result::Result<T, MasterError>;
