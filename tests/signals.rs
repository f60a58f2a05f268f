//! What a user's Ctrl-C, SIGTERM or a full disk does to a run: it stops with exit code 130
//! (or 1), its temporary folders are gone, its streamed rows are kept, and a results folder
//! is the old one or a whole new one.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn derating(tmp: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_derating"));
    // Everything the run puts in the temporary directory lands here, where the test looks.
    command.env("TMPDIR", tmp).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    command
}

fn signal(child: &Child, signal: libc::c_int) {
    // SAFETY: kill(2) on the PID of a child this test spawned and has not reaped yet.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
}

/// Waits until `ready` holds (or fails after 60 s).
fn wait_for(what: &str, ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < Duration::from_secs(60), "never saw {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()
}

fn finish(child: Child) -> (Option<i32>, String) {
    let output = child.wait_with_output().unwrap();
    (output.status.code(), String::from_utf8_lossy(&output.stderr).into_owned())
}

#[test]
fn an_interrupted_run_system_keeps_its_rows_and_removes_its_unpacked_fmus() {
    let tmp = tempfile::tempdir().unwrap();
    let fmus = tempfile::tempdir().unwrap();
    let exported = Command::new(env!("CARGO_BIN_EXE_derating")).args(["export", "--out"]).arg(fmus.path()).output().unwrap();
    assert!(exported.status.success(), "{}", String::from_utf8_lossy(&exported.stderr));
    let csv = fmus.path().join("rows.csv");
    for sig in [libc::SIGINT, libc::SIGTERM] {
        let _ = std::fs::remove_file(&csv);
        let child = derating(tmp.path())
            .arg("run-system")
            .arg(fmus.path().join("LapSystem.ssp"))
            .args(["--stop-time", "100000", "--step", "0.01", "--out"])
            .arg(&csv)
            .spawn()
            .unwrap();
        // Streamed: rows are on disk long before the end.
        wait_for("streamed rows", || std::fs::metadata(&csv).is_ok_and(|m| m.len() > 100_000));
        assert!(!entries(tmp.path()).is_empty(), "the FMUs are unpacked in TMPDIR while it runs");
        signal(&child, sig);
        let (code, stderr) = finish(child);
        assert_eq!(code, Some(130), "signal {sig}: {stderr}");
        assert!(stderr.contains("interrupted at t = "), "{stderr}");
        assert_eq!(entries(tmp.path()), Vec::<String>::new(), "signal {sig}: temporary folders left");
        let text = std::fs::read_to_string(&csv).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("\"time\""));
        let columns = lines[0].split(',').count();
        assert!(lines.len() > 100, "signal {sig}: {} lines", lines.len());
        assert!(lines[1..].iter().all(|l| l.split(',').count() == columns), "signal {sig}: whole rows only");
    }
}

#[test]
fn an_interrupted_simulate_leaves_the_old_results_and_no_temporary_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let parent = tempfile::tempdir().unwrap();
    let out = parent.path().join("results");
    // The old results: one lap in-process.
    let first = derating(tmp.path()).args(["simulate", "--in-process", "--laps", "1", "--no-plots", "--out"]).arg(&out).output().unwrap();
    assert!(first.status.success());
    let old_summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    for (engine, sig) in [(None, libc::SIGINT), (Some("--in-process"), libc::SIGTERM)] {
        let mut command = derating(tmp.path());
        command.args(["simulate", "--laps", "200", "--no-plots", "--out"]).arg(&out);
        command.args(engine);
        let child = command.spawn().unwrap();
        // Running: the staging folder beside the results exists.
        wait_for("the run's staging folder", || entries(parent.path()).len() > 1);
        std::thread::sleep(Duration::from_millis(300));
        signal(&child, sig);
        let (code, stderr) = finish(child);
        assert_eq!(code, Some(130), "{engine:?}: {stderr}");
        assert_eq!(entries(tmp.path()), Vec::<String>::new(), "{engine:?}: exported or unpacked FMUs left");
        assert_eq!(entries(parent.path()), ["results"], "{engine:?}: a staging folder left");
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), old_summary, "{engine:?}: the old results");
    }
}

