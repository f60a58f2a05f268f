//! The importer and master seen from outside: a hand-written C FMU compiled here, hostile
//! archives, the three algorithms, algebraic loops, and the lap study through the
//! project's FMUs against the in-process run. (Over 600 lines: one test per behaviour, on the
//! fixture helpers at the top they share.)

use derating::master::StartValue;
use std::path::Path;
use std::process::Command;

use derating::fmu_laps::{simulate_through_fmus, FmuRunOptions};
use derating::importer::{Fmu, ImportErrorKind, LogTarget};
use derating::master::{MasterError, System, SystemFile};
use derating::run_fmu::{run_fmu, run_fmu_into, CsvRows, RunFmuOptions};
use fmu_core::derating::Strategy;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use zip::write::SimpleFileOptions;

#[path = "common/lag.rs"]
mod lag;
use lag::{compile, lag_chain, lag_fmu, zip_fmu, FIXTURE};

fn memory_log() -> LogTarget {
    LogTarget::Memory(Default::default())
}

#[test]
fn run_fmu_simulates_a_foreign_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = lag_fmu(dir.path());
    let input = dir.path().join("in.csv");
    std::fs::write(&input, "time,u\n0,1\n1,1\n1,3\n3,3\n").unwrap();
    let options =
        RunFmuOptions { fmu, stop_time: 3.0, step: 0.1, input: Some(input), log: memory_log(), starts: Vec::new(), interrupt: None };
    let run = run_fmu(&options).unwrap();
    let (header, rows) = (run.header, run.rows);
    assert_eq!(header, ["time", "y", "z"]);
    assert_eq!(rows.len(), 31);
    // up to t = 1 the lag follows 1 - exp(-t/T) exactly at the communication points
    for row in &rows[..=10] {
        let expected = 1.0 - (-row[0] / 0.5f64).exp();
        assert!((row[1] - expected).abs() < 1e-12, "t={}: {} vs {expected}", row[0], row[1]);
    }
    assert_eq!(rows[5][2], 2.0, "feedthrough sees the input of its own point");
    assert_eq!(rows[20][2], 6.0);
    let mut csv = CsvRows::new(Vec::new());
    assert_eq!(run_fmu_into(&options, &mut csv).unwrap(), None);
    let text = String::from_utf8(csv.into_inner().unwrap()).unwrap();
    assert!(text.starts_with("\"time\",\"y\",\"z\"\n0.0,0.0,2.0\n"), "{text}");
    assert_eq!(text.lines().count(), 32);
}

fn two_lags(dir: &Path, algorithm: &str, loop_back: bool) -> SystemFile {
    lag_fmu(dir);
    let back = if loop_back { "[[connections]]\nfrom = \"b.z\"\nto = \"a.u\"\n" } else { "" };
    SystemFile::parse(&format!(
        "algorithm = \"{algorithm}\"\n[[components]]\nname = \"a\"\nfmu = \"lag.fmu\"\nstart = {{ u = 1.0 }}\n[[components]]\nname = \"b\"\nfmu = \"lag.fmu\"\n[[connections]]\nfrom = \"a.z\"\nto = \"b.u\"\n{back}"
    ))
    .unwrap()
}

#[test]
fn feedthrough_order_resolves_feedthrough_at_the_same_point_and_jacobi_does_not() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    // a.z -> b.u -> (feedthrough) b.z -> c.u, with a.u = 1 and gain 2
    let chain = |algorithm: &str| lag_chain(algorithm, &[("b.z", "c.u"), ("a.z", "b.u")]);
    let input_of_c = |algorithm: &str| {
        let mut system = System::new(&chain(algorithm), dir.path(), 0.1, 0.0, memory_log()).unwrap();
        let order: Vec<String> = system.evaluation_order().iter().map(|s| s.to_string()).collect();
        let c = system.component("c").unwrap();
        let u = c.fmu().variable("u").unwrap().clone();
        (c.get_number(&u).unwrap(), order)
    };
    let (feedthrough, order) = input_of_c("jacobi-feedthrough");
    assert_eq!(order, ["a.z", "b.z"], "ordered by feedthrough, not by declaration");
    assert_eq!(feedthrough, 4.0, "the whole chain is resolved at the same point");
    let (jacobi, _) = input_of_c("jacobi");
    assert_eq!(jacobi, 0.0, "Jacobi passes on the values read before any input was set");
}

