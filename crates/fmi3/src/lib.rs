//! The FMI 3.0 C types of `fmi3PlatformTypes.h` and `fmi3FunctionTypes.h` that the
//! Co-Simulation interface uses, declared once for both sides of the C boundary: the exporter
//! (`fmu-export`) implements functions of these types, the importer (`derating`) calls them.
//!
//! `fmi3Boolean` is C's `bool`. It is declared here as `u8`, which has its size and passing
//! convention: Rust's `bool` may only hold 0 or 1, and a byte an importer wrote is not
//! checked until it is read as a number.

use std::ffi::{c_char, c_void};

pub type Instance = *mut c_void;
pub type InstanceEnvironment = *mut c_void;
pub type FmuState = *mut c_void;
pub type ValueReference = u32;
pub type Boolean = u8;
pub type Byte = u8;
pub type String = *const c_char;
/// fmi3Status: one of the `OK` .. `FATAL` constants (an enum in C, an int in size).
pub type Status = i32;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

/// The statuses' names without the `fmi3` prefix, by value.
pub const STATUS_NAMES: [&str; 5] = ["OK", "Warning", "Discard", "Error", "Fatal"];

/// `fmi3LogMessageCallback`: not variadic, unlike FMI 2.0's logger.
pub type LogMessageCallback = unsafe extern "C" fn(InstanceEnvironment, Status, *const c_char, *const c_char);

/// `fmi3IntermediateUpdateCallback`.
pub type IntermediateUpdateCallback =
    unsafe extern "C" fn(InstanceEnvironment, f64, Boolean, Boolean, Boolean, Boolean, *mut Boolean, *mut f64);

/// `fmi3ClockUpdateCallback`.
pub type ClockUpdateCallback = unsafe extern "C" fn(InstanceEnvironment);
/// `fmi3LockPreemptionCallback` and `fmi3UnlockPreemptionCallback`.
pub type PreemptionCallback = unsafe extern "C" fn();

pub type GetVersionFn = unsafe extern "C" fn() -> *const c_char;
pub type InstantiateCoSimulationFn = unsafe extern "C" fn(
    String,
    String,
    String,
    Boolean,
    Boolean,
    Boolean,
    Boolean,
    *const ValueReference,
    usize,
    InstanceEnvironment,
    Option<LogMessageCallback>,
    Option<IntermediateUpdateCallback>,
) -> Instance;
pub type FreeInstanceFn = unsafe extern "C" fn(Instance);
pub type SetDebugLoggingFn = unsafe extern "C" fn(Instance, Boolean, usize, *const String) -> Status;
pub type EnterInitializationModeFn = unsafe extern "C" fn(Instance, Boolean, f64, f64, Boolean, f64) -> Status;
pub type InstanceFn = unsafe extern "C" fn(Instance) -> Status;
pub type GetFn<T> = unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut T, usize) -> Status;
pub type SetFn<T> = unsafe extern "C" fn(Instance, *const ValueReference, usize, *const T, usize) -> Status;
pub type DoStepFn = unsafe extern "C" fn(Instance, f64, f64, Boolean, *mut Boolean, *mut Boolean, *mut Boolean, *mut f64) -> Status;
pub type GetFmuStateFn = unsafe extern "C" fn(Instance, *mut FmuState) -> Status;
pub type SetFmuStateFn = unsafe extern "C" fn(Instance, FmuState) -> Status;
pub type SerializedFmuStateSizeFn = unsafe extern "C" fn(Instance, FmuState, *mut usize) -> Status;
pub type SerializeFmuStateFn = unsafe extern "C" fn(Instance, FmuState, *mut Byte, usize) -> Status;
pub type DeserializeFmuStateFn = unsafe extern "C" fn(Instance, *const Byte, usize, *mut FmuState) -> Status;
