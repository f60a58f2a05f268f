//! The importer against a hand-written FMU that holds it to the rules of FMI 2.0
//! (tests/fixtures/rules): allocateMemory/freeMemory required, Integer/Boolean/String
//! inputs, a stop time no multiple of the step, an FMU that asks to terminate at 9 s, and an
//! `<Annotations>` element inside a ScalarVariable.

#[path = "common/lag.rs"]
mod common;

use derating::master::StartValue;
use std::path::{Path, PathBuf};

use derating::importer::LogTarget;
use derating::master::{System, SystemFile};
use derating::run_fmu::{run_fmu, run_fmu_into, CsvRows, FmuRun, RunFmuOptions};

fn rules_fmu(dir: &Path) -> PathBuf {
    common::fixture_fmu("rules", "linux64", dir)
}

fn run(fmu: &Path, stop_time: f64, step: f64, input: Option<&Path>) -> FmuRun {
    run_fmu(&RunFmuOptions {
        fmu: fmu.to_path_buf(),
        stop_time,
        step,
        input: input.map(Path::to_path_buf),
        starts: Vec::new(),
        interrupt: None,
        log: LogTarget::Memory(Default::default()),
    })
    .unwrap()
}

fn column(run: &FmuRun, name: &str) -> Vec<f64> {
    let i = run.header.iter().position(|h| h == name).unwrap();
    run.rows.iter().map(|r| r[i]).collect()
}

#[test]
fn the_last_step_lands_on_a_stop_time_that_is_no_multiple_of_the_step() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = rules_fmu(dir.path());
    for (step, times) in [(0.3, vec![0.0, 0.3, 0.6, 0.9, 1.0]), (0.4, vec![0.0, 0.4, 0.8, 1.0]), (0.25, vec![0.0, 0.25, 0.5, 0.75, 1.0])] {
        let run = run(&fmu, 1.0, step, None);
        assert!(run.stopped.is_none(), "{:?}", run.stopped);
        let got = column(&run, "time");
        assert_eq!(got.len(), times.len(), "step {step}: {got:?}");
        for (g, t) in got.iter().zip(&times) {
            assert!((g - t).abs() < 1e-12, "step {step}: {got:?}");
        }
        assert_eq!(*got.last().unwrap(), 1.0, "the last point is the stop time itself");
    }
}

#[test]
fn discrete_inputs_are_held_reals_interpolated_strings_given() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = rules_fmu(dir.path());
    let input = dir.path().join("input.csv");
    std::fs::write(&input, "time,u,n,b,s\n0,1,1,0,ab\n1,3,5,1,abcd\n2,3,5,1,abcd\n").unwrap();
    let run = run(&fmu, 1.5, 0.1, Some(&input));
    let (t, n, b, len, x) = (column(&run, "time"), column(&run, "n_out"), column(&run, "b_out"), column(&run, "length"), column(&run, "x"));
    for k in 0..t.len() {
        let after = t[k] >= 1.0 - 1e-12;
        assert_eq!(n[k], if after { 5.0 } else { 1.0 }, "n at t = {}", t[k]);
        assert_eq!(b[k], if after { 1.0 } else { 0.0 }, "b at t = {}", t[k]);
        assert_eq!(len[k], if after { 4.0 } else { 2.0 }, "the string at t = {}", t[k]);
    }
    // x integrates u = 1 + 2 t (linear between the rows), held over each step: sum of 0.1 u(t_k)
    let at_one = t.iter().position(|&v| (v - 1.0).abs() < 1e-12).unwrap();
    assert!((x[at_one] - 1.9).abs() < 1e-12, "{}", x[at_one]);
}

#[test]
fn an_fmu_that_asks_to_terminate_ends_the_run_with_its_rows() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = rules_fmu(dir.path());
    let out = dir.path().join("out.csv");
    let options = RunFmuOptions {
        fmu: fmu.clone(),
        stop_time: 20.0,
        step: 1.0,
        input: None,
        log: LogTarget::Memory(Default::default()),
        starts: Vec::new(),
        interrupt: None,
    };
    let result = run_fmu(&options).unwrap();
    let mut csv = CsvRows::new(std::fs::File::create(&out).unwrap());
    assert_eq!(run_fmu_into(&options, &mut csv).unwrap(), result.stopped);
    csv.flush().unwrap();
    drop(csv);
    let reason = result.stopped.clone().expect("stopped at 9 s");
    assert!(reason.contains("asked to terminate at t = 9 s") && reason.contains("fmi2Terminated"), "{reason}");
    assert_eq!(*column(&result, "time").last().unwrap(), 9.0);
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 1 + 10, "header and t = 0..9");

    // As fmpy records the Reference FMU Stair at 0.2 s steps: the step from 8.8 s reaches
    // 9 s, then the FMU asks to terminate; the rows end at its last successful time, with
    // its values there (x = 2 t).
    let stair = RunFmuOptions {
        fmu: fmu.clone(),
        stop_time: 20.0,
        step: 0.4,
        input: None,
        log: LogTarget::Memory(Default::default()),
        starts: vec![("u".into(), StartValue::Float(2.0))],
        interrupt: None,
    };
    let result = run_fmu(&stair).unwrap();
    assert!(result.stopped.as_deref().is_some_and(|r| r.contains("asked to terminate at t = 9 s")), "{:?}", result.stopped);
    let times = column(&result, "time");
    assert_eq!(&times[times.len() - 2..], &[8.8, 9.0]);
    assert!((column(&result, "x").last().unwrap() - 18.0).abs() < 1e-12);

    // the master too: run-system keeps its rows and says why it stopped
    std::fs::copy(&fmu, dir.path().join("r.fmu")).unwrap();
    let file = SystemFile::parse("[[components]]\nname = \"r\"\nfmu = \"r.fmu\"\nstart = { u = 2.0 }\n").unwrap();
    let mut system = System::new(&file, dir.path(), 0.5, 0.0, LogTarget::Memory(Default::default())).unwrap();
    let run = system.run(20.0, &["r.x".to_string()], 1).unwrap();
    assert!(run.stopped.as_deref().is_some_and(|r| r.contains("asked to terminate at t = 9 s")), "{:?}", run.stopped);
    // The master's rows end at the last point every component completed (8.5 s): after a
    // discarded step it reads nothing more.
    let last = run.rows.last().unwrap();
    assert_eq!(last[0], 8.5);
    assert!((last[1] - 17.0).abs() < 1e-12, "x = 2 t up to 8.5 s: {last:?}");
    system.terminate().unwrap();
}