/// Gauss-Seidel steps the FMUs one after another: b steps on a's output at t + h. With the
/// states chained (a.y -> b.u -> b.y, no feedthrough), one step of h from rest gives
/// b.y(h) = (1 - e^(-h/T)) a.y(h) under Gauss-Seidel and 0 under a Jacobi step.
#[test]
fn gauss_seidel_steps_each_fmu_on_its_predecessors_new_outputs() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    let (h, t): (f64, f64) = (0.1, 0.5);
    let decay = 1.0 - (-h / t).exp();
    for (algorithm, expected) in [("gauss-seidel", decay * decay), ("jacobi-feedthrough", 0.0), ("jacobi", 0.0)] {
        // listed against their dependency order: c is fed by b, b by a
        let file = lag_chain(algorithm, &[("b.y", "c.u"), ("a.y", "b.u")]);
        let mut system = System::new(&file, dir.path(), h, 0.0, memory_log()).unwrap();
        if algorithm == "gauss-seidel" {
            assert_eq!(system.step_order(), ["a", "b", "c"]);
        }
        let handles = system.watch(&["a.y", "b.y", "c.y"]).unwrap();
        system.step().unwrap();
        system.propagate().unwrap();
        let (a, b, c) = (system.value(handles[0]), system.value(handles[1]), system.value(handles[2]));
        assert!((a - decay).abs() < 1e-15, "{algorithm}: a.y = {a}");
        assert!((b - expected).abs() < 1e-15, "{algorithm}: b.y = {b}, expected {expected}");
        let c_expected = if algorithm == "gauss-seidel" { decay * decay * decay } else { 0.0 };
        assert!((c - c_expected).abs() < 1e-15, "{algorithm}: c.y = {c}");
    }
}

#[test]
fn watched_outputs_are_read_once_their_inputs_are_set() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    let file = lag_chain("jacobi-feedthrough", &[("a.z", "b.u"), ("b.z", "c.u")]);
    let mut system = System::new(&file, dir.path(), 0.1, 0.0, memory_log()).unwrap();
    // c.z = 2 c.u feeds through from c.u, which is set from b.z: it must be read after that set
    let handles = system.watch(&["c.z", "a.y", "b.z"]).unwrap();
    assert_eq!([system.value(handles[0]), system.value(handles[1]), system.value(handles[2])], [8.0, 0.0, 4.0]);
    let plan = system.describe_plan();
    let set_c = plan.iter().position(|l| l == "set c u<-b.z").unwrap();
    let get_c = plan.iter().position(|l| l == "get c z").unwrap();
    assert!(get_c > set_c, "{plan:?}");
    // a.y (a state) joins the read of the connected a.z; b.z is connected and watched: one read serves both
    assert!(plan.contains(&"get a z y".to_string()), "{plan:?}");
    assert_eq!(plan.iter().filter(|l| l.starts_with("get b")).count(), 1, "{plan:?}");
    // an input is read after the master sets it, a parameter after everything
    let later = system.watch(&["c.u", "c.gain"]).unwrap();
    assert_eq!([system.value(later[0]), system.value(later[1])], [4.0, 2.0]);
    let plan = system.describe_plan();
    assert!(
        plan.iter().position(|l| l.starts_with("get c") && l.contains(" u")).unwrap()
            > plan.iter().position(|l| l == "set c u<-b.z").unwrap(),
        "{plan:?}"
    );
    let error = system.watch(&["c.nothing"]).unwrap_err().to_string();
    assert!(error.contains("nothing"), "{error}");
    assert!(system.watch(&["nobody.z"]).is_err());
}

#[test]
fn an_algebraic_loop_is_reported_with_its_variables() {
    let dir = tempfile::tempdir().unwrap();
    let file = two_lags(dir.path(), "jacobi-feedthrough", true);
    match System::new(&file, dir.path(), 0.1, 0.0, memory_log()) {
        Err(MasterError::AlgebraicLoop(cycle)) => assert!(cycle.contains("a.z") && cycle.contains("b.z"), "{cycle}"),
        Err(other) => panic!("wrong error: {other}"),
        Ok(_) => panic!("the loop went unnoticed"),
    }
    // Jacobi breaks the loop with a one-step delay, so it runs
    let file = two_lags(dir.path(), "jacobi", true);
    assert!(System::new(&file, dir.path(), 0.1, 0.0, memory_log()).is_ok());
}

