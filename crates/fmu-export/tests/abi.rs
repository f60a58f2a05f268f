//! The C ABI called as an importer would (without a logger: log output is checked by the
//! fmpy harness), on bad input, out of order, with FMU states, and from many threads.

use std::ffi::{c_char, c_int, CString};
use std::ptr::{null, null_mut};

use fmu_core::params::rpm_to_rad_s;
use fmu_core::thermal::MotorThermal;
use fmu_core::Params;
use fmu_export::abi::*;
use fmu_export::models::ModelKind;

const OK: c_int = 0;
const DISCARD: c_int = 2;
const ERROR: c_int = 3;

fn callbacks() -> CallbackFunctions {
    CallbackFunctions { logger: None, allocate_memory: None, free_memory: None, step_finished: None, component_environment: null_mut() }
}

struct Fmu {
    c: Component,
    _callbacks: Box<CallbackFunctions>,
}

impl Fmu {
    fn new(kind: ModelKind) -> Fmu {
        let callbacks = Box::new(callbacks());
        let name = CString::new("test").unwrap();
        let guid = CString::new(kind.registered().guid.clone()).unwrap();
        let resources = CString::new("file:///nonexistent/resources").unwrap();
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        let c = unsafe { fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), resources.as_ptr(), &*callbacks, 0, 0) };
        assert!(!c.is_null());
        Fmu { c, _callbacks: callbacks }
    }

    fn vr(kind: ModelKind, name: &str) -> u32 {
        kind.registered().spec.index_of(name).unwrap_or_else(|| panic!("no {name}")) as u32
    }

    fn initialize(&self) {
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), OK);
            assert_eq!(fmi2ExitInitializationMode(self.c), OK);
        }
    }

    fn set(&self, vr: u32, value: f64) -> c_int {
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe { fmi2SetReal(self.c, &vr, 1, &value) }
    }

    fn get(&self, vr: u32) -> f64 {
        let mut value = f64::NAN;
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        assert_eq!(unsafe { fmi2GetReal(self.c, &vr, 1, &mut value) }, OK);
        value
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe { fmi2FreeInstance(self.c) };
    }
}

#[test]
fn instantiate_refuses_bad_arguments() {
    let cb = callbacks();
    let name = CString::new("x").unwrap();
    let guid = CString::new(ModelKind::Vehicle.registered().guid.clone()).unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert!(fmi2Instantiate(null(), 1, guid.as_ptr(), null(), &cb, 0, 0).is_null());
        assert!(fmi2Instantiate(name.as_ptr(), 0, guid.as_ptr(), null(), &cb, 0, 0).is_null(), "Model Exchange is not offered");
        assert!(fmi2Instantiate(name.as_ptr(), 1, wrong.as_ptr(), null(), &cb, 0, 0).is_null());
        assert!(fmi2Instantiate(name.as_ptr(), 1, null(), null(), null(), 0, 0).is_null());
        // no callbacks and no resource location: still an instance
        let c = fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), null(), null(), 0, 0);
        assert!(!c.is_null());
        fmi2FreeInstance(c);
    }
}

#[test]
fn null_component_and_pointers_are_errors() {
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2DoStep(null_mut(), 0.0, 0.01, 1), ERROR);
        assert_eq!(fmi2GetReal(null_mut(), null(), 0, null_mut()), ERROR);
        fmi2FreeInstance(null_mut());
    }
    let fmu = Fmu::new(ModelKind::MotorThermal);
    fmu.initialize();
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2GetReal(fmu.c, null(), 1, null_mut()), ERROR);
        assert_eq!(fmi2GetReal(fmu.c, null(), 0, null_mut()), OK, "empty requests may pass null");
        assert_eq!(fmi2GetFMUstate(fmu.c, null_mut()), ERROR);
        assert_eq!(fmi2SetFMUstate(fmu.c, null_mut()), ERROR);
    }
}

