//! The estimator against the plant (`thermal::MotorThermal`) read through its sensor.
use super::*;
use crate::params::Params;
use crate::thermal::MotorThermal;

/// The plant at full torque, 60 s on and 10 s off at 6000 rpm, read through its sensor:
/// the worst errors of the end windings' and the rotor's estimates after 5 min, the last
/// estimate.
fn run(sensor: SensorParams, plant_r12_factor: f64, plant_c2_factor: f64, seconds: usize) -> (f64, f64, Estimate) {
    let params = Params { sensor, ..Params::default() };
    let motor = Motor::new(params.motor.clone());
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let mut estimator = Estimator::new(&motor, &net, &params.estimator, &params.sensor, 65.0);
    let mut state = estimator.initial_state();
    let mut plant_params = params.clone();
    plant_params.thermal.r12 *= plant_r12_factor;
    plant_params.thermal.c2 *= plant_c2_factor;
    let mut plant = MotorThermal::new(&plant_params);
    let (mut worst_ew, mut worst_rotor, mut last) = (0.0f64, 0.0f64, None);
    for k in 0..seconds * 100 {
        let torque = if k % 7000 < 6000 { 150.0 } else { 0.0 };
        let readings = Readings { end_winding_c: plant.sensor.reading_c(), rotor_c: None };
        let (estimate, _) = estimator.update(&mut state, &readings, torque, None, 6000.0, 65.0, 0.01);
        if k > 30_000 {
            worst_ew = worst_ew.max((estimate.temps.end_winding_c - plant.temps.end_winding_c).abs());
            worst_rotor = worst_rotor.max((estimate.temps.rotor_c - plant.temps.rotor_c).abs());
        }
        last = Some(estimate);
        plant.step(torque, 6000.0, 65.0, 0.01);
    }
    (worst_ew, worst_rotor, last.expect("a step was run"))
}

#[test]
fn without_noise_or_lag_the_estimate_is_the_reading() {
    let (ew, rotor, last) = run(SensorParams::default(), 1.0, 1.0, 600);
    let mismatch = last.mismatch_w;
    assert_eq!(ew, 0.0);
    assert!(rotor < 0.05 && mismatch.abs() < 1.0, "rotor off by {rotor} K, mismatch {mismatch} W");
    assert!((last.end_winding_capacity_factor - 1.0).abs() < 1e-3, "capacity factor {}", last.end_winding_capacity_factor);
}

#[test]
fn a_noisy_lagging_sensor_on_an_aged_motor_is_seen_through() {
    let sensor = SensorParams { time_constant_s: 4.0, noise_k: 1.0, seed: 3 };
    let (ew, rotor, last) = run(sensor, 1.5, 1.0, 900);
    let mismatch = last.mismatch_w;
    // The plant's end windings shed less heat than the model's: a positive mismatch.
    assert!(mismatch > 100.0, "mismatch {mismatch} W");
    assert!(ew < 1.5, "end windings off by {ew} K");
    assert!(rotor < 2.0, "rotor off by {rotor} K");
}

#[test]
fn a_smaller_capacity_is_learnt_as_capacity_not_as_heat() {
    let sensor = SensorParams { time_constant_s: 4.0, noise_k: 1.0, seed: 3 };
    let (ew, _, last) = run(sensor, 1.0, 0.7, 900);
    let factor = last.end_winding_capacity_factor;
    assert!((factor - 0.7).abs() < 0.1, "capacity factor {factor}");
    assert!(last.mismatch_w.abs() < 100.0, "mismatch {} W", last.mismatch_w);
    assert!(ew < 1.5, "end windings off by {ew} K");
}

/// The variances of an instant's estimate (updated on a few entries) are the full
/// covariance update's, with a lagging noisy sensor and a rotor sensor too; the rotor,
/// never read, stays uncertain.
#[test]
fn the_estimates_variances_are_the_full_updates() {
    for measured_rotor in [false, true] {
        let mut params = Params { sensor: SensorParams { time_constant_s: 4.0, noise_k: 1.0, seed: 3 }, ..Params::default() };
        params.estimator.measured_rotor = measured_rotor;
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
        let mut estimator = Estimator::new(&motor, &net, &params.estimator, &params.sensor, 65.0);
        let mut state = estimator.initial_state();
        for k in 0..2000 {
            let readings = Readings { end_winding_c: 65.0 + 0.01 * k as f64, rotor_c: Some(65.0) };
            let instant = estimator.estimate(&state, &readings);
            let (updated, _) = estimator.update(&mut state, &readings, 150.0, None, 6000.0, 65.0, 0.01);
            for (a, b) in [(instant.end_winding_sigma_k, updated.end_winding_sigma_k), (instant.rotor_sigma_k, updated.rotor_sigma_k)] {
                assert!((a - b).abs() <= 1e-12 * b.max(1.0), "step {k}, rotor read {measured_rotor}: {a} against {b}");
            }
        }
        let last = estimator.estimate(&state, &Readings { end_winding_c: 85.0, rotor_c: Some(65.0) });
        assert!(measured_rotor || last.rotor_sigma_k > 0.1, "an unread rotor's sigma {} K", last.rotor_sigma_k);
    }
}
