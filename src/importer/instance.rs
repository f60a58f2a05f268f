//! One instance of an FMU of either FMI version: the callbacks it is given (FMI 2.0: a logger
//! that formats printf-style messages in C, calloc and free; FMI 3.0: a logMessage callback),
//! the calls of the standard as safe methods, and its errors named by function and status.
//!
//! The methods are FMI 2.0's (get_real, set_integer, ...), as the master calls them; for an
//! FMI 3.0 FMU each becomes the call of the variable's FMI 3.0 type (Float64, Int32, ...,
//! Enumeration through Int64), fmi2SetupExperiment's experiment is passed on to
//! fmi3EnterInitializationMode, and fmi3DoStep's terminateSimulation and earlyReturn are
//! reported as FMI 2.0's Discard is (a step not completed; `terminated` and
//! `last_successful_time` then answer from what the step returned).
//!
//! (Over 600 lines: one small method per call of the standard, each choosing its FMI 2.0 or
//! 3.0 function in place; split by version, every method and its checks would be written twice.)

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::io::Write;
use std::sync::Arc;

use fmi2::{CallbackFunctions, Status};
use fmi2::{
    DISCARD as FMI2_DISCARD, FATAL as FMI2_FATAL, LAST_SUCCESSFUL_TIME as FMI2_LAST_SUCCESSFUL_TIME, STATUS_NAMES,
    TERMINATED as FMI2_TERMINATED,
};
use model_description::{ScalarVariable, VariableKind};

use super::library::{Api, Functions3};
use super::{fail, status_name_of, Fmu, ImportErrorKind, LogTarget, Result, Type3};

extern "C" {
    /// src/fmi2_logger.c: formats the printf-style message and calls `derating_log_text`.
    fn derating_fmi2_logger(env: *mut c_void, instance: *const c_char, status: c_int, category: *const c_char, message: *const c_char, ...);
}

pub(super) struct LogContext {
    fmu: String,
    /// The instance's name: FMI 3.0's logMessage does not pass it.
    instance: String,
    target: LogTarget,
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
    // SAFETY: the FMU passes its instance's name (or null), as FMI 2.0's logger gets it.
    unsafe { deliver(env, Some(instance), status, category, text) }
}

/// FMI 3.0's logMessage callback: the message is text, not a format.
unsafe extern "C" fn log_message3(env: *mut c_void, status: fmi3::Status, category: *const c_char, message: *const c_char) {
    // SAFETY: as for `deliver`: the environment is our LogContext, the strings the FMU's.
    unsafe { deliver(env, None, status, category, message) }
}

