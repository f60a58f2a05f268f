//! The 75 functions of the FMI 3.0 C API, as one list over the core of `abi`. The FMUs are
//! Co-Simulation FMUs without event mode, clocks, structural parameters or arrays:
//!
//! - the declared variables keep their value references and are Float64 (FMI 2.0 Real),
//!   Int32 (Integer), Boolean, String and Enumeration (read and written with fmi3GetInt64 /
//!   fmi3SetInt64, as FMI 3.0 asks); the independent variable `time` follows them;
//! - the getters and setters of the other types accept only an empty list (no variable has
//!   those types); Binary and Clock likewise;
//! - the Model Exchange and Scheduled Execution functions, the clock and event functions and
//!   the configuration mode are exported (an importer's look-up succeeds) and refused with
//!   fmi3Error and a message.

use std::ffi::{c_char, c_int, CStr};
use std::panic::catch_unwind;
use std::path::PathBuf;

use super::{fmi_functions, instantiate, ok, out, slice, slice_mut, text, Handle};
use crate::fsm::Function3 as F;
use crate::instance::{FmiError, FmiResult, LogSink, Status};
use crate::models::{ModelKind, TypeCode};

pub use fmi3::{Boolean, Byte, FmuState, Instance, InstanceEnvironment, ValueReference};
use fmi3::{ClockUpdateCallback, IntermediateUpdateCallback, LogMessageCallback, PreemptionCallback};

/// The importer's `logMessage` callback with its environment. The importer owns both and
/// calls an instance from one thread at a time, so handing the sink to that thread is sound.
#[derive(Clone)]
struct LogMessageSink {
    callback: Option<LogMessageCallback>,
    environment: InstanceEnvironment,
}

// SAFETY: a C function pointer and an opaque pointer the importer owns; the FMI contract lets the instance call
// them from whichever thread calls the instance, one at a time.
unsafe impl Send for LogMessageSink {}

impl LogSink for LogMessageSink {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(callback) = self.callback {
            // Not a printf format (unlike FMI 2.0's logger): the text goes as it is.
            let (category, message) = (super::c_string(category), super::c_string(message));
            // SAFETY: the importer gave us this callback with its environment for exactly this.
            unsafe { callback(self.environment, status as i32, category.as_ptr(), message.as_ptr()) };
        }
    }
}

static VERSION: &CStr = c"3.0";

/// The FMI version (`3.0`), a static string.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    VERSION.as_ptr()
}

