//! A binary of an FMU loaded with `dlopen` (through libc) and its functions resolved with
//! `dlsym`: the 34 of FMI 2.0 Co-Simulation, or the FMI 3.0 ones a Co-Simulation importer
//! calls.

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::Path;

use fmi2::functions as f2;
use fmi3::Boolean as Boolean3;

use super::{fail, ImportErrorKind, Result};

macro_rules! fmi_functions {
    ($(#[$doc:meta])* $struct:ident: $($field:ident = $name:literal : $ty:ty,)*) => {
        $(#[$doc])*
        #[allow(dead_code)]
        pub(super) struct $struct { $(pub(super) $field: $ty,)* }

        impl $struct {
            #[allow(dead_code)]
            pub(super) const NAMES: &'static [&'static str] = &[$($name,)*];

            /// # Safety
            /// `handle` must be a live dlopen handle.
            unsafe fn resolve(handle: *mut c_void, path: &Path) -> Result<Self> {
                Ok(Self { $($field: {
                    // SAFETY: `handle` is a live dlopen handle (the caller's contract) and the name a
                    // NUL-terminated literal.
                    let symbol = unsafe { libc::dlsym(handle, concat!($name, "\0").as_ptr() as *const c_char) };
                    if symbol.is_null() {
                        return fail(path, ImportErrorKind::Binary, format!("the binary does not export {}", $name));
                    }
                    // SAFETY: the symbol is the FMI function of this name, whose C type is $ty.
                    unsafe { std::mem::transmute::<*mut c_void, $ty>(symbol) }
                },)* })
            }
        }
    };
}

fmi_functions! {
    /// All 34 functions of the FMI 2.0 Co-Simulation API, resolved from the binary: all
    /// are required to load, not all are called (hence the allowance).
    Functions:
    get_types_platform = "fmi2GetTypesPlatform": f2::GetTypesPlatform,
    get_version = "fmi2GetVersion": f2::GetVersion,
    set_debug_logging = "fmi2SetDebugLogging": f2::SetDebugLogging,
    instantiate = "fmi2Instantiate": f2::Instantiate,
    free_instance = "fmi2FreeInstance": f2::FreeInstance,
    setup_experiment = "fmi2SetupExperiment": f2::SetupExperiment,
    enter_initialization_mode = "fmi2EnterInitializationMode": f2::OneArg,
    exit_initialization_mode = "fmi2ExitInitializationMode": f2::OneArg,
    terminate = "fmi2Terminate": f2::OneArg,
    reset = "fmi2Reset": f2::OneArg,
    get_real = "fmi2GetReal": f2::GetReal,
    get_integer = "fmi2GetInteger": f2::GetInteger,
    get_boolean = "fmi2GetBoolean": f2::GetBoolean,
    get_string = "fmi2GetString": f2::GetString,
    set_real = "fmi2SetReal": f2::SetReal,
    set_integer = "fmi2SetInteger": f2::SetInteger,
    set_boolean = "fmi2SetBoolean": f2::SetBoolean,
    set_string = "fmi2SetString": f2::SetString,
    get_fmu_state = "fmi2GetFMUstate": f2::GetFmuState,
    set_fmu_state = "fmi2SetFMUstate": f2::SetFmuState,
    free_fmu_state = "fmi2FreeFMUstate": f2::GetFmuState,
    serialized_fmu_state_size = "fmi2SerializedFMUstateSize": f2::SerializedFmuStateSize,
    serialize_fmu_state = "fmi2SerializeFMUstate": f2::SerializeFmuState,
    deserialize_fmu_state = "fmi2DeSerializeFMUstate": f2::DeserializeFmuState,
    get_directional_derivative = "fmi2GetDirectionalDerivative": f2::GetDirectionalDerivative,
    set_real_input_derivatives = "fmi2SetRealInputDerivatives": f2::SetRealInputDerivatives,
    get_real_output_derivatives = "fmi2GetRealOutputDerivatives": f2::GetRealOutputDerivatives,
    do_step = "fmi2DoStep": f2::DoStep,
    cancel_step = "fmi2CancelStep": f2::OneArg,
    get_status = "fmi2GetStatus": f2::GetStatus,
    get_real_status = "fmi2GetRealStatus": f2::GetRealStatus,
    get_integer_status = "fmi2GetIntegerStatus": f2::GetIntegerStatus,
    get_boolean_status = "fmi2GetBooleanStatus": f2::GetBooleanStatus,
    get_string_status = "fmi2GetStringStatus": f2::GetStringStatus,
}

fmi_functions! {
    /// The FMI 3.0 functions a Co-Simulation importer without event mode calls: every FMI 3.0
    /// binary exports them (they are common or Co-Simulation functions), so all are required.
    Functions3:
    get_version = "fmi3GetVersion": fmi3::GetVersionFn,
    set_debug_logging = "fmi3SetDebugLogging": fmi3::SetDebugLoggingFn,
    instantiate = "fmi3InstantiateCoSimulation": fmi3::InstantiateCoSimulationFn,
    free_instance = "fmi3FreeInstance": fmi3::FreeInstanceFn,
    enter_initialization_mode = "fmi3EnterInitializationMode": fmi3::EnterInitializationModeFn,
    exit_initialization_mode = "fmi3ExitInitializationMode": fmi3::InstanceFn,
    terminate = "fmi3Terminate": fmi3::InstanceFn,
    reset = "fmi3Reset": fmi3::InstanceFn,
    get_float32 = "fmi3GetFloat32": fmi3::GetFn<f32>,
    get_float64 = "fmi3GetFloat64": fmi3::GetFn<f64>,
    get_int8 = "fmi3GetInt8": fmi3::GetFn<i8>,
    get_uint8 = "fmi3GetUInt8": fmi3::GetFn<u8>,
    get_int16 = "fmi3GetInt16": fmi3::GetFn<i16>,
    get_uint16 = "fmi3GetUInt16": fmi3::GetFn<u16>,
    get_int32 = "fmi3GetInt32": fmi3::GetFn<i32>,
    get_uint32 = "fmi3GetUInt32": fmi3::GetFn<u32>,
    get_int64 = "fmi3GetInt64": fmi3::GetFn<i64>,
    get_uint64 = "fmi3GetUInt64": fmi3::GetFn<u64>,
    get_boolean = "fmi3GetBoolean": fmi3::GetFn<Boolean3>,
    get_string = "fmi3GetString": fmi3::GetFn<*const c_char>,
    set_float32 = "fmi3SetFloat32": fmi3::SetFn<f32>,
    set_float64 = "fmi3SetFloat64": fmi3::SetFn<f64>,
    set_int8 = "fmi3SetInt8": fmi3::SetFn<i8>,
    set_uint8 = "fmi3SetUInt8": fmi3::SetFn<u8>,
    set_int16 = "fmi3SetInt16": fmi3::SetFn<i16>,
    set_uint16 = "fmi3SetUInt16": fmi3::SetFn<u16>,
    set_int32 = "fmi3SetInt32": fmi3::SetFn<i32>,
    set_uint32 = "fmi3SetUInt32": fmi3::SetFn<u32>,
    set_int64 = "fmi3SetInt64": fmi3::SetFn<i64>,
    set_uint64 = "fmi3SetUInt64": fmi3::SetFn<u64>,
    set_boolean = "fmi3SetBoolean": fmi3::SetFn<Boolean3>,
    set_string = "fmi3SetString": fmi3::SetFn<*const c_char>,
    get_fmu_state = "fmi3GetFMUState": fmi3::GetFmuStateFn,
    set_fmu_state = "fmi3SetFMUState": fmi3::SetFmuStateFn,
    free_fmu_state = "fmi3FreeFMUState": fmi3::GetFmuStateFn,
    do_step = "fmi3DoStep": fmi3::DoStepFn,
}

/// One FMI version's functions.
pub(super) enum Api {
    V2(Functions),
    V3(Functions3),
}

/// A loaded binary: the dlopen handle and its functions, closed when its FMU (and with it
/// the last instance) is dropped.
pub(super) struct Library {
    handle: *mut c_void,
    pub(super) api: Api,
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
    /// dlopens `binary` (`relative` in the FMU at `path`) and resolves every function of
    /// FMI version 2 or 3 (`fmi3`).
    pub(super) fn open(path: &Path, binary: &Path, relative: &Path, fmi3: bool) -> Result<Library> {
        let c_binary = CString::new(binary.as_os_str().as_encoded_bytes())
            .or_else(|_| fail(path, ImportErrorKind::Binary, "binary path contains NUL"))?;
        // SAFETY: loading a shared library runs its initialisers: that is what importing an FMU is.
        let handle = unsafe { libc::dlopen(c_binary.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
        if handle.is_null() {
            return fail(path, ImportErrorKind::Binary, format!("cannot load {}: {}", relative.display(), dl_error()));
        }
        // SAFETY: `handle` was just returned by dlopen.
        let resolved = unsafe {
            if fmi3 {
                Functions3::resolve(handle, path).map(Api::V3)
            } else {
                Functions::resolve(handle, path).map(Api::V2)
            }
        };
        let api = match resolved {
            Ok(api) => api,
            Err(e) => {
                // SAFETY: `handle` came from dlopen above and is closed once, on this error path; nothing of
                // it was handed out.
                unsafe { libc::dlclose(handle) };
                return Err(e);
            }
        };
        let (get_version, expected) = match &api {
            Api::V2(f) => (f.get_version, "2.0"),
            Api::V3(f) => (f.get_version, "3."),
        };
        // SAFETY: fmi2GetVersion and fmi3GetVersion take nothing and return a static string
        // (or, from a broken binary, null, which is checked before it is read).
        let version_ptr = unsafe { get_version() };
        let version = if version_ptr.is_null() {
            "none (NULL)".to_string()
        } else {
            // SAFETY: non-null (checked), and fmi2GetVersion returns a NUL-terminated static string.
            unsafe { CStr::from_ptr(version_ptr) }.to_string_lossy().into_owned()
        };
        // FMI 2.0 binaries report "2.0"; FMI 3.0 ones the version of the standard, 3.x.
        if !version.starts_with(expected) || (expected == "2.0" && version != expected) {
            // SAFETY: `handle` came from dlopen above and is closed once, on this error path; nothing of it
            // was handed out.
            unsafe { libc::dlclose(handle) };
            return fail(
                path,
                ImportErrorKind::Binary,
                format!("the binary reports FMI version {version}, its modelDescription.xml {expected}"),
            );
        }
        Ok(Library { handle, api })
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
