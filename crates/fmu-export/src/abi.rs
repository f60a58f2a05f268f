//! The 34 functions of the FMI 2.0 Co-Simulation C API.
//!
//! Each function only translates pointers and calls `Instance`; `dispatch` applies the
//! call-order table, catches panics (none may cross into the importer) and logs failures.
//!
//! # Safety (of every function here)
//!
//! The FMI 2.0 contract: a component is null (refused) or a value this library's
//! fmi2Instantiate returned and fmi2FreeInstance did not free yet, used by one thread at a
//! time; pointer arguments are null (refused where the standard gives them a meaning) or
//! point at buffers of the lengths passed, valid for the call; strings are NUL-terminated.

#![allow(non_snake_case)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use crate::fsm::{Function, State};
use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::instance::{FmiError, FmiResult, Instance, LogSink, Snapshot, Status};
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

/// Messages are preformatted: '%' doubled so a printf-style logger prints them verbatim.
fn c_text(text: &str) -> CString {
    CString::new(text.replace('%', "%%").replace('\0', " ")).expect("NULs were replaced")
}

impl LogSink for CallbackSink {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(logger) = self.logger {
            let category = CString::new(category.replace('\0', " ")).expect("NULs were replaced");
            let message = c_text(message);
            // SAFETY: the importer gave us this logger with its environment for exactly this.
            unsafe { logger(self.environment, self.instance_name.as_ptr(), status as c_int, category.as_ptr(), message.as_ptr()) };
        }
    }
}

/// What an fmi2Component points to: the instance behind a flag that one call at a time
/// holds. The standard forbids calling one instance from two threads at once, but a careless
/// importer does it (and corrupted the heap): the second caller gets fmi2Error and a message
/// through `alarm`, a copy of the importer's logger, instead of a second `&mut` to the handle.
struct Guarded {
    busy: AtomicBool,
    alarm: CallbackSink,
    handle: UnsafeCell<Handle>,
}

/// Gives the flag back when a call ends, however it ends.
struct Release<'a>(&'a AtomicBool);

impl Drop for Release<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

/// Instance data the C side needs besides the instance: buffers for fmi2GetString, and the
/// FMU states handed to the importer.
pub struct Handle {
    instance: Instance,
    strings: Vec<CString>,
    states: StateTable,
}

/// The FMU states of one instance. An fmi2FMUstate is a handle, never a pointer this code
/// reads through: its low 32 bits are the slot number + 1, its high 32 bits a tag drawn for
/// the state (a random start per instance plus a serial number). A handle of another
/// instance, a stale one whose slot was freed or reused, or a twice-freed one is refused by a
/// table look-up (another instance's tag matches by a 1-in-2^32 chance), and every state is
/// freed with its instance.
struct StateTable {
    slots: Vec<Option<(u32, Snapshot)>>,
    next_tag: u32,
}

impl StateTable {
    fn new() -> Self {
        use std::hash::{BuildHasher, Hasher};
        // RandomState draws fresh keys per table: no global counter needed.
        let seed = std::collections::hash_map::RandomState::new().build_hasher().finish();
        Self { slots: Vec::new(), next_tag: seed as u32 }
    }

    fn handle(index: usize, tag: u32) -> FmuState {
        ((u64::from(tag) << 32) | (index as u64 + 1)) as usize as FmuState
    }

    /// The slot a handle names, if its tag is the one that slot's state was handed out with.
    fn index_of(&self, state: FmuState) -> FmiResult<usize> {
        if state.is_null() {
            return Err(FmiError::usage("FMUstate is a null pointer"));
        }
        let bits = state as usize as u64;
        let (index, tag) = (((bits & 0xFFFF_FFFF) as usize).wrapping_sub(1), (bits >> 32) as u32);
        match self.slots.get(index) {
            Some(Some((stored_tag, _))) if *stored_tag == tag => Ok(index),
            Some(_) => Err(FmiError::usage("FMUstate was freed already or was not made by this instance")),
            None => Err(FmiError::usage("FMUstate was not made by this instance")),
        }
    }

    fn get(&self, state: FmuState) -> FmiResult<&Snapshot> {
        let index = self.index_of(state)?;
        Ok(&self.slots[index].as_ref().expect("index_of found a state").1)
    }

