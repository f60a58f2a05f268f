//! The 34 functions of the FMI 2.0 Co-Simulation C API, as one list over the core of
//! `abi`: each translates pointers and calls `Instance`.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::catch_unwind;

use super::{fmi_functions, instantiate, ok, out, resource_directory, slice, slice_mut, text};
use crate::fsm::Function;
use crate::instance::{FmiError, FmiResult, LogSink, Status};
use crate::models::{ModelKind, TypeCode};

use fmi2::LoggerFn;
pub use fmi2::{Boolean as FmiBoolean, CallbackFunctions, Component, FmuState, ValueReference};

/// The importer's logger. The importer owns the environment pointer and calls an instance
/// from one thread at a time, so handing the sink to that thread is sound.
#[derive(Clone)]
struct CallbackSink {
    logger: Option<LoggerFn>,
    environment: *mut c_void,
    instance_name: CString,
}

// SAFETY: the logger is a C function pointer and the environment an opaque pointer the importer owns; the FMI
// contract lets the instance call them from whichever thread calls the instance, one at a time.
unsafe impl Send for CallbackSink {}

impl LogSink for CallbackSink {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(logger) = self.logger {
            let category = super::c_string(category);
            let message = super::c_text(message);
            // SAFETY: the importer gave us this logger with its environment for exactly this.
            unsafe { logger(self.environment, self.instance_name.as_ptr(), status as c_int, category.as_ptr(), message.as_ptr()) };
        }
    }
}

static TYPES_PLATFORM: &CStr = c"default";
static VERSION: &CStr = c"2.0";

/// The types platform this binary was compiled for (`default`), a static string.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

/// The FMI version (`2.0`), a static string.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    VERSION.as_ptr()
}

