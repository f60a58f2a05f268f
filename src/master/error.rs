//! What can go wrong in a system's run, by kind.

use crate::importer::ImportError;

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error(transparent)]
    Import(#[from] ImportError),
    /// The system file (TOML, .ssd, .ssp) is malformed or names files it may not.
    #[error("system file: {0}")]
    SystemFile(String),
    /// A `component.variable` names no component or variable, or one that cannot be used so.
    #[error("system file: {0}")]
    Port(String),
    /// A connection joins variables that cannot be joined, or an input twice.
    #[error("system file: {0}")]
    Connection(String),
    /// A start value does not fit its variable.
    #[error("system file: {0}")]
    StartValue(String),
    /// An argument of the run (step, stop time) is out of its range, or the run cannot be made
    /// with the FMUs as they are (a shorter last step to an FMU of fixed steps).
    #[error("{0}")]
    Argument(String),
    /// A file of inputs (run-fmu's CSV) cannot be read as one.
    #[error("{0}")]
    InputFile(String),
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

impl MasterError {
    /// Whether the error lies in what the user gave (files, names, values, arguments), not in
    /// an FMU or the machine: the CLI exits with 2, Python raises ValueError.
    pub fn is_users_input(&self) -> bool {
        matches!(
            self,
            MasterError::SystemFile(_)
                | MasterError::Port(_)
                | MasterError::Connection(_)
                | MasterError::StartValue(_)
                | MasterError::Argument(_)
                | MasterError::InputFile(_)
                | MasterError::TooLarge(_)
        )
    }

    /// The same error with its message prefixed by the file it is in (input errors only).
    pub fn in_file(self, path: &std::path::Path) -> MasterError {
        let prefix = |message: String| format!("{}: {message}", path.display());
        match self {
            MasterError::SystemFile(m) => MasterError::SystemFile(prefix(m)),
            MasterError::Port(m) => MasterError::Port(prefix(m)),
            MasterError::Connection(m) => MasterError::Connection(prefix(m)),
            MasterError::StartValue(m) => MasterError::StartValue(prefix(m)),
            other => other,
        }
    }
}