/// # Safety
/// Strings null or NUL-terminated, `required_intermediate` null or of the length passed
/// (the `abi` module's docs).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: Boolean,
    logging_on: Boolean,
    event_mode_used: Boolean,
    _early_return_allowed: Boolean,
    _required_intermediate: *const ValueReference,
    n_required_intermediate: usize,
    instance_environment: InstanceEnvironment,
    log_message: Option<LogMessageCallback>,
    _intermediate_update: Option<IntermediateUpdateCallback>,
) -> Instance {
    let result = catch_unwind(|| {
        let sink = LogMessageSink { callback: log_message, environment: instance_environment };
        let fail = |message: String| {
            sink.log(Status::Error, "logStatusError", &format!("fmi3InstantiateCoSimulation: {message}"));
            std::ptr::null_mut()
        };
        // SAFETY: null or a NUL-terminated string.
        let name = match unsafe { text(instance_name, "instanceName") } {
            Ok(name) => name,
            Err(e) => return fail(e.message.clone()),
        };
        if event_mode_used != 0 {
            return fail("eventModeUsed is true, but these FMUs have no event mode (hasEventMode=false)".into());
        }
        if n_required_intermediate > 0 {
            return fail(format!(
                "{n_required_intermediate} requiredIntermediateVariables, but these FMUs provide no intermediate update (providesIntermediateUpdate=false)"
            ));
        }
        // SAFETY: null or a NUL-terminated string.
        let token = match unsafe { text(instantiation_token, "instantiationToken") } {
            Ok(token) => token,
            Err(e) => return fail(e.message.clone()),
        };
        let registered = match ModelKind::for_guid(&token) {
            Ok(registered) => registered,
            Err(why) => return fail(why.to_string().replace("GUID", "instantiation token")),
        };
        // FMI 3.0 passes the resources folder as a native path (FMI 2.0: a file URI).
        // SAFETY: null or a NUL-terminated string.
        let resources = match unsafe { text(resource_path, "resourcePath") } {
            Ok(path) if PathBuf::from(&path).is_absolute() => Some(PathBuf::from(path)),
            Ok(path) => {
                let message =
                    format!("fmi3InstantiateCoSimulation: resourcePath `{path}` is not an absolute path; resources/ will not be found");
                sink.log(Status::Warning, "logStatusWarning", &message);
                None
            }
            Err(_) => None,
        };
        let alarm = Box::new(sink.clone());
        instantiate(registered, &name, resources, logging_on != 0, Box::new(sink), alarm)
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// Refused: these FMUs are Co-Simulation FMUs. The message goes to `log_message`.
///
/// # Safety
/// `log_message` null or the importer's callback (the `abi` module's docs).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: Boolean,
    _logging_on: Boolean,
    instance_environment: InstanceEnvironment,
    log_message: Option<LogMessageCallback>,
) -> Instance {
    not_offered("fmi3InstantiateModelExchange", "Model Exchange", log_message, instance_environment)
}

/// Refused: these FMUs are Co-Simulation FMUs. The message goes to `log_message`.
///
/// # Safety
/// `log_message` null or the importer's callback (the `abi` module's docs).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: Boolean,
    _logging_on: Boolean,
    instance_environment: InstanceEnvironment,
    log_message: Option<LogMessageCallback>,
    _clock_update: Option<ClockUpdateCallback>,
    _lock_preemption: Option<PreemptionCallback>,
    _unlock_preemption: Option<PreemptionCallback>,
) -> Instance {
    not_offered("fmi3InstantiateScheduledExecution", "Scheduled Execution", log_message, instance_environment)
}

fn not_offered(function: &str, interface: &str, log_message: Option<LogMessageCallback>, environment: InstanceEnvironment) -> Instance {
    let sink = LogMessageSink { callback: log_message, environment };
    let message = format!("{function}: these FMUs offer Co-Simulation only, not {interface} (see modelDescription.xml)");
    // Logging crosses into the importer's code, which may unwind no more than ours.
    let _ = catch_unwind(|| sink.log(Status::Error, "logStatusError", &message));
    std::ptr::null_mut()
}

/// # Safety
/// The FMI 3.0 contract of the `abi` module's docs; a null instance is ignored.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(c: Instance) {
    // SAFETY: the FMI contract; the importer does not use `c` after freeing it.
    unsafe { super::free_instance(c, F::FreeInstance) }
}

/// FMI 3.0's getters and setters take the number of values beside the number of value
/// references: they differ only for arrays, which these FMUs do not have.
fn scalars(n_value_references: usize, n_values: usize) -> FmiResult<()> {
    if n_values != n_value_references {
        return Err(FmiError::usage(format!(
            "nValues = {n_values} for {n_value_references} value references: these FMUs have no arrays, so the two must be equal"
        )));
    }
    Ok(())
}

/// The FMI 3.0 type of a declared variable's slot.
fn type_name(code: TypeCode, enumeration: bool) -> &'static str {
    match code {
        TypeCode::Real => "Float64",
        TypeCode::Integer if enumeration => "Enumeration",
        TypeCode::Integer => "Int32",
        TypeCode::Boolean => "Boolean",
        TypeCode::String => "String",
    }
}

/// A getter or setter of a type no variable has: an empty list is fine, any reference wrong.
fn none_of_type(h: &Handle, vrs: &[u32], wanted: &str) -> FmiResult<Status> {
    match vrs.first() {
        None => Ok(Status::Ok),
        Some(&vr) => Err(reference_error(h, vr, wanted)),
    }
}

#[cold]
fn reference_error(h: &Handle, vr: u32, wanted: &str) -> FmiError {
    if vr == h.instance.time_value_reference() {
        return FmiError::usage(format!("value reference {vr} is `time`, a Float64 (read it with fmi3GetFloat64), not {wanted}"));
    }
    match h.instance.slot_of(vr) {
        Some((variable, slot)) => FmiError::usage(format!(
            "value reference {vr} (`{}`) is {}, not {wanted}",
            variable.name,
            type_name(slot.type_code, slot.items > 0)
        )),
        None => FmiError::usage(format!("unknown value reference {vr}")),
    }
}

