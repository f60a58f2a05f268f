//! The command line as a user meets it.

use std::process::Command;

fn derating() -> Command {
    Command::new(env!("CARGO_BIN_EXE_derating"))
}

#[test]
fn simulate_json_has_the_documented_fields() {
    let out = std::env::temp_dir().join(format!("derating-cli-{}", std::process::id()));
    let output = derating().args(["simulate", "--json", "--laps", "1", "--no-plots", "--out"]).arg(&out).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let summaries: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    for s in summaries.as_array().unwrap() {
        for key in [
            "lap_times_s",
            "total_time_s",
            "fluctuation_motor",
            "fluctuation_generator",
            "energy_kwh_per_100km",
            "max_temp_c",
            "derating_active_since_s",
        ] {
            assert!(s.get(key).is_some(), "missing {key}");
        }
        for node in ["end_winding", "stator", "rotor"] {
            assert!(s["max_temp_c"][node].is_number());
        }
    }
    assert!(out.join("basic.csv").exists() && out.join("plp.csv").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_files_and_arguments_exit_with_2_and_one_line() {
    let dir = std::env::temp_dir().join(format!("derating-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let params = dir.join("bad.toml");
    std::fs::write(&params, "[vehicle]\nmass = \"heavy\"\n").unwrap();
    let output = derating().args(["simulate", "--params"]).arg(&params).output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("bad.toml") && stderr.contains("line 2"), "{stderr}");
    let track = dir.join("bad.json");
    std::fs::write(&track, "{\"name\": \"x\", \"segments\": [{\"L\": -1, \"k0\": 0, \"k1\": 0}]}").unwrap();
    let output = derating().args(["simulate", "--track"]).arg(&track).output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("segment 0"));
    let output = derating().args(["simulate", "--strategy", "fastest"]).output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn steady_state_json_balances_heat() {
    let output = derating().args(["steady-state", "--speed", "6000", "--torque", "150", "--json"]).output().unwrap();
    assert!(output.status.success());
    let v: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    // At the steady state every watt of loss leaves through the two paths to the coolant
    // (end windings and stator, paper Fig. 3): the sum of the flows equals the losses.
    let thermal = fmu_core::Params::default().thermal;
    let (t, coolant) = (&v["temperature_c"], v["coolant_c"].as_f64().unwrap());
    let to_coolant = (t["end_winding"].as_f64().unwrap() - coolant) / thermal.r12 + (t["stator"].as_f64().unwrap() - coolant) / thermal.r13;
    let losses: f64 = ["end_winding", "stator", "rotor"].iter().map(|node| v["loss_w"][node].as_f64().unwrap()).sum();
    assert!(losses > 1000.0, "{losses} W at 150 N*m and 6000 rpm");
    assert!((to_coolant - losses).abs() <= 1e-6 * losses, "{to_coolant} W to the coolant, {losses} W of losses");
    assert!(t["rotor"].as_f64().unwrap() > t["stator"].as_f64().unwrap(), "the rotor's heat leaves through the stator");
}

#[test]
fn optimize_gives_a_feasible_non_dominated_front_deterministically() {
    let out = std::env::temp_dir().join(format!("derating-opt-{}", std::process::id()));
    let run = || {
        let output = derating()
            .args(["optimize", "--json", "--population", "8", "--generations", "2", "--laps", "3", "--seed", "5", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let v: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        v["front"].clone()
    };
    let front = run();
    let points = front.as_array().unwrap();
    assert!(!points.is_empty());
    for p in points {
        assert!(p["energy_kwh_per_100km"].as_f64().unwrap() <= 85.0);
        assert!(p["window_short_s"].as_f64().unwrap() <= p["window_long_s"].as_f64().unwrap());
    }
    for a in points {
        for b in points {
            let (ta, fa, tb, fb) = (
                a["total_time_s"].as_f64().unwrap(),
                a["fluctuation_motor"].as_f64().unwrap(),
                b["total_time_s"].as_f64().unwrap(),
                b["fluctuation_motor"].as_f64().unwrap(),
            );
            assert!(!(ta <= tb && fa <= fb && (ta < tb || fa < fb)), "a front point dominates another");
        }
    }
    assert_eq!(run(), front, "same seed, same front");
    assert!(out.join("pareto.csv").exists() && out.join("pareto.png").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn optimize_across_circuits_keeps_every_circuit_feasible() {
    let out = std::env::temp_dir().join(format!("derating-opt-tracks-{}", std::process::id()));
    let tracks = format!("handling,{}", concat!(env!("CARGO_MANIFEST_DIR"), "/assets/test-track.json"));
    let output = derating()
        .args(["optimize", "--json", "--population", "6", "--generations", "1", "--laps", "2", "--seed", "3", "--tracks", &tracks, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let v: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let points = v["front"].as_array().unwrap();
    assert!(!points.is_empty());
    for p in points {
        assert!(p["energy_kwh_per_100km"].as_f64().unwrap() <= 85.0, "{p}");
        assert!(p["max_end_winding_c"].as_f64().unwrap() <= 180.0, "{p}");
        // two circuits of two laps: the total is the sum of both circuits' times
        assert!(p["total_time_s"].as_f64().unwrap() > 2.0 * 2.0 * p["mean_lap_s"].as_f64().unwrap() * 0.9, "{p}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

/// Values that size work or memory, and values no motor has, end at once with one line that
/// names the field (exit 2 for a parameter), never a hang, an abort or nonsense.
#[test]
fn values_that_would_hang_abort_or_mislead_are_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str); 6] = [
        ("[plp]\ncritical_c = nan\n", "lut", "plp.critical_c"),
        ("[plp]\ntable_speed_step_rpm = 1e-4\n", "lut", "plp.table_speed_step_rpm"),
        ("[profile]\ngrid_m = 1e-6\n", "simulate", "profile.grid_m"),
        ("[vehicle]\ngravity = nan\n", "simulate", "vehicle.gravity"),
        ("[vehicle]\ncd_a = -5\n", "simulate", "vehicle.cd_a"),
        ("[motor]\nmagnet_loss = -1e9\n", "lut", "motor.magnet_loss"),
    ];
    for (i, (text, command, field)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("p{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let mut args = vec![*command, "--params", path.to_str().unwrap()];
        if *command == "simulate" {
            args.extend(["--in-process", "--no-plots", "--out", dir.path().to_str().unwrap()]);
        }
        let output = derating().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{text}: {stderr}");
        assert!(stderr.contains(field) && stderr.lines().count() == 1, "{text}: {stderr}");
    }
    for args in [["simulate", "--laps", "1000000"], ["simulate", "--dt", "1e-9"]] {
        let output = derating().args(args).args(["--in-process", "--out", dir.path().to_str().unwrap()]).output().unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}");
    }
}

/// Results are replaced as a whole: a later run with fewer strategies leaves no stale files,
/// a folder holding other files is refused, and a run killed at any moment leaves the old
/// results or the new ones, whole.
#[test]
fn results_are_replaced_whole_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    let simulate = |strategy: &str, laps: &str| {
        derating().args(["simulate", "--in-process", "--strategy", strategy, "--laps", laps, "--out"]).arg(&out).output().unwrap()
    };
    assert!(simulate("both", "1").status.success());
    assert!(out.join("plp.csv").exists() && out.join("basic.csv").exists());
    // another command's folder inside survives the replacement
    std::fs::create_dir_all(out.join("study")).unwrap();
    std::fs::write(out.join("study/study.csv"), "x").unwrap();
    assert!(simulate("basic", "1").status.success());
    assert!(!out.join("plp.csv").exists(), "a basic run keeps no plp.csv of an earlier run");
    let summary = |path: &std::path::Path| -> Vec<String> {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path.join("summary.json")).unwrap()).unwrap();
        v.as_array().unwrap().iter().map(|s| s["strategy"].as_str().unwrap().to_string()).collect()
    };
    assert_eq!(summary(&out), ["basic"]);
    assert_eq!(std::fs::read_to_string(out.join("study/study.csv")).unwrap(), "x");

    let foreign = dir.path().join("mine");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "keep me").unwrap();
    let refused = derating().args(["simulate", "--in-process", "--laps", "1", "--out"]).arg(&foreign).output().unwrap();
    assert!(!refused.status.success() && String::from_utf8_lossy(&refused.stderr).contains("notes.txt"));
    assert_eq!(std::fs::read_to_string(foreign.join("notes.txt")).unwrap(), "keep me");

    // killed part way, again and again: the folder is the basic run's or a whole new both run
    for wait_ms in [5, 40, 120, 250, 400] {
        let mut child =
            derating().args(["simulate", "--in-process", "--strategy", "both", "--laps", "2", "--out"]).arg(&out).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(wait_ms));
        let _ = child.kill();
        let _ = child.wait();
        let strategies = summary(&out);
        for s in &strategies {
            assert!(out.join(format!("{s}.csv")).exists(), "after {wait_ms} ms: {s}.csv is missing");
        }
        let files: Vec<String> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        let csvs = files.iter().filter(|f| f.ends_with(".csv")).count();
        assert_eq!(csvs, strategies.len(), "after {wait_ms} ms: {files:?} against {strategies:?}");
        // each run ends in a clean state: the basic run again
        assert!(simulate("basic", "1").status.success());
    }
    // (A killed run may leave its hidden staging folder beside the results: no handler runs
    // on SIGKILL. The results folder itself is never broken.)
}

/// The lap system and MotorThermal, exported into `dir`, for the runners' argument checks.
fn exported_system_and_fmu(dir: &std::path::Path) -> [(&'static str, std::path::PathBuf); 2] {
    let fmus = dir.join("fmus");
    assert!(derating().args(["export", "--out"]).arg(&fmus).output().unwrap().status.success());
    [("run-system", fmus.join("LapSystem.ssp")), ("run-fmu", fmus.join("MotorThermal.fmu"))]
}

/// Runs `command` on `file` to `stop` in steps of `step`, asserts that it is refused (exit 2,
/// no rows) and returns what it said.
fn refused_run(command: &str, file: &std::path::Path, stop: &str, step: &str) -> String {
    let output = derating().arg(command).arg(file).arg(format!("--stop-time={stop}")).arg(format!("--step={step}")).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(2), "{command} {stop} {step}: {stderr}");
    assert!(output.stdout.is_empty(), "{command} {stop} {step}: no rows");
    stderr
}

/// Runs of more steps than a run may take are refused with exit 2 and a readable count, at
/// any size: 1e20 steps once saturated the step count and wrapped to a run of one row.
#[test]
fn runs_beyond_the_step_limit_are_refused_at_any_size() {
    let dir = tempfile::tempdir().unwrap();
    let runners = exported_system_and_fmu(dir.path());
    for (stop, step) in [("1e20", "1"), ("1e300", "0.1"), ("1", "5e-324"), ("1.9e19", "1"), ("1", "1e-320")] {
        for (command, file) in &runners {
            let stderr = refused_run(command, file, stop, step);
            assert!(stderr.contains("more than 100000000") && stderr.len() < 300, "{command} {stop} {step}: {stderr}");
        }
    }
}

/// A step or stop time that is not a finite number in range is refused with exit 2 and a
/// message that says what it must be, before anything is loaded or run.
#[test]
fn steps_and_stop_times_out_of_range_are_refused_saying_what_they_must_be() {
    let dir = tempfile::tempdir().unwrap();
    let runners = exported_system_and_fmu(dir.path());
    let cases = [
        ("inf", "0.1", "stop time (inf s) must be finite"),
        ("NaN", "0.1", "stop time (NaN s) must be finite"),
        ("-1", "0.1", "stop time (-1 s) must be finite and not "),
        ("10", "0", "step (0 s) must be finite and positive"),
        ("10", "inf", "step (inf s) must be finite and positive"),
        ("10", "-0.1", "step (-0.1 s) must be finite and positive"),
    ];
    for (stop, step, expected) in cases {
        for (command, file) in &runners {
            let stderr = refused_run(command, file, stop, step);
            assert!(stderr.contains(expected) && stderr.lines().count() == 1, "{command} {stop} {step}: {stderr}");
        }
    }
}

/// Files the user names are regular files of bounded size: `/dev/zero` as parameters or
/// track is refused at once, exit 2 (it once read until the memory ran out).
#[test]
fn devices_as_parameter_or_track_files_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    for args in [vec!["lut", "--params", "/dev/zero"], vec!["simulate", "--track", "/dev/zero", "--in-process", "--no-plots", "--out", out]]
    {
        let output = derating().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("not a regular file"), "{args:?}: {stderr}");
    }
}

/// A run whose series would not fit the memory is refused before it starts, with the figure
/// (1000 laps at 0.1 ms, both within their ranges, once aborted allocating 160 GB).
#[test]
fn a_series_too_large_for_memory_is_refused_with_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["simulate", "--laps", "1000", "--dt", "0.0001", "--in-process", "--no-plots", "--out", dir.path().to_str().unwrap()];
    let output = derating().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("rows, more than 2e7"), "{stderr}");
}