/// # Safety
/// Strings null or NUL-terminated, `functions` null or valid for the call (module docs).
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: FmiBoolean,
    logging_on: FmiBoolean,
) -> Component {
    let result = catch_unwind(|| {
        // SAFETY: null or the importer's callback struct.
        let functions = unsafe { functions.as_ref() };
        // SAFETY: null or a NUL-terminated string.
        let name = unsafe { text(instance_name, "instanceName") }.ok();
        let sink = CallbackSink {
            logger: functions.and_then(|f| f.logger),
            environment: functions.map_or(std::ptr::null_mut(), |f| f.component_environment),
            instance_name: super::c_string(&name.clone().unwrap_or_default()),
        };
        let fail = |message: String| {
            sink.log(Status::Error, "logStatusError", &format!("fmi2Instantiate: {message}"));
            std::ptr::null_mut()
        };
        let Some(name) = name else { return fail("instanceName is a null pointer or not UTF-8".into()) };
        if fmu_type != fmi2::CO_SIMULATION {
            return fail(format!("fmuType {fmu_type}: this FMU supports Co-Simulation ({}) only", fmi2::CO_SIMULATION));
        }
        // SAFETY: null or a NUL-terminated string.
        let guid = match unsafe { text(guid, "fmuGUID") } {
            Ok(g) => g,
            Err(e) => return fail(e.message.clone()),
        };
        let registered = match ModelKind::for_guid(&guid) {
            Ok(registered) => registered,
            Err(why) => return fail(why.to_string()),
        };
        // SAFETY: null or a NUL-terminated string.
        let resources = match unsafe { text(resource_location, "fmuResourceLocation") } {
            Ok(uri) => {
                let dir = resource_directory(&uri);
                if dir.is_none() {
                    sink.log(
                        Status::Warning,
                        "logStatusWarning",
                        &format!("fmi2Instantiate: fmuResourceLocation `{uri}` is no local file URI; resources/ will not be found"),
                    );
                }
                dir
            }
            Err(_) => None,
        };
        let alarm = Box::new(sink.clone());
        instantiate(registered, &name, resources, logging_on != 0, Box::new(sink), alarm)
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// The FMI 2.0 contract of the `abi` module's docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    // SAFETY: the FMI contract; the importer does not use `c` after freeing it.
    unsafe { super::free_instance(c, Function::FreeInstance) }
}

fn no_such_status(kind: c_int, type_name: &str) -> FmiError {
    FmiError::discard(format!("status kind {kind} has no {type_name} value here (steps are synchronous)"))
}

fmi_functions! { Component =>
    fn fmi2SetDebugLogging(c, logging_on: FmiBoolean, n_categories: usize, categories: *const *const c_char) =
        Function::SetDebugLogging, |h, call| {
            let pointers = slice(call, categories, n_categories, "categories")?;
            let names = pointers.iter().map(|&p| text(p, "category")).collect::<FmiResult<Vec<String>>>()?;
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            ok(h.instance.set_debug_logging(logging_on != 0, &names))
        };

    fn fmi2SetupExperiment(c, _tolerance_defined: FmiBoolean, _tolerance: f64, start_time: f64, stop_time_defined: FmiBoolean, stop_time: f64) =
        Function::SetupExperiment, |h, _| ok(h.instance.setup_experiment(start_time, (stop_time_defined != 0).then_some(stop_time)));

    fn fmi2EnterInitializationMode(c) = Function::EnterInitializationMode, |h, _| ok(h.instance.enter_initialization_mode());

    fn fmi2ExitInitializationMode(c) = Function::ExitInitializationMode, |h, _| ok(h.instance.exit_initialization_mode());

    fn fmi2Terminate(c) = Function::Terminate, |h, _| ok(h.instance.terminate());

    fn fmi2Reset(c) = Function::Reset, |h, _| ok(h.instance.reset());

    fn fmi2GetReal(c, vr: *const ValueReference, nvr: usize, value: *mut f64) = Function::GetReal, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
        ok(h.instance.get_numbers(vrs, TypeCode::Real, values, |v| v))
    };

    fn fmi2GetInteger(c, vr: *const ValueReference, nvr: usize, value: *mut c_int) = Function::GetInteger, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
        ok(h.instance.get_numbers(vrs, TypeCode::Integer, values, |v| v as c_int))
    };

    fn fmi2GetBoolean(c, vr: *const ValueReference, nvr: usize, value: *mut FmiBoolean) = Function::GetBoolean, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
        ok(h.instance.get_numbers(vrs, TypeCode::Boolean, values, |v| (v != 0.0) as FmiBoolean))
    };

    fn fmi2GetString(c, vr: *const ValueReference, nvr: usize, value: *mut *const c_char) = Function::GetString, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
        let strings = h.instance.get_strings(vrs)?;
        h.hand_out_strings(strings, values);
        Ok(Status::Ok)
    };

    fn fmi2SetReal(c, vr: *const ValueReference, nvr: usize, value: *const f64) = Function::SetReal, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
        ok(h.instance.set_numbers(vrs, values, TypeCode::Real))
    };

    fn fmi2SetInteger(c, vr: *const ValueReference, nvr: usize, value: *const c_int) = Function::SetInteger, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
        let values: Vec<f64> = values.iter().map(|&v| v as f64).collect();
        ok(h.instance.set_numbers(vrs, &values, TypeCode::Integer))
    };

    fn fmi2SetBoolean(c, vr: *const ValueReference, nvr: usize, value: *const FmiBoolean) = Function::SetBoolean, |h, call| {
        let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
        let values: Vec<f64> = values.iter().map(|&v| if v != 0 { 1.0 } else { 0.0 }).collect();
        ok(h.instance.set_numbers(vrs, &values, TypeCode::Boolean))
    };

    fn fmi2SetString(c, vr: *const ValueReference, nvr: usize, value: *const *const c_char) = Function::SetString, |h, call| {
        let (vrs, pointers) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
        let values = pointers.iter().map(|&p| text(p, "value")).collect::<FmiResult<Vec<String>>>()?;
        ok(h.instance.set_strings(vrs, &values))
    };

    fn fmi2GetFMUstate(c, state: *mut FmuState) = Function::GetFMUstate, |h, call| h.get_fmu_state(out(call, state, "FMUstate")?);

    fn fmi2SetFMUstate(c, state: FmuState) = Function::SetFMUstate, |h, _| h.set_fmu_state(state);

    fn fmi2FreeFMUstate(c, state: *mut FmuState) = Function::FreeFMUstate, |h, _| h.free_fmu_state(state.as_mut());

    fn fmi2SerializedFMUstateSize(c, state: FmuState, size: *mut usize) = Function::SerializedFMUstateSize, |h, call| {
        *out(call, size, "size")? = h.serialized_size(state)?;
        Ok(Status::Ok)
    };

    fn fmi2SerializeFMUstate(c, state: FmuState, serialized: *mut c_char, size: usize) = Function::SerializeFMUstate, |h, call| {
        h.serialize_into(state, call, serialized as *mut u8, size)
    };

    fn fmi2DeSerializeFMUstate(c, serialized: *const c_char, size: usize, state: *mut FmuState) = Function::DeSerializeFMUstate, |h, call| {
        let bytes = slice(call, serialized as *const u8, size, "serializedState")?;
        h.deserialize_into(bytes, out(call, state, "FMUstate")?)
    };

    fn fmi2GetDirectionalDerivative(c, _unknown: *const ValueReference, _n_unknown: usize, _known: *const ValueReference, _n_known: usize, _dv_known: *const f64, _dv_unknown: *mut f64) =
        Function::GetDirectionalDerivative, |_, _| Err(FmiError::usage("directional derivatives are not provided (providesDirectionalDerivative=false)"));

    fn fmi2SetRealInputDerivatives(c, _vr: *const ValueReference, _nvr: usize, _order: *const c_int, _value: *const f64) =
        Function::SetRealInputDerivatives, |_, _| Err(FmiError::usage("input derivatives are not supported (canInterpolateInputs=false)"));

    fn fmi2GetRealOutputDerivatives(c, _vr: *const ValueReference, _nvr: usize, _order: *const c_int, _value: *mut f64) =
        Function::GetRealOutputDerivatives, |_, _| Err(FmiError::usage("output derivatives are not provided (maxOutputDerivativeOrder=0)"));

    fn fmi2DoStep(c, current_communication_point: f64, step_size: f64, _no_set_fmu_state_prior: FmiBoolean) =
        Function::DoStep, |h, _| ok(h.instance.do_step(current_communication_point, step_size));

    /// Steps are synchronous, so the table never lets this through; kept for the importer.
    fn fmi2CancelStep(c) = Function::CancelStep, |_, _| Err(FmiError::usage("no asynchronous step to cancel"));

    fn fmi2GetStatus(c, kind: c_int, value: *mut c_int) = Function::GetStatus, |_, call| match kind {
        fmi2::DO_STEP_STATUS => {
            *out(call, value, "value")? = Status::Ok as c_int;
            Ok(Status::Ok)
        }
        // fmi2PendingStatus has no answer here: steps never pend.
        other => Err(no_such_status(other, "fmi2Status")),
    };

    fn fmi2GetRealStatus(c, kind: c_int, value: *mut f64) = Function::GetRealStatus, |h, call| match kind {
        fmi2::LAST_SUCCESSFUL_TIME => {
            *out(call, value, "value")? = h.instance.time();
            Ok(Status::Ok)
        }
        other => Err(no_such_status(other, "Real")),
    };

    fn fmi2GetIntegerStatus(c, kind: c_int, _value: *mut c_int) = Function::GetIntegerStatus, |_, _| Err(no_such_status(kind, "Integer"));

    fn fmi2GetBooleanStatus(c, kind: c_int, value: *mut FmiBoolean) = Function::GetBooleanStatus, |_, call| match kind {
        // The slave never asks the master to stop.
        fmi2::TERMINATED => {
            *out(call, value, "value")? = 0;
            Ok(Status::Ok)
        }
        other => Err(no_such_status(other, "Boolean")),
    };

    fn fmi2GetStringStatus(c, kind: c_int, _value: *mut *const c_char) = Function::GetStringStatus, |_, _| Err(no_such_status(kind, "String"));
}