/// Int32 and Enumeration share the Integer slots: each must be accessed with its own
/// function (fmi3GetInt32 / fmi3GetInt64).
fn integers_of_kind(h: &Handle, vrs: &[u32], enumeration: bool) -> FmiResult<()> {
    let wanted = if enumeration { "an Enumeration (fmi3GetInt64 / fmi3SetInt64 access only Enumerations here)" } else { "an Int32" };
    for &vr in vrs {
        match h.instance.slot_of(vr) {
            Some((_, slot)) if slot.type_code == TypeCode::Integer && (slot.items > 0) == enumeration => {}
            _ => return Err(reference_error(h, vr, wanted)),
        }
    }
    Ok(())
}

fn get_float64(h: &mut Handle, vrs: &[u32], values: &mut [f64]) -> FmiResult<Status> {
    let time_vr = h.instance.time_value_reference();
    if !vrs.contains(&time_vr) {
        return ok(h.instance.get_numbers(vrs, TypeCode::Real, values, |v| v));
    }
    for (vr, value) in vrs.iter().zip(values) {
        if *vr == time_vr {
            *value = h.instance.time();
        } else {
            h.instance.get_numbers(std::slice::from_ref(vr), TypeCode::Real, std::slice::from_mut(value), |v| v)?;
        }
    }
    Ok(Status::Ok)
}

fn set_float64(h: &mut Handle, vrs: &[u32], values: &[f64]) -> FmiResult<Status> {
    if vrs.contains(&h.instance.time_value_reference()) {
        return Err(FmiError::usage("`time` is the independent variable: the step sets it, fmi3SetFloat64 cannot"));
    }
    ok(h.instance.set_numbers(vrs, values, TypeCode::Real))
}

fn unsupported(what: &str) -> FmiError {
    FmiError::usage(what.to_string())
}

const NO_CLOCKS: &str = "these FMUs have no clocks (no Clock variables, no event mode)";
const NO_EVENT_MODE: &str = "these FMUs have no event mode (hasEventMode=false)";
const CO_SIMULATION_ONLY: &str = "these FMUs offer Co-Simulation only";