    /// Stores a snapshot into the state `*state` names, or into a new one whose handle is
    /// written to `*state` when it is null.
    fn store(&mut self, state: &mut FmuState, snapshot: Snapshot) -> FmiResult<()> {
        if !state.is_null() {
            let index = self.index_of(*state)?;
            self.slots[index].as_mut().expect("index_of found a state").1 = snapshot;
            return Ok(());
        }
        if self.slots.len() >= u32::MAX as usize - 1 {
            return Err(FmiError::usage("too many FMU states are alive"));
        }
        let index = self.slots.iter().position(Option::is_none).unwrap_or_else(|| {
            self.slots.push(None);
            self.slots.len() - 1
        });
        let tag = self.next_tag;
        self.next_tag = self.next_tag.wrapping_add(1);
        self.slots[index] = Some((tag, snapshot));
        *state = Self::handle(index, tag);
        Ok(())
    }

    fn free(&mut self, state: FmuState) -> FmiResult<()> {
        let index = self.index_of(state)?;
        self.slots[index] = None;
        Ok(())
    }
}

fn category_of(status: Status) -> &'static str {
    match status {
        Status::Warning | Status::Discard => "logStatusWarning",
        Status::Fatal => "logStatusFatal",
        _ => "logStatusError",
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs one FMI call: call-order check, panic barrier, error logging.
/// The extent of one FMI call. The importer's pointers are valid for the call (FMI 2.0,
/// 2.1.3), so the references `slice`, `slice_mut` and `out` make from them borrow the `Scope`
/// that `dispatch` lends to the call's body: none can outlive the call.
struct Scope(std::marker::PhantomData<*const ()>);

unsafe fn dispatch(c: Component, function: Function, body: impl FnOnce(&mut Handle, &Scope) -> FmiResult<Status>) -> c_int {
    if c.is_null() {
        return Status::Error as c_int;
    }
    // SAFETY: non-null components come from fmi2Instantiate and stay valid until freed; of
    // the guard only shared references are made (its flag is atomic, its handle in a cell).
    let guarded = unsafe { &*(c as *const Guarded) };
    if guarded.busy.swap(true, Ordering::Acquire) {
        let message = format!("{}: another call into this instance is running (from another thread): refused", function.name());
        guarded.alarm.log(Status::Error, "logStatusError", &message);
        return Status::Error as c_int;
    }
    let _release = Release(&guarded.busy);
    // SAFETY: the flag is this call's until `_release` drops, so this is the only reference
    // to the handle meanwhile.
    let handle = unsafe { &mut *guarded.handle.get() };
    if !function.allowed_in(handle.instance.state) {
        let message = format!("{} is not allowed in state {:?}", function.name(), handle.instance.state);
        handle.instance.log(Status::Error, "logStatusError", &message);
        return Status::Error as c_int;
    }
    handle.instance.log(Status::Ok, "logCalls", function.name());
    let scope = Scope(std::marker::PhantomData);
    match catch_unwind(AssertUnwindSafe(|| body(handle, &scope))) {
        Ok(Ok(status)) => status as c_int,
        Ok(Err(error)) => {
            handle.instance.log(error.status, category_of(error.status), &format!("{}: {}", function.name(), error.message));
            if error.poisons {
                handle.instance.state = State::Error;
            }
            error.status as c_int
        }
        Err(payload) => {
            handle.instance.state = State::Fatal;
            handle.instance.log(
                Status::Fatal,
                "logStatusFatal",
                &format!("{}: internal error: {}", function.name(), panic_text(payload.as_ref())),
            );
            Status::Fatal as c_int
        }
    }
}

fn ok(result: FmiResult<()>) -> FmiResult<Status> {
    result.map(|()| Status::Ok)
}

/// A C array as a slice; a null pointer is an error unless the length is zero.
unsafe fn slice<'a, T>(_call: &'a Scope, ptr: *const T, len: usize, what: &str) -> FmiResult<&'a [T]> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(FmiError::usage(format!("{what} is a null pointer")));
    }
    // SAFETY: the importer promises `len` readable elements behind a non-null pointer.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

