//! Importing FMI 2.0 and FMI 3.0 Co-Simulation FMUs like any importer: unzip into a private
//! temporary directory (`archive`: every entry checked first), read modelDescription.xml with
//! the modelDescription crate (FMI 3.0's seen through `view` as the FMI 2.0 schema's types,
//! with each variable's FMI 3.0 type beside), `dlopen` the binary through libc and resolve its
//! functions (`library`), and wrap an instance in a safe API of either version (`instance`).

mod archive;
mod instance;
mod library;
mod view;

use std::collections::HashMap;

use std::ffi::c_int;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use fmi2::STATUS_NAMES;
use model_description::{Causality, ModelDescription, ScalarVariable};

use archive::Archive;
pub use instance::{Instance, StepStatus};
use library::{Api, Library};
pub use view::Type3;

/// Variables an FMI 3.0 view leaves out: name and why.
type Unusable = Vec<(String, &'static str)>;

/// A modelDescription.xml as read: the importer's view, and for FMI 3.0 each variable's
/// type by value reference and the variables left out of the view.
pub(crate) struct Described {
    pub description: ModelDescription,
    pub fmi3: Option<(HashMap<u32, Type3>, Unusable)>,
}

/// Everything that can go wrong, naming the FMU file, what kind of thing went wrong (for a
/// caller to act on) and the cause (for a person to read).
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ImportError {
    pub path: PathBuf,
    pub kind: ImportErrorKind,
    pub message: String,
}

/// What went wrong on import.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImportErrorKind {
    /// The file or the unpacked folder could not be read or written (the machine's side).
    Io,
    /// The archive is no FMU: not a zip, an entry outside its folder, a link, too large.
    Archive,
    /// modelDescription.xml is missing, not UTF-8, malformed or inconsistent.
    ModelDescription,
    /// A valid FMU this importer does not run: another FMI version, no Co-Simulation, an
    /// execution tool.
    Unsupported,
    /// The binary is missing, does not load, lacks an FMI function or reports another version.
    Binary,
    /// An FMI function returned an error status (the FMU's side).
    FmuCall,
    /// A value asked or given does not fit the variable (type, range, a NUL in a string).
    Value,
}

pub type Result<T> = std::result::Result<T, ImportError>;

fn fail<T>(path: &Path, kind: ImportErrorKind, message: impl Into<String>) -> Result<T> {
    Err(ImportError { path: path.to_path_buf(), kind, message: message.into() })
}

/// The modelDescription.xml of an .fmu, read from the archive (checked as for loading)
/// without unpacking or loading anything.
pub fn read_model_description(path: &Path) -> Result<ModelDescription> {
    Ok(Archive::open(path)?.model_description()?.description)
}

/// Unpacks an archive (an .ssp) into `into`, with the checks FMUs get: nothing outside the
/// folder, no links, size limits.
pub fn unpack_archive(path: &Path, into: &Path) -> Result<()> {
    Archive::open(path)?.unpack(into)
}