#[test]
fn the_master_lands_on_the_stop_time_too() {
    let dir = tempfile::tempdir().unwrap();
    rules_fmu(dir.path());
    let file = SystemFile::parse("[[components]]\nname = \"r\"\nfmu = \"rules.fmu\"\nstart = { u = 1.0 }\n").unwrap();
    let mut system = System::new(&file, dir.path(), 0.4, 0.0, LogTarget::Memory(Default::default())).unwrap();
    let run = system.run(1.0, &["r.x".to_string()], 1).unwrap();
    let times: Vec<f64> = run.rows.iter().map(|r| r[0]).collect();
    assert_eq!(times.len(), 4, "{times:?}");
    assert_eq!(times[3], 1.0);
    assert!((run.rows[3][1] - 1.0).abs() < 1e-12);
}

#[test]
fn after_fmi2_fatal_nothing_is_called_not_even_free_instance() {
    let dir = tempfile::tempdir().unwrap();
    rules_fmu(dir.path());
    let run = |u: &str| {
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let file = SystemFile::parse(&format!("[[components]]\nname = \"r\"\nfmu = \"rules.fmu\"\nstart = {{ u = {u} }}\n")).unwrap();
        let mut system = System::new(&file, dir.path(), 0.5, 0.0, LogTarget::Memory(lines.clone())).unwrap();
        let result = system.run(2.0, &["r.x".to_string()], 1);
        drop(system);
        let lines = lines.lock().unwrap().clone();
        (result, lines)
    };
    let (fine, lines) = run("1.0");
    assert!(fine.is_ok());
    assert!(lines.iter().any(|l| l.contains("fmi2FreeInstance of r")), "{lines:?}");
    let (fatal, lines) = run("nan");
    let error = fatal.expect_err("fmi2Fatal is an error").to_string();
    assert!(error.contains("fmi2Fatal"), "{error}");
    assert!(lines.iter().any(|l| l.contains("u is NaN")), "{lines:?}");
    assert!(!lines.iter().any(|l| l.contains("fmi2FreeInstance")), "freed after fmi2Fatal: {lines:?}");
}

/// Integer and Boolean signals travel between FMUs as they are (fmi2GetInteger ->
/// fmi2SetInteger, fmi2GetBoolean -> fmi2SetBoolean), resolved at the same point through the
/// declared feedthrough; a connection between types is refused.
#[test]
fn integer_and_boolean_connections_pass_their_values() {
    let dir = tempfile::tempdir().unwrap();
    rules_fmu(dir.path());
    let system_text = |extra: &str| {
        format!(
            "[[components]]\nname = \"a\"\nfmu = \"rules.fmu\"\nstart = {{ n = 7, b = true, u = 1.0 }}\n\
             [[components]]\nname = \"b\"\nfmu = \"rules.fmu\"\nstart = {{ u = 1.0 }}\n\
             [[connections]]\nfrom = \"a.n_out\"\nto = \"b.n\"\n[[connections]]\nfrom = \"a.b_out\"\nto = \"b.b\"\n{extra}"
        )
    };
    let file = SystemFile::parse(&system_text("")).unwrap();
    let mut system = System::new(&file, dir.path(), 0.5, 0.0, LogTarget::Memory(Default::default())).unwrap();
    let plan = system.describe_plan();
    assert!(plan.contains(&"set-integer b n<-a.n_out".to_string()) && plan.contains(&"set-boolean b b<-a.b_out".to_string()), "{plan:?}");
    let run = system.run(2.0, &["b.n_out".to_string(), "b.b_out".to_string()], 1).unwrap();
    for row in &run.rows {
        assert_eq!((row[1], row[2]), (7.0, 1.0), "the same point sees a's values: {row:?}");
    }
    let mixed = SystemFile::parse(&system_text("[[connections]]\nfrom = \"a.x\"\nto = \"b.n\"\n")).unwrap();
    let error = System::new(&mixed, dir.path(), 0.5, 0.0, LogTarget::Memory(Default::default())).err().unwrap().to_string();
    assert!(error.contains("a.x -> b.n") && error.contains("two Real, two Integer"), "{error}");
}