#[test]
fn hostile_and_malformed_archives_are_refused_and_write_nothing_outside() {
    let dir = tempfile::tempdir().unwrap();
    let md = std::fs::read(Path::new(FIXTURE).join("modelDescription.xml")).unwrap();
    let so = dir.path().join("lag.so");
    compile(&Path::new(FIXTURE).join("lag.c"), &so, &[]);
    let binary = std::fs::read(&so).unwrap();
    // The archive unpacks into a fresh folder in the temporary directory: `..` would land here.
    let escape_name = format!("derating-escape-{}.txt", std::process::id());
    let escape = std::env::temp_dir().join(&escape_name);
    let dotdot = format!("../{escape_name}");
    type Case<'a> = (&'a str, Vec<(&'a str, Vec<u8>)>, &'a str, ImportErrorKind);
    use ImportErrorKind::*;
    let cases: Vec<Case> = vec![
        ("dotdot", vec![("modelDescription.xml", md.clone()), (dotdot.as_str(), b"x".to_vec())], "outside", Archive),
        ("absolute", vec![("/tmp/derating-absolute-escape.txt", b"x".to_vec()), ("modelDescription.xml", md.clone())], "outside", Archive),
        ("no-description", vec![("binaries/linux64/lag.so", binary.clone())], "modelDescription.xml", Archive),
        ("bad-xml", vec![("modelDescription.xml", b"<fmiModelDescription fmiVersion=".to_vec())], "modelDescription", ModelDescription),
        (
            "fmi1",
            vec![(
                "modelDescription.xml",
                String::from_utf8(md.clone()).unwrap().replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\"").into_bytes(),
            )],
            "1.0",
            Unsupported,
        ),
        (
            "model-exchange-only",
            vec![(
                "modelDescription.xml",
                String::from_utf8(md.clone())
                    .unwrap()
                    .replace("<CoSimulation modelIdentifier=\"lag\" canHandleVariableCommunicationStepSize=\"true\"/>", "")
                    .into_bytes(),
            )],
            "Co-Simulation",
            Unsupported,
        ),
        ("no-binary", vec![("modelDescription.xml", md.clone())], "lag.so", Binary),
        (
            "not-a-library",
            vec![("modelDescription.xml", md.clone()), ("binaries/linux64/lag.so", b"\x7fELF garbage".to_vec())],
            "cannot load",
            Binary,
        ),
        (
            "traversing-identifier",
            vec![(
                "modelDescription.xml",
                String::from_utf8(md.clone()).unwrap().replace("modelIdentifier=\"lag\"", "modelIdentifier=\"../../lag\"").into_bytes(),
            )],
            "plain file name",
            ModelDescription,
        ),
    ];
    for (name, entries, expected, kind) in cases {
        let path = dir.path().join(format!("{name}.fmu"));
        let borrowed: Vec<(&str, &[u8])> = entries.iter().map(|(n, b)| (*n, b.as_slice())).collect();
        zip_fmu(&path, &borrowed);
        let error = Fmu::load(&path).err().unwrap_or_else(|| panic!("{name} was accepted"));
        // The kind tells a caller what went wrong; the message tells a person.
        assert_eq!(error.kind, kind, "{name}: {error}");
        let error = error.to_string();
        assert!(error.contains(&format!("{name}.fmu")) && error.contains(expected), "{name}: {error}");
    }
    assert!(!escape.exists());
    assert!(!Path::new("/tmp/derating-absolute-escape.txt").exists());
    // a symbolic link entry
    let path = dir.path().join("symlink.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    zip.add_symlink("modelDescription.xml", "/etc/passwd", SimpleFileOptions::default()).unwrap();
    zip.finish().unwrap();
    assert!(Fmu::load(&path).err().unwrap().to_string().contains("symbolic link"));
    // a library missing one of the 34 functions
    let partial = dir.path().join("partial.so");
    compile(&Path::new(FIXTURE).join("lag.c"), &partial, &["-DOMIT_CANCEL_STEP"]);
    let path = dir.path().join("partial.fmu");
    zip_fmu(&path, &[("modelDescription.xml", &md), ("binaries/linux64/lag.so", &std::fs::read(&partial).unwrap())]);
    let error = Fmu::load(&path).err().unwrap();
    assert_eq!(error.kind, Binary);
    assert!(error.to_string().contains("does not export fmi2CancelStep"));
    std::fs::write(dir.path().join("garbage.fmu"), b"PK\x03\x04 not really").unwrap();
    assert!(Fmu::load(&dir.path().join("garbage.fmu")).err().unwrap().to_string().contains("zip"));
}

fn exported_fmus() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let binary = fmu_export::package::locate_binary(&std::env::current_exe().unwrap()).unwrap();
    fmu_export::package::export_all(&binary, dir.path()).unwrap();
    dir
}

#[test]
fn the_lap_study_through_fmus_agrees_with_the_in_process_run() {
    let fmus = exported_fmus();
    let params = Params::default();
    let track = Track::default_circuit();
    for strategy in [Strategy::Basic, Strategy::Plp] {
        let mut options = RunOptions::new(strategy);
        options.record_every = 0;
        let direct = simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary;
        let fmu_options = FmuRunOptions { fmu_dir: fmus.path(), track_file: None, record_every: 0, log: memory_log(), plant_thermal: None };
        let coupled = simulate_through_fmus(&params, &track, strategy, &fmu_options, &mut fmu_core::sim::keep_going).unwrap().summary;
        let close = |a: f64, b: f64, what: &str| assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-12), "{strategy:?} {what}: {a} vs {b}");
        assert_eq!(coupled.lap_times_s.len(), direct.lap_times_s.len());
        for (a, b) in coupled.lap_times_s.iter().zip(&direct.lap_times_s) {
            close(*a, *b, "lap time");
        }
        close(coupled.total_time_s, direct.total_time_s, "total time");
        close(coupled.fluctuation_motor, direct.fluctuation_motor, "fluctuation motor");
        close(coupled.fluctuation_generator, direct.fluctuation_generator, "fluctuation generator");
        close(coupled.energy_kwh_per_100km, direct.energy_kwh_per_100km, "energy");
        close(coupled.max_temp_c.end_winding, direct.max_temp_c.end_winding, "max end winding");
        close(coupled.max_temp_c.stator, direct.max_temp_c.stator, "max stator");
        close(coupled.max_temp_c.rotor, direct.max_temp_c.rotor, "max rotor");
        close(coupled.derating_active_since_s.unwrap(), direct.derating_active_since_s.unwrap(), "derating start");
    }
}

