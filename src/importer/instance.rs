//! One instance of an FMU: the callbacks it is given (a logger that formats printf-style
//! messages in C, calloc and free), the calls of the standard as safe methods, and its
//! errors named by function and status.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::io::Write;
use std::sync::Arc;

use fmi2::{CallbackFunctions, Component, Status};
use fmi2::{
    DISCARD as FMI2_DISCARD, FATAL as FMI2_FATAL, LAST_SUCCESSFUL_TIME as FMI2_LAST_SUCCESSFUL_TIME, STATUS_NAMES,
    TERMINATED as FMI2_TERMINATED,
};
use model_description::{ScalarVariable, VariableKind};

use super::{fail, status_name, Fmu, LogTarget, Result};

extern "C" {
    /// src/fmi2_logger.c: formats the printf-style message and calls `derating_log_text`.
    fn derating_fmi2_logger(env: *mut c_void, instance: *const c_char, status: c_int, category: *const c_char, message: *const c_char, ...);
}

pub(super) struct LogContext {
    fmu: String,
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

    /// How far a discarded step from `from` over `h` got: fmi2LastSuccessfulTime where the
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
        match self.terminated() {
            Ok(true) => format!("`{}` asked to terminate at t = {reached} s (fmi2Discard, fmi2Terminated)", self.name),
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