fmi_functions! { Instance =>
    fn fmi3SetDebugLogging(c, logging_on: Boolean, n_categories: usize, categories: *const *const c_char) =
        F::SetDebugLogging, |h, call| {
            let pointers = slice(call, categories, n_categories, "categories")?;
            let names = pointers.iter().map(|&p| text(p, "category")).collect::<FmiResult<Vec<String>>>()?;
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            ok(h.instance.set_debug_logging(logging_on != 0, &names))
        };

    fn fmi3EnterInitializationMode(c, _tolerance_defined: Boolean, _tolerance: f64, start_time: f64, stop_time_defined: Boolean, stop_time: f64) =
        F::EnterInitializationMode, |h, _| {
            h.instance.setup_experiment(start_time, (stop_time_defined != 0).then_some(stop_time))?;
            ok(h.instance.enter_initialization_mode())
        };

    /// Without event mode, Co-Simulation goes on in Step Mode.
    fn fmi3ExitInitializationMode(c) = F::ExitInitializationMode, |h, _| ok(h.instance.exit_initialization_mode());

    fn fmi3EnterEventMode(c) = F::EnterEventMode, |_, _| Err(unsupported(NO_EVENT_MODE));

    fn fmi3Terminate(c) = F::Terminate, |h, _| ok(h.instance.terminate());

    fn fmi3Reset(c) = F::Reset, |h, _| ok(h.instance.reset());

    fn fmi3GetFloat64(c, vr: *const ValueReference, nvr: usize, value: *mut f64, n_values: usize) = F::GetFloat64, |h, call| {
        scalars(nvr, n_values)?;
        get_float64(h, slice(call, vr, nvr, "valueReferences")?, slice_mut(call, value, nvr, "values")?)
    };

    fn fmi3GetInt32(c, vr: *const ValueReference, nvr: usize, value: *mut i32, n_values: usize) = F::GetInt32, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice_mut(call, value, nvr, "values")?);
        integers_of_kind(h, vrs, false)?;
        ok(h.instance.get_numbers(vrs, TypeCode::Integer, values, |v| v as i32))
    };

    fn fmi3GetInt64(c, vr: *const ValueReference, nvr: usize, value: *mut i64, n_values: usize) = F::GetInt64, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice_mut(call, value, nvr, "values")?);
        integers_of_kind(h, vrs, true)?;
        ok(h.instance.get_numbers(vrs, TypeCode::Integer, values, |v| v as i64))
    };

    fn fmi3GetBoolean(c, vr: *const ValueReference, nvr: usize, value: *mut Boolean, n_values: usize) = F::GetBoolean, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice_mut(call, value, nvr, "values")?);
        ok(h.instance.get_numbers(vrs, TypeCode::Boolean, values, |v| (v != 0.0) as Boolean))
    };

    fn fmi3GetString(c, vr: *const ValueReference, nvr: usize, value: *mut *const c_char, n_values: usize) = F::GetString, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice_mut(call, value, nvr, "values")?);
        let strings = h.instance.get_strings(vrs)?;
        h.hand_out_strings(strings, values);
        Ok(Status::Ok)
    };

    fn fmi3GetFloat32(c, vr: *const ValueReference, nvr: usize, _value: *mut f32, n_values: usize) = F::GetFloat32, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Float32")
    };
    fn fmi3GetInt8(c, vr: *const ValueReference, nvr: usize, _value: *mut i8, n_values: usize) = F::GetInt8, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Int8")
    };
    fn fmi3GetUInt8(c, vr: *const ValueReference, nvr: usize, _value: *mut u8, n_values: usize) = F::GetUInt8, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt8")
    };
    fn fmi3GetInt16(c, vr: *const ValueReference, nvr: usize, _value: *mut i16, n_values: usize) = F::GetInt16, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Int16")
    };
    fn fmi3GetUInt16(c, vr: *const ValueReference, nvr: usize, _value: *mut u16, n_values: usize) = F::GetUInt16, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt16")
    };
    fn fmi3GetUInt32(c, vr: *const ValueReference, nvr: usize, _value: *mut u32, n_values: usize) = F::GetUInt32, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt32")
    };
    fn fmi3GetUInt64(c, vr: *const ValueReference, nvr: usize, _value: *mut u64, n_values: usize) = F::GetUInt64, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt64")
    };
    fn fmi3GetBinary(c, vr: *const ValueReference, nvr: usize, _sizes: *mut usize, _value: *mut *const Byte, n_values: usize) = F::GetBinary, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Binary")
    };
    fn fmi3GetClock(c, _vr: *const ValueReference, _nvr: usize, _value: *mut Boolean) = F::GetClock, |_, _| Err(unsupported(NO_CLOCKS));

    fn fmi3SetFloat64(c, vr: *const ValueReference, nvr: usize, value: *const f64, n_values: usize) = F::SetFloat64, |h, call| {
        scalars(nvr, n_values)?;
        set_float64(h, slice(call, vr, nvr, "valueReferences")?, slice(call, value, nvr, "values")?)
    };

    fn fmi3SetInt32(c, vr: *const ValueReference, nvr: usize, value: *const i32, n_values: usize) = F::SetInt32, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice(call, value, nvr, "values")?);
        integers_of_kind(h, vrs, false)?;
        let values: Vec<f64> = values.iter().map(|&v| f64::from(v)).collect();
        ok(h.instance.set_numbers(vrs, &values, TypeCode::Integer))
    };

    fn fmi3SetInt64(c, vr: *const ValueReference, nvr: usize, value: *const i64, n_values: usize) = F::SetInt64, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice(call, value, nvr, "values")?);
        integers_of_kind(h, vrs, true)?;
        // Enumeration values are checked against the items (1..=n), so the cast loses nothing that is accepted.
        let values: Vec<f64> = values.iter().map(|&v| v as f64).collect();
        ok(h.instance.set_numbers(vrs, &values, TypeCode::Integer))
    };

    fn fmi3SetBoolean(c, vr: *const ValueReference, nvr: usize, value: *const Boolean, n_values: usize) = F::SetBoolean, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, values) = (slice(call, vr, nvr, "valueReferences")?, slice(call, value, nvr, "values")?);
        let values: Vec<f64> = values.iter().map(|&v| if v != 0 { 1.0 } else { 0.0 }).collect();
        ok(h.instance.set_numbers(vrs, &values, TypeCode::Boolean))
    };

    fn fmi3SetString(c, vr: *const ValueReference, nvr: usize, value: *const *const c_char, n_values: usize) = F::SetString, |h, call| {
        scalars(nvr, n_values)?;
        let (vrs, pointers) = (slice(call, vr, nvr, "valueReferences")?, slice(call, value, nvr, "values")?);
        let values = pointers.iter().map(|&p| text(p, "value")).collect::<FmiResult<Vec<String>>>()?;
        ok(h.instance.set_strings(vrs, &values))
    };

    fn fmi3SetFloat32(c, vr: *const ValueReference, nvr: usize, _value: *const f32, n_values: usize) = F::SetFloat32, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Float32")
    };
    fn fmi3SetInt8(c, vr: *const ValueReference, nvr: usize, _value: *const i8, n_values: usize) = F::SetInt8, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Int8")
    };
    fn fmi3SetUInt8(c, vr: *const ValueReference, nvr: usize, _value: *const u8, n_values: usize) = F::SetUInt8, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt8")
    };
    fn fmi3SetInt16(c, vr: *const ValueReference, nvr: usize, _value: *const i16, n_values: usize) = F::SetInt16, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Int16")
    };
    fn fmi3SetUInt16(c, vr: *const ValueReference, nvr: usize, _value: *const u16, n_values: usize) = F::SetUInt16, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt16")
    };
    fn fmi3SetUInt32(c, vr: *const ValueReference, nvr: usize, _value: *const u32, n_values: usize) = F::SetUInt32, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt32")
    };
    fn fmi3SetUInt64(c, vr: *const ValueReference, nvr: usize, _value: *const u64, n_values: usize) = F::SetUInt64, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "UInt64")
    };
    fn fmi3SetBinary(c, vr: *const ValueReference, nvr: usize, _sizes: *const usize, _value: *const *const Byte, n_values: usize) = F::SetBinary, |h, call| {
        scalars(nvr, n_values)?;
        none_of_type(h, slice(call, vr, nvr, "valueReferences")?, "Binary")
    };
    fn fmi3SetClock(c, _vr: *const ValueReference, _nvr: usize, _value: *const Boolean) = F::SetClock, |_, _| Err(unsupported(NO_CLOCKS));

    fn fmi3GetNumberOfVariableDependencies(c, _vr: ValueReference, _n: *mut usize) = F::GetNumberOfVariableDependencies,
        |_, _| Err(unsupported("dependencies are in modelDescription.xml's ModelStructure (providesPerElementDependencies=false)"));
    fn fmi3GetVariableDependencies(c, _dependent: ValueReference, _element_of_dependent: *mut usize, _independents: *mut ValueReference, _element_of_independents: *mut usize, _kinds: *mut c_int, _n: usize) =
        F::GetVariableDependencies,
        |_, _| Err(unsupported("dependencies are in modelDescription.xml's ModelStructure (providesPerElementDependencies=false)"));

    fn fmi3GetFMUState(c, state: *mut FmuState) = F::GetFMUState, |h, call| h.get_fmu_state(out(call, state, "FMUState")?);

    fn fmi3SetFMUState(c, state: FmuState) = F::SetFMUState, |h, _| h.set_fmu_state(state);

    fn fmi3FreeFMUState(c, state: *mut FmuState) = F::FreeFMUState, |h, _| h.free_fmu_state(state.as_mut());

    fn fmi3SerializedFMUStateSize(c, state: FmuState, size: *mut usize) = F::SerializedFMUStateSize, |h, call| {
        *out(call, size, "size")? = h.serialized_size(state)?;
        Ok(Status::Ok)
    };

    fn fmi3SerializeFMUState(c, state: FmuState, serialized: *mut Byte, size: usize) = F::SerializeFMUState,
        |h, call| h.serialize_into(state, call, serialized, size);

    fn fmi3DeserializeFMUState(c, serialized: *const Byte, size: usize, state: *mut FmuState) = F::DeserializeFMUState, |h, call| {
        let bytes = slice(call, serialized, size, "serializedState")?;
        h.deserialize_into(bytes, out(call, state, "FMUState")?)
    };

    fn fmi3GetDirectionalDerivative(c, _unknowns: *const ValueReference, _n_unknowns: usize, _knowns: *const ValueReference, _n_knowns: usize, _seed: *const f64, _n_seed: usize, _sensitivity: *mut f64, _n_sensitivity: usize) =
        F::GetDirectionalDerivative, |_, _| Err(unsupported("directional derivatives are not provided (providesDirectionalDerivatives=false)"));
    fn fmi3GetAdjointDerivative(c, _unknowns: *const ValueReference, _n_unknowns: usize, _knowns: *const ValueReference, _n_knowns: usize, _seed: *const f64, _n_seed: usize, _sensitivity: *mut f64, _n_sensitivity: usize) =
        F::GetAdjointDerivative, |_, _| Err(unsupported("adjoint derivatives are not provided (providesAdjointDerivatives=false)"));

    fn fmi3EnterConfigurationMode(c) = F::EnterConfigurationMode,
        |_, _| Err(unsupported("these FMUs have no structural parameters: there is nothing to configure"));
    fn fmi3ExitConfigurationMode(c) = F::ExitConfigurationMode, |_, _| Err(unsupported("configuration mode is never entered"));

    fn fmi3GetIntervalDecimal(c, _vr: *const ValueReference, _nvr: usize, _intervals: *mut f64, _qualifiers: *mut c_int) = F::GetIntervalDecimal, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3GetIntervalFraction(c, _vr: *const ValueReference, _nvr: usize, _counters: *mut u64, _resolutions: *mut u64, _qualifiers: *mut c_int) = F::GetIntervalFraction, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3GetShiftDecimal(c, _vr: *const ValueReference, _nvr: usize, _shifts: *mut f64) = F::GetShiftDecimal, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3GetShiftFraction(c, _vr: *const ValueReference, _nvr: usize, _counters: *mut u64, _resolutions: *mut u64) = F::GetShiftFraction, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3SetIntervalDecimal(c, _vr: *const ValueReference, _nvr: usize, _intervals: *const f64) = F::SetIntervalDecimal, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3SetIntervalFraction(c, _vr: *const ValueReference, _nvr: usize, _counters: *const u64, _resolutions: *const u64) = F::SetIntervalFraction, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3SetShiftDecimal(c, _vr: *const ValueReference, _nvr: usize, _shifts: *const f64) = F::SetShiftDecimal, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3SetShiftFraction(c, _vr: *const ValueReference, _nvr: usize, _counters: *const u64, _resolutions: *const u64) = F::SetShiftFraction, |_, _| Err(unsupported(NO_CLOCKS));
    fn fmi3EvaluateDiscreteStates(c) = F::EvaluateDiscreteStates, |_, _| Err(unsupported(NO_EVENT_MODE));
    fn fmi3UpdateDiscreteStates(c, _update_again: *mut Boolean, _terminate: *mut Boolean, _nominals_changed: *mut Boolean, _values_changed: *mut Boolean, _next_event_defined: *mut Boolean, _next_event: *mut f64) =
        F::UpdateDiscreteStates, |_, _| Err(unsupported(NO_EVENT_MODE));

    fn fmi3EnterContinuousTimeMode(c) = F::EnterContinuousTimeMode, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3CompletedIntegratorStep(c, _no_set_prior: Boolean, _enter_event_mode: *mut Boolean, _terminate: *mut Boolean) = F::CompletedIntegratorStep, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3SetTime(c, _time: f64) = F::SetTime, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3SetContinuousStates(c, _x: *const f64, _nx: usize) = F::SetContinuousStates, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3GetContinuousStateDerivatives(c, _dx: *mut f64, _nx: usize) = F::GetContinuousStateDerivatives, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3GetEventIndicators(c, _z: *mut f64, _nz: usize) = F::GetEventIndicators, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3GetContinuousStates(c, _x: *mut f64, _nx: usize) = F::GetContinuousStates, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3GetNominalsOfContinuousStates(c, _nominals: *mut f64, _nx: usize) = F::GetNominalsOfContinuousStates, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3GetNumberOfEventIndicators(c, _n: *mut usize) = F::GetNumberOfEventIndicators, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
    fn fmi3GetNumberOfContinuousStates(c, _n: *mut usize) = F::GetNumberOfContinuousStates, |_, _| Err(unsupported(CO_SIMULATION_ONLY));

    fn fmi3EnterStepMode(c) = F::EnterStepMode, |_, _| Err(unsupported(NO_EVENT_MODE));
    fn fmi3GetOutputDerivatives(c, _vr: *const ValueReference, _nvr: usize, _orders: *const i32, _values: *mut f64, _n_values: usize) =
        F::GetOutputDerivatives, |_, _| Err(unsupported("output derivatives are not provided (maxOutputDerivativeOrder=0)"));

    /// Never an event, an early return or a request to terminate: the flags are written
    /// false and the last successful time is the instance's time after the call.
    fn fmi3DoStep(c, current_communication_point: f64, step_size: f64, _no_set_prior: Boolean, event_handling_needed: *mut Boolean, terminate_simulation: *mut Boolean, early_return: *mut Boolean, last_successful_time: *mut f64) =
        F::DoStep, |h, call| {
            let (event, terminate) = (out(call, event_handling_needed, "eventHandlingNeeded")?, out(call, terminate_simulation, "terminateSimulation")?);
            let (early, last) = (out(call, early_return, "earlyReturn")?, out(call, last_successful_time, "lastSuccessfulTime")?);
            let result = h.instance.do_step(current_communication_point, step_size);
            (*event, *terminate, *early, *last) = (0, 0, 0, h.instance.time());
            ok(result)
        };

    fn fmi3ActivateModelPartition(c, _clock: ValueReference, _activation_time: f64) = F::ActivateModelPartition, |_, _| Err(unsupported(CO_SIMULATION_ONLY));
}

