//! Every parameter of every exported FMU, at its declared bounds, between them and beyond
//! them, NaN and infinities included, each case in a process of its own (`derating run-fmu
//! --start name=value`) with a deadline, so that an abort or a hang is seen as one:
//!
//! - no case ends by a signal, panics, or outlives its deadline;
//! - a value outside the declared range, or no number, is refused (exit 1, a message);
//! - a run that succeeds gives finite outputs only.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use derating::importer::read_model_description;
use model_description::{Causality, ScalarVariable, VariableKind};

const DEADLINE: Duration = Duration::from_secs(60);

struct Case {
    fmu: PathBuf,
    name: String,
    value: String,
    /// Whether the value lies outside what the modelDescription declares.
    out_of_range: bool,
    /// The declared start value: it must run.
    must_run: bool,
}

fn real_values(min: Option<f64>, max: Option<f64>) -> Vec<(f64, bool)> {
    let (lo, hi) = (min.unwrap_or(f64::NEG_INFINITY), max.unwrap_or(f64::INFINITY));
    let inside = |v: f64| v >= lo && v <= hi;
    let mut values = vec![0.0, -1.0, 1.0, 5e-324, 1e300, -1e300, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    for bound in [lo, hi].into_iter().filter(|b| b.is_finite()) {
        let nudge = (bound.abs() * 1e-3).max(1e-9);
        values.extend([bound, bound - nudge, bound + nudge]);
    }
    if lo.is_finite() && hi.is_finite() {
        values.push(lo + (hi - lo) / 2.0);
    }
    values.into_iter().map(|v| (v, !inside(v))).collect()
}

fn integer_values(min: Option<i32>, max: Option<i32>) -> Vec<(f64, bool)> {
    let (lo, hi) = (f64::from(min.unwrap_or(i32::MIN)), f64::from(max.unwrap_or(i32::MAX)));
    let values = [lo, hi, lo - 1.0, hi + 1.0, 0.0, -1.0, f64::from(i32::MAX), f64::from(i32::MIN), 1e10, 0.5];
    values.into_iter().map(|v| (v, !(v >= lo && v <= hi && v.fract() == 0.0 && v.abs() <= f64::from(i32::MAX)))).collect()
}

/// TOML spellings `--start` reads: nan, inf and -inf as TOML writes them.
fn toml_number(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v:e}")
    }
}

fn cases_of(fmu: &Path, variable: &ScalarVariable, scratch: &Path) -> Vec<Case> {
    let case = |value: String, out_of_range: bool| Case {
        fmu: fmu.to_path_buf(),
        name: variable.name.clone(),
        value,
        out_of_range,
        must_run: false,
    };
    // The declared start value must run: an FMU that refused every value would pass the rest.
    let start = match &variable.kind {
        VariableKind::Real(r) => r.start.map(toml_number),
        VariableKind::Integer(i) => i.start.map(|v| toml_number(v.into())),
        VariableKind::Enumeration(e) => e.start.map(|v| toml_number(v.into())),
        VariableKind::Boolean(b) => b.start.map(|v| v.to_string()),
        VariableKind::String(s) => s.start.as_ref().map(|v| format!("{v:?}")),
    };
    let declared = start.map(|value| Case { must_run: true, ..case(value, false) });
    let mut cases: Vec<Case> = declared.into_iter().collect();
    cases.extend(match &variable.kind {
        VariableKind::Real(r) => real_values(r.min, r.max).into_iter().map(|(v, out)| case(toml_number(v), out)).collect::<Vec<_>>(),
        VariableKind::Integer(i) => integer_values(i.min, i.max).into_iter().map(|(v, out)| case(toml_number(v), out)).collect::<Vec<_>>(),
        VariableKind::Enumeration(_) => {
            // Items are 1..=n (as declared); the FMU's own bounds decide the rest.
            integer_values(None, None)
                .into_iter()
                .chain([(1.0, false), (2.0, false)])
                .map(|(v, _)| case(toml_number(v), false))
                .collect::<Vec<_>>()
        }
        VariableKind::Boolean(_) => ["true", "false", "2", "-1"].into_iter().map(|v| case(v.into(), false)).collect::<Vec<_>>(),
        VariableKind::String(_) => {
            let garbage = scratch.join("garbage.csv");
            std::fs::write(&garbage, b"x,y\n\xff\xfe,1e999\n\n,,,\n").unwrap();
            let huge = scratch.join("huge.csv");
            std::fs::write(&huge, "x,y,w_tr_right,w_tr_left\n0,0,5,5\n1e12,0,5,5\n0,1e12,5,5\n").unwrap();
            [
                String::new(),
                "/nonexistent/track.csv".into(),
                "../../../../../../etc/passwd".into(),
                "x".repeat(100_000),
                garbage.display().to_string(),
                huge.display().to_string(),
                scratch.display().to_string(),
            ]
            .into_iter()
            .map(|v| case(format!("{v:?}"), false))
            .collect::<Vec<_>>()
        }
    });
    cases
}