/// An aged motor through the FMUs: MotorThermal gets the aged network, the controller keeps
/// its parameters, as in the in-process run with `plant_thermal` (to 1e-9); the plant really
/// is hotter than the controller's model.
#[test]
fn an_aged_plant_through_fmus_agrees_with_the_in_process_run() {
    let fmus = exported_fmus();
    let mut params = Params::default();
    params.sim.laps = 3;
    let track = Track::default_circuit();
    let plant = params.thermal.aged(2.0, 0.7);
    let mut options = RunOptions::new(Strategy::Plp);
    options.record_every = 0;
    let nominal = simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary;
    options.plant_thermal = Some(plant.clone());
    let direct = simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary;
    let fmu_options =
        FmuRunOptions { fmu_dir: fmus.path(), track_file: None, record_every: 0, log: memory_log(), plant_thermal: Some(&plant) };
    let coupled = simulate_through_fmus(&params, &track, Strategy::Plp, &fmu_options, &mut fmu_core::sim::keep_going).unwrap().summary;
    assert!(direct.completed && coupled.completed);
    let close = |a: f64, b: f64, what: &str| assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-12), "{what}: {a} vs {b}");
    close(coupled.total_time_s, direct.total_time_s, "total time");
    close(coupled.fluctuation_motor, direct.fluctuation_motor, "fluctuation motor");
    close(coupled.max_temp_c.end_winding, direct.max_temp_c.end_winding, "max end winding");
    close(coupled.max_temp_c.rotor, direct.max_temp_c.rotor, "max rotor");
    assert!(direct.max_temp_c.end_winding <= params.plp.critical_c + 0.05, "{}", direct.max_temp_c.end_winding);
    // The aged plant derates sooner than the motor the controller was made for.
    let (aged_start, nominal_start) = (direct.derating_active_since_s.unwrap(), nominal.derating_active_since_s.unwrap());
    assert!(aged_start < nominal_start - 10.0, "derating from {aged_start} s on the aged plant, {nominal_start} s on the nominal one");
}

/// The lap system's plan: feedthrough resolved at the same point in four reads and five
/// writes, each input set after its source's read and before the reads that depend on it.
#[test]
fn the_lap_plan_resolves_feedthrough_level_by_level() {
    let fmus = exported_fmus();
    let file = SystemFile::parse(derating::master::LAP_SYSTEM_TOML).unwrap();
    let system = System::new(&file, fmus.path(), 0.01, 0.0, memory_log()).unwrap();
    let plan = system.describe_plan();
    assert_eq!(plan.iter().filter(|l| l.starts_with("get ")).count(), 4, "{plan:?}");
    assert_eq!(plan.iter().filter(|l| l.starts_with("set ")).count(), 5, "{plan:?}");
    let position = |line: &str| plan.iter().position(|l| l == line).unwrap_or_else(|| panic!("{line} not in {plan:?}"));
    let torque_read = position("get vehicle motor_torque");
    assert!(torque_read < position("set motor motor_torque<-vehicle.motor_torque"));
    assert!(torque_read < position("set controller motor_torque<-vehicle.motor_torque"));
    let controller_inputs = "set controller motor_speed<-vehicle.motor_speed end_winding_temperature<-motor.end_winding_sensor_temperature";
    assert!(position(controller_inputs) < position("get controller allowed_torque_positive allowed_torque_negative"));
    let limits_in = "set vehicle allowed_torque_positive<-controller.allowed_torque_positive allowed_torque_negative<-controller.allowed_torque_negative";
    assert!(position("get controller allowed_torque_positive allowed_torque_negative") < position(limits_in));
    assert!(position(limits_in) < torque_read);
}