// The functions the importer calls have the types crates/fmi3 declares for both sides: a
// signature that drifted is a compile error here.
const _: () = {
    let _: fmi3::GetVersionFn = fmi3GetVersion;
    let _: fmi3::InstantiateCoSimulationFn = fmi3InstantiateCoSimulation;
    let _: fmi3::FreeInstanceFn = fmi3FreeInstance;
    let _: fmi3::SetDebugLoggingFn = fmi3SetDebugLogging;
    let _: fmi3::EnterInitializationModeFn = fmi3EnterInitializationMode;
    let _: [fmi3::InstanceFn; 3] = [fmi3ExitInitializationMode, fmi3Terminate, fmi3Reset];
    let _: fmi3::GetFn<f64> = fmi3GetFloat64;
    let _: fmi3::SetFn<f64> = fmi3SetFloat64;
    let _: fmi3::GetFn<f32> = fmi3GetFloat32;
    let _: fmi3::SetFn<f32> = fmi3SetFloat32;
    let _: fmi3::GetFn<i8> = fmi3GetInt8;
    let _: fmi3::SetFn<i8> = fmi3SetInt8;
    let _: fmi3::GetFn<u8> = fmi3GetUInt8;
    let _: fmi3::SetFn<u8> = fmi3SetUInt8;
    let _: fmi3::GetFn<i16> = fmi3GetInt16;
    let _: fmi3::SetFn<i16> = fmi3SetInt16;
    let _: fmi3::GetFn<u16> = fmi3GetUInt16;
    let _: fmi3::SetFn<u16> = fmi3SetUInt16;
    let _: fmi3::GetFn<i32> = fmi3GetInt32;
    let _: fmi3::SetFn<i32> = fmi3SetInt32;
    let _: fmi3::GetFn<u32> = fmi3GetUInt32;
    let _: fmi3::SetFn<u32> = fmi3SetUInt32;
    let _: fmi3::GetFn<i64> = fmi3GetInt64;
    let _: fmi3::SetFn<i64> = fmi3SetInt64;
    let _: fmi3::GetFn<u64> = fmi3GetUInt64;
    let _: fmi3::SetFn<u64> = fmi3SetUInt64;
    let _: fmi3::GetFn<Boolean> = fmi3GetBoolean;
    let _: fmi3::SetFn<Boolean> = fmi3SetBoolean;
    let _: fmi3::GetFn<*const c_char> = fmi3GetString;
    let _: fmi3::SetFn<*const c_char> = fmi3SetString;
    let _: [fmi3::GetFmuStateFn; 2] = [fmi3GetFMUState, fmi3FreeFMUState];
    let _: fmi3::SetFmuStateFn = fmi3SetFMUState;
    let _: fmi3::SerializedFmuStateSizeFn = fmi3SerializedFMUStateSize;
    let _: fmi3::SerializeFmuStateFn = fmi3SerializeFMUState;
    let _: fmi3::DeserializeFmuStateFn = fmi3DeserializeFMUState;
    let _: fmi3::DoStepFn = fmi3DoStep;
};