#[test]
fn a_full_disk_on_stdout_is_an_error_not_a_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else { return };
    let tmp = tempfile::tempdir().unwrap();
    for args in [&["params"][..], &["lut"], &["steady-state", "--speed", "3000", "--torque", "100"]] {
        let output = derating(tmp.path()).args(args).stdout(full.try_clone().unwrap()).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains("cannot write to stdout") && !stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn an_fmu_error_part_way_keeps_the_rows_before_it_and_says_when() {
    let tmp = tempfile::tempdir().unwrap();
    let fmus = tempfile::tempdir().unwrap();
    let exported = Command::new(env!("CARGO_BIN_EXE_derating")).args(["export", "--out"]).arg(fmus.path()).output().unwrap();
    assert!(exported.status.success());
    let input = tmp.path().join("in.csv");
    // From t = 2 s the torque is beyond the FMU's declared maximum: fmi2SetReal fails.
    std::fs::write(&input, "time,motor_torque,motor_speed\n0,100,300\n2,100,300\n2,1e12,300\n5,1e12,300\n").unwrap();
    let out = tmp.path().join("out.csv");
    let output = derating(tmp.path())
        .arg("run-fmu")
        .arg(fmus.path().join("MotorThermal.fmu"))
        .args(["--stop-time", "5", "--step", "0.5", "--input"])
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr.contains("error: stopped at t = 2 s:") && stderr.contains("maximum"), "{stderr}");
    let times: Vec<String> =
        std::fs::read_to_string(&out).unwrap().lines().skip(1).map(|l| l.split(',').next().unwrap().to_string()).collect();
    assert_eq!(times, ["0.0", "0.5", "1.0", "1.5"]);
    let left: Vec<String> = entries(tmp.path()).into_iter().filter(|e| e.starts_with("derating-")).collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_full_stderr_keeps_the_exit_code() {
    // An error to report where stderr cannot be written (eprintln! would panic, exit 101):
    // the message is lost, the exit code still says what happened.
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else { return };
    let status =
        Command::new(env!("CARGO_BIN_EXE_derating")).args(["lut", "--params", "/nonexistent/params.toml"]).stderr(full).status().unwrap();
    assert_eq!(status.code(), Some(2));
}

#[test]
fn what_a_killed_run_left_in_tmpdir_is_removed_by_the_next_run() {
    let tmp = tempfile::tempdir().unwrap();
    let fmus = tempfile::tempdir().unwrap();
    let exported = Command::new(env!("CARGO_BIN_EXE_derating")).args(["export", "--out"]).arg(fmus.path()).output().unwrap();
    assert!(exported.status.success());
    let mut child = derating(tmp.path())
        .arg("run-system")
        .arg(fmus.path().join("LapSystem.ssp"))
        .args(["--stop-time", "100000", "--step", "0.01", "--out"])
        .arg(fmus.path().join("rows.csv"))
        .spawn()
        .unwrap();
    wait_for("unpacked FMUs", || entries(tmp.path()).len() >= 4);
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    assert!(!entries(tmp.path()).is_empty(), "SIGKILL leaves the unpacked FMUs");
    assert!(derating(tmp.path()).arg("params").status().unwrap().success());
    assert_eq!(entries(tmp.path()), Vec::<String>::new(), "the next run removed them");
}

/// An interrupted study skips the cases it has not started and stops those under way (it once
/// ran every queued case first, 12 s after Ctrl-C, and a SIGTERM did not stop a 20-hour grid;
/// then it finished the cases under way): exit 130 well within the time its queue would take
/// (5 s here against about 12 s) or one of its cases (1000 laps, some 13 s).
#[test]
fn an_interrupted_study_stops_without_running_its_queue() {
    let tmp = tempfile::tempdir().unwrap();
    let coolants: Vec<String> = (0..400).map(|i| format!("{}", 40.0 + 0.1 * f64::from(i))).collect();
    let many_cases = ["--laps".to_string(), "10".into(), "--coolant".into(), coolants.join(",")];
    let long_cases = ["--laps".to_string(), "1000".into(), "--coolant".into(), "40,41".into()];
    for (sig, cases) in [(libc::SIGINT, &many_cases), (libc::SIGTERM, &many_cases), (libc::SIGINT, &long_cases)] {
        let out = tmp.path().join("study");
        let child = derating(tmp.path()).arg("study").args(cases).args(["--out", out.to_str().unwrap()]).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        signal(&child, sig);
        let sent = Instant::now();
        let (code, stderr) = finish(child);
        assert_eq!(code, Some(130), "{stderr}");
        assert!(sent.elapsed() < Duration::from_secs(5), "{:?} after the signal", sent.elapsed());
        assert!(!out.join("study.csv").exists(), "an interrupted study writes no results");
    }
}
