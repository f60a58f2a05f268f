//! Importing FMI 2.0 Co-Simulation FMUs like any importer: unzip into a private temporary
//! directory (`archive`: every entry checked first), read modelDescription.xml with the
//! modelDescription crate, `dlopen` the binary through libc and resolve all 34 functions
//! (`library`), and wrap an instance in a safe API (`instance`).

mod archive;
mod instance;
mod library;

use std::ffi::c_int;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use fmi2::STATUS_NAMES;
use model_description::{Causality, ModelDescription, ScalarVariable};

use archive::Archive;
pub use instance::{Instance, StepStatus};
use library::Library;

/// Everything that can go wrong, naming the FMU file and the cause.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ImportError {
    pub path: PathBuf,
    pub message: String,
}

pub type Result<T> = std::result::Result<T, ImportError>;

fn fail<T>(path: &Path, message: impl Into<String>) -> Result<T> {
    Err(ImportError { path: path.to_path_buf(), message: message.into() })
}

/// The modelDescription.xml of an .fmu, read from the archive (checked as for loading)
/// without unpacking or loading anything.
pub fn read_model_description(path: &Path) -> Result<ModelDescription> {
    Archive::open(path)?.model_description()
}

/// Unpacks an archive (an .ssp) into `into`, with the checks FMUs get: nothing outside the
/// folder, no links, size limits.
pub fn unpack_archive(path: &Path, into: &Path) -> Result<()> {
    Archive::open(path)?.unpack(into)
}

/// An FMU unpacked and loaded; instances keep it alive.
pub struct Fmu {
    pub path: PathBuf,
    pub description: ModelDescription,
    // Dropped in this order: the library is closed before its folder is removed.
    library: Library,
    directory: tempfile::TempDir,
}

/// What all FMUs of one system may unpack to together \[bytes\]: a small .ssp naming one
/// large FMU in many components once wrote 6 GB to the temporary folder.
pub const MAX_SYSTEM_UNPACKED_BYTES: u64 = 2 * archive::MAX_UNPACKED_BYTES;

impl Fmu {
    /// What the FMU at `path` unpacks to, from its archive's headers, without unpacking it.
    pub fn unpacked_size(path: &Path) -> Result<u64> {
        Ok(Archive::open(path)?.unpacked_bytes())
    }

    /// Unpacks the FMU into a temporary folder of its own and loads its binary. Every FMU
    /// loaded is a library of its own (one `dlopen` of its own copy), also the same archive
    /// twice.
    pub fn load(path: &Path) -> Result<Arc<Fmu>> {
        let mut archive = Archive::open(path)?;
        let description = archive.model_description()?;
        if description.fmi_version != "2.0" {
            return fail(path, format!("fmiVersion {} is not 2.0", description.fmi_version));
        }
        let Some(cs) = &description.co_simulation else { return fail(path, "the FMU does not support Co-Simulation") };
        if cs.needs_execution_tool == Some(true) {
            return fail(path, "the FMU needs its execution tool (needsExecutionTool), which this importer cannot start");
        }
        let identifier = &cs.model_identifier;
        if identifier.is_empty() || identifier.contains(['/', '\\']) || identifier.contains("..") {
            return fail(path, format!("modelIdentifier `{identifier}` is not a plain file name"));
        }
        let relative = Path::new("binaries/linux64").join(format!("{identifier}.so"));
        if archive.find(&relative).is_none() {
            return fail(path, format!("no binary {}", relative.display()));
        }
        let directory = tempfile::Builder::new()
            .prefix(&crate::scratch::prefix("derating-fmu"))
            .tempdir()
            .or_else(|e| fail(path, format!("cannot create a temporary directory: {e}")))?;
        archive.unpack(directory.path())?;
        let library = Library::open(path, &directory.path().join(&relative), identifier)?;
        Ok(Arc::new(Fmu { path: path.to_path_buf(), description, library, directory }))
    }

    /// Whether the FMU takes only steps of one size: canHandleVariableCommunicationStepSize
    /// is false, or not given (its default in FMI 2.0).
    pub fn fixed_step_only(&self) -> bool {
        self.description.co_simulation.as_ref().and_then(|c| c.can_handle_variable_communication_step_size) != Some(true)
    }

    /// Whether the FMU declares canBeInstantiatedOnlyOncePerProcess.
    pub fn once_per_process(&self) -> bool {
        self.description.co_simulation.as_ref().and_then(|c| c.can_be_instantiated_only_once_per_process) == Some(true)
    }

    fn functions(&self) -> &library::Functions {
        &self.library.functions
    }

    pub fn function_names() -> &'static [&'static str] {
        library::Functions::NAMES
    }

    pub fn resources_uri(&self) -> String {
        let dir = self.directory.path().join("resources");
        let mut uri = String::from("file://");
        for byte in dir.as_os_str().as_encoded_bytes() {
            match byte {
                b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => uri.push(*byte as char),
                other => uri.push_str(&format!("%{other:02X}")),
            }
        }
        uri.push('/');
        uri
    }

    pub fn variable(&self, name: &str) -> Result<&ScalarVariable> {
        self.description
            .variable(name)
            .ok_or_else(|| ImportError { path: self.path.clone(), message: format!("no variable `{}`", crate::ssp::clip(name)) })
    }

    pub fn outputs(&self) -> impl Iterator<Item = &ScalarVariable> {
        self.description.model_variables.variables.iter().filter(|v| v.causality() == Causality::Output)
    }
}

/// Where FMU log messages go.
#[derive(Clone)]
pub enum LogTarget {
    Stderr,
    File(Arc<Mutex<std::fs::File>>),
    /// Collected in memory (tests).
    Memory(Arc<Mutex<Vec<String>>>),
}

/// `fmi2OK`, `fmi2Discard`, ...: a status as the standard names it.
pub fn status_name(status: c_int) -> String {
    match STATUS_NAMES.get(status as usize) {
        Some(name) => format!("fmi2{name}"),
        None => format!("an unknown status ({status})"),
    }
}