// Every function above has the type the standard gives it (declared once, in crates/fmi2, as
// the importer calls it): a signature that drifted is a compile error here.
const _: () = {
    use fmi2::functions as f;
    let _: f::GetTypesPlatform = fmi2GetTypesPlatform;
    let _: f::GetVersion = fmi2GetVersion;
    let _: f::SetDebugLogging = fmi2SetDebugLogging;
    let _: f::Instantiate = fmi2Instantiate;
    let _: f::FreeInstance = fmi2FreeInstance;
    let _: f::SetupExperiment = fmi2SetupExperiment;
    let _: [f::OneArg; 5] = [fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2Terminate, fmi2Reset, fmi2CancelStep];
    let _: f::GetReal = fmi2GetReal;
    let _: f::GetInteger = fmi2GetInteger;
    let _: f::GetBoolean = fmi2GetBoolean;
    let _: f::GetString = fmi2GetString;
    let _: f::SetReal = fmi2SetReal;
    let _: f::SetInteger = fmi2SetInteger;
    let _: f::SetBoolean = fmi2SetBoolean;
    let _: f::SetString = fmi2SetString;
    let _: [f::GetFmuState; 2] = [fmi2GetFMUstate, fmi2FreeFMUstate];
    let _: f::SetFmuState = fmi2SetFMUstate;
    let _: f::SerializedFmuStateSize = fmi2SerializedFMUstateSize;
    let _: f::SerializeFmuState = fmi2SerializeFMUstate;
    let _: f::DeserializeFmuState = fmi2DeSerializeFMUstate;
    let _: f::GetDirectionalDerivative = fmi2GetDirectionalDerivative;
    let _: f::SetRealInputDerivatives = fmi2SetRealInputDerivatives;
    let _: f::GetRealOutputDerivatives = fmi2GetRealOutputDerivatives;
    let _: f::DoStep = fmi2DoStep;
    let _: f::GetStatus = fmi2GetStatus;
    let _: f::GetRealStatus = fmi2GetRealStatus;
    let _: f::GetIntegerStatus = fmi2GetIntegerStatus;
    let _: f::GetBooleanStatus = fmi2GetBooleanStatus;
    let _: f::GetStringStatus = fmi2GetStringStatus;
};
