//! Seeded random call sequences through the FMI 3.0 C ABI, wild values included (NaN,
//! infinities, huge numbers, unknown value references, the independent `time`, null
//! pointers, steps out of order, functions of interface types not offered). Each status is
//! checked against the standard's state table (FMI 3.0, 3.2 and 4.2, written again in this
//! file, not taken from the FMU's):
//!
//! - a call the table forbids returns fmi3Error and changes no state;
//! - an allowed call never returns Fatal; one that is valid by construction (a known variable
//!   of the function's type, a finite in-range value, a buffer) must return OK;
//! - after an allowed call fails, a probe (fmi3GetFMUState, which only the Error state
//!   forbids) tells whether the instance went to the Error state; there, the table's
//!   forbidden calls must be refused, and fmi3Reset must bring it back.
//!
//! The choices come from proptest tapes (`common/rng.rs`): a failure is shrunk and printed.

use std::cell::Cell;
use std::ffi::{c_char, CString};
use std::ptr::{null, null_mut};

use fmu_export::abi::v3::*;
use fmu_export::models::{ModelKind, Registered, Settable, TypeCode};

const SEQUENCES: u32 = 5_000;
const CALLS_PER_SEQUENCE: usize = 24;
/// Words of a tape: enough for most sequences' calls (each reads a handful), fewer after
/// shrinking.
const WORDS: std::ops::RangeInclusive<usize> = 200..=600;
const OK: i32 = 0;
const ERROR: i32 = 3;

#[path = "common/rng.rs"]
mod rng;
use rng::{for_each_tape, Rng};