// The scope only bounds the lifetime: the memory is the importer's buffer, not the scope's.
#[allow(clippy::mut_from_ref)]
unsafe fn slice_mut<'a, T>(_call: &'a Scope, ptr: *mut T, len: usize, what: &str) -> FmiResult<&'a mut [T]> {
    if len == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(FmiError::usage(format!("{what} is a null pointer")));
    }
    // SAFETY: the importer promises `len` writable elements behind a non-null pointer.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

unsafe fn text(ptr: *const c_char, what: &str) -> FmiResult<String> {
    if ptr.is_null() {
        return Err(FmiError::usage(format!("{what} is a null pointer")));
    }
    // SAFETY: the importer passes NUL-terminated strings.
    unsafe { CStr::from_ptr(ptr) }.to_str().map(str::to_owned).map_err(|_| FmiError::usage(format!("{what} is not UTF-8")))
}

// The scope only bounds the lifetime: the memory is the importer's buffer, not the scope's.
#[allow(clippy::mut_from_ref)]
unsafe fn out<'a, T>(_call: &'a Scope, ptr: *mut T, what: &str) -> FmiResult<&'a mut T> {
    // SAFETY: a non-null output pointer from the importer points at writable memory.
    unsafe { ptr.as_mut() }.ok_or_else(|| FmiError::usage(format!("{what} is a null pointer")))
}

