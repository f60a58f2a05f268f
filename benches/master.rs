//! `cargo bench --bench master`: five laps through the three FMUs against fmu-core
//! in-process, and the master's own cost per FMU step on trivial FMUs.

use std::hint::black_box;
use std::process::Command;

use criterion::{criterion_group, criterion_main, Criterion};
use derating::fmu_laps::{simulate_through_fmus, FmuRunOptions};
use derating::importer::LogTarget;
use derating::master::System;
use fmu_core::derating::Strategy;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;

#[path = "../tests/common/lag.rs"]
mod lag;

fn five_laps(c: &mut Criterion) {
    let fmus = tempfile::tempdir().unwrap();
    let binary = fmu_export::package::locate_binary(&std::env::current_exe().unwrap()).unwrap();
    fmu_export::package::export_all(&binary, fmus.path()).unwrap();
    let params = Params::default();
    let track = Track::default_circuit();
    let mut group = c.benchmark_group("five_laps_whole_run");
    group.sample_size(10);
    for strategy in [Strategy::Basic, Strategy::Plp] {
        let mut options = RunOptions::new(strategy);
        options.record_every = 0;
        group.bench_function(format!("in_process/{}", strategy.name()), |b| {
            b.iter(|| black_box(simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary.total_time_s))
        });
        let fmu_options =
            FmuRunOptions { fmu_dir: fmus.path(), track_file: None, record_every: 0, log: LogTarget::Stderr, plant_thermal: None };
        group.bench_function(format!("through_fmus/{}", strategy.name()), |b| {
            b.iter(|| {
                black_box(
                    simulate_through_fmus(&params, &track, strategy, &fmu_options, &mut fmu_core::sim::keep_going)
                        .unwrap()
                        .summary
                        .total_time_s,
                )
            })
        });
    }
    group.finish();
}

/// The main job as README.md runs it (`derating simulate`: both strategies, table, CSV and
/// plots), the whole process: through the FMUs exported on the fly, through FMUs exported
/// before, and in-process. What a user waits for, beside the bare simulation above.
fn main_job(c: &mut Criterion) {
    let derating = env!("CARGO_BIN_EXE_derating");
    let work = tempfile::tempdir().unwrap();
    let fmus = work.path().join("fmus");
    assert!(Command::new(derating).arg("export").arg("--out").arg(&fmus).output().unwrap().status.success());
    let out = work.path().join("results");
    let mut group = c.benchmark_group("main_job_process");
    group.sample_size(10);
    let variants: [(&str, Vec<&std::ffi::OsStr>); 3] = [
        ("through_fmus_exported_on_the_fly", vec![]),
        ("through_fmus_given", vec!["--fmus".as_ref(), fmus.as_os_str()]),
        ("in_process", vec!["--in-process".as_ref()]),
    ];
    for (name, extra) in variants {
        group.bench_function(name, |b| {
            b.iter(|| {
                let run = Command::new(derating).arg("simulate").arg("--json").arg("--out").arg(&out).args(&extra).output().unwrap();
                assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
            })
        });
    }
    group.finish();
}

/// Three hand-written lag FMUs in a chain: the FMUs do almost nothing, so a step's time is
/// the master's propagation plus the FFI calls.
fn master_overhead(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    lag::lag_fmu(dir.path());
    let file = lag::lag_chain("jacobi-feedthrough", &[("a.z", "b.u"), ("b.z", "c.u")]);
    let mut system = System::new(&file, dir.path(), 1e-3, 0.0, LogTarget::Stderr).unwrap();
    c.bench_function("master_step_3_trivial_fmus", |b| b.iter(|| system.step().unwrap()));
}

criterion_group!(benches, five_laps, main_job, master_overhead);
criterion_main!(benches);
