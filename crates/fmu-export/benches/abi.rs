//! `cargo bench -p fmu-export --bench abi`: the cost of one C-ABI call on our FMUs, the
//! model's work excluded (a state output read again, an input that feeds no output).

use std::ffi::CString;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use fmu_export::abi::*;
use fmu_export::models::ModelKind;

fn calls(c: &mut Criterion) {
    let callbacks = CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let kind = ModelKind::DeratingController;
    let name = CString::new("bench").unwrap();
    let guid = CString::new(kind.registered().guid.clone()).unwrap();
    // SAFETY: a live component of the benchmark and buffers of the lengths passed, valid for the call.
    let fmu = unsafe { fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &callbacks, 0, 0) };
    // SAFETY: a live component of the benchmark and buffers of the lengths passed, valid for the call.
    unsafe {
        fmi2EnterInitializationMode(fmu);
        fmi2ExitInitializationMode(fmu);
    }
    let vr = |n: &str| kind.registered().spec.index_of(n).unwrap() as u32;
    let (load_ratio, loss) = (vr("load_ratio"), vr("end_winding_loss"));
    let mut value = 0.0;
    // SAFETY: a live component of the benchmark and buffers of the lengths passed, valid for the call.
    c.bench_function("fmi2GetReal_one_fresh_output", |b| b.iter(|| unsafe { black_box(fmi2GetReal(fmu, &load_ratio, 1, &mut value)) }));
    // SAFETY: a live component of the benchmark and buffers of the lengths passed, valid for the call.
    c.bench_function("fmi2SetReal_one_step_only_input", |b| b.iter(|| unsafe { black_box(fmi2SetReal(fmu, &loss, 1, &1000.0)) }));
    // SAFETY: a live component of the benchmark and buffers of the lengths passed, valid for the call.
    unsafe { fmi2FreeInstance(fmu) };
}

criterion_group!(benches, calls);
criterion_main!(benches);