/// An FMU unpacked and loaded; instances keep it alive.
pub struct Fmu {
    pub path: PathBuf,
    /// For an FMI 3.0 FMU, its view (see `view`): `fmi_version` tells which.
    pub description: ModelDescription,
    /// FMI 3.0: each usable variable's type by value reference (empty for FMI 2.0).
    types3: HashMap<u32, Type3>,
    /// FMI 3.0: whether any Real is a Float32 (the Float64 calls then go one by one).
    has_float32: bool,
    /// FMI 3.0: variables the importer cannot use, and why.
    unusable: Unusable,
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
        let Described { description, fmi3 } = archive.model_description()?;
        if fmi3.is_none() && description.fmi_version != "2.0" {
            return fail(
                path,
                ImportErrorKind::Unsupported,
                format!("fmiVersion {} is neither 2.0 nor 3.x", crate::ssp::clip(&description.fmi_version)),
            );
        }
        let Some(cs) = &description.co_simulation else {
            return fail(path, ImportErrorKind::Unsupported, "the FMU does not support Co-Simulation");
        };
        if cs.needs_execution_tool == Some(true) {
            return fail(
                path,
                ImportErrorKind::Unsupported,
                "the FMU needs its execution tool (needsExecutionTool), which this importer cannot start",
            );
        }
        let identifier = &cs.model_identifier;
        if identifier.is_empty() || identifier.contains(['/', '\\']) || identifier.contains("..") {
            return fail(path, ImportErrorKind::ModelDescription, format!("modelIdentifier `{identifier}` is not a plain file name"));
        }
        // The platform folder each standard names for 64-bit Linux.
        let platform = if fmi3.is_some() { "binaries/x86_64-linux" } else { "binaries/linux64" };
        let relative = Path::new(platform).join(format!("{identifier}.so"));
        if archive.find(&relative).is_none() {
            return fail(path, ImportErrorKind::Binary, format!("no binary {}", relative.display()));
        }
        let directory = tempfile::Builder::new()
            .prefix(&crate::scratch::prefix("derating-fmu"))
            .tempdir()
            .or_else(|e| fail(path, ImportErrorKind::Io, format!("cannot create a temporary directory: {e}")))?;
        archive.unpack(directory.path())?;
        let library = Library::open(path, &directory.path().join(&relative), &relative, fmi3.is_some())?;
        let (types3, unusable) = fmi3.unwrap_or_default();
        let has_float32 = types3.values().any(|t| *t == Type3::Float32);
        Ok(Arc::new(Fmu { path: path.to_path_buf(), description, types3, has_float32, unusable, library, directory }))
    }

    /// The FMI version's major number: 2 or 3.
    pub fn fmi_major(&self) -> u8 {
        match self.library.api {
            Api::V2(_) => 2,
            Api::V3(_) => 3,
        }
    }

    /// FMI 3.0: a variable's type by value reference.
    pub fn type3(&self, vr: u32) -> Option<Type3> {
        self.types3.get(&vr).copied()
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

    fn api(&self) -> &Api {
        &self.library.api
    }

    pub fn function_names() -> &'static [&'static str] {
        library::Functions::NAMES
    }

    /// FMI 3.0's resourcePath: the unpacked resources/ folder as a native path, with the
    /// trailing separator the standard asks for.
    pub fn resources_path(&self) -> String {
        format!("{}/", self.directory.path().join("resources").display())
    }

    /// FMI 2.0's fmuResourceLocation: the unpacked resources/ folder as a `file:` URI.
    pub fn resources_uri(&self) -> String {
        let dir = self.directory.path().join("resources");
        // The folder is an absolute path of our own making (a temporary directory).
        url::Url::from_directory_path(&dir).map(String::from).unwrap_or_else(|()| format!("file://{}/", dir.display()))
    }

    pub fn variable(&self, name: &str) -> Result<&ScalarVariable> {
        self.description.variable(name).ok_or_else(|| {
            let message = match self.unusable.iter().find(|(n, _)| n == name) {
                Some((_, why)) => format!("`{}` is {why}", crate::ssp::clip(name)),
                None => format!("no variable `{}`", crate::ssp::clip(name)),
            };
            ImportError { path: self.path.clone(), kind: ImportErrorKind::Value, message }
        })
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

/// `fmi2OK`, `fmi2Discard`, ...: a status as the FMI 2.0 standard names it.
pub fn status_name(status: c_int) -> String {
    status_name_of(2, status)
}

/// `fmi2OK` or `fmi3OK`, ...: a status as the standard of FMI version `major` names it.
pub fn status_name_of(major: u8, status: c_int) -> String {
    let names: &[&str] = if major == 3 { &fmi3::STATUS_NAMES } else { &STATUS_NAMES };
    match names.get(status as usize) {
        Some(name) => format!("fmi{major}{name}"),
        None => format!("an unknown status ({status})"),
    }
}