#[test]
fn call_order_is_enforced() {
    let fmu = Fmu::new(ModelKind::MotorThermal);
    let vr = Fmu::vr(ModelKind::MotorThermal, "end_winding_temperature");
    let mut value = 0.0;
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2DoStep(fmu.c, 0.0, 0.01, 1), ERROR, "no step before initialisation");
        assert_eq!(fmi2GetReal(fmu.c, &vr, 1, &mut value), ERROR, "no get in Instantiated");
        assert_eq!(fmi2ExitInitializationMode(fmu.c), ERROR);
        assert_eq!(fmi2EnterInitializationMode(fmu.c), OK);
        assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, 0.0, 0, 0.0), ERROR, "setup only when instantiated");
        assert_eq!(fmi2ExitInitializationMode(fmu.c), OK);
        assert_eq!(fmi2DoStep(fmu.c, 0.0, 0.01, 1), OK);
        assert_eq!(fmi2DoStep(fmu.c, 5.0, 0.01, 1), ERROR, "the communication point must continue");
        assert_eq!(fmi2DoStep(fmu.c, 0.01, -1.0, 1), ERROR);
        assert_eq!(fmi2DoStep(fmu.c, 0.01, f64::NAN, 1), ERROR);
        assert_eq!(fmi2DoStep(fmu.c, 0.01, f64::INFINITY, 1), ERROR);
        assert_eq!(fmi2DoStep(fmu.c, 0.01, 0.0, 1), ERROR);
        assert_eq!(fmi2DoStep(fmu.c, f64::NAN, 0.01, 1), ERROR);
        assert_eq!(fmi2DoStep(fmu.c, 0.01, 0.01, 1), OK, "refused steps leave the instance as it was");
        assert_eq!(fmi2CancelStep(fmu.c), ERROR);
        assert_eq!(fmi2Terminate(fmu.c), OK);
        assert_eq!(fmi2DoStep(fmu.c, 0.01, 0.01, 1), ERROR, "no step after terminate");
        assert_eq!(fmi2GetReal(fmu.c, &vr, 1, &mut value), OK, "get after terminate");
        assert_eq!(fmi2Reset(fmu.c), OK);
        assert_eq!(fmi2EnterInitializationMode(fmu.c), OK, "usable again after reset");
    }
}

#[test]
fn bad_values_and_references_are_refused_without_harm() {
    let kind = ModelKind::MotorThermal;
    let fmu = Fmu::new(kind);
    let torque = Fmu::vr(kind, "motor_torque");
    let r12 = Fmu::vr(kind, "thermal.r12");
    let output = Fmu::vr(kind, "total_loss");
    assert_eq!(fmu.set(r12, -1.0), ERROR, "below the declared minimum: refused at once");
    assert_eq!(fmu.set(r12, 1e9), ERROR, "above the declared maximum");
    fmu.initialize();
    assert_eq!(fmu.set(torque, f64::NAN), ERROR);
    assert_eq!(fmu.set(torque, f64::INFINITY), ERROR);
    assert_eq!(fmu.set(9999, 1.0), ERROR);
    assert_eq!(fmu.set(output, 1.0), ERROR, "outputs are not settable");
    assert_eq!(fmu.set(r12, 0.1), ERROR, "fixed parameters are not settable after initialisation");
    let mut i = 0;
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2GetInteger(fmu.c, &torque, 1, &mut i), ERROR, "type mismatch");
    }
    assert_eq!(fmu.set(torque, 100.0), OK);
    assert!(fmu.get(output) > 0.0, "the instance still works");
}

#[test]
fn parameters_are_checked_as_a_whole_at_initialisation() {
    let kind = ModelKind::DeratingController;
    let fmu = Fmu::new(kind);
    // each within its range, together not: the last resort would end above the critical temperature
    assert_eq!(fmu.set(Fmu::vr(kind, "plp.last_resort.end"), 460.0), OK);
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(fmu.c), ERROR, "refused as a whole");
        assert_eq!(fmi2Reset(fmu.c), OK);
    }
    fmu.initialize();
}