#[test]
fn parameters_reach_the_fmus() {
    let fmus = exported_fmus();
    let mut params = Params::default();
    params.sim.laps = 1;
    params.thermal.r12 = 0.12;
    params.sim.coolant_inlet_c = 50.0;
    let track = Track::default_circuit();
    let mut options = RunOptions::new(Strategy::Basic);
    options.record_every = 0;
    let direct = simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary;
    let fmu_options = FmuRunOptions { fmu_dir: fmus.path(), track_file: None, record_every: 0, log: memory_log(), plant_thermal: None };
    let coupled = simulate_through_fmus(&params, &track, Strategy::Basic, &fmu_options, &mut fmu_core::sim::keep_going).unwrap().summary;
    assert!((coupled.max_temp_c.end_winding - direct.max_temp_c.end_winding).abs() < 1e-9 * direct.max_temp_c.end_winding);
    assert!(direct.max_temp_c.end_winding != run_default_max(&track));
}

fn run_default_max(track: &Track) -> f64 {
    let mut params = Params::default();
    params.sim.laps = 1;
    let mut options = RunOptions::new(Strategy::Basic);
    options.record_every = 0;
    simulate(&params, track, &options, &mut fmu_core::sim::keep_going).summary.max_temp_c.end_winding
}

#[test]
fn run_system_records_the_chosen_variables_at_the_interval_via_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    let system = dir.path().join("system.toml");
    std::fs::write(&system, "[[components]]\nname = \"a\"\nfmu = \"lag.fmu\"\nstart = { u = 1.0, T = 0.25 }\n[[components]]\nname = \"b\"\nfmu = \"lag.fmu\"\n[[connections]]\nfrom = \"a.y\"\nto = \"b.u\"\n").unwrap();
    let out = dir.path().join("out.csv");
    let status = Command::new(env!("CARGO_BIN_EXE_derating"))
        .args(["run-system"])
        .arg(&system)
        .args(["--stop-time", "1", "--step", "0.01", "--interval", "10", "--record", "a.y,b.z", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "\"time\",\"a.y\",\"b.z\"");
    assert_eq!(lines.len(), 12, "t = 0, 0.1, ..., 1.0");
    let last: Vec<f64> = lines[11].split(',').map(|v| v.parse().unwrap()).collect();
    assert!((last[0] - 1.0).abs() < 1e-12);
    assert!((last[1] - (1.0 - (-1.0f64 / 0.25).exp())).abs() < 1e-12, "a.y at t = 1");
    assert!((last[2] - 2.0 * last[1]).abs() < 1e-12, "b.z = gain * b.u = 2 a.y at the same point");
}

#[test]
fn every_packaged_fmu_exports_all_34_functions() {
    let fmus = exported_fmus();
    assert_eq!(Fmu::function_names().len(), 34);
    for name in ["MotorThermal", "DeratingController", "Vehicle"] {
        // loading resolves every one of the 34 names with dlsym and fails on a missing one
        let fmu = Fmu::load(&fmus.path().join(format!("{name}.fmu"))).unwrap();
        assert_eq!(fmu.description.co_simulation.as_ref().unwrap().model_identifier, name);
    }
}

/// Each component's FMU is a library of its own, also an archive used twice (two
/// independent instances); an FMU that may be instantiated only once per process is refused
/// the second time.
#[test]
fn an_archive_twice_is_two_libraries_unless_the_fmu_allows_one_instance() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    let twice = "[[components]]\nname = \"a\"\nfmu = \"lag.fmu\"\nstart = { u = 1.0 }\n[[components]]\nname = \"b\"\nfmu = \"lag.fmu\"\nstart = { u = 3.0 }\n";
    let mut system = System::new(&SystemFile::parse(twice).unwrap(), dir.path(), 0.1, 0.0, memory_log()).unwrap();
    let rows = system.run(1.0, &["a.y".to_string(), "b.y".to_string()], 1).unwrap().rows;
    let last = rows.last().unwrap();
    assert!((last[2] / last[1] - 3.0).abs() < 1e-12, "independent instances: {last:?}");
    let xml = std::fs::read_to_string(Path::new(FIXTURE).join("modelDescription.xml"))
        .unwrap()
        .replace("<CoSimulation ", "<CoSimulation canBeInstantiatedOnlyOncePerProcess=\"true\" ");
    zip_fmu(
        &dir.path().join("once.fmu"),
        &[("modelDescription.xml", xml.as_bytes()), ("binaries/linux64/lag.so", &std::fs::read(dir.path().join("lag.so")).unwrap())],
    );
    let once = twice.replace("lag.fmu", "once.fmu");
    let error = System::new(&SystemFile::parse(&once).unwrap(), dir.path(), 0.1, 0.0, memory_log()).err().unwrap().to_string();
    assert!(error.contains("once per process"), "{error}");
    let alone = "[[components]]\nname = \"a\"\nfmu = \"once.fmu\"\n";
    assert!(System::new(&SystemFile::parse(alone).unwrap(), dir.path(), 0.1, 0.0, memory_log()).is_ok());
}

