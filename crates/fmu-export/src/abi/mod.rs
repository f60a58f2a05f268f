//! The FMI C APIs, 2.0 (`v2`) and 3.0 (`v3`), over one core: the instance behind a guard,
//! its FMU states, the call-order check, the panic barrier and the logging are written once
//! here; each version's module is its list of functions, each only translating pointers and
//! calling `Instance`.
//!
//! # Safety (of every function of both versions)
//!
//! The FMI contract: an instance (fmi2Component, fmi3Instance) is null (refused) or a value
//! this library's instantiate function returned and the free function did not free yet, used
//! by one thread at a time (a second thread is refused by the guard); pointer arguments are
//! null (refused where the standard gives them a meaning) or point at buffers of the lengths
//! passed, valid for the call; strings are NUL-terminated. Every function the `fmi_functions!`
//! macro generates relies on exactly this, which is why its SAFETY comment is written once,
//! in the macro.

#![allow(non_snake_case)]

use std::cell::UnsafeCell;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::fsm::{Rule, State};
use crate::instance::{FmiError, FmiResult, Instance, LogSink, Snapshot, Status};
use crate::models::Registered;

pub mod v2;
pub mod v3;

// The FMI 2.0 functions under their C names, where importers and tests in Rust look for them.
pub use v2::*;

/// An FMU state handle of either version (fmi2FMUstate, fmi3FMUState: both `void*`).
type AnyFmuState = *mut c_void;

/// Messages are preformatted: '%' doubled so a printf-style logger prints them verbatim.
fn c_text(text: &str) -> CString {
    CString::new(text.replace('%', "%%").replace('\0', " ")).expect("NULs were replaced")
}

/// A string for a C logger: NULs replaced, nothing else changed.
fn c_string(text: &str) -> CString {
    CString::new(text.replace('\0', " ")).expect("NULs were replaced")
}

/// What an fmi2Component or fmi3Instance points to: the instance behind a flag that one call
/// at a time holds. The standard forbids calling one instance from two threads at once, but a
/// careless importer does it (and corrupted the heap): the second caller gets an error and a
/// message through `alarm`, a copy of the importer's logger, instead of a second `&mut` to the
/// handle.
struct Guarded {
    busy: AtomicBool,
    alarm: Box<dyn LogSink>,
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

impl Handle {
    fn get_fmu_state(&mut self, state: &mut AnyFmuState) -> FmiResult<Status> {
        let snapshot = self.instance.snapshot();
        ok(self.states.store(state, snapshot))
    }

    fn set_fmu_state(&mut self, state: AnyFmuState) -> FmiResult<Status> {
        ok(self.instance.restore(self.states.get(state)?))
    }

    /// Frees the state `*slot` names and nulls it; a null slot or state is no error.
    fn free_fmu_state(&mut self, slot: Option<&mut AnyFmuState>) -> FmiResult<Status> {
        let Some(slot) = slot else { return Ok(Status::Ok) };
        if slot.is_null() {
            return Ok(Status::Ok);
        }
        self.states.free(*slot)?;
        *slot = std::ptr::null_mut();
        Ok(Status::Ok)
    }

    fn serialized_size(&self, state: AnyFmuState) -> FmiResult<usize> {
        Ok(self.instance.serialize(self.states.get(state)?)?.len())
    }

    fn serialize_into(&self, state: AnyFmuState, call: &Scope, buffer: *mut u8, size: usize) -> FmiResult<Status> {
        let bytes = self.instance.serialize(self.states.get(state)?)?;
        if size < bytes.len() {
            return Err(FmiError::usage(format!("buffer of {size} bytes is too small for {} bytes", bytes.len())));
        }
        // SAFETY: the importer promises `size` writable bytes, of which this writes fewer.
        let buffer = unsafe { slice_mut(call, buffer, bytes.len(), "serializedState")? };
        buffer.copy_from_slice(&bytes);
        Ok(Status::Ok)
    }

    fn deserialize_into(&mut self, bytes: &[u8], state: &mut AnyFmuState) -> FmiResult<Status> {
        let snapshot = self.instance.deserialize(bytes)?;
        ok(self.states.store(state, snapshot))
    }

    /// Strings for a get call: they stay valid until the next call on this instance, as both
    /// standards ask, and are handed out as pointers into `strings`.
    fn hand_out_strings(&mut self, values: Vec<String>, out: &mut [*const c_char]) {
        self.strings = values.into_iter().map(|s| CString::new(s.replace('\0', " ")).expect("NULs were replaced")).collect();
        for (slot, s) in out.iter_mut().zip(&self.strings) {
            *slot = s.as_ptr();
        }
    }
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

    fn handle(index: usize, tag: u32) -> AnyFmuState {
        ((u64::from(tag) << 32) | (index as u64 + 1)) as usize as AnyFmuState
    }