impl Case {
    fn label(&self) -> String {
        let model = self.fmu.file_stem().unwrap_or_default().to_string_lossy();
        format!("{model} {}={}", self.name, self.value.chars().take(40).collect::<String>())
    }
}

/// stderr goes to a file: a pipe nobody reads while the case runs could fill and block it.
fn spawn(case: &Case, out: &Path, stderr: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_derating"))
        .arg("run-fmu")
        .arg(&case.fmu)
        .args(["--stop-time", "1", "--step", "0.1", "--start"])
        .arg(format!("{}={}", case.name, case.value))
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(stderr).unwrap())
        .spawn()
        .unwrap()
}

/// What is wrong with a finished case, if anything.
fn judge(case: &Case, code: Option<i32>, stderr: &str, out: &Path) -> Option<String> {
    let what = case.label();
    let said_why = stderr.contains("error:");
    let stderr: String = stderr.chars().take(400).collect();
    match code {
        None => Some(format!("{what}: ended by a signal; {stderr}")),
        Some(_) if stderr.contains("panicked") => Some(format!("{what}: panicked; {stderr}")),
        Some(0) if case.out_of_range => Some(format!("{what}: a value outside the declared range was accepted")),
        Some(_) if case.must_run && code != Some(0) => Some(format!("{what}: its declared start value was refused; {stderr}")),
        Some(0) => {
            let text = std::fs::read_to_string(out).unwrap_or_default();
            let bad = text.lines().skip(1).flat_map(|l| l.split(',')).find(|v| !v.parse::<f64>().is_ok_and(f64::is_finite));
            bad.map(|v| format!("{what}: output `{v}` is not a finite number"))
        }
        // 1: the FMU refused it; 2: the importer refused it as given (a wrong type, say).
        Some(code @ (1 | 2)) if !said_why => Some(format!("{what}: exit {code} without a message")),
        Some(1 | 2) => None,
        Some(other) => Some(format!("{what}: exit code {other}; {stderr}")),
    }
}

#[test]
fn every_parameter_at_and_beyond_its_range_is_run_or_refused_never_crashes() {
    let scratch = tempfile::tempdir().unwrap();
    let fmus = scratch.path().join("fmus");
    let exported = Command::new(env!("CARGO_BIN_EXE_derating")).args(["export", "--out"]).arg(&fmus).output().unwrap();
    assert!(exported.status.success(), "{}", String::from_utf8_lossy(&exported.stderr));
    let mut cases = Vec::new();
    let mut parameters = 0;
    for model in ["MotorThermal", "DeratingController", "Vehicle"] {
        let fmu = fmus.join(format!("{model}.fmu"));
        let description = read_model_description(&fmu).unwrap();
        for variable in description.model_variables.variables.iter().filter(|v| v.causality() == Causality::Parameter) {
            parameters += 1;
            cases.extend(cases_of(&fmu, variable, scratch.path()));
        }
    }
    assert!(parameters >= 90, "{parameters} parameters");

    let parallel = std::thread::available_parallelism().map_or(2, |n| n.get()).max(2);
    let mut running: Vec<(usize, Child, Instant)> = Vec::new();
    let mut next = 0;
    let mut failures = Vec::new();
    let (mut refused, mut ran) = (0, 0);
    let out_of = |i: usize| scratch.path().join(format!("case-{}.csv", i % (4 * parallel)));
    let err_of = |i: usize| scratch.path().join(format!("case-{}.err", i % (4 * parallel)));
    while next < cases.len() || !running.is_empty() {
        while running.len() < parallel && next < cases.len() {
            let _ = std::fs::remove_file(out_of(next));
            running.push((next, spawn(&cases[next], &out_of(next), &err_of(next)), Instant::now()));
            next += 1;
        }
        let mut still = Vec::new();
        for (i, mut child, started) in running.drain(..) {
            match child.try_wait().unwrap() {
                Some(status) => {
                    let stderr = String::from_utf8_lossy(&std::fs::read(err_of(i)).unwrap_or_default()).into_owned();
                    match status.code() {
                        Some(0) => ran += 1,
                        Some(1 | 2) => refused += 1,
                        _ => {}
                    }
                    failures.extend(judge(&cases[i], status.code(), &stderr, &out_of(i)));
                }
                None if started.elapsed() > DEADLINE => {
                    let _ = child.kill();
                    let _ = child.wait();
                    failures.push(format!("{}: still running after {DEADLINE:?}", cases[i].label()));
                }
                None => still.push((i, child, started)),
            }
        }
        running = still;
        std::thread::sleep(Duration::from_millis(2));
    }
    eprintln!("{} cases over {parameters} parameters: {ran} ran, {refused} refused", cases.len());
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
    // Every case ended (ran or refused with a message), every parameter's start value among those that ran.
    assert_eq!(ran + refused, cases.len(), "{ran} ran and {refused} refused of {} cases", cases.len());
    assert!(ran >= parameters, "{ran} cases ran, fewer than the {parameters} declared start values");
}
