//! Importing FMI 2.0 Co-Simulation FMUs like any importer: unzip into a private temporary
//! directory, read modelDescription.xml with the modelDescription crate, `dlopen` the binary
//! through libc and resolve all 34 functions, and wrap an instance in a safe API.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use fmi2::{CallbackFunctions, Component, FmuState as FmuStatePtr, Status};
use fmi2::{
    DISCARD as FMI2_DISCARD, FATAL as FMI2_FATAL, LAST_SUCCESSFUL_TIME as FMI2_LAST_SUCCESSFUL_TIME, STATUS_NAMES,
    TERMINATED as FMI2_TERMINATED,
};
use model_description::{Causality, ModelDescription, ScalarVariable, VariableKind};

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

/// Refuses archives that would unpack to more than this (zip bombs).
const MAX_UNPACKED_BYTES: u64 = 2 << 30;
const MAX_ENTRIES: usize = 100_000;

/// An opened .fmu whose every entry was checked before anything is read or written: none
/// would escape the unpack folder (absolute paths, `..`, symbolic links) and together they
/// stay under the size limit.
struct Archive<'a> {
    path: &'a Path,
    zip: zip::ZipArchive<std::fs::File>,
    /// (index, path inside the FMU, is a folder) of every entry.
    entries: Vec<(usize, PathBuf, bool)>,
}

impl<'a> Archive<'a> {
    fn open(path: &'a Path) -> Result<Self> {
        let file = std::fs::File::open(path).or_else(|e| fail(path, format!("cannot open: {e}")))?;
        let mut zip = zip::ZipArchive::new(file).or_else(|e| fail(path, format!("not a zip archive: {e}")))?;
        if zip.len() > MAX_ENTRIES {
            return fail(path, format!("{} entries is more than an FMU needs", zip.len()));
        }
        let mut total = 0u64;
        let mut entries = Vec::with_capacity(zip.len());
        for i in 0..zip.len() {
            let entry = zip.by_index_raw(i).or_else(|e| fail(path, format!("entry {i}: {e}")))?;
            let Some(relative) = entry.enclosed_name() else {
                return fail(path, format!("entry `{}` would be written outside the FMU's directory", entry.name()));
            };
            if entry.is_symlink() {
                return fail(path, format!("entry `{}` is a symbolic link", entry.name()));
            }
            total = total.saturating_add(entry.size());
            if total > MAX_UNPACKED_BYTES {
                return fail(path, "unpacks to more than 2 GiB");
            }
            entries.push((i, relative, entry.is_dir()));
        }
        Ok(Self { path, zip, entries })
    }

    /// The index of the file entry at `relative`.
    fn find(&self, relative: &Path) -> Option<usize> {
        self.entries.iter().find(|(_, r, is_dir)| !is_dir && r == relative).map(|&(i, _, _)| i)
    }

    /// Streams entry `i` into `out`, at most its declared size (+1 to notice a lie), so a
    /// forged header cannot flood the disk or the memory.
    fn copy(&mut self, i: usize, out: &mut impl Write) -> Result<()> {
        let mut entry = self.zip.by_index(i).or_else(|e| fail(self.path, format!("entry {i}: {e}")))?;
        let declared = entry.size();
        let name = entry.name().to_string();
        let copied = std::io::copy(&mut (&mut entry).take(declared + 1), out).or_else(|e| fail(self.path, format!("{name}: {e}")))?;
        if copied > declared {
            return fail(self.path, format!("entry `{name}` is larger than its header says"));
        }
        Ok(())
    }

    fn read(&mut self, i: usize) -> Result<Vec<u8>> {
        let declared = self.zip.by_index_raw(i).map_or(0, |e| e.size());
        let mut bytes = Vec::with_capacity(declared.min(MAX_UNPACKED_BYTES) as usize);
        self.copy(i, &mut bytes)?;
        Ok(bytes)
    }

    /// Whether entry `i` holds exactly `bytes`, compared as it streams (its CRC checked
    /// too): no copy of it is made.
    fn holds(&mut self, i: usize, bytes: &[u8]) -> Result<bool> {
        let mut entry = self.zip.by_index(i).or_else(|e| fail(self.path, format!("entry {i}: {e}")))?;
        if entry.size() != bytes.len() as u64 {
            return Ok(false);
        }
        let mut chunk = [0u8; 1 << 16];
        let mut at = 0;
        loop {
            let n = entry.read(&mut chunk).or_else(|e| fail(self.path, format!("{}: {e}", entry.name())))?;
            if n == 0 {
                return Ok(at == bytes.len());
            }
            if bytes.get(at..at + n) != Some(&chunk[..n]) {
                return Ok(false);
            }
            at += n;
        }
    }