/// FMUs log printf-style (a format and its arguments): the importer formats them.
#[test]
fn an_fmus_formatted_log_message_arrives_formatted() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(&lag_fmu(dir.path())).unwrap();
    let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let mut instance = derating::importer::Instance::new(&fmu, "lag1", false, LogTarget::Memory(lines.clone())).unwrap();
    let error = instance.set_real(&[1], &[2.0]).unwrap_err().to_string();
    assert!(error.contains("fmi2SetReal") && error.contains("fmi2Error"), "{error}");
    let logged = lines.lock().unwrap().join("\n");
    assert!(
        logged.contains("[Lag:lag1] Error logStatusError: fmi2SetReal: value reference 1 is not settable (100% of the request refused)"),
        "{logged}"
    );
}

/// Two lap systems on the same FMU files in two threads (as `derating simulate` runs the
/// strategies) give what each gives alone: no state is shared between instances.
#[test]
fn lap_systems_in_parallel_threads_match_sequential_runs() {
    let fmus = exported_fmus();
    let mut params = Params::default();
    params.sim.laps = 3;
    let track = Track::default_circuit();
    let run = |strategy: Strategy| {
        let options = FmuRunOptions { fmu_dir: fmus.path(), track_file: None, record_every: 0, log: memory_log(), plant_thermal: None };
        simulate_through_fmus(&params, &track, strategy, &options, &mut fmu_core::sim::keep_going).unwrap().summary
    };
    let alone: Vec<_> = [Strategy::Basic, Strategy::Plp].into_iter().map(run).collect();
    let together: Vec<_> = std::thread::scope(|scope| {
        let threads: Vec<_> =
            [Strategy::Basic, Strategy::Plp, Strategy::Basic, Strategy::Plp].into_iter().map(|s| scope.spawn(move || run(s))).collect();
        threads.into_iter().map(|t| t.join().unwrap()).collect()
    });
    for (i, summary) in together.iter().enumerate() {
        let reference = &alone[i % 2];
        assert_eq!(summary.lap_times_s, reference.lap_times_s);
        assert_eq!(summary.fluctuation_motor, reference.fluctuation_motor);
        assert_eq!(summary.max_temp_c.end_winding, reference.max_temp_c.end_winding);
    }
}

/// Under Jacobi too, a watched feedthrough output is read after the input it depends on is
/// set at this point: it agrees with the input (z = gain u) at every communication point.
#[test]
fn jacobi_reads_watched_feedthrough_after_the_sets() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    let file = lag_chain("jacobi", &[("a.z", "b.u"), ("b.z", "c.u")]);
    let mut system = System::new(&file, dir.path(), 0.1, 0.0, memory_log()).unwrap();
    let rows = system.run(1.0, &["c.z".to_string(), "c.u".to_string()], 1).unwrap().rows;
    assert_eq!(rows.len(), 11);
    for row in &rows {
        assert_eq!(row[1], 2.0 * row[2], "{row:?}");
    }
    assert!(rows.last().unwrap()[2] > 0.0);
}

/// The lap system as SSP: run-system on the .ssp (and on its unpacked .ssd) gives what it
/// gives on the TOML system file, to 1e-12; the parameter set carries the strategy as its
/// Integer code (every SSP tool sets Integers), and an Enumeration by item name still works.
#[test]
fn the_lap_system_as_ssp_runs_as_the_toml_does() {
    let fmus = exported_fmus();
    let file = SystemFile::parse(derating::master::LAP_SYSTEM_TOML).unwrap();
    let ssp = fmus.path().join("LapSystem.ssp");
    derating::ssp::write_ssp("LapSystem", &file, fmus.path(), &ssp, 430.0, 0.01).unwrap();
    let ports: Vec<String> =
        ["vehicle.distance", "motor.end_winding_temperature", "controller.allowed_torque_positive", "motor.rotor_temperature"]
            .map(String::from)
            .to_vec();
    let run =
        |file: &SystemFile, base: &Path| System::new(file, base, 0.01, 0.0, memory_log()).unwrap().run(300.0, &ports, 100).unwrap().rows;
    let reference = run(&file, fmus.path());
    let opened = derating::ssp::open_system(&ssp).unwrap();
    assert_eq!(opened.file.components.len(), 3);
    assert_eq!(opened.file.connections.len(), file.connections.len());
    assert_eq!(opened.file.algorithm, file.algorithm);
    assert_eq!(opened.file.components[1].start.get("strategy_code"), Some(&StartValue::Integer(2)));
    let from_ssp = run(&opened.file, &opened.base);
    let unpacked = tempfile::tempdir().unwrap();
    derating::importer::unpack_archive(&ssp, unpacked.path()).unwrap();
    let ssd = derating::ssp::open_system(&unpacked.path().join("SystemStructure.ssd")).unwrap();
    let from_ssd = run(&ssd.file, &ssd.base);
    assert_eq!(reference.len(), from_ssp.len());
    for (rows, what) in [(&from_ssp, "ssp"), (&from_ssd, "ssd")] {
        for (a, b) in reference.iter().zip(rows) {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{what}: {a:?} against {b:?}");
            }
        }
    }
    // basic in the parameter set is basic in the run, by code or by the enumeration's name
    let mut by_code = file.clone();
    by_code.components[1].start.insert("strategy_code".into(), StartValue::Integer(1));
    let mut by_name = file.clone();
    by_name.components[1].start.remove("strategy_code");
    by_name.components[1].start.insert("strategy".into(), StartValue::String("basic".into()));
    let mut basic_runs = Vec::new();
    for basic in [by_code, by_name] {
        derating::ssp::write_ssp("LapSystem", &basic, fmus.path(), &ssp, 430.0, 0.01).unwrap();
        let opened = derating::ssp::open_system(&ssp).unwrap();
        basic_runs.push(run(&opened.file, &opened.base));
    }
    assert_ne!(basic_runs[0].last(), reference.last(), "basic derates otherwise than PLP");
    assert_eq!(basic_runs[0], basic_runs[1]);
}