/// Writes one log line; `instance` is None for FMI 3.0, whose context names the instance.
///
/// # Safety
/// `env` is null or a LogContext this importer registered; the strings are null or
/// NUL-terminated (FMI 2.0, 2.1.5; FMI 3.0, 2.2.5).
unsafe fn deliver(env: *mut c_void, instance: Option<*const c_char>, status: c_int, category: *const c_char, text: *const c_char) {
    let _ = std::panic::catch_unwind(|| {
        // SAFETY: non-null (checked); the FMU passes NUL-terminated strings to its logger.
        let read = |p: *const c_char| if p.is_null() { String::new() } else { unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned() };
        // SAFETY: env is the LogContext this importer registered with the instance.
        let Some(context) = (unsafe { (env as *const LogContext).as_ref() }) else { return };
        let status = STATUS_NAMES.get(status as usize).copied().unwrap_or("?");
        let instance = instance.map_or_else(|| context.instance.clone(), read);
        let line = format!("[{}:{instance}] {status} {}: {}", context.fmu, read(category), read(text));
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
    component: *mut c_void,
    pub name: String,
    /// The FMU returned Fatal: no function of it may be called again, not even the free
    /// function (FMI 2.0, 2.1.3; FMI 3.0, 2.2.3).
    fatal: std::cell::Cell<bool>,
    /// FMI 3.0: the experiment fmi3EnterInitializationMode takes (start, stop).
    experiment: (f64, Option<f64>),
    /// FMI 3.0: what the last fmi3DoStep returned: terminateSimulation and lastSuccessfulTime.
    last_step: (bool, f64),
    _callbacks: Option<Box<CallbackFunctions>>,
    _log: Box<LogContext>,
}

// SAFETY: an instance is used by one thread at a time (&mut self on every call that steps it).
unsafe impl Send for Instance {}

/// What the master's FMI 2.0-shaped calls become for an FMI 3.0 FMU: a call per type.
macro_rules! get3 {
    ($self:ident, $f:ident, $getter:ident, $name:literal, $ty:ty, $vr:expr) => {{
        let mut value: [$ty; 1] = Default::default();
        // SAFETY: a live instance, one value reference and a buffer of one value.
        let status = unsafe { ($f.$getter)($self.component, $vr.as_ptr(), 1, value.as_mut_ptr(), 1) };
        $self.check($name, status)?;
        value[0]
    }};
}

macro_rules! set3 {
    ($self:ident, $f:ident, $setter:ident, $name:literal, $value:expr, $vr:expr) => {{
        let value = [$value];
        // SAFETY: a live instance, one value reference and a buffer of one value.
        let status = unsafe { ($f.$setter)($self.component, $vr.as_ptr(), 1, value.as_ptr(), 1) };
        $self.check($name, status)
    }};
}

impl Instance {
    pub fn new(fmu: &Arc<Fmu>, name: &str, logging_on: bool, target: LogTarget) -> Result<Instance> {
        let log = Box::new(LogContext { fmu: fmu.description.model_name.clone(), instance: name.into(), target });
        let environment = &*log as *const LogContext as *mut c_void;
        let c_name = CString::new(name).or_else(|_| fail(&fmu.path, ImportErrorKind::Value, "instance name contains NUL"))?;
        let guid = CString::new(fmu.description.guid.as_str())
            .or_else(|_| fail(&fmu.path, ImportErrorKind::ModelDescription, "GUID contains NUL"))?;
        let (component, callbacks, function) = match fmu.api() {
            Api::V2(f) => {
                // calloc and free, as fmpy and the FMI Library pass them: FMUs from the FMI 2.0
                // sample template refuse to instantiate without them, and some allocate through
                // them unchecked.
                let callbacks = Box::new(CallbackFunctions {
                    logger: Some(derating_fmi2_logger),
                    allocate_memory: Some(libc::calloc),
                    free_memory: Some(libc::free),
                    step_finished: None,
                    component_environment: environment,
                });
                let resources =
                    CString::new(fmu.resources_uri()).or_else(|_| fail(&fmu.path, ImportErrorKind::Value, "resource path contains NUL"))?;
                // SAFETY: all pointers are valid NUL-terminated strings or our boxed callbacks, which outlive the instance.
                let component = unsafe {
                    (f.instantiate)(
                        c_name.as_ptr(),
                        fmi2::CO_SIMULATION,
                        guid.as_ptr(),
                        resources.as_ptr(),
                        &*callbacks,
                        0,
                        logging_on as c_int,
                    )
                };
                (component, Some(callbacks), "fmi2Instantiate")
            }
            Api::V3(f) => {
                let resources = CString::new(fmu.resources_path())
                    .or_else(|_| fail(&fmu.path, ImportErrorKind::Value, "resource path contains NUL"))?;
                // No event mode, no early return, no intermediate variables: the importer steps
                // from communication point to communication point.
                // SAFETY: valid NUL-terminated strings; the environment is our boxed LogContext, which outlives the instance.
                let component = unsafe {
                    (f.instantiate)(
                        c_name.as_ptr(),
                        guid.as_ptr(),
                        resources.as_ptr(),
                        0,
                        logging_on as u8,
                        0,
                        0,
                        std::ptr::null(),
                        0,
                        environment,
                        Some(log_message3),
                        None,
                    )
                };
                (component, None, "fmi3InstantiateCoSimulation")
            }
        };
        if component.is_null() {
            return fail(&fmu.path, ImportErrorKind::FmuCall, format!("{function} failed for instance `{name}`"));
        }
        Ok(Instance {
            fmu: fmu.clone(),
            component,
            name: name.into(),
            fatal: std::cell::Cell::new(false),
            experiment: (0.0, None),
            last_step: (false, f64::NAN),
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
        fail(
            &self.fmu.path,
            ImportErrorKind::FmuCall,
            format!("{function} on `{}` returned {}", self.name, status_name_of(self.fmu.fmi_major(), status)),
        )
    }

    /// The FMU asks the master to end the simulation: fmi2GetBooleanStatus(fmi2Terminated),
    /// or the last fmi3DoStep's terminateSimulation.
    pub fn terminated(&mut self) -> Result<bool> {
        let f = match self.fmu.api() {
            Api::V2(f) => f,
            Api::V3(_) => return Ok(self.last_step.0),
        };
        let mut value: c_int = 0;
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (f.get_boolean_status)(self.component, FMI2_TERMINATED, &mut value) };
        self.check("fmi2GetBooleanStatus(fmi2Terminated)", status)?;
        Ok(value != 0)
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime), or the last fmi3DoStep's lastSuccessfulTime.
    pub fn last_successful_time(&mut self) -> Result<f64> {
        let f = match self.fmu.api() {
            Api::V2(f) => f,
            Api::V3(_) => return Ok(self.last_step.1),
        };
        let mut value = f64::NAN;
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (f.get_real_status)(self.component, FMI2_LAST_SUCCESSFUL_TIME, &mut value) };
        self.check("fmi2GetRealStatus(fmi2LastSuccessfulTime)", status)?;
        Ok(value)
    }

    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<()> {
        let f = match self.fmu.api() {
            Api::V2(f) => f,
            Api::V3(_) => {
                self.experiment = (start_time, stop_time);
                return Ok(());
            }
        };
        // SAFETY: a live component (here and in every method below).
        let status =
            unsafe { (f.setup_experiment)(self.component, 0, 0.0, start_time, stop_time.is_some() as c_int, stop_time.unwrap_or(0.0)) };
        self.check("fmi2SetupExperiment", status)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        match self.fmu.api() {
            // SAFETY: a live component of this FMU's library (freed only when the Instance drops).
            Api::V2(f) => self.check("fmi2EnterInitializationMode", unsafe { (f.enter_initialization_mode)(self.component) }),
            Api::V3(f) => {
                let (start, stop) = self.experiment;
                // SAFETY: a live instance of this FMU's library (freed only when the Instance drops).
                let status =
                    unsafe { (f.enter_initialization_mode)(self.component, 0, 0.0, start, stop.is_some() as u8, stop.unwrap_or(0.0)) };
                self.check("fmi3EnterInitializationMode", status)
            }
        }
    }

    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        let (function, status) = match self.fmu.api() {
            // SAFETY: a live component of this FMU's library (freed only when the Instance drops).
            Api::V2(f) => ("fmi2ExitInitializationMode", unsafe { (f.exit_initialization_mode)(self.component) }),
            // SAFETY: as above.
            Api::V3(f) => ("fmi3ExitInitializationMode", unsafe { (f.exit_initialization_mode)(self.component) }),
        };
        self.check(function, status)
    }

    pub fn terminate(&mut self) -> Result<()> {
        let (function, status) = match self.fmu.api() {
            // SAFETY: a live component of this FMU's library (freed only when the Instance drops).
            Api::V2(f) => ("fmi2Terminate", unsafe { (f.terminate)(self.component) }),
            // SAFETY: as above.
            Api::V3(f) => ("fmi3Terminate", unsafe { (f.terminate)(self.component) }),
        };
        self.check(function, status)
    }

    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        assert_eq!(vrs.len(), out.len());
        match self.fmu.api() {
            Api::V2(f) => {
                // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the
                // pointers are to buffers of the lengths passed, valid for the call.
                let status = unsafe { (f.get_real)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
                self.check("fmi2GetReal", status)
            }
            Api::V3(f) if !self.fmu.has_float32 => {
                // SAFETY: as above; nValues = nValueReferences: scalars.
                let status = unsafe { (f.get_float64)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len()) };
                self.check("fmi3GetFloat64", status)
            }
            Api::V3(_) => {
                for (vr, o) in vrs.iter().zip(out) {
                    *o = self.get3(*vr)?;
                }
                Ok(())
            }
        }
    }

    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        assert_eq!(vrs.len(), values.len());
        match self.fmu.api() {
            Api::V2(f) => {
                // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the
                // pointers are to buffers of the lengths passed, valid for the call.
                let status = unsafe { (f.set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
                self.check("fmi2SetReal", status)
            }
            Api::V3(f) if !self.fmu.has_float32 => {
                // SAFETY: as above; nValues = nValueReferences: scalars.
                let status = unsafe { (f.set_float64)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len()) };
                self.check("fmi3SetFloat64", status)
            }
            Api::V3(_) => vrs.iter().zip(values).try_for_each(|(vr, v)| self.set3(*vr, *v)),
        }
    }

    #[inline]
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        assert_eq!(vrs.len(), out.len());
        let f = match self.fmu.api() {
            Api::V2(f) => f,
            Api::V3(_) => {
                for (vr, o) in vrs.iter().zip(out) {
                    let value = self.get3(*vr)?;
                    *o = self.fits_i32(*vr, value)?;
                }
                return Ok(());
            }
        };
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (f.get_integer)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetInteger", status)
    }

    #[cold]
    fn fits_i32(&self, vr: u32, value: f64) -> Result<i32> {
        if value.fract() == 0.0 && (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&value) {
            return Ok(value as i32);
        }
        fail(
            &self.fmu.path,
            ImportErrorKind::Value,
            format!("value reference {vr} holds {value}, beyond an fmi2Integer: read it with get_number"),
        )
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        assert_eq!(vrs.len(), values.len());
        let f = match self.fmu.api() {
            Api::V2(f) => f,
            Api::V3(_) => return vrs.iter().zip(values).try_for_each(|(vr, v)| self.set3(*vr, f64::from(*v))),
        };
        // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the pointers
        // are to buffers of the lengths passed, valid for the call.
        let status = unsafe { (f.set_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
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

    /// Boolean values as FMI 2.0's C API gives them (0 is false), into a caller's buffer.
    #[inline]
    pub fn get_boolean_raw(&mut self, vrs: &[u32], out: &mut [c_int]) -> Result<()> {
        assert_eq!(vrs.len(), out.len());
        match self.fmu.api() {
            Api::V2(f) => {
                // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the
                // pointers are to buffers of the lengths passed, valid for the call.
                let status = unsafe { (f.get_boolean)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
                self.check("fmi2GetBoolean", status)
            }
            Api::V3(f) => {
                let mut bytes = vec![0u8; vrs.len()];
                // SAFETY: as above, with a buffer of fmi3Boolean (one byte each).
                let status = unsafe { (f.get_boolean)(self.component, vrs.as_ptr(), vrs.len(), bytes.as_mut_ptr(), bytes.len()) };
                self.check("fmi3GetBoolean", status)?;
                for (o, b) in out.iter_mut().zip(bytes) {
                    *o = c_int::from(b != 0);
                }
                Ok(())
            }
        }
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        match self.fmu.api() {
            Api::V2(f) => {
                let raw: Vec<c_int> = values.iter().map(|&b| b as c_int).collect();
                // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the
                // pointers are to buffers of the lengths passed, valid for the call.
                let status = unsafe { (f.set_boolean)(self.component, vrs.as_ptr(), vrs.len(), raw.as_ptr()) };
                self.check("fmi2SetBoolean", status)
            }
            Api::V3(f) => {
                let raw: Vec<u8> = values.iter().map(|&b| b as u8).collect();
                // SAFETY: as above, with a buffer of fmi3Boolean (one byte each).
                let status = unsafe { (f.set_boolean)(self.component, vrs.as_ptr(), vrs.len(), raw.as_ptr(), raw.len()) };
                self.check("fmi3SetBoolean", status)
            }
        }
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<std::result::Result<_, _>>()
            .or_else(|_| fail(&self.fmu.path, ImportErrorKind::Value, "string value contains NUL"))?;
        let pointers: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
        match self.fmu.api() {
            Api::V2(f) => {
                // SAFETY: a live component of this FMU's library (freed only when the Instance drops); the
                // pointers are to buffers of the lengths passed, valid for the call.
                let status = unsafe { (f.set_string)(self.component, vrs.as_ptr(), vrs.len(), pointers.as_ptr()) };
                self.check("fmi2SetString", status)
            }
            Api::V3(f) => {
                // SAFETY: as above.
                let status = unsafe { (f.set_string)(self.component, vrs.as_ptr(), vrs.len(), pointers.as_ptr(), pointers.len()) };
                self.check("fmi3SetString", status)
            }
        }
    }

    fn type3(&self, vr: u32) -> Result<Type3> {
        self.fmu.type3(vr).ok_or_else(|| super::ImportError {
            path: self.fmu.path.clone(),
            kind: ImportErrorKind::Value,
            message: format!("no usable variable has value reference {vr}"),
        })
    }

    fn functions3(&self) -> &Functions3 {
        match self.fmu.api() {
            Api::V3(f) => f,
            Api::V2(_) => unreachable!("FMI 3.0 calls are made on FMI 3.0 FMUs only"),
        }
    }

    /// One FMI 3.0 numeric variable as f64, by its type's getter.
    fn get3(&self, vr: u32) -> Result<f64> {
        let f = self.functions3();
        let vr = [vr];
        Ok(match self.type3(vr[0])? {
            Type3::Float64 => get3!(self, f, get_float64, "fmi3GetFloat64", f64, vr),
            Type3::Float32 => f64::from(get3!(self, f, get_float32, "fmi3GetFloat32", f32, vr)),
            Type3::Int8 => f64::from(get3!(self, f, get_int8, "fmi3GetInt8", i8, vr)),
            Type3::UInt8 => f64::from(get3!(self, f, get_uint8, "fmi3GetUInt8", u8, vr)),
            Type3::Int16 => f64::from(get3!(self, f, get_int16, "fmi3GetInt16", i16, vr)),
            Type3::UInt16 => f64::from(get3!(self, f, get_uint16, "fmi3GetUInt16", u16, vr)),
            Type3::Int32 => f64::from(get3!(self, f, get_int32, "fmi3GetInt32", i32, vr)),
            Type3::UInt32 => f64::from(get3!(self, f, get_uint32, "fmi3GetUInt32", u32, vr)),
            Type3::Int64 | Type3::Enumeration => get3!(self, f, get_int64, "fmi3GetInt64", i64, vr) as f64,
            Type3::UInt64 => get3!(self, f, get_uint64, "fmi3GetUInt64", u64, vr) as f64,
            Type3::Boolean => f64::from(get3!(self, f, get_boolean, "fmi3GetBoolean", u8, vr) != 0),
            Type3::String => return fail(&self.fmu.path, ImportErrorKind::Value, format!("value reference {} is a String", vr[0])),
        })
    }

    /// Sets one FMI 3.0 numeric variable from an f64: an integer type takes only a whole
    /// number in its range (no silent rounding or saturation).
    fn set3(&self, vr: u32, value: f64) -> Result<()> {
        let f = self.functions3();
        let type3 = self.type3(vr)?;
        let vr = [vr];
        if let Some((min, max)) = type3.integer_range() {
            // NaN and infinities have no whole part; `as i128` saturates far beyond any range.
            if !(value.fract() == 0.0 && (min..=max).contains(&(value as i128))) {
                return fail(&self.fmu.path, ImportErrorKind::Value, format!("{value} is no {type3:?} value (value reference {})", vr[0]));
            }
        }
        match type3 {
            Type3::Float64 => set3!(self, f, set_float64, "fmi3SetFloat64", value, vr),
            // FMI 3.0 lets the importer round to the variable's type.
            Type3::Float32 => set3!(self, f, set_float32, "fmi3SetFloat32", value as f32, vr),
            Type3::Int8 => set3!(self, f, set_int8, "fmi3SetInt8", value as i8, vr),
            Type3::UInt8 => set3!(self, f, set_uint8, "fmi3SetUInt8", value as u8, vr),
            Type3::Int16 => set3!(self, f, set_int16, "fmi3SetInt16", value as i16, vr),
            Type3::UInt16 => set3!(self, f, set_uint16, "fmi3SetUInt16", value as u16, vr),
            Type3::Int32 => set3!(self, f, set_int32, "fmi3SetInt32", value as i32, vr),
            Type3::UInt32 => set3!(self, f, set_uint32, "fmi3SetUInt32", value as u32, vr),
            Type3::Int64 | Type3::Enumeration => set3!(self, f, set_int64, "fmi3SetInt64", value as i64, vr),
            Type3::UInt64 => set3!(self, f, set_uint64, "fmi3SetUInt64", value as u64, vr),
            Type3::Boolean => set3!(self, f, set_boolean, "fmi3SetBoolean", u8::from(value != 0.0), vr),
            Type3::String => fail(&self.fmu.path, ImportErrorKind::Value, format!("value reference {} is a String", vr[0])),
        }
    }

    /// A value of any numeric type as f64, by variable.
    pub fn get_number(&mut self, variable: &ScalarVariable) -> Result<f64> {
        if self.fmu.fmi_major() == 3 {
            return self.get3(variable.value_reference);
        }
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
            VariableKind::String(_) => return fail(&self.fmu.path, ImportErrorKind::Value, format!("`{}` is a String", variable.name)),
        })
    }

    /// Sets a numeric variable of any type from an f64.
    pub fn set_number(&mut self, variable: &ScalarVariable, value: f64) -> Result<()> {
        if self.fmu.fmi_major() == 3 {
            return self.set3(variable.value_reference, value);
        }
        let vr = [variable.value_reference];
        match &variable.kind {
            VariableKind::Real(_) => self.set_real(&vr, &[value]),
            VariableKind::Integer(_) | VariableKind::Enumeration(_) => {
                // No silent rounding or saturation: an fmi2Integer holds exactly this or nothing.
                if value.fract() != 0.0 || !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&value) {
                    return fail(&self.fmu.path, ImportErrorKind::Value, format!("{value} is no fmi2Integer value (`{}`)", variable.name));
                }
                self.set_integer(&vr, &[value as i32])
            }
            VariableKind::Boolean(_) => self.set_boolean(&vr, &[value != 0.0]),
            VariableKind::String(_) => fail(&self.fmu.path, ImportErrorKind::Value, format!("`{}` is a String", variable.name)),
        }
    }

    /// One communication step. fmi2Discard is no error: the FMU could not complete the
    /// step (and may ask to terminate); what to do is the master's choice. FMI 3.0's
    /// terminateSimulation and an early return are the same for the master.
    #[inline]
    pub fn do_step(&mut self, time: f64, h: f64) -> Result<StepStatus> {
        let status = match self.fmu.api() {
            // SAFETY: a live component of this FMU's library (freed only when the Instance drops).
            Api::V2(f) => unsafe { (f.do_step)(self.component, time, h, 1) },
            Api::V3(f) => {
                let do_step = f.do_step;
                return self.do_step3(do_step, time, h);
            }
        };
        match status {
            0 | 1 => Ok(StepStatus::Completed),
            FMI2_DISCARD => Ok(StepStatus::Discarded),
            _ => self.step_failed("fmi2DoStep", time, status),
        }
    }

    fn do_step3(&mut self, do_step: fmi3::DoStepFn, time: f64, h: f64) -> Result<StepStatus> {
        let (mut event, mut terminate, mut early, mut last) = (0u8, 0u8, 0u8, f64::NAN);
        // SAFETY: a live instance of this FMU's library; the out pointers are locals.
        let status = unsafe { do_step(self.component, time, h, 1, &mut event, &mut terminate, &mut early, &mut last) };
        self.last_step = (terminate != 0, last);
        match status {
            // An event without event mode is the FMU's own business (eventModeUsed was false).
            0 | 1 if terminate == 0 && early == 0 => Ok(StepStatus::Completed),
            0..=2 => Ok(StepStatus::Discarded),
            _ => self.step_failed("fmi3DoStep", time, status),
        }
    }

    #[cold]
    fn step_failed(&self, function: &str, time: f64, status: Status) -> Result<StepStatus> {
        if status == FMI2_FATAL {
            self.fatal.set(true);
        }
        let status = status_name_of(self.fmu.fmi_major(), status);
        fail(&self.fmu.path, ImportErrorKind::FmuCall, format!("{function} on `{}` at t = {time} s returned {status}", self.name))
    }

    /// How far a discarded step from `from` over `h` got: the last successful time where the
    /// FMU reports one within the step (the Reference FMU Stair completes its last step and
    /// then asks to terminate), else `from`.
    pub fn reached_time(&mut self, from: f64, h: f64) -> f64 {
        match self.last_successful_time() {
            Ok(last) if last > from && last <= from + h * (1.0 + 1e-9) => last,
            _ => from,
        }
    }

    /// Why a discarded step from `time` over `h` ended the run, in words: the FMU asked to
    /// terminate (at the time it reached), or the last time it reached.
    pub fn discard_reason(&mut self, time: f64, h: f64) -> String {
        let reached = self.reached_time(time, h);
        let (how, terminated) = match self.fmu.fmi_major() {
            3 => ("fmi3DoStep", "terminateSimulation"),
            _ => ("fmi2Discard", "fmi2Terminated"),
        };
        match self.terminated() {
            Ok(true) => format!("`{}` asked to terminate at t = {reached} s ({how}, {terminated})", self.name),
            _ => match self.last_successful_time() {
                Ok(last) if self.fmu.fmi_major() == 3 => {
                    format!("`{}` returned early from the step from t = {time} s (fmi3DoStep; last successful time {last} s)", self.name)
                }
                Ok(last) => format!("`{}` discarded the step from t = {time} s (fmi2Discard; last successful time {last} s)", self.name),
                Err(_) => format!("`{}` discarded the step from t = {time} s (fmi2Discard)", self.name),
            },
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.fatal.get() {
            // After Fatal the standard allows no call at all: the instance is left as it is.
            return;
        }
        match self.fmu.api() {
            // SAFETY: the component is live and freed exactly once, here.
            Api::V2(f) => unsafe { (f.free_instance)(self.component) },
            // SAFETY: as above.
            Api::V3(f) => unsafe { (f.free_instance)(self.component) },
        }
    }
}