#[test]
fn enumeration_and_string_parameters() {
    let fmu = Fmu::new(ModelKind::DeratingController);
    let strategy = Fmu::vr(ModelKind::DeratingController, "strategy");
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2SetInteger(fmu.c, &strategy, 1, &7), ERROR, "not an item");
        assert_eq!(fmi2SetInteger(fmu.c, &strategy, 1, &1), OK);
    }
    fmu.initialize();
    let vehicle = Fmu::new(ModelKind::Vehicle);
    let track = Fmu::vr(ModelKind::Vehicle, "track_file");
    let missing = CString::new("no-such-track.json").unwrap();
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2SetString(vehicle.c, &track, 1, &missing.as_ptr()), OK);
        assert_eq!(fmi2EnterInitializationMode(vehicle.c), ERROR, "a missing track file is an error");
        assert_eq!(fmi2Reset(vehicle.c), OK);
        let mut value = null();
        assert_eq!(fmi2GetString(vehicle.c, &track, 1, &mut value), ERROR, "no get before initialisation");
        assert_eq!(fmi2EnterInitializationMode(vehicle.c), OK);
        assert_eq!(fmi2GetString(vehicle.c, &track, 1, &mut value), OK);
        assert_eq!(std::ffi::CStr::from_ptr(value).to_str().unwrap(), "");
    }
}

#[test]
fn status_queries() {
    let fmu = Fmu::new(ModelKind::Vehicle);
    fmu.initialize();
    let mut t = 0.0;
    let mut b = 1;
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2DoStep(fmu.c, 0.0, 0.25, 1), OK);
        assert_eq!(fmi2GetRealStatus(fmu.c, 2, &mut t), OK);
        assert_eq!(t, 0.25);
        assert_eq!(fmi2GetBooleanStatus(fmu.c, 3, &mut b), OK);
        assert_eq!(b, 0);
        assert_eq!(fmi2GetRealStatus(fmu.c, 0, &mut t), DISCARD);
        let mut unknown = [0u32; 1];
        assert_eq!(fmi2GetDirectionalDerivative(fmu.c, unknown.as_ptr(), 1, unknown.as_mut_ptr(), 1, null(), null_mut()), ERROR);
    }
}

/// Drives MotorThermal with a torque and speed step and compares with fmu-core.
fn motor_run(fmu: &Fmu, torque: f64, speed_rpm: f64, steps: usize) -> Vec<f64> {
    let kind = ModelKind::MotorThermal;
    let (t_vr, n_vr, ew_vr) = (Fmu::vr(kind, "motor_torque"), Fmu::vr(kind, "motor_speed"), Fmu::vr(kind, "end_winding_temperature"));
    let mut out = Vec::new();
    for k in 0..steps {
        assert_eq!(fmu.set(t_vr, torque), OK);
        assert_eq!(fmu.set(n_vr, rpm_to_rad_s(speed_rpm)), OK);
        out.push(fmu.get(ew_vr));
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        assert_eq!(unsafe { fmi2DoStep(fmu.c, k as f64 * 0.1, 0.1, 1) }, OK);
    }
    out
}

#[test]
fn motor_thermal_matches_fmu_core_exactly() {
    let fmu = Fmu::new(ModelKind::MotorThermal);
    fmu.initialize();
    let got = motor_run(&fmu, 200.0, 6000.0, 500);
    let mut core = MotorThermal::new(&Params::default());
    for (k, value) in got.iter().enumerate() {
        let expected = core.temps.end_winding_c + 273.15;
        assert!((value - expected).abs() <= 1e-9 * expected, "step {k}: {value} vs {expected}");
        // the FMU converts rad/s back to rpm; the core is driven with the same round trip
        core.step(200.0, fmu_core::params::rad_s_to_rpm(rpm_to_rad_s(6000.0)), 65.0, 0.1);
    }
}

