//! The importer on FMI 3.0 Co-Simulation FMUs it did not make: a hand-written one
//! (tests/fixtures/widths3) with inputs of six FMI 3.0 types echoed to outputs, a UInt64
//! beyond 2^63, a String, an array and a Binary it must leave alone, and a step that asks
//! to terminate; and our own FMI 3.0 FMUs coupled with FMI 2.0 ones in one system.

#[path = "common/lag.rs"]
mod common;

use derating::master::StartValue;
use std::path::{Path, PathBuf};

use derating::importer::LogTarget;
use derating::master::{System, SystemFile, LAP_SYSTEM_TOML};
use derating::run_fmu::{run_fmu, FmuRun, RunFmuOptions};

fn widths_fmu(dir: &Path) -> PathBuf {
    common::fixture_fmu("widths3", "x86_64-linux", dir)
}

fn run(fmu: &Path, starts: &[(&str, StartValue)]) -> Result<FmuRun, String> {
    run_fmu(&RunFmuOptions {
        fmu: fmu.to_path_buf(),
        stop_time: 20.0,
        step: 0.5,
        input: None,
        starts: starts.iter().map(|(n, v)| (n.to_string(), v.clone())).collect(),
        interrupt: None,
        log: LogTarget::Memory(Default::default()),
    })
    .map_err(|e| e.to_string())
}

fn column(run: &FmuRun, name: &str) -> Vec<f64> {
    let i = run.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {:?}", run.header));
    run.rows.iter().map(|r| r[i]).collect()
}

#[test]
fn every_fmi3_type_goes_in_and_comes_out_with_its_value() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = widths_fmu(dir.path());
    use StartValue::{Boolean, Float, Integer, String};
    let result = run(
        &fmu,
        &[
            ("f", Float(0.3)),
            ("i8", Integer(-100)),
            ("u16", Integer(60000)),
            ("i64", Integer(1 << 40)),
            ("mode", String("high".into())),
            ("b", Boolean(true)),
            ("s", String("hello".into())),
        ],
    )
    .unwrap();
    for (name, value) in
        [("i8_out", -100.0), ("u16_out", 60000.0), ("i64_out", (1u64 << 40) as f64), ("b_out", 1.0), ("mode_out", 3.0), ("len", 5.0)]
    {
        assert!(column(&result, name).iter().all(|&v| v == value), "{name}: {:?}", column(&result, name));
    }
    // y integrates the Float32 input: 0.3 as a Float32, over 0.5 s steps.
    let y = column(&result, "y");
    assert_eq!(y[2], 2.0 * 0.5 * f64::from(0.3f32));
    assert!(!result.header.iter().any(|h| h == "v"), "the array output is left out: {:?}", result.header);
    // The FMU asks to terminate at 9 s (fmi3DoStep's terminateSimulation, status OK).
    let reason = result.stopped.clone().expect("stopped at 9 s");
    assert!(reason.contains("asked to terminate at t = 9 s") && reason.contains("terminateSimulation"), "{reason}");
    assert_eq!(*column(&result, "time").last().unwrap(), 9.0);
}

#[test]
fn values_a_type_cannot_hold_and_variables_not_read_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = widths_fmu(dir.path());
    use StartValue::{Float, Integer, String};
    for (name, value, expected) in [
        ("i8", Integer(200), "200 is no Int8 value"),
        ("u16", Integer(-1), "-1 is no UInt16 value"),
        ("i8", Float(1.5), "1.5 is no Int8 value"),
        ("v", Float(1.0), "`v` is an array"),
        ("blob", String("00".into()), "`blob` is a Binary variable"),
        ("mode", Integer(4), "fmi3SetInt64"),
    ] {
        let Err(err) = run(&fmu, &[(name, value.clone())]) else { panic!("{name} = {value} was accepted") };
        assert!(err.contains(expected), "{name} = {value}: {err}");
    }
}

fn lap_system(fmus: &Path, seconds: f64) -> Vec<Vec<f64>> {
    let file = SystemFile::parse(LAP_SYSTEM_TOML).unwrap();
    let mut system = System::new(&file, fmus, 0.01, 0.0, LogTarget::Memory(Default::default())).unwrap();
    let recorded: Vec<String> = [
        "vehicle.distance",
        "vehicle.motor_torque",
        "controller.allowed_torque_positive",
        "motor.end_winding_temperature",
        "motor.rotor_temperature",
    ]
    .map(String::from)
    .to_vec();
    let run = system.run(seconds, &recorded, 1).unwrap();
    assert!(run.stopped.is_none(), "{:?}", run.stopped);
    run.rows
}

/// The lap system through FMI 3.0 FMUs, and with the motor as FMI 2.0 beside an FMI 3.0
/// controller and vehicle, equals it through the FMI 2.0 FMUs bit for bit.
#[test]
fn fmi3_and_mixed_systems_run_as_the_fmi2_system() {
    let dir = tempfile::tempdir().unwrap();
    let fmi2 = dir.path().join("fmi2");
    let fmi3 = dir.path().join("fmi3");
    let mixed = dir.path().join("mixed");
    let binary = fmu_export::package::locate_binary(&std::env::current_exe().unwrap()).unwrap();
    fmu_export::package::export_all_of(&binary, fmu_export::package::FmiVersion::V2, &fmi2).unwrap();
    fmu_export::package::export_all_of(&binary, fmu_export::package::FmiVersion::V3, &fmi3).unwrap();
    std::fs::create_dir_all(&mixed).unwrap();
    std::fs::copy(fmi2.join("MotorThermal.fmu"), mixed.join("MotorThermal.fmu")).unwrap();
    for model in ["DeratingController", "Vehicle"] {
        std::fs::copy(fmi3.join(format!("{model}.fmu")), mixed.join(format!("{model}.fmu"))).unwrap();
    }
    let reference = lap_system(&fmi2, 100.0);
    assert_eq!(reference.len(), 10_001);
    assert_eq!(lap_system(&fmi3, 100.0), reference);
    assert_eq!(lap_system(&mixed, 100.0), reference);
}