/// An FMU that does not declare canHandleVariableCommunicationStepSize="true" takes steps of
/// one size only: a run whose last step would be shorter is refused before it starts (by
/// run-fmu and by the master), a whole number of steps runs; an FMU that needs its execution
/// tool is refused at load.
#[test]
fn fixed_step_fmus_get_fixed_steps_and_execution_tools_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    lag_fmu(dir.path());
    let md = std::fs::read_to_string(Path::new(FIXTURE).join("modelDescription.xml")).unwrap();
    let binary = std::fs::read(dir.path().join("lag.so")).unwrap();
    let fixed = dir.path().join("fixed.fmu");
    let xml = md.replace(" canHandleVariableCommunicationStepSize=\"true\"", "");
    assert_ne!(xml, md);
    zip_fmu(&fixed, &[("modelDescription.xml", xml.as_bytes()), ("binaries/linux64/lag.so", &binary)]);
    let options = |stop_time: f64| RunFmuOptions {
        fmu: fixed.clone(),
        stop_time,
        step: 0.1,
        input: None,
        starts: Vec::new(),
        log: memory_log(),
        interrupt: None,
    };
    let error = run_fmu(&options(1.05)).err().unwrap().to_string();
    assert!(error.contains("canHandleVariableCommunicationStepSize") && error.contains("k * 0.1 s"), "{error}");
    assert_eq!(run_fmu(&options(1.0)).unwrap().rows.len(), 11);
    let file = SystemFile::parse("[[components]]\nname = \"f\"\nfmu = \"fixed.fmu\"\n").unwrap();
    let mut system = System::new(&file, dir.path(), 0.1, 0.0, memory_log()).unwrap();
    let error = system.run(1.05, &["f.y".to_string()], 1).err().unwrap().to_string();
    assert!(error.contains("`f`") && error.contains("one size only"), "{error}");
    assert_eq!(system.run(1.0, &["f.y".to_string()], 1).unwrap().rows.len(), 11);

    let tool = dir.path().join("tool.fmu");
    let xml = md.replace("<CoSimulation ", "<CoSimulation needsExecutionTool=\"true\" ");
    zip_fmu(&tool, &[("modelDescription.xml", xml.as_bytes()), ("binaries/linux64/lag.so", &binary)]);
    let error = Fmu::load(&tool).err().unwrap().to_string();
    assert!(error.contains("needsExecutionTool"), "{error}");
}

/// Start values must be of their variable's type (issue 20): a Boolean for the strategy
/// enumeration, a number for a Boolean, text for a Real are refused naming both types, in
/// system files and SSP parameter sets alike; an SSP Boolean is true, false, 1 or 0 only.
#[test]
fn start_values_of_the_wrong_type_are_refused() {
    let fmus = exported_fmus();
    for (variable, value, kinds) in [
        ("strategy", StartValue::Boolean(true), "is an Enumeration, and its start value is of type boolean"),
        ("plp.guard.enabled", StartValue::Integer(1), "is a Boolean, and its start value is of type integer"),
        ("plp.critical", StartValue::String("hot".into()), "is a Real, and its start value is of type string"),
    ] {
        let mut file = SystemFile::parse(derating::master::LAP_SYSTEM_TOML).unwrap();
        file.components[1].start.insert(variable.into(), value);
        let error = System::new(&file, fmus.path(), 0.01, 0.0, memory_log()).err().expect("refused").to_string();
        assert!(error.contains(variable) && error.contains(kinds), "{error}");
    }
    let file = SystemFile::parse(derating::master::LAP_SYSTEM_TOML).unwrap();
    let ssp = fmus.path().join("Typed.ssp");
    derating::ssp::write_ssp("LapSystem", &file, fmus.path(), &ssp, 430.0, 0.01).unwrap();
    let unpacked = tempfile::tempdir().unwrap();
    derating::importer::unpack_archive(&ssp, unpacked.path()).unwrap();
    let ssv = unpacked.path().join("resources/controller.ssv");
    let text = std::fs::read_to_string(&ssv).unwrap().replace("<ssv:Integer value=\"2\"/>", "<ssv:Boolean value=\"yes\"/>");
    std::fs::write(&ssv, text).unwrap();
    let error = derating::ssp::open_system(&unpacked.path().join("SystemStructure.ssd")).err().expect("refused").to_string();
    assert!(error.contains("`yes` is not a Boolean"), "{error}");
}

