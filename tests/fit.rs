//! The thermal fit on the virtual test bench: fitted on the handling circuit, validated on
//! the test track, every value of the paper's Table 1 under its 5 K tolerance.

use derating::fit::{apply, bench_log, compromise, validate, FitProblem, Measurements};
use fmu_core::track::Track;
use fmu_core::Params;

fn measurements(track: &Track, seed: u64) -> Measurements {
    let mut m = Measurements::default();
    for row in bench_log(&Params::default(), track, seed) {
        m.push(&row);
    }
    m
}

#[test]
fn fit_on_one_circuit_validates_on_another_within_5_k() {
    let fit_data = measurements(&Track::default_circuit(), 1);
    let check_data = measurements(&Track::test_track(), 2);
    let motor = Params::default().motor;
    let problem = FitProblem { measurements: &fit_data, motor: motor.clone() };
    // the budget of `derating fit`'s defaults
    let outcome =
        nsga2::optimize(&problem, &nsga2::Settings { population: 60, generations: 80, seed: 1, ..Default::default() }, &mut |_| {
            std::ops::ControlFlow::Continue(())
        });
    let front: Vec<(Vec<f64>, [f64; 2])> =
        outcome.archive.iter().map(|i| (i.x.clone(), [i.evaluation.objectives[0], i.evaluation.objectives[1]])).collect();
    let (thermal, motor) = apply(&front[compromise(&front).unwrap()].0, &motor);
    let (v, _, _) = validate(&check_data, &thermal, &motor);
    println!("{v:?}");
    for value in
        [v.max_temp_deviation_end_winding_k, v.max_temp_deviation_rotor_k, v.mean_deviation_end_winding_k, v.mean_deviation_rotor_k]
    {
        assert!(value < 5.0, "{v:?}");
    }
    // the unfitted defaults are the model the bench differs from: the fit must do better
    let (unfitted, _, _) = validate(&check_data, &Params::default().thermal, &Params::default().motor);
    assert!(
        v.mean_deviation_end_winding_k + v.mean_deviation_rotor_k < unfitted.mean_deviation_end_winding_k + unfitted.mean_deviation_rotor_k,
        "{unfitted:?}"
    );
}

#[test]
fn measurement_files_with_bad_rows_are_refused_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.csv");
    std::fs::write(&path, "time_s,speed_rpm,torque_nm,coolant_c,end_winding_c,rotor_c\n0,0,0,65,65,65\n0.1,0,x,65,65,65\n").unwrap();
    let err = Measurements::read(&path).unwrap_err();
    assert!(err.contains("line 3"), "{err}");
}