/// The local directory of an fmuResourceLocation URI: `file:///p`, `file://localhost/p`,
/// `file:/p`, percent-escaped. Anything else has no local directory.
pub fn resource_directory(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let path = if let Some(after) = rest.strip_prefix("//") {
        let slash = after.find('/')?;
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return None;
        }
        &after[slash..]
    } else {
        rest
    };
    let bytes = path.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            decoded.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            decoded.push(bytes[i]);
            i += 1;
        }
    }
    let path = PathBuf::from(String::from_utf8(decoded).ok()?);
    path.is_absolute().then_some(path)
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
            instance_name: CString::new(name.clone().unwrap_or_default().replace('\0', " ")).unwrap_or_default(),
        };
        let fail = |message: String| {
            sink.log(Status::Error, "logStatusError", &format!("fmi2Instantiate: {message}"));
            std::ptr::null_mut()
        };
        let Some(name) = name else { return fail("instanceName is a null pointer or not UTF-8".into()) };
        if fmu_type != 1 {
            return fail(format!("fmuType {fmu_type}: this FMU supports Co-Simulation (1) only"));
        }
        // SAFETY: null or a NUL-terminated string.
        let guid = match unsafe { text(guid, "fmuGUID") } {
            Ok(g) => g,
            Err(e) => return fail(e.message.clone()),
        };
        let registered = match ModelKind::for_guid(&guid) {
            Ok(registered) => registered,
            Err(why) => return fail(why),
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
        let alarm = sink.clone();
        let instance = Instance::new(registered, &name, resources, logging_on != 0, Box::new(sink));
        let handle = Handle { instance, strings: Vec::new(), states: StateTable::new() };
        Box::into_raw(Box::new(Guarded { busy: AtomicBool::new(false), alarm, handle: UnsafeCell::new(handle) })) as Component
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    let mut allowed = false;
    // SAFETY: see dispatch.
    unsafe {
        dispatch(c, Function::FreeInstance, |_, _| {
            allowed = true;
            Ok(Status::Ok)
        })
    };
    if allowed {
        // SAFETY: the component came from Box::into_raw in fmi2Instantiate and is freed once.
        drop(unsafe { Box::from_raw(c as *mut Guarded) });
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    logging_on: FmiBoolean,
    n_categories: usize,
    categories: *const *const c_char,
) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SetDebugLogging, |h, call| {
            let pointers = slice(call, categories, n_categories, "categories")?;
            let names = pointers.iter().map(|&p| text(p, "category")).collect::<FmiResult<Vec<String>>>()?;
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            ok(h.instance.set_debug_logging(logging_on != 0, &names))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tolerance_defined: FmiBoolean,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: FmiBoolean,
    stop_time: f64,
) -> c_int {
    let stop_time = (stop_time_defined != 0).then_some(stop_time);
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::SetupExperiment, |h, _| ok(h.instance.setup_experiment(start_time, stop_time))) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::EnterInitializationMode, |h, _| ok(h.instance.enter_initialization_mode())) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::ExitInitializationMode, |h, _| ok(h.instance.exit_initialization_mode())) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::Terminate, |h, _| ok(h.instance.terminate())) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Component) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::Reset, |h, _| ok(h.instance.reset())) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: Component, vr: *const ValueReference, nvr: usize, value: *mut f64) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetReal, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
            ok(h.instance.get_numbers(vrs, TypeCode::Real, values, |v| v))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(c: Component, vr: *const ValueReference, nvr: usize, value: *mut c_int) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetInteger, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
            ok(h.instance.get_numbers(vrs, TypeCode::Integer, values, |v| v as c_int))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(c: Component, vr: *const ValueReference, nvr: usize, value: *mut FmiBoolean) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetBoolean, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
            ok(h.instance.get_numbers(vrs, TypeCode::Boolean, values, |v| (v != 0.0) as FmiBoolean))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: Component, vr: *const ValueReference, nvr: usize, value: *mut *const c_char) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetString, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice_mut(call, value, nvr, "value")?);
            // The strings stay valid until the next call on this instance, as the standard asks.
            h.strings =
                h.instance.get_strings(vrs)?.iter().map(|s| CString::new(s.replace('\0', " ")).expect("NULs were replaced")).collect();
            for (slot, s) in values.iter_mut().zip(&h.strings) {
                *slot = s.as_ptr();
            }
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: Component, vr: *const ValueReference, nvr: usize, value: *const f64) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SetReal, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
            ok(h.instance.set_numbers(vrs, values, TypeCode::Real))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(c: Component, vr: *const ValueReference, nvr: usize, value: *const c_int) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SetInteger, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
            let values: Vec<f64> = values.iter().map(|&v| v as f64).collect();
            ok(h.instance.set_numbers(vrs, &values, TypeCode::Integer))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(c: Component, vr: *const ValueReference, nvr: usize, value: *const FmiBoolean) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SetBoolean, |h, call| {
            let (vrs, values) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
            let values: Vec<f64> = values.iter().map(|&v| if v != 0 { 1.0 } else { 0.0 }).collect();
            ok(h.instance.set_numbers(vrs, &values, TypeCode::Boolean))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(c: Component, vr: *const ValueReference, nvr: usize, value: *const *const c_char) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SetString, |h, call| {
            let (vrs, pointers) = (slice(call, vr, nvr, "vr")?, slice(call, value, nvr, "value")?);
            let values = pointers.iter().map(|&p| text(p, "value")).collect::<FmiResult<Vec<String>>>()?;
            ok(h.instance.set_strings(vrs, &values))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut FmuState) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetFMUstate, |h, call| {
            let snapshot = h.instance.snapshot();
            ok(h.states.store(out(call, state, "FMUstate")?, snapshot))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, state: FmuState) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::SetFMUstate, |h, _| ok(h.instance.restore(h.states.get(state)?))) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut FmuState) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::FreeFMUstate, |h, _| {
            let Some(slot) = state.as_mut() else { return Ok(Status::Ok) };
            if slot.is_null() {
                return Ok(Status::Ok);
            }
            h.states.free(*slot)?;
            *slot = std::ptr::null_mut();
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: Component, state: FmuState, size: *mut usize) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SerializedFMUstateSize, |h, call| {
            let bytes = h.instance.serialize(h.states.get(state)?)?;
            *out(call, size, "size")? = bytes.len();
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(c: Component, state: FmuState, serialized: *mut c_char, size: usize) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SerializeFMUstate, |h, call| {
            let bytes = h.instance.serialize(h.states.get(state)?)?;
            if size < bytes.len() {
                return Err(FmiError::usage(format!("buffer of {size} bytes is too small for {} bytes", bytes.len())));
            }
            let buffer = slice_mut(call, serialized as *mut u8, bytes.len(), "serializedState")?;
            buffer.copy_from_slice(&bytes);
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(c: Component, serialized: *const c_char, size: usize, state: *mut FmuState) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::DeSerializeFMUstate, |h, call| {
            let bytes = slice(call, serialized as *const u8, size, "serializedState")?;
            let snapshot = h.instance.deserialize(bytes)?;
            ok(h.states.store(out(call, state, "FMUstate")?, snapshot))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Component,
    _unknown: *const ValueReference,
    _n_unknown: usize,
    _known: *const ValueReference,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetDirectionalDerivative, |_, _| {
            Err(FmiError::usage("directional derivatives are not provided (providesDirectionalDerivative=false)"))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Component,
    _vr: *const ValueReference,
    _nvr: usize,
    _order: *const c_int,
    _value: *const f64,
) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::SetRealInputDerivatives, |_, _| {
            Err(FmiError::usage("input derivatives are not supported (canInterpolateInputs=false)"))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Component,
    _vr: *const ValueReference,
    _nvr: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetRealOutputDerivatives, |_, _| {
            Err(FmiError::usage("output derivatives are not provided (maxOutputDerivativeOrder=0)"))
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Component,
    current_communication_point: f64,
    step_size: f64,
    _no_set_fmu_state_prior: FmiBoolean,
) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::DoStep, |h, _| ok(h.instance.do_step(current_communication_point, step_size))) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> c_int {
    // Steps are synchronous, so the table never lets this through; kept for the importer.
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::CancelStep, |_, _| Err(FmiError::usage("no asynchronous step to cancel"))) }
}

// fmi2StatusKind values; fmi2PendingStatus (1) has no answer here: steps never pend.
const DO_STEP_STATUS: c_int = 0;
const LAST_SUCCESSFUL_TIME: c_int = 2;
const TERMINATED: c_int = 3;

fn no_such_status(kind: c_int, type_name: &str) -> FmiError {
    FmiError::discard(format!("status kind {kind} has no {type_name} value here (steps are synchronous)"))
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Component, kind: c_int, value: *mut c_int) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetStatus, |_, call| match kind {
            DO_STEP_STATUS => {
                *out(call, value, "value")? = Status::Ok as c_int;
                Ok(Status::Ok)
            }
            other => Err(no_such_status(other, "fmi2Status")),
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: c_int, value: *mut f64) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetRealStatus, |h, call| match kind {
            LAST_SUCCESSFUL_TIME => {
                *out(call, value, "value")? = h.instance.time();
                Ok(Status::Ok)
            }
            other => Err(no_such_status(other, "Real")),
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: Component, kind: c_int, _value: *mut c_int) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::GetIntegerStatus, |_, _| Err(no_such_status(kind, "Integer"))) }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: Component, kind: c_int, value: *mut FmiBoolean) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe {
        dispatch(c, Function::GetBooleanStatus, |_, call| match kind {
            // The slave never asks the master to stop.
            TERMINATED => {
                *out(call, value, "value")? = 0;
                Ok(Status::Ok)
            }
            other => Err(no_such_status(other, "Boolean")),
        })
    }
}