/// Plant factors that take R12 or C2 out of their ranges are refused naming them (issue 20:
/// 1e-300 printed an energy of NaN).
#[test]
fn plant_factors_beyond_the_parameter_ranges_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for command in ["study", "simulate"] {
        for factor in ["--r12-factor", "--c2-factor"] {
            let output =
                derating().args([command, "--laps", "1", factor, "1e-300", "--out", dir.path().to_str().unwrap()]).output().unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(output.status.code(), Some(2), "{command} {factor}: {stderr}");
            assert!(
                stderr.contains("aged plant") && stderr.contains(if factor == "--r12-factor" { "thermal.r12" } else { "thermal.c2" }),
                "{command}: {stderr}"
            );
        }
    }
}

/// The study names its least calm pair with the `derating simulate` command that runs it
/// again, and that command gives the study's figures.
#[test]
fn the_study_names_a_command_that_runs_its_least_calm_pair_again() {
    let dir = tempfile::tempdir().unwrap();
    let study_out = dir.path().join("study");
    // The handling circuit as a file in a folder with a space and a quote in its name: the
    // printed command must carry the path as one argument.
    let folder = dir.path().join("driver's circuits");
    std::fs::create_dir(&folder).unwrap();
    let track = folder.join("handling circuit.json");
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/handling-circuit.json"), &track).unwrap();
    let output = derating()
        .args(["study", "--tracks"])
        .arg(&track)
        .args(["--laps", "2", "--coolant", "90", "--r12-factor", "1.5,2", "--c2-factor", "0.7", "--out"])
        .arg(&study_out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let line = stdout
        .lines()
        .find(|l| l.starts_with("least calm pair where basic derates: handling-circuit"))
        .unwrap_or_else(|| panic!("{stdout}"));
    let command = line.split("again with its series: derating ").nth(1).unwrap();
    let again = derating()
        .args(shlex::split(command).unwrap_or_else(|| panic!("not a shell command: {command}")))
        .args(["--in-process", "--strategy", "plp", "--json", "--no-plots", "--out"])
        .arg(dir.path().join("again"))
        .output()
        .unwrap();
    assert!(again.status.success(), "{command}: {}", String::from_utf8_lossy(&again.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    let csv = std::fs::read_to_string(study_out.join("study.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let fluctuations: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[column("strategy")] == "plp")
        .map(|f| f[column("fluctuation_motor")].parse().unwrap())
        .collect();
    let again_fluctuation = summary[0]["fluctuation_motor"].as_f64().unwrap();
    assert!(fluctuations.contains(&again_fluctuation), "{again_fluctuation} not among {fluctuations:?}");
}

/// `simulate` with a case's coolant, sensor and plant factors runs one `study` case again:
/// the same figures to the last digit, with the series written.
#[test]
fn simulate_runs_a_study_case_again() {
    let dir = tempfile::tempdir().unwrap();
    let case = ["--laps", "2", "--coolant", "90", "--sensor-noise", "1", "--sensor-lag", "4", "--r12-factor", "1.5", "--c2-factor", "0.7"];
    let json = |args: &[&str]| -> serde_json::Value {
        let output = derating().args(args).args(case).args(["--json", "--out"]).arg(dir.path().join(args[0])).output().unwrap();
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        serde_json::from_slice(&output.stdout).unwrap()
    };
    let rows = json(&["study", "--tracks", "handling", "--strategy", "plp"]);
    let summaries = json(&["simulate", "--in-process", "--strategy", "plp", "--no-plots"]);
    let (row, summary) = (&rows[0], &summaries[0]);
    let laps: Vec<f64> = summary["lap_times_s"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(laps.iter().sum::<f64>() / laps.len() as f64, row["mean_lap_s"].as_f64().unwrap());
    assert_eq!(summary["fluctuation_motor"], row["fluctuation_motor"]);
    assert_eq!(summary["max_temp_c"]["end_winding"], row["max_end_winding_c"]);
    assert!(dir.path().join("simulate").join("plp.csv").is_file());
}

/// In-range but extreme parameters that drive the nodes out of the model's range stop the
/// in-process run with an error naming it, as the MotorThermal FMU refuses such a step
/// (issue 20: 2e64 degC was reported, exit 0).
#[test]
fn an_in_process_run_that_leaves_the_models_range_stops_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("extreme.toml");
    std::fs::write(&params, "[motor]\nfield_weakening_current = 100000\ntorque_constant = 1e-4\n").unwrap();
    let out = dir.path().join("out");
    let args =
        ["simulate", "--in-process", "--no-plots", "--laps", "1", "--params", params.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let output = derating().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("left the model's range") && stderr.contains("end windings"), "{stderr}");
    assert!(!out.join("summary.json").exists(), "no results from a run that left the model");
}

/// A grid above the case limit is refused with its count and an estimate of its time, unless
/// `--max-cases` raises the limit.
#[test]
fn a_study_above_the_case_limit_is_refused_with_its_size() {
    let coolants: Vec<String> = (0..200).map(|i| format!("{}", 40.0 + 0.25 * f64::from(i))).collect();
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "study",
        "--laps",
        "1",
        "--coolant",
        &coolants.join(","),
        "--r12-factor",
        &coolants[..60].iter().map(|_| "1").collect::<Vec<_>>().join(","),
        "--out",
        dir.path().to_str().unwrap(),
    ];
    let output = derating().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("24000 cases (about") && stderr.contains("--max-cases 10000"), "{stderr}");
}

/// `export` writes the lap system of the FMI 3.0 FMUs too (`fmi3/LapSystem.ssp`): run-system
/// runs it to the same figures as the FMI 2.0 one.
#[test]
fn the_fmi3_lap_system_runs_as_the_fmi2_one() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = dir.path().join("fmus");
    assert!(derating().args(["export", "--out"]).arg(&fmus).output().unwrap().status.success());
    let run = |system: std::path::PathBuf| {
        let output = derating()
            .arg("run-system")
            .arg(&system)
            .args(["--stop-time", "60", "--step", "0.01", "--record", "vehicle.distance,motor.end_winding_temperature"])
            .output()
            .unwrap();
        assert!(output.status.success(), "{}: {}", system.display(), String::from_utf8_lossy(&output.stderr));
        let text = String::from_utf8(output.stdout).unwrap();
        let last = text.lines().last().unwrap().to_string();
        last.split(',').map(|v| v.parse::<f64>().unwrap()).collect::<Vec<_>>()
    };
    let (v2, v3) = (run(fmus.join("LapSystem.ssp")), run(fmus.join("fmi3").join("LapSystem.ssp")));
    assert_eq!(v2.len(), 3);
    assert!(v2[1] > 1000.0, "the car drove: {v2:?}");
    for (a, b) in v2.iter().zip(&v3) {
        assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "FMI 2.0 {v2:?} against FMI 3.0 {v3:?}");
    }
}