#[test]
fn fmu_state_restores_and_serializes_exactly() {
    for kind in ModelKind::ALL {
        let fmu = Fmu::new(kind);
        fmu.initialize();
        let output =
            kind.registered().spec.variables.iter().position(|v| v.causality == fmu_export::spec::Causality::Output).unwrap() as u32;
        let step = |from: usize, to: usize| {
            let mut values = Vec::new();
            for k in from..to {
                values.push(fmu.get(output));
                // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
                assert_eq!(unsafe { fmi2DoStep(fmu.c, k as f64 * 0.5, 0.5, 1) }, OK);
            }
            values
        };
        step(0, 40);
        let mut state: FmuState = null_mut();
        let mut size = 0usize;
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe {
            assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), OK);
            assert_eq!(fmi2SerializedFMUstateSize(fmu.c, state, &mut size), OK);
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe { assert_eq!(fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr() as *mut _, size), OK) };
        let first = step(40, 100);
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe { assert_eq!(fmi2SetFMUstate(fmu.c, state), OK) };
        assert_eq!(step(40, 100), first, "{kind:?}: in-memory state");
        // a fresh instance restored from the bytes continues identically
        let other = Fmu::new(kind);
        other.initialize();
        let mut restored: FmuState = null_mut();
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe {
            assert_eq!(fmi2DeSerializeFMUstate(other.c, bytes.as_ptr() as *const _, size, &mut restored), OK);
            assert_eq!(fmi2SetFMUstate(other.c, restored), OK);
        }
        let mut again = Vec::new();
        for k in 40..100 {
            again.push(other.get(output));
            // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
            assert_eq!(unsafe { fmi2DoStep(other.c, k as f64 * 0.5, 0.5, 1) }, OK);
        }
        assert_eq!(again, first, "{kind:?}: serialized state");
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe {
            assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), OK);
            assert!(state.is_null());
            assert_eq!(fmi2FreeFMUstate(other.c, &mut restored), OK);
            assert_eq!(fmi2FreeFMUstate(other.c, &mut restored), OK, "freeing null is fine");
        }
    }
}

#[test]
fn corrupt_or_foreign_serialized_states_are_refused() {
    let motor = Fmu::new(ModelKind::MotorThermal);
    motor.initialize();
    let vehicle = Fmu::new(ModelKind::Vehicle);
    vehicle.initialize();
    let serialize = |fmu: &Fmu| {
        let mut state: FmuState = null_mut();
        let mut size = 0;
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        unsafe {
            fmi2GetFMUstate(fmu.c, &mut state);
            fmi2SerializedFMUstateSize(fmu.c, state, &mut size);
            let mut bytes = vec![0u8; size];
            assert_eq!(fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr() as *mut _, size - 1), ERROR, "buffer too small");
            fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr() as *mut _, size);
            fmi2FreeFMUstate(fmu.c, &mut state);
            bytes
        }
    };
    let good = serialize(&motor);
    let deserialize = |bytes: &[u8]| {
        let mut state: FmuState = null_mut();
        // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
        let status = unsafe { fmi2DeSerializeFMUstate(motor.c, bytes.as_ptr() as *const _, bytes.len(), &mut state) };
        if !state.is_null() {
            // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
            unsafe { fmi2FreeFMUstate(motor.c, &mut state) };
        }
        status
    };
    assert_eq!(deserialize(&good), OK);
    assert_eq!(deserialize(&serialize(&vehicle)), ERROR, "another model's state");
    assert_eq!(deserialize(&good[..good.len() / 2]), ERROR, "truncated");
    assert_eq!(deserialize(&[]), ERROR);
    let mut wrong_version = good.clone();
    wrong_version[8] = 99;
    assert_eq!(deserialize(&wrong_version), ERROR);
    let text = String::from_utf8_lossy(&good[12..]).replace("\"end_winding_c\"", "\"end_winding\"");
    let mut wrong_state = good[..12].to_vec();
    wrong_state.extend_from_slice(text.as_bytes());
    assert_eq!(deserialize(&wrong_state), ERROR, "model state of the wrong shape");
    let mut flipped = good.clone();
    for i in (12..flipped.len()).step_by(7) {
        flipped[i] ^= 0x5a;
    }
    assert_eq!(deserialize(&flipped), ERROR);
    // the instance is unharmed by all of this
    let vr = Fmu::vr(ModelKind::MotorThermal, "end_winding_temperature");
    assert_eq!(motor.get(vr), 338.15);
}

