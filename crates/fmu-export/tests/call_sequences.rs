//! Seeded random call sequences through the C ABI, wild values included (NaN, infinities,
//! huge and negative numbers, unknown value references, null pointers, steps out of order).
//! Each status is checked against the standard's state table (FMI 2.0, 4.2.4, written again
//! in this file, not taken from the FMU's): a call the table forbids in the state the
//! sequence has reached returns fmi2Error and changes no state; an allowed one returns OK,
//! Warning, Discard or Error, never Fatal or Pending, and OK where it is valid by
//! construction (a known Real, an input set within its range, a buffer); the state follows
//! the standard's transitions. After an allowed call fails, a probe (an empty fmi2SetReal,
//! which the Error state forbids) tells whether the instance went to the Error state; there
//! the sequence goes on or resets, and the table's refusals are checked in the Error state as
//! in any other. Each sequence reads its choices from a tape of words that proptest draws
//! from a fixed seed (`common/rng.rs`): a failure is shrunk to the smallest tape that still
//! fails and printed.

use std::cell::Cell;
use std::ffi::{c_char, c_int, CString};
use std::ptr::{null, null_mut};

use fmu_export::abi::*;
use fmu_export::fsm::{Function, Rule, State};
use fmu_export::models::{ModelKind, Registered, Settable, TypeCode};

const SEQUENCES: u32 = 10_000;
const CALLS_PER_SEQUENCE: usize = 24;
/// Words of a tape: enough for most sequences' calls (each reads a handful), fewer after
/// shrinking.
const WORDS: std::ops::RangeInclusive<usize> = 200..=600;
const OK: c_int = 0;
const ERROR: c_int = 3;

#[path = "common/rng.rs"]
mod rng;
use rng::{for_each_tape, Rng};

/// One call of the sequence, whether it is valid by construction (so an allowed one must
/// return OK), and its status.
///
/// Once a parameter was set (`parameters_set`, kept by the sequence and set here), a
/// GetReal is no longer valid by construction: parameters each in range may not build a
/// model together (an end below its start), and a Get that needs the model then fails.
fn call(rng: &mut Rng, c: Component, registered: &Registered, time: &mut f64, parameters_set: &mut bool) -> (Function, bool, c_int) {
    let n_vars = registered.spec.variables.len() as u32;
    let vr = if rng.below(5) == 0 { 10_000 + rng.below(10) as u32 } else { rng.below(n_vars as u64) as u32 };
    let slot = registered.slots.get(vr as usize);
    let mut real = [rng.wild()];
    let mut int = [rng.below(7) as c_int - 2];
    let null_buffer = rng.below(10) == 0;
    let known_real = !null_buffer && !*parameters_set && slot.is_some_and(|s| s.type_code == TypeCode::Real);
    let is_parameter = slot.is_some_and(|s| s.settable == Settable::Parameter);
    let input = slot.filter(|s| s.type_code == TypeCode::Real && s.settable == Settable::Input);
    let input_in_range = !null_buffer && input.is_some_and(|s| real[0].is_finite() && real[0] >= s.min && real[0] <= s.max);
    // SAFETY: `c` is a live component of the sequence; every pointer is a live local buffer of
    // the length passed, or null on purpose (the FMU must refuse it).
    unsafe {
        let (real_ptr, int_ptr) = if null_buffer { (null_mut(), null_mut()) } else { (real.as_mut_ptr(), int.as_mut_ptr()) };
        let (function, status) = match rng.below(20) {
            0 => (Function::SetupExperiment, fmi2SetupExperiment(c, 0, 0.0, 0.0, rng.below(2) as c_int, rng.wild().abs())),
            1 => (Function::EnterInitializationMode, fmi2EnterInitializationMode(c)),
            2 => (Function::ExitInitializationMode, fmi2ExitInitializationMode(c)),
            3..=5 => {
                let h = if rng.below(4) == 0 { rng.wild() } else { 0.01 * (1 + rng.below(100)) as f64 };
                let at = if rng.below(8) == 0 { rng.wild() } else { *time };
                let status = fmi2DoStep(c, at, h, 1);
                if status == OK {
                    *time = at + h;
                }
                (Function::DoStep, status)
            }
            6 => return (Function::Terminate, true, fmi2Terminate(c)),
            7 => return (Function::Reset, true, fmi2Reset(c)),
            8 | 9 => return (Function::GetReal, known_real, fmi2GetReal(c, &vr, 1, real_ptr)),
            10 | 11 => {
                let status = fmi2SetReal(c, &vr, 1, real_ptr);
                *parameters_set |= status == OK && is_parameter;
                return (Function::SetReal, input_in_range, status);
            }
            12 => (Function::GetInteger, fmi2GetInteger(c, &vr, 1, int_ptr)),
            13 => {
                let status = fmi2SetInteger(c, &vr, 1, int_ptr);
                *parameters_set |= status == OK && is_parameter;
                (Function::SetInteger, status)
            }
            14 => {
                let mut b: [FmiBoolean; 1] = [0];
                (Function::GetBoolean, fmi2GetBoolean(c, &vr, 1, b.as_mut_ptr()))
            }
            15 => {
                let mut s: [*const c_char; 1] = [null()];
                (Function::GetString, fmi2GetString(c, &vr, 1, s.as_mut_ptr()))
            }
            16 => {
                let mut state: FmuState = null_mut();
                let got = fmi2GetFMUstate(c, &mut state);
                if got == OK {
                    let mut size = 0usize;
                    assert_eq!(fmi2SerializedFMUstateSize(c, state, &mut size), OK);
                    assert_eq!(fmi2SetFMUstate(c, state), OK);
                    assert_eq!(fmi2FreeFMUstate(c, &mut state), OK);
                }
                return (Function::GetFMUstate, true, got);
            }
            17 => (Function::SetFMUstate, fmi2SetFMUstate(c, (1 + rng.below(3) as usize) as FmuState)),
            18 => {
                let mut v = 0;
                (Function::GetStatus, fmi2GetStatus(c, rng.below(4) as c_int, &mut v))
            }
            _ => (Function::CancelStep, fmi2CancelStep(c)),
        };
        (function, false, status)
    }
}