    /// The slot a handle names, if its tag is the one that slot's state was handed out with.
    fn index_of(&self, state: AnyFmuState) -> FmiResult<usize> {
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

    fn get(&self, state: AnyFmuState) -> FmiResult<&Snapshot> {
        let index = self.index_of(state)?;
        Ok(&self.slots[index].as_ref().expect("index_of found a state").1)
    }

    /// Stores a snapshot into the state `*state` names, or into a new one whose handle is
    /// written to `*state` when it is null.
    fn store(&mut self, state: &mut AnyFmuState, snapshot: Snapshot) -> FmiResult<()> {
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

    fn free(&mut self, state: AnyFmuState) -> FmiResult<()> {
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

/// The extent of one FMI call. The importer's pointers are valid for the call (FMI 2.0,
/// 2.1.3), so the references `slice`, `slice_mut` and `out` make from them borrow the `Scope`
/// that `dispatch` lends to the call's body: none can outlive the call.
struct Scope(std::marker::PhantomData<*const ()>);

/// Runs one FMI call of either version: call-order check, panic barrier, error logging.
///
/// # Safety
/// `c` is null or a pointer `instantiate` returned that was not freed yet.
unsafe fn dispatch<F: Rule>(c: *mut c_void, function: F, body: impl FnOnce(&mut Handle, &Scope) -> FmiResult<Status>) -> c_int {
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
        let message = if function.offered() {
            format!("{} is not allowed in state {:?}", function.name(), handle.instance.state)
        } else {
            format!("{} belongs to an interface type this FMU does not offer (Co-Simulation only)", function.name())
        };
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
/// `file:/p`, percent-escaped. Anything else has no local directory. (Parsed here rather
/// than with the `url` crate, whose international-domain tables would double the FMU binary
/// for a scheme and a host; the escapes are decoded by the crate `url` uses.)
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
    // A '%' not followed by two hex digits is no escape: refused rather than kept.
    let bytes = path.as_bytes();
    let well_formed =
        bytes.iter().enumerate().all(|(i, &b)| b != b'%' || bytes.get(i + 1..i + 3).is_some_and(|h| h.iter().all(u8::is_ascii_hexdigit)));
    let decoded = percent_encoding::percent_decode_str(path).decode_utf8().ok().filter(|_| well_formed)?;
    let path = PathBuf::from(decoded.into_owned());
    path.is_absolute().then_some(path)
}

/// A new instance behind its guard, as the pointer both versions hand out.
fn instantiate(
    registered: Registered,
    name: &str,
    resources: Option<PathBuf>,
    logging_on: bool,
    sink: Box<dyn LogSink>,
    alarm: Box<dyn LogSink>,
) -> *mut c_void {
    let instance = Instance::new(registered, name, resources, logging_on, sink);
    let handle = Handle { instance, strings: Vec::new(), states: StateTable::new() };
    Box::into_raw(Box::new(Guarded { busy: AtomicBool::new(false), alarm, handle: UnsafeCell::new(handle) })) as *mut c_void
}

/// Frees an instance if the call-order table allows it now.
///
/// # Safety
/// As `dispatch`; `c` is not used again after this call frees it.
unsafe fn free_instance<F: Rule>(c: *mut c_void, function: F) {
    let mut allowed = false;
    // SAFETY: the caller's promise is dispatch's.
    unsafe {
        dispatch(c, function, |_, _| {
            allowed = true;
            Ok(Status::Ok)
        })
    };
    if allowed {
        // SAFETY: the pointer came from Box::into_raw in `instantiate` and is freed once.
        drop(unsafe { Box::from_raw(c as *mut Guarded) });
    }
}

/// Generates `extern "C"` functions that run their body through `dispatch`, each with
/// the instance as first argument. The body is an expression of the handle and the call's
/// scope; `unsafe` helpers (`slice`, `text`, `out`) may be used in it, their pointers being
/// the function's arguments.
macro_rules! fmi_functions {
    ($instance:ty => $(
        $(#[$doc:meta])*
        fn $name:ident($c:ident $(, $arg:ident: $ty:ty)* $(,)?) = $rule:expr, |$h:pat_param, $call:pat_param| $body:expr;
    )*) => {
        $(
            $(#[$doc])*
            ///
            /// # Safety
            /// The FMI contract of the `abi` module's docs.
            #[no_mangle]
            pub unsafe extern "C" fn $name($c: $instance $(, $arg: $ty)*) -> std::ffi::c_int {
                // SAFETY: the instance is null (refused by dispatch) or what this library's
                // instantiate function returned and did not free yet, as the FMI contract of
                // every function requires; pointer arguments are checked for null by
                // slice/slice_mut/out/text before use, and their lengths are the importer's
                // promise (the `abi` module's docs).
                unsafe { $crate::abi::dispatch($c, $rule, |$h, $call| $body) }
            }
        )*
    };
}
pub(crate) use fmi_functions;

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