/// The states a sequence can reach (no configuration, event or clock states: entering them
/// is refused).
#[derive(Debug, Clone, Copy, PartialEq)]
enum S {
    Instantiated,
    Initialization,
    Step,
    Terminated,
    Error,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Call {
    EnterInitializationMode,
    ExitInitializationMode,
    DoStep,
    Terminate,
    Reset,
    Get,
    Set,
    GetFmuState,
    SetFmuState,
    EnterEventMode,
    EnterConfigurationMode,
    ModelExchange,
    GetOutputDerivatives,
}

/// The standard's table, from FMI 3.0 sections 3.2 (common states) and 4.2 (Co-Simulation).
fn standard_allows(call: Call, state: S) -> bool {
    use S::*;
    let states: &[S] = match call {
        Call::EnterInitializationMode => &[Instantiated],
        Call::ExitInitializationMode => &[Initialization],
        Call::DoStep | Call::EnterEventMode => &[Step],
        Call::Terminate => &[Step],
        Call::Reset | Call::SetFmuState => &[Instantiated, Initialization, Step, Terminated, Error],
        Call::GetFmuState => &[Instantiated, Initialization, Step, Terminated],
        Call::Get => &[Initialization, Step, Terminated],
        Call::Set => &[Instantiated, Initialization, Step],
        Call::EnterConfigurationMode => &[Instantiated, Step],
        Call::GetOutputDerivatives => &[Step, Terminated],
        Call::ModelExchange => &[],
    };
    states.contains(&state)
}

/// A call, whether it is valid by construction (so an allowed one must return OK), and its status.
struct Outcome {
    call: Call,
    valid: bool,
    status: i32,
}

/// One call; with `parameters_set` (a parameter was set since instantiation or reset), a Get
/// is no longer valid by construction: a combination of parameters that are each in range
/// may not build a model (an end below its start), and the Get that needs the model then
/// returns fmi3Error (proptest found such a sequence). Returns whether it set a parameter.
fn one_call(rng: &mut Rng, c: Instance, registered: &Registered, time: &mut f64, parameters_set: bool) -> (Outcome, bool) {
    let n_vars = registered.spec.variables.len() as u32;
    let time_vr = registered.spec.time_value_reference();
    let vr = match rng.below(8) {
        0 => 10_000 + rng.below(10) as u32,
        1 => time_vr,
        _ => rng.below(n_vars as u64) as u32,
    };
    let slot = registered.slots.get(vr as usize);
    let is_parameter = slot.is_some_and(|s| s.settable == Settable::Parameter);
    let is_real = vr == time_vr || slot.is_some_and(|s| s.type_code == TypeCode::Real);
    let null_buffer = rng.below(10) == 0;
    let mut real = [rng.wild()];
    let real_ptr = if null_buffer { null_mut() } else { real.as_mut_ptr() };
    // SAFETY: `c` is a live instance of the sequence; every pointer is a live local buffer of
    // the length passed, or null on purpose (the FMU must refuse it).
    let mut outcome = unsafe {
        match rng.below(22) {
            0 => {
                let status = fmi3EnterInitializationMode(c, 0, 0.0, 0.0, rng.below(2) as u8, rng.wild().abs());
                Outcome { call: Call::EnterInitializationMode, valid: false, status }
            }
            1 => Outcome { call: Call::ExitInitializationMode, valid: false, status: fmi3ExitInitializationMode(c) },
            2..=4 => {
                let h = if rng.below(4) == 0 { rng.wild() } else { 0.01 * (1 + rng.below(100)) as f64 };
                let at = if rng.below(8) == 0 { rng.wild() } else { *time };
                let (mut event, mut terminate, mut early, mut last) = (1u8, 1u8, 1u8, f64::NAN);
                let status = fmi3DoStep(c, at, h, 1, &mut event, &mut terminate, &mut early, &mut last);
                if status == OK {
                    assert_eq!((event, terminate, early, last), (0, 0, 0, at + h), "a step's flags and time");
                    *time = at + h;
                }
                Outcome { call: Call::DoStep, valid: false, status }
            }
            5 => Outcome { call: Call::Terminate, valid: true, status: fmi3Terminate(c) },
            6 => Outcome { call: Call::Reset, valid: true, status: fmi3Reset(c) },
            7..=9 => {
                let n_values = if rng.below(12) == 0 { 2 } else { 1 };
                let status = fmi3GetFloat64(c, &vr, 1, real_ptr, n_values);
                Outcome { call: Call::Get, valid: is_real && !null_buffer && n_values == 1, status }
            }
            10..=12 => {
                let status = fmi3SetFloat64(c, &vr, 1, real_ptr, 1);
                let input = slot.filter(|s| s.type_code == TypeCode::Real && s.settable == Settable::Input);
                let in_range = input.is_some_and(|s| real[0].is_finite() && real[0] >= s.min && real[0] <= s.max);
                Outcome { call: Call::Set, valid: in_range && !null_buffer, status }
            }
            13 => {
                let mut value = [0i32];
                let status = fmi3GetInt32(c, &vr, 1, value.as_mut_ptr(), 1);
                let int32 = slot.is_some_and(|s| s.type_code == TypeCode::Integer && s.items == 0);
                Outcome { call: Call::Get, valid: int32, status }
            }
            14 => {
                let value = [rng.below(5) as i64 - 1];
                let status = fmi3SetInt64(c, &vr, 1, value.as_ptr(), 1);
                Outcome { call: Call::Set, valid: false, status }
            }
            15 => {
                let mut value = [7u8];
                let status = fmi3GetBoolean(c, &vr, 1, value.as_mut_ptr(), 1);
                let boolean = slot.is_some_and(|s| s.type_code == TypeCode::Boolean);
                if status == OK {
                    assert!(value[0] <= 1, "a Boolean is 0 or 1");
                }
                Outcome { call: Call::Get, valid: boolean, status }
            }
            16 => {
                let mut value: [*const c_char; 1] = [null()];
                let status = fmi3GetString(c, &vr, 1, value.as_mut_ptr(), 1);
                let string = slot.is_some_and(|s| s.type_code == TypeCode::String);
                Outcome { call: Call::Get, valid: string, status }
            }
            17 => {
                let mut state: FmuState = null_mut();
                let status = fmi3GetFMUState(c, &mut state);
                if status == OK {
                    let mut size = 0usize;
                    assert_eq!(fmi3SerializedFMUStateSize(c, state, &mut size), OK);
                    let mut bytes = vec![0u8; size];
                    assert_eq!(fmi3SerializeFMUState(c, state, bytes.as_mut_ptr(), size), OK);
                    let mut copy: FmuState = null_mut();
                    assert_eq!(fmi3DeserializeFMUState(c, bytes.as_ptr(), size, &mut copy), OK);
                    assert_eq!(fmi3SetFMUState(c, copy), OK);
                    assert_eq!(fmi3FreeFMUState(c, &mut copy), OK);
                    assert_eq!(fmi3FreeFMUState(c, &mut state), OK);
                    assert!(state.is_null() && copy.is_null());
                }
                Outcome { call: Call::GetFmuState, valid: true, status }
            }
            // A handle this instance never made: refused even where SetFMUState is allowed.
            18 => Outcome { call: Call::SetFmuState, valid: false, status: fmi3SetFMUState(c, (1 + rng.below(3) as usize) as FmuState) },
            19 => Outcome { call: Call::EnterEventMode, valid: false, status: fmi3EnterEventMode(c) },
            20 => Outcome { call: Call::EnterConfigurationMode, valid: false, status: fmi3EnterConfigurationMode(c) },
            _ => match rng.below(3) {
                0 => Outcome { call: Call::ModelExchange, valid: false, status: fmi3SetTime(c, 1.0) },
                // Every input at its maximum for a very long step: the motor's network leaves
                // its range (a model error, the Error state), the other models go on.
                1 => {
                    for (input, slot) in registered.slots.iter().enumerate() {
                        if slot.type_code == TypeCode::Real && slot.settable == Settable::Input && slot.max.is_finite() {
                            fmi3SetFloat64(c, &(input as u32), 1, &slot.max, 1);
                        }
                    }
                    let flags = &mut 0u8 as *mut u8;
                    let status = fmi3DoStep(c, *time, 1e7, 1, flags, flags, flags, &mut 0.0);
                    if status == OK {
                        *time += 1e7;
                    }
                    Outcome { call: Call::DoStep, valid: false, status }
                }
                _ => {
                    let order = [1i32];
                    let status = fmi3GetOutputDerivatives(c, &vr, 1, order.as_ptr(), real.as_mut_ptr(), 1);
                    Outcome { call: Call::GetOutputDerivatives, valid: false, status }
                }
            },
        }
    };
    outcome.valid &= !(outcome.call == Call::Get && parameters_set);
    let sets_parameter = outcome.call == Call::Set && outcome.status == OK && is_parameter;
    (outcome, sets_parameter)
}

/// The state after an allowed call that returned OK, by the standard.
fn next_state(state: S, call: Call) -> S {
    match call {
        Call::EnterInitializationMode => S::Initialization,
        Call::ExitInitializationMode => S::Step,
        Call::Terminate => S::Terminated,
        Call::Reset => S::Instantiated,
        _ => state,
    }
}

/// Whether the instance is in the Error state: fmi3GetFMUState is allowed everywhere else.
fn in_error_state(c: Instance) -> bool {
    let mut state: FmuState = null_mut();
    // SAFETY: a live instance and a local out pointer.
    unsafe {
        let status = fmi3GetFMUState(c, &mut state);
        if status == OK {
            assert_eq!(fmi3FreeFMUState(c, &mut state), OK);
        }
        status == ERROR
    }
}

#[test]
fn five_thousand_random_fmi3_call_sequences_keep_the_state_table() {
    let declared = ModelKind::ALL.map(ModelKind::registered);
    let (oks, refused, error_states, calls) = (Cell::new(0usize), Cell::new(0usize), Cell::new(0usize), Cell::new(0usize));
    for_each_tape(SEQUENCES, WORDS, |rng| {
        // the controller's table takes milliseconds to make: one sequence in twenty
        let kind = match rng.below(20) {
            0 => ModelKind::DeratingController,
            1..=4 => ModelKind::Vehicle,
            _ => ModelKind::MotorThermal,
        };
        let registered = &declared[kind as usize];
        let name = CString::new("fuzz").unwrap();
        let token = CString::new(registered.guid.clone()).unwrap();
        let resources = CString::new("/nonexistent/resources/").unwrap();
        // SAFETY: valid NUL-terminated strings; no callbacks.
        let c = unsafe {
            fmi3InstantiateCoSimulation(name.as_ptr(), token.as_ptr(), resources.as_ptr(), 0, 0, 0, 0, null(), 0, null_mut(), None, None)
        };
        assert!(!c.is_null(), "instantiation failed");
        let mut state = S::Instantiated;
        let mut time = 0.0;
        let mut parameters_set = false;
        for step in 0..CALLS_PER_SEQUENCE {
            if rng.exhausted() {
                break;
            }
            calls.set(calls.get() + 1);
            let (outcome, sets_parameter) = one_call(rng, c, registered, &mut time, parameters_set);
            parameters_set |= sets_parameter;
            let at = format!("call {step}: {:?} in {state:?} returned {}", outcome.call, outcome.status);
            assert!((0..=3).contains(&outcome.status), "{at}: never fmi3Fatal");
            if !standard_allows(outcome.call, state) {
                assert_eq!(outcome.status, ERROR, "{at}: the table forbids it");
                refused.set(refused.get() + 1);
                continue;
            }
            if outcome.valid {
                assert_eq!(outcome.status, OK, "{at}: a valid call");
            }
            if outcome.status == OK {
                oks.set(oks.get() + 1);
                state = next_state(state, outcome.call);
                if outcome.call == Call::Reset {
                    time = 0.0;
                    parameters_set = false;
                }
                continue;
            }
            if state != S::Error && in_error_state(c) {
                // The model failed (a step, or building it from the parameters): the Error state.
                error_states.set(error_states.get() + 1);
                state = S::Error;
                // SAFETY: a live instance, a local buffer.
                unsafe {
                    let (vr, mut value) = (0u32, [0.0f64]);
                    assert_eq!(fmi3GetFloat64(c, &vr, 1, value.as_mut_ptr(), 1), ERROR, "{at}: no getter in the Error state");
                    let flags = &mut 0u8 as *mut u8;
                    assert_eq!(fmi3DoStep(c, time, 0.1, 1, flags, flags, flags, &mut 0.0), ERROR, "{at}: no step in the Error state");
                }
                if rng.below(2) == 0 {
                    // SAFETY: a live instance.
                    assert_eq!(unsafe { fmi3Reset(c) }, OK, "{at}: reset from the Error state");
                    state = S::Instantiated;
                    time = 0.0;
                    parameters_set = false;
                }
            }
        }
        // SAFETY: freed once, at the end of its sequence.
        unsafe { fmi3FreeInstance(c) };
    });
    let (oks, refused, error_states, calls) = (oks.get(), refused.get(), error_states.get(), calls.get());
    eprintln!("{calls} calls: {oks} OK, {refused} refused by the table, {error_states} Error states entered");
    // The sequences reach what they are to check: many allowed calls succeed, many are
    // refused by the table, and the Error state is entered (and left) more than a few times.
    assert!(oks > calls / 8 && refused > calls / 4 && error_states >= 20, "{oks} OK, {refused} refused, {error_states} Error states");
}