/// # Safety
/// The FMI 2.0 contract of the module docs.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: Component, kind: c_int, _value: *mut *const c_char) -> c_int {
    // SAFETY: `c` is null (refused by dispatch) or what fmi2Instantiate returned and not yet freed, as the
    // FMI contract of this function requires; pointer arguments are checked for null by slice/out/text before
    // use, their lengths are the importer's promise.
    unsafe { dispatch(c, Function::GetStringStatus, |_, _| Err(no_such_status(kind, "String"))) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris_in_their_forms() {
        assert_eq!(resource_directory("file:///tmp/a%20b/resources"), Some(PathBuf::from("/tmp/a b/resources")));
        assert_eq!(resource_directory("file:/tmp/r/"), Some(PathBuf::from("/tmp/r/")));
        assert_eq!(resource_directory("file://localhost/tmp/r"), Some(PathBuf::from("/tmp/r")));
        assert_eq!(resource_directory("file://server/share"), None);
        assert_eq!(resource_directory("http://x/y"), None);
        assert_eq!(resource_directory("file:///tmp/%zz"), None);
        assert_eq!(resource_directory("file:///tmp/%2"), None);
    }

    #[test]
    fn percent_is_escaped_for_printf_loggers() {
        assert_eq!(c_text("100% sure").to_str().unwrap(), "100%% sure");
    }
}