/// Whether the instance is in the Error state: an empty fmi2SetReal is allowed in every
/// other state the sequences reach but Terminated.
fn in_error_state(c: Component) -> bool {
    // SAFETY: a live component; no value is read or written.
    unsafe { fmi2SetReal(c, null(), 0, null()) == ERROR }
}

/// The standard's table (FMI 2.0, 4.2.4), written here again from the standard, so that the
/// FMU's own table (`fsm.rs`) is checked, not trusted.
fn standard_allows(function: Function, state: State) -> bool {
    use State::*;
    let alive = [Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error];
    let getters = [InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error];
    let states: &[State] = match function {
        Function::SetupExperiment | Function::EnterInitializationMode => &[Instantiated],
        Function::ExitInitializationMode => &[InitializationMode],
        Function::DoStep => &[StepComplete],
        Function::Terminate => &[StepComplete, StepFailed],
        Function::Reset | Function::GetFMUstate | Function::SetFMUstate => &alive,
        Function::GetReal | Function::GetInteger | Function::GetBoolean | Function::GetString => &getters,
        Function::SetReal | Function::SetInteger => &[Instantiated, InitializationMode, StepComplete],
        Function::GetStatus => &[StepComplete, StepInProgress, StepFailed, Terminated],
        Function::CancelStep => &[StepInProgress],
        other => panic!("{} is not in the sequences", other.name()),
    };
    states.contains(&state)
}

/// The state after an allowed call that returned `status`, by the standard.
fn next_state(state: State, function: Function, status: c_int) -> State {
    if status > 1 {
        // fmi2Error (and Discard) leave the state as it was for usage errors; a failed model
        // call may move to Error, which the caller's probe finds out.
        return state;
    }
    match function {
        Function::EnterInitializationMode => State::InitializationMode,
        Function::ExitInitializationMode => State::StepComplete,
        Function::Terminate => State::Terminated,
        Function::Reset => State::Instantiated,
        _ => state,
    }
}

#[test]
fn ten_thousand_random_call_sequences_keep_the_state_table() {
    let (oks, refused, error_states, calls) = (Cell::new(0usize), Cell::new(0usize), Cell::new(0usize), Cell::new(0usize));
    let declared = ModelKind::ALL.map(ModelKind::registered);
    for_each_tape(SEQUENCES, WORDS, |rng| {
        // the controller's table takes milliseconds to make: one sequence in twenty
        let kind = match rng.below(20) {
            0 => ModelKind::DeratingController,
            1..=4 => ModelKind::Vehicle,
            _ => ModelKind::MotorThermal,
        };
        let name = CString::new("fuzz").unwrap();
        let registered = &declared[kind as usize];
        let guid = CString::new(registered.guid.clone()).unwrap();
        let resources = CString::new("file:///nonexistent/resources").unwrap();
        let callbacks = CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: null_mut(),
        };
        // SAFETY: valid NUL-terminated strings and callbacks that outlive the instance.
        let c = unsafe { fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), resources.as_ptr(), &callbacks, 0, 0) };
        assert!(!c.is_null(), "instantiation failed");
        let mut state = State::Instantiated;
        let mut time = 0.0;
        let mut parameters_set = false;
        for step in 0..CALLS_PER_SEQUENCE {
            if rng.exhausted() {
                break;
            }
            calls.set(calls.get() + 1);
            let (function, valid, status) = call(rng, c, registered, &mut time, &mut parameters_set);
            let at = format!("call {step}: {} in {state:?} returned {status}", function.name());
            assert!((0..=3).contains(&status), "{at}: never fmi2Fatal or fmi2Pending");
            if !standard_allows(function, state) {
                assert_eq!(status, ERROR, "{at}: the table forbids it");
                refused.set(refused.get() + 1);
                continue;
            }
            if valid {
                assert_eq!(status, OK, "{at}: a valid call");
            }
            if status <= 1 {
                oks.set(oks.get() + 1);
                state = next_state(state, function, status);
                if function == Function::Reset {
                    time = 0.0;
                    parameters_set = false;
                }
                continue;
            }
            if status == ERROR && !matches!(state, State::Error | State::Terminated) && in_error_state(c) {
                // The model failed (a step, or building it from the parameters).
                error_states.set(error_states.get() + 1);
                state = State::Error;
                if rng.below(2) == 0 {
                    // SAFETY: a live component.
                    assert_eq!(unsafe { fmi2Reset(c) }, OK, "{at}: reset from the Error state");
                    state = State::Instantiated;
                    time = 0.0;
                    parameters_set = false;
                }
            }
        }
        // SAFETY: freed once, at the end of its sequence.
        unsafe { fmi2FreeInstance(c) };
    });
    let (oks, refused, error_states, calls) = (oks.get(), refused.get(), error_states.get(), calls.get());
    eprintln!("{calls} calls: {oks} OK, {refused} refused by the table, {error_states} Error states entered");
    // The sequences reach what they check: many allowed calls succeed, many are refused by
    // the table, and the Error state is entered.
    assert!(oks > calls / 8 && refused > calls / 4 && error_states >= 5, "{oks} OK, {refused} refused, {error_states} Error states");
}
