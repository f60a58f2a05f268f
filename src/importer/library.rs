//! A binary of an FMU loaded with `dlopen` (through libc) and its 34 FMI 2.0 functions
//! resolved with `dlsym`.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::Path;

use fmi2::{CallbackFunctions, Component, FmuState as FmuStatePtr, Status};

use super::{fail, Result};

macro_rules! fmi_functions {
    ($($field:ident = $name:literal : $ty:ty,)*) => {
        /// All 34 functions of the FMI 2.0 Co-Simulation API, resolved from the binary: all
        /// are required to load, not all are called (hence the allowance).
        #[allow(dead_code)]
        pub(super) struct Functions { $(pub(super) $field: $ty,)* }

        impl Functions {
            pub(super) const NAMES: &'static [&'static str] = &[$($name,)*];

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

/// A loaded binary: the dlopen handle and its 34 functions, closed when its FMU (and with it
/// the last instance) is dropped.
pub(super) struct Library {
    handle: *mut c_void,
    pub(super) functions: Functions,
}

// SAFETY: the library handle and function pointers are immutable after loading; FMI
// functions themselves are called through `Instance`, one thread at a time per instance.
unsafe impl Send for Library {}
// SAFETY: as for Send above: after loading, the handle and the function pointers are only read.
unsafe impl Sync for Library {}

impl Drop for Library {
    fn drop(&mut self) {
        // SAFETY: every instance holds an Arc<Fmu> owning this, so none is alive when this runs.
        unsafe { libc::dlclose(self.handle) };
    }
}

impl Library {
    /// dlopens `binary` (of the FMU at `path`) and resolves every function.
    pub(super) fn open(path: &Path, binary: &Path, identifier: &str) -> Result<Library> {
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
        Ok(Library { handle, functions })
    }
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
