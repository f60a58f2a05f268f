//! The FMI 2.0 C types of `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`, declared once for
//! both sides of the C boundary: the exporter (`fmu-export`) implements functions of these
//! types, the importer (`derating`) calls them.

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type Component = *mut c_void;
pub type ComponentEnvironment = *mut c_void;
pub type FmuState = *mut c_void;
pub type ValueReference = c_uint;
pub type Boolean = c_int;
/// fmi2Status: one of the `OK` .. `PENDING` constants.
pub type Status = c_int;
/// fmi2StatusKind.
pub type StatusKind = c_int;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;
pub const PENDING: Status = 5;

/// The statuses' names without the `fmi2` prefix, by value.
pub const STATUS_NAMES: [&str; 6] = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"];

pub const DO_STEP_STATUS: StatusKind = 0;
pub const PENDING_STATUS: StatusKind = 1;
pub const LAST_SUCCESSFUL_TIME: StatusKind = 2;
pub const TERMINATED: StatusKind = 3;

/// fmi2Type.
pub const MODEL_EXCHANGE: c_int = 0;
pub const CO_SIMULATION: c_int = 1;

/// `fmi2CallbackLogger`: variadic, the message is a printf format.
pub type LoggerFn = unsafe extern "C" fn(ComponentEnvironment, *const c_char, Status, *const c_char, *const c_char, ...);
pub type AllocateMemoryFn = unsafe extern "C" fn(usize, usize) -> *mut c_void;
pub type FreeMemoryFn = unsafe extern "C" fn(*mut c_void);
pub type StepFinishedFn = unsafe extern "C" fn(ComponentEnvironment, Status);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Option<LoggerFn>,
    pub allocate_memory: Option<AllocateMemoryFn>,
    pub free_memory: Option<FreeMemoryFn>,
    pub step_finished: Option<StepFinishedFn>,
    pub component_environment: ComponentEnvironment,
}

/// The 34 function types of `fmi2FunctionTypes.h` (Co-Simulation and common functions), as
/// the importer calls them and the exporter's functions are checked against.
pub mod functions {
    use super::{Boolean, CallbackFunctions, Component, FmuState, Status, StatusKind, ValueReference};
    use std::ffi::{c_char, c_int};

    pub type GetTypesPlatform = unsafe extern "C" fn() -> *const c_char;
    pub type GetVersion = unsafe extern "C" fn() -> *const c_char;
    pub type SetDebugLogging = unsafe extern "C" fn(Component, Boolean, usize, *const *const c_char) -> Status;
    pub type Instantiate =
        unsafe extern "C" fn(*const c_char, c_int, *const c_char, *const c_char, *const CallbackFunctions, Boolean, Boolean) -> Component;
    pub type FreeInstance = unsafe extern "C" fn(Component);
    pub type SetupExperiment = unsafe extern "C" fn(Component, Boolean, f64, f64, Boolean, f64) -> Status;
    pub type OneArg = unsafe extern "C" fn(Component) -> Status;
    pub type GetReal = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut f64) -> Status;
    pub type GetInteger = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut c_int) -> Status;
    pub type GetBoolean = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Boolean) -> Status;
    pub type GetString = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut *const c_char) -> Status;
    pub type SetReal = unsafe extern "C" fn(Component, *const ValueReference, usize, *const f64) -> Status;
    pub type SetInteger = unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int) -> Status;
    pub type SetBoolean = unsafe extern "C" fn(Component, *const ValueReference, usize, *const Boolean) -> Status;
    pub type SetString = unsafe extern "C" fn(Component, *const ValueReference, usize, *const *const c_char) -> Status;
    pub type GetFmuState = unsafe extern "C" fn(Component, *mut FmuState) -> Status;
    pub type SetFmuState = unsafe extern "C" fn(Component, FmuState) -> Status;
    pub type SerializedFmuStateSize = unsafe extern "C" fn(Component, FmuState, *mut usize) -> Status;
    pub type SerializeFmuState = unsafe extern "C" fn(Component, FmuState, *mut c_char, usize) -> Status;
    pub type DeserializeFmuState = unsafe extern "C" fn(Component, *const c_char, usize, *mut FmuState) -> Status;
    pub type GetDirectionalDerivative =
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const ValueReference, usize, *const f64, *mut f64) -> Status;
    pub type SetRealInputDerivatives = unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int, *const f64) -> Status;
    pub type GetRealOutputDerivatives = unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int, *mut f64) -> Status;
    pub type DoStep = unsafe extern "C" fn(Component, f64, f64, Boolean) -> Status;
    pub type GetStatus = unsafe extern "C" fn(Component, StatusKind, *mut Status) -> Status;
    pub type GetRealStatus = unsafe extern "C" fn(Component, StatusKind, *mut f64) -> Status;
    pub type GetIntegerStatus = unsafe extern "C" fn(Component, StatusKind, *mut c_int) -> Status;
    pub type GetBooleanStatus = unsafe extern "C" fn(Component, StatusKind, *mut Boolean) -> Status;
    pub type GetStringStatus = unsafe extern "C" fn(Component, StatusKind, *mut *const c_char) -> Status;
}