#[test]
fn many_instances_in_many_threads_do_not_interfere() {
    let reference: Vec<Vec<f64>> = (0..4)
        .map(|i| {
            let fmu = Fmu::new(ModelKind::MotorThermal);
            fmu.initialize();
            motor_run(&fmu, 50.0 + 50.0 * i as f64, 3000.0 * (i + 1) as f64, 300)
        })
        .collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|i| {
                scope.spawn(move || {
                    let fmu = Fmu::new(ModelKind::MotorThermal);
                    fmu.initialize();
                    motor_run(&fmu, 50.0 + 50.0 * i as f64, 3000.0 * (i + 1) as f64, 300)
                })
            })
            .collect();
        for (i, h) in handles.into_iter().enumerate() {
            assert_eq!(h.join().unwrap(), reference[i]);
        }
    });
}

#[test]
fn absurd_steps_and_inputs_are_refused_not_stepped_into_nan() {
    let kind = ModelKind::MotorThermal;
    let fmu = Fmu::new(kind);
    fmu.initialize();
    let (torque, temperature) = (Fmu::vr(kind, "motor_torque"), Fmu::vr(kind, "end_winding_temperature"));
    assert_eq!(fmu.set(torque, 1e20), ERROR, "far beyond any motor");
    assert_eq!(fmu.set(torque, 1e5), OK);
    let before = fmu.get(temperature);
    // at 1e5 N*m the steady state is far beyond any copper: refused, the state kept
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    assert_eq!(unsafe { fmi2DoStep(fmu.c, 0.0, 1e30, 1) }, ERROR);
    assert_eq!(fmu.get(temperature), before);
    // a failed step leaves the instance in the error state: reset, as an importer would
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe { assert_eq!(fmi2Reset(fmu.c), OK) };
    fmu.initialize();
    assert_eq!(fmu.set(torque, 100.0), OK);
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    assert_eq!(unsafe { fmi2DoStep(fmu.c, 0.0, 1e30, 1) }, OK, "a long step at a sane point reaches the steady state");
    assert!(fmu.get(temperature).is_finite());
}

#[test]
fn fmu_states_are_handles_a_foreign_or_freed_one_is_refused() {
    let kind = ModelKind::MotorThermal;
    let fmu = Fmu::new(kind);
    fmu.initialize();
    let mut state: FmuState = null_mut();
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), OK);
        let mut copy = state;
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), OK);
        assert!(state.is_null());
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut copy), ERROR, "freed twice through a copied handle: refused, no heap harm");
        assert_eq!(fmi2SetFMUstate(fmu.c, copy), ERROR, "a freed state");
        let mut foreign = 0xdead_beef_usize as FmuState;
        assert_eq!(fmi2SetFMUstate(fmu.c, foreign), ERROR, "never read through");
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut foreign), ERROR);
        // a state of another instance is no state of this one
        let other = Fmu::new(kind);
        other.initialize();
        let mut theirs: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(other.c, &mut theirs), OK);
        assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), OK);
        assert_eq!(state as usize & 0xFFFF_FFFF, theirs as usize & 0xFFFF_FFFF, "both in their first slot");
        assert_eq!(fmi2SetFMUstate(fmu.c, theirs), ERROR, "another instance's state in the same slot");
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut theirs), ERROR);
        assert_eq!(fmi2SetFMUstate(fmu.c, copy), ERROR, "a freed handle whose slot was reused");
        assert_eq!(fmi2SetFMUstate(fmu.c, state), OK);
        assert_eq!(fmi2DoStep(fmu.c, 0.0, 1.0, 1), OK, "the instance goes on");
        assert_eq!(fmi2FreeFMUstate(other.c, &mut theirs), OK, "still its owner's");
    }
}