    /// Its modelDescription.xml, read and checked.
    fn model_description(&mut self) -> Result<ModelDescription> {
        let path = self.path;
        let Some(i) = self.find(Path::new("modelDescription.xml")) else { return fail(path, "no modelDescription.xml") };
        let xml = String::from_utf8(self.read(i)?).or_else(|_| fail(path, "modelDescription.xml is not UTF-8"))?;
        ModelDescription::from_xml(&xml).or_else(|e| fail(path, e.to_string()))
    }

    /// Writes every entry but `except` below `into`.
    fn unpack(&mut self, into: &Path, except: Option<usize>) -> Result<()> {
        for (i, relative, is_dir) in std::mem::take(&mut self.entries) {
            let target = into.join(&relative);
            let folder = if is_dir { Some(target.as_path()) } else { target.parent() };
            if let Some(folder) = folder {
                std::fs::create_dir_all(folder).or_else(|e| fail(self.path, format!("{}: {e}", folder.display())))?;
            }
            if is_dir || except == Some(i) {
                continue;
            }
            let mut out = std::fs::File::create(&target).or_else(|e| fail(self.path, format!("{}: {e}", target.display())))?;
            self.copy(i, &mut out)?;
            out.flush().or_else(|e| fail(self.path, format!("{}: {e}", target.display())))?;
        }
        Ok(())
    }
}

extern "C" {
    /// src/fmi2_logger.c: formats the printf-style message and calls `derating_log_text`.
    fn derating_fmi2_logger(env: *mut c_void, instance: *const c_char, status: c_int, category: *const c_char, message: *const c_char, ...);
}

macro_rules! fmi_functions {
    ($($field:ident = $name:literal : $ty:ty,)*) => {
        /// All 34 functions of the FMI 2.0 Co-Simulation API, resolved from the binary: all
        /// are required to load, not all are called (hence the allowance).
        #[allow(dead_code)]
        struct Functions { $($field: $ty,)* }

        impl Functions {
            const NAMES: &'static [&'static str] = &[$($name,)*];

            /// # Safety
            /// `handle` must be a live dlopen handle.
            unsafe fn resolve(handle: *mut c_void, path: &Path) -> Result<Self> {
                Ok(Self { $($field: {
                    // SAFETY: `handle` is a live dlopen handle (the caller's contract) and the name a
                    // NUL-terminated literal.
                    let symbol = unsafe { libc::dlsym(handle, concat!($name, "\0").as_ptr() as *const c_char) };
                    if symbol.is_null() {
                        return fail(path, format!("the binary does not export {}", $name));
                    }
                    // SAFETY: the symbol is the FMI function of this name, whose C type is $ty.
                    unsafe { std::mem::transmute::<*mut c_void, $ty>(symbol) }
                },)* })
            }
        }
    };
}