/// A system file with no components, or two of one name, is refused (as an SSD is).
#[test]
fn systems_without_components_or_with_a_name_twice_are_refused() {
    let empty = SystemFile::parse("algorithm = \"jacobi\"\ncomponents = []\n").expect_err("refused").to_string();
    assert!(empty.contains("no components"), "{empty}");
    let twice = "[[components]]\nname = \"m\"\nfmu = \"MotorThermal.fmu\"\n[[components]]\nname = \"m\"\nfmu = \"Vehicle.fmu\"\n";
    let error = SystemFile::parse(twice).expect_err("refused").to_string();
    assert!(error.contains("two components are named `m`"), "{error}");
}

/// An SSD names files of its own archive or folder only (issue 20): an absolute path, a way
/// up through `..` or a link out is refused naming the reference, for FMUs and parameter
/// sets alike; nothing is read or loaded from there.
#[test]
fn ssd_references_outside_the_system_are_refused() {
    let fmus = exported_fmus();
    let file = SystemFile::parse(derating::master::LAP_SYSTEM_TOML).unwrap();
    let ssp = fmus.path().join("Refs.ssp");
    derating::ssp::write_ssp("LapSystem", &file, fmus.path(), &ssp, 430.0, 0.01).unwrap();
    let unpacked = tempfile::tempdir().unwrap();
    derating::importer::unpack_archive(&ssp, unpacked.path()).unwrap();
    let ssd_path = unpacked.path().join("SystemStructure.ssd");
    let original = std::fs::read_to_string(&ssd_path).unwrap();
    std::os::unix::fs::symlink("/etc", unpacked.path().join("resources/out")).unwrap();
    for (from, to) in [
        ("source=\"resources/Vehicle.fmu\"", "source=\"/tmp/Vehicle.fmu\""),
        ("source=\"resources/Vehicle.fmu\"", "source=\"../../../../tmp/Vehicle.fmu\""),
        ("source=\"resources/controller.ssv\"", "source=\"/etc/passwd\""),
        ("source=\"resources/controller.ssv\"", "source=\"resources/../../controller.ssv\""),
        ("source=\"resources/controller.ssv\"", "source=\"resources/out/passwd\""),
    ] {
        assert!(original.contains(from));
        std::fs::write(&ssd_path, original.replacen(from, to, 1)).unwrap();
        let error = derating::ssp::open_system(&ssd_path).err().expect("refused").to_string();
        let reference = to.trim_start_matches("source=\"").trim_end_matches('"');
        assert!(error.contains(&format!("the reference `{reference}`")), "{to}: {error}");
        assert_eq!(error.matches("system file:").count(), 1, "named once: {error}");
    }
}

/// One FMU file in several components is unpacked and loaded once (a small .ssp naming a
/// 2 GiB FMU in 300 components once wrote 6 GB); each component keeps an instance of its
/// own, and they run apart.
#[test]
fn one_fmu_file_in_many_components_is_unpacked_once() {
    let fmus = exported_fmus();
    let mut text = String::new();
    for i in 0..5 {
        text += &format!(
            "[[components]]\nname = \"m{i}\"\nfmu = \"MotorThermal.fmu\"\nstart = {{ motor_torque = {}.0, motor_speed = 600.0 }}\n",
            50 * i
        );
    }
    let file = SystemFile::parse(&text).unwrap();
    let mut system = System::new(&file, fmus.path(), 0.5, 0.0, memory_log()).unwrap();
    let first = std::sync::Arc::as_ptr(system.component("m0").unwrap().fmu());
    for i in 1..5 {
        assert!(std::ptr::eq(first, std::sync::Arc::as_ptr(system.component(&format!("m{i}")).unwrap().fmu())), "m{i}");
    }
    let ports: Vec<String> = (0..5).map(|i| format!("m{i}.end_winding_temperature")).collect();
    let rows = system.run(30.0, &ports, 60).unwrap().rows;
    let last = rows.last().unwrap();
    assert!(last[1..].windows(2).all(|w| w[0] < w[1]), "more torque, hotter windings, each instance its own: {last:?}");
}