#[test]
fn a_deserialized_state_no_run_could_reach_is_refused() {
    let kind = ModelKind::DeratingController;
    let fmu = Fmu::new(kind);
    fmu.initialize();
    // SAFETY: a live component of the test and buffers of the lengths passed, valid for the call.
    unsafe {
        assert_eq!(fmi2DoStep(fmu.c, 0.0, 0.1, 1), OK);
        let mut state: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), OK);
        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(fmu.c, state, &mut size), OK);
        let mut bytes = vec![0u8; size];
        assert_eq!(fmi2SerializeFMUstate(fmu.c, state, bytes.as_mut_ptr() as *mut c_char, size), OK);
        // a settling factor of 5: the loop keeps it in (0, 1]
        let text = String::from_utf8_lossy(&bytes).into_owned();
        let forged = text.replacen("\"settle_factor\":1.0", "\"settle_factor\":5.0", 1);
        assert_ne!(forged, text, "the serialized state holds the settling factor");
        let mut restored: FmuState = null_mut();
        assert_eq!(fmi2DeSerializeFMUstate(fmu.c, forged.as_ptr() as *const c_char, forged.len(), &mut restored), OK, "its shape is fine");
        assert_eq!(fmi2SetFMUstate(fmu.c, restored), ERROR, "but no run reaches it");
        assert_eq!(fmi2DoStep(fmu.c, 0.1, 0.1, 1), OK, "the instance goes on");
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut restored), OK);
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut state), OK);
    }
}

/// Two threads calling one instance at once (the standard forbids it; a careless importer
/// does it, and once corrupted the heap): the second caller of a moment gets fmi2Error, no
/// call sees a torn state, and the instance goes on afterwards as if called in turn.
#[test]
fn two_threads_in_one_instance_get_an_error_not_a_corrupt_heap() {
    let kind = ModelKind::MotorThermal;
    let fmu = Fmu::new(kind);
    fmu.initialize();
    let torque = Fmu::vr(kind, "motor_torque");
    let speed = Fmu::vr(kind, "motor_speed");
    let temperature = Fmu::vr(kind, "end_winding_temperature");
    assert_eq!(fmu.set(torque, 200.0), OK);
    assert_eq!(fmu.set(speed, 600.0), OK);
    struct Shared(Component);
    // SAFETY: the pointer is only handed to the FMU's functions, which guard themselves.
    unsafe impl Send for Shared {}
    // SAFETY: as for Send: the threads share nothing but calls into the guarded instance.
    unsafe impl Sync for Shared {}
    let shared = Shared(fmu.c);
    let refused = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for worker in 0..2 {
            let (shared, refused) = (&shared, &refused);
            scope.spawn(move || {
                for k in 0..20_000 {
                    let mut value = 0.0;
                    // SAFETY: a live component; the buffers are this thread's, valid for the call.
                    let status = unsafe {
                        if (k + worker) % 2 == 0 {
                            fmi2GetReal(shared.0, &temperature, 1, &mut value)
                        } else {
                            fmi2SetReal(shared.0, &speed, 1, &600.0)
                        }
                    };
                    assert!(status == OK || status == ERROR, "{status}");
                    if status == ERROR {
                        refused.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    } else if (k + worker) % 2 == 0 {
                        assert!(value.is_finite() && value > 300.0, "{value}");
                    }
                }
            });
        }
    });
    // In turn again, everything works (the refusals left no flag behind).
    // SAFETY: a live component of the test.
    assert_eq!(unsafe { fmi2DoStep(fmu.c, 0.0, 1.0, 1) }, OK);
    assert!(fmu.get(temperature) > 338.15);
    eprintln!("{} of 40,000 concurrent calls refused", refused.into_inner());
}