fmi_functions! {
    get_types_platform = "fmi2GetTypesPlatform": unsafe extern "C" fn() -> *const c_char,
    get_version = "fmi2GetVersion": unsafe extern "C" fn() -> *const c_char,
    set_debug_logging = "fmi2SetDebugLogging": unsafe extern "C" fn(Component, c_int, usize, *const *const c_char) -> Status,
    instantiate = "fmi2Instantiate": unsafe extern "C" fn(*const c_char, c_int, *const c_char, *const c_char, *const CallbackFunctions, c_int, c_int) -> Component,
    free_instance = "fmi2FreeInstance": unsafe extern "C" fn(Component),
    setup_experiment = "fmi2SetupExperiment": unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status,
    enter_initialization_mode = "fmi2EnterInitializationMode": unsafe extern "C" fn(Component) -> Status,
    exit_initialization_mode = "fmi2ExitInitializationMode": unsafe extern "C" fn(Component) -> Status,
    terminate = "fmi2Terminate": unsafe extern "C" fn(Component) -> Status,
    reset = "fmi2Reset": unsafe extern "C" fn(Component) -> Status,
    get_real = "fmi2GetReal": unsafe extern "C" fn(Component, *const c_uint, usize, *mut f64) -> Status,
    get_integer = "fmi2GetInteger": unsafe extern "C" fn(Component, *const c_uint, usize, *mut c_int) -> Status,
    get_boolean = "fmi2GetBoolean": unsafe extern "C" fn(Component, *const c_uint, usize, *mut c_int) -> Status,
    get_string = "fmi2GetString": unsafe extern "C" fn(Component, *const c_uint, usize, *mut *const c_char) -> Status,
    set_real = "fmi2SetReal": unsafe extern "C" fn(Component, *const c_uint, usize, *const f64) -> Status,
    set_integer = "fmi2SetInteger": unsafe extern "C" fn(Component, *const c_uint, usize, *const c_int) -> Status,
    set_boolean = "fmi2SetBoolean": unsafe extern "C" fn(Component, *const c_uint, usize, *const c_int) -> Status,
    set_string = "fmi2SetString": unsafe extern "C" fn(Component, *const c_uint, usize, *const *const c_char) -> Status,
    get_fmu_state = "fmi2GetFMUstate": unsafe extern "C" fn(Component, *mut FmuStatePtr) -> Status,
    set_fmu_state = "fmi2SetFMUstate": unsafe extern "C" fn(Component, FmuStatePtr) -> Status,
    free_fmu_state = "fmi2FreeFMUstate": unsafe extern "C" fn(Component, *mut FmuStatePtr) -> Status,
    serialized_fmu_state_size = "fmi2SerializedFMUstateSize": unsafe extern "C" fn(Component, FmuStatePtr, *mut usize) -> Status,
    serialize_fmu_state = "fmi2SerializeFMUstate": unsafe extern "C" fn(Component, FmuStatePtr, *mut c_char, usize) -> Status,
    deserialize_fmu_state = "fmi2DeSerializeFMUstate": unsafe extern "C" fn(Component, *const c_char, usize, *mut FmuStatePtr) -> Status,
    get_directional_derivative = "fmi2GetDirectionalDerivative": unsafe extern "C" fn(Component, *const c_uint, usize, *const c_uint, usize, *const f64, *mut f64) -> Status,
    set_real_input_derivatives = "fmi2SetRealInputDerivatives": unsafe extern "C" fn(Component, *const c_uint, usize, *const c_int, *const f64) -> Status,
    get_real_output_derivatives = "fmi2GetRealOutputDerivatives": unsafe extern "C" fn(Component, *const c_uint, usize, *const c_int, *mut f64) -> Status,
    do_step = "fmi2DoStep": unsafe extern "C" fn(Component, f64, f64, c_int) -> Status,
    cancel_step = "fmi2CancelStep": unsafe extern "C" fn(Component) -> Status,
    get_status = "fmi2GetStatus": unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    get_real_status = "fmi2GetRealStatus": unsafe extern "C" fn(Component, c_int, *mut f64) -> Status,
    get_integer_status = "fmi2GetIntegerStatus": unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    get_boolean_status = "fmi2GetBooleanStatus": unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    get_string_status = "fmi2GetStringStatus": unsafe extern "C" fn(Component, c_int, *mut *const c_char) -> Status,
}

/// A loaded binary: the dlopen handle and its 34 functions, closed when the last FMU that
/// uses it is dropped. It keeps the folder its file was unpacked into, and the file's bytes,
/// against which another FMU's binary is compared in memory.
struct Library {
    handle: *mut c_void,
    functions: Functions,
    bytes: Vec<u8>,
    _directory: Arc<tempfile::TempDir>,
}

// SAFETY: the library handle and function pointers are immutable after loading; FMI
// functions themselves are called through `Instance`, one thread at a time per instance.
unsafe impl Send for Library {}
// SAFETY: as for Send above: after loading, the handle and the function pointers are only read.
unsafe impl Sync for Library {}

impl Drop for Library {
    fn drop(&mut self) {
        // SAFETY: every instance holds an Arc<Fmu> holding this, so none is alive when this runs.
        unsafe { libc::dlclose(self.handle) };
    }
}

impl Library {
    /// dlopens `binary` (of the FMU at `path`, holding `bytes`) and resolves every function.
    fn open(path: &Path, binary: &Path, bytes: Vec<u8>, identifier: &str, directory: Arc<tempfile::TempDir>) -> Result<Library> {
        let c_binary = CString::new(binary.as_os_str().as_encoded_bytes()).or_else(|_| fail(path, "binary path contains NUL"))?;
        // SAFETY: loading a shared library runs its initialisers: that is what importing an FMU is.
        let handle = unsafe { libc::dlopen(c_binary.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
        if handle.is_null() {
            return fail(path, format!("cannot load binaries/linux64/{identifier}.so: {}", dl_error()));
        }
        // SAFETY: `handle` was just returned by dlopen.
        let functions = match unsafe { Functions::resolve(handle, path) } {
            Ok(f) => f,
            Err(e) => {
                // SAFETY: `handle` came from dlopen above and is closed once, on this error path; nothing of
                // it was handed out.
                unsafe { libc::dlclose(handle) };
                return Err(e);
            }
        };
        // SAFETY: fmi2GetVersion takes nothing and returns a static string (or, from a
        // broken binary, null, which is checked before it is read).
        let version_ptr = unsafe { (functions.get_version)() };
        let version = if version_ptr.is_null() {
            "none (NULL)".to_string()
        } else {
            // SAFETY: non-null (checked), and fmi2GetVersion returns a NUL-terminated static string.
            unsafe { CStr::from_ptr(version_ptr) }.to_string_lossy().into_owned()
        };
        if version != "2.0" {
            // SAFETY: `handle` came from dlopen above and is closed once, on this error path; nothing of it
            // was handed out.
            unsafe { libc::dlclose(handle) };
            return fail(path, format!("the binary reports FMI version {version}"));
        }
        Ok(Library { handle, functions, bytes, _directory: directory })
    }
}

/// The modelDescription.xml of an .fmu, read from the archive (checked as for loading)
/// without unpacking or loading anything.
pub fn read_model_description(path: &Path) -> Result<ModelDescription> {
    Archive::open(path)?.model_description()
}

/// Unpacks an archive (an .ssp) into `into`, with the checks FMUs get: nothing outside the
/// folder, no links, size limits.
pub fn unpack_archive(path: &Path, into: &Path) -> Result<()> {
    Archive::open(path)?.unpack(into, None)
}

/// An FMU unpacked and loaded; instances keep it alive.
pub struct Fmu {
    pub path: PathBuf,
    pub description: ModelDescription,
    directory: Arc<tempfile::TempDir>,
    library: Arc<Library>,
}

fn dl_error() -> String {
    // SAFETY: dlerror returns null or a NUL-terminated message.
    let message = unsafe { libc::dlerror() };
    if message.is_null() {
        "unknown dlopen error".into()
    } else {
        // SAFETY: non-null (checked), and dlerror returns a NUL-terminated string valid until the next dl
        // call.
        unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned()
    }
}

impl Fmu {
    pub fn load(path: &Path) -> Result<Arc<Fmu>> {
        Self::load_sharing(path, &[])
    }

    /// Loads an FMU for a system that has already loaded `loaded`. The same archive again is
    /// the same FMU (its instances share it); another archive whose binary is byte for byte
    /// one already loaded shares that library, as instances of one FMU would: one copy of
    /// the code in memory and in the caches. Neither happens for an FMU that declares
    /// canBeInstantiatedOnlyOncePerProcess, and a second instance of such an FMU is refused.
    pub fn load_sharing(path: &Path, loaded: &[Arc<Fmu>]) -> Result<Arc<Fmu>> {
        let canonical = std::fs::canonicalize(path).or_else(|e| fail(path, format!("cannot open: {e}")))?;
        if let Some(same) = loaded.iter().find(|f| std::fs::canonicalize(&f.path).is_ok_and(|p| p == canonical)) {
            if same.once_per_process() {
                return fail(
                    path,
                    "the FMU can be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess) and is in the system twice",
                );
            }
            return Ok(same.clone());
        }
        let mut archive = Archive::open(path)?;
        let description = archive.model_description()?;
        if description.fmi_version != "2.0" {
            return fail(path, format!("fmiVersion {} is not 2.0", description.fmi_version));
        }
        let Some(cs) = &description.co_simulation else { return fail(path, "the FMU does not support Co-Simulation") };
        let identifier = &cs.model_identifier;
        if identifier.is_empty() || identifier.contains(['/', '\\']) || identifier.contains("..") {
            return fail(path, format!("modelIdentifier `{identifier}` is not a plain file name"));
        }
        let relative = Path::new("binaries/linux64").join(format!("{identifier}.so"));
        let Some(binary_entry) = archive.find(&relative) else { return fail(path, format!("no binary {}", relative.display())) };
        let once = cs.can_be_instantiated_only_once_per_process == Some(true);
        let mut shared = None;
        for f in loaded.iter().filter(|f| !once && !f.once_per_process()) {
            if archive.holds(binary_entry, &f.library.bytes)? {
                shared = Some(f.library.clone());
                break;
            }
        }
        let directory = tempfile::Builder::new()
            .prefix("derating-fmu-")
            .tempdir()
            .or_else(|e| fail(path, format!("cannot create a temporary directory: {e}")))?;
        // A shared binary is not written again: the FMU runs on the library already loaded.
        archive.unpack(directory.path(), Some(binary_entry))?;
        let directory = Arc::new(directory);
        let library = match shared {
            Some(library) => library,
            None => {
                let bytes = archive.read(binary_entry)?;
                let binary = directory.path().join(&relative);
                std::fs::write(&binary, &bytes).or_else(|e| fail(path, format!("{}: {e}", binary.display())))?;
                Arc::new(Library::open(path, &binary, bytes, identifier, directory.clone())?)
            }
        };
        Ok(Arc::new(Fmu { path: path.to_path_buf(), description, directory, library }))
    }

    fn once_per_process(&self) -> bool {
        self.description.co_simulation.as_ref().and_then(|c| c.can_be_instantiated_only_once_per_process) == Some(true)
    }

    /// Whether this FMU runs on the same loaded library as `other`.
    pub fn shares_library_with(&self, other: &Fmu) -> bool {
        Arc::ptr_eq(&self.library, &other.library)
    }

    fn functions(&self) -> &Functions {
        &self.library.functions
    }

    pub fn function_names() -> &'static [&'static str] {
        Functions::NAMES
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
        self.description.variable(name).ok_or_else(|| ImportError { path: self.path.clone(), message: format!("no variable `{name}`") })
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

struct LogContext {
    fmu: String,
    target: LogTarget,
}

/// `fmi2OK`, `fmi2Discard`, ...: a status as the standard names it.
pub fn status_name(status: c_int) -> String {
    match STATUS_NAMES.get(status as usize) {
        Some(name) => format!("fmi2{name}"),
        None => format!("an unknown status ({status})"),
    }
}

/// How a communication step ended, short of an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    Completed,
    /// fmi2Discard: the step was not completed.
    Discarded,
}

/// Where the C logger (src/fmi2_logger.c) delivers a formatted message. Nothing may unwind
/// into C, so a panic here (a poisoned lock, say) loses the message, not the process.
#[no_mangle]
unsafe extern "C" fn derating_log_text(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    text: *const c_char,
) {
    let _ = std::panic::catch_unwind(|| {
        // SAFETY: non-null (checked); the FMU passes NUL-terminated strings to its logger (FMI 2.0, 2.1.5).
        let read = |p: *const c_char| if p.is_null() { String::new() } else { unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned() };
        // SAFETY: env is the LogContext this importer registered with the instance.
        let Some(context) = (unsafe { (env as *const LogContext).as_ref() }) else { return };
        let status = STATUS_NAMES.get(status as usize).copied().unwrap_or("?");
        let line = format!("[{}:{}] {status} {}: {}", context.fmu, read(instance), read(category), read(text));
        match &context.target {
            LogTarget::Stderr => eprintln!("{line}"),
            LogTarget::File(file) => {
                if let Ok(mut f) = file.lock() {
                    let _ = writeln!(f, "{line}");
                }
            }
            LogTarget::Memory(lines) => {
                if let Ok(mut l) = lines.lock() {
                    l.push(line);
                }
            }
        }
    });
}

/// One instance of an FMU; freed on drop.
pub struct Instance {
    fmu: Arc<Fmu>,
    component: Component,
    pub name: String,
    /// The FMU returned fmi2Fatal: no function of it may be called again, not even
    /// fmi2FreeInstance (FMI 2.0, 2.1.3).
    fatal: std::cell::Cell<bool>,
    _callbacks: Box<CallbackFunctions>,
    _log: Box<LogContext>,
}

// SAFETY: an instance is used by one thread at a time (&mut self on every call that steps it).
unsafe impl Send for Instance {}

impl Instance {
    pub fn new(fmu: &Arc<Fmu>, name: &str, logging_on: bool, target: LogTarget) -> Result<Instance> {
        let log = Box::new(LogContext { fmu: fmu.description.model_name.clone(), target });
        // calloc and free, as fmpy and the FMI Library pass them: FMUs from the FMI 2.0 sample
        // template refuse to instantiate without them, and some allocate through them unchecked.
        let callbacks = Box::new(CallbackFunctions {
            logger: Some(derating_fmi2_logger),
            allocate_memory: Some(libc::calloc),
            free_memory: Some(libc::free),
            step_finished: None,
            component_environment: &*log as *const LogContext as *mut c_void,
        });
        let c_name = CString::new(name).or_else(|_| fail(&fmu.path, "instance name contains NUL"))?;
        let guid = CString::new(fmu.description.guid.as_str()).or_else(|_| fail(&fmu.path, "GUID contains NUL"))?;
        let resources = CString::new(fmu.resources_uri()).or_else(|_| fail(&fmu.path, "resource path contains NUL"))?;
        // SAFETY: all pointers are valid NUL-terminated strings or our boxed callbacks, which outlive the instance.
        let component = unsafe {
            (fmu.functions().instantiate)(
                c_name.as_ptr(),
                fmi2::CO_SIMULATION,
                guid.as_ptr(),
                resources.as_ptr(),
                &*callbacks,
                0,
                logging_on as c_int,
            )
        };
        if component.is_null() {
            return fail(&fmu.path, format!("fmi2Instantiate failed for instance `{name}`"));
        }
        Ok(Instance {
            fmu: fmu.clone(),
            component,
            name: name.into(),
            fatal: std::cell::Cell::new(false),
            _callbacks: callbacks,
            _log: log,
        })
    }

    pub fn fmu(&self) -> &Arc<Fmu> {
        &self.fmu
    }

    #[inline]
    fn check(&self, function: &str, status: Status) -> Result<()> {
        if status <= 1 {
            return Ok(());
        }
        self.failed(function, status)
    }

    #[cold]
    fn failed(&self, function: &str, status: Status) -> Result<()> {
        if status == FMI2_FATAL {
            self.fatal.set(true);
        }
        fail(&self.fmu.path, format!("{function} on `{}` returned {}", self.name, status_name(status)))
    }

    /// fmi2GetBooleanStatus(fmi2Terminated): the FMU asks the master to end the simulation.
    pub fn terminated(&mut self) -> Result<bool> {
        let mut value: c_int = 0;
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().get_boolean_status)(self.component, FMI2_TERMINATED, &mut value) };
        self.check("fmi2GetBooleanStatus(fmi2Terminated)", status)?;
        Ok(value != 0)
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime).
    pub fn last_successful_time(&mut self) -> Result<f64> {
        let mut value = f64::NAN;
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().get_real_status)(self.component, FMI2_LAST_SUCCESSFUL_TIME, &mut value) };
        self.check("fmi2GetRealStatus(fmi2LastSuccessfulTime)", status)?;
        Ok(value)
    }

    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()> {
        let f = self.fmu.functions().setup_experiment;
        // SAFETY: a live component (here and in every method below).
        let status = unsafe { f(self.component, 0, 0.0, start_time, stop_time.is_some() as c_int, stop_time.unwrap_or(0.0)) };
        self.check("fmi2SetupExperiment", status)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().enter_initialization_mode)(self.component) };
        self.check("fmi2EnterInitializationMode", status)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().exit_initialization_mode)(self.component) };
        self.check("fmi2ExitInitializationMode", status)
    }

    pub fn terminate(&mut self) -> Result<()> {
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().terminate)(self.component) };
        self.check("fmi2Terminate", status)
    }

    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().get_real)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetReal", status)
    }

    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetReal", status)
    }

    #[inline]
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().get_integer)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetInteger", status)
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().set_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetInteger", status)
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Result<()> {
        let mut raw = vec![0 as c_int; vrs.len()];
        self.get_boolean_raw(vrs, &mut raw)?;
        for (o, r) in out.iter_mut().zip(raw) {
            *o = r != 0;
        }
        Ok(())
    }

    /// fmi2Boolean values as the C API gives them (0 is false), into a caller's buffer.
    #[inline]
    pub fn get_boolean_raw(&mut self, vrs: &[u32], out: &mut [c_int]) -> Result<()> {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().get_boolean)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetBoolean", status)
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        let raw: Vec<c_int> = values.iter().map(|&b| b as c_int).collect();
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().set_boolean)(self.component, vrs.as_ptr(), vrs.len(), raw.as_ptr()) };
        self.check("fmi2SetBoolean", status)
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<std::result::Result<_, _>>()
            .or_else(|_| fail(&self.fmu.path, "string value contains NUL"))?;
        let pointers: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().set_string)(self.component, vrs.as_ptr(), vrs.len(), pointers.as_ptr()) };
        self.check("fmi2SetString", status)
    }

    /// A value of any numeric type as f64, by variable.
    pub fn get_number(&mut self, variable: &ScalarVariable) -> Result<f64> {
        let vr = [variable.value_reference];
        Ok(match &variable.kind {
            VariableKind::Real(_) => {
                let mut v = [0.0];
                self.get_real(&vr, &mut v)?;
                v[0]
            }
            VariableKind::Integer(_) | VariableKind::Enumeration(_) => {
                let mut v = [0];
                self.get_integer(&vr, &mut v)?;
                v[0] as f64
            }
            VariableKind::Boolean(_) => {
                let mut v = [false];
                self.get_boolean(&vr, &mut v)?;
                v[0] as u8 as f64
            }
            VariableKind::String(_) => return fail(&self.fmu.path, format!("`{}` is a String", variable.name)),
        })
    }

    /// Sets a numeric variable of any type from an f64.
    pub fn set_number(&mut self, variable: &ScalarVariable, value: f64) -> Result<()> {
        let vr = [variable.value_reference];
        match &variable.kind {
            VariableKind::Real(_) => self.set_real(&vr, &[value]),
            VariableKind::Integer(_) | VariableKind::Enumeration(_) => {
                // No silent rounding or saturation: an fmi2Integer holds exactly this or nothing.
                if value.fract() != 0.0 || !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&value) {
                    return fail(&self.fmu.path, format!("{value} is no fmi2Integer value (`{}`)", variable.name));
                }
                self.set_integer(&vr, &[value as i32])
            }
            VariableKind::Boolean(_) => self.set_boolean(&vr, &[value != 0.0]),
            VariableKind::String(_) => fail(&self.fmu.path, format!("`{}` is a String", variable.name)),
        }
    }

    /// One communication step. fmi2Discard is no error: the FMU could not complete the
    /// step (and may ask to terminate); what to do is the master's choice.
    #[inline]
    pub fn do_step(&mut self, time: f64, h: f64) -> Result<StepStatus> {
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (self.fmu.functions().do_step)(self.component, time, h, 1) };
        match status {
            0 | 1 => Ok(StepStatus::Completed),
            FMI2_DISCARD => Ok(StepStatus::Discarded),
            _ => self.step_failed(time, status),
        }
    }

    #[cold]
    fn step_failed(&self, time: f64, status: Status) -> Result<StepStatus> {
        if status == FMI2_FATAL {
            self.fatal.set(true);
        }
        fail(&self.fmu.path, format!("fmi2DoStep on `{}` at t = {time} s returned {}", self.name, status_name(status)))
    }

    /// Why a discarded step ended the run, in words: the FMU asked to terminate, or the
    /// last time it reached.
    pub fn discard_reason(&mut self, time: f64) -> String {
        match self.terminated() {
            Ok(true) => format!("`{}` asked to terminate at t = {time} s (fmi2Discard, fmi2Terminated)", self.name),
            _ => match self.last_successful_time() {
                Ok(last) => format!("`{}` discarded the step from t = {time} s (fmi2Discard; last successful time {last} s)", self.name),
                Err(_) => format!("`{}` discarded the step from t = {time} s (fmi2Discard)", self.name),
            },
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.fatal.get() {
            // After fmi2Fatal the standard allows no call at all: the instance is left as it is.
            return;
        }
        // SAFETY: the component is live and freed exactly once, here.
        unsafe { (self.fmu.functions().free_instance)(self.component) };
    }
}
