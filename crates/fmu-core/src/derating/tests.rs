use super::guard::Prediction;
use super::*;
use crate::motor::CopperTemps;
use crate::thermal::{MotorThermal, NodeTemps};

#[test]
fn basic_curve_is_linear_between_its_temperatures() {
    let c = BasicParams::default();
    assert_eq!(linear_curve(&c, 150.0), 1.0);
    assert_eq!(linear_curve(&c, 176.0), 1.0);
    assert!((linear_curve(&c, 178.0) - 0.5).abs() < 1e-12);
    assert_eq!(linear_curve(&c, 181.0), 0.0);
}

fn measured(speed_rpm: f64, end_winding_c: f64) -> Measurements {
    Measurements { speed_rpm, end_winding_c, inlet_c: 65.0, rotor_c: None }
}

fn step(torque_nm: f64) -> StepInputs {
    StepInputs { torque_nm, losses: None, limits: None }
}

#[test]
fn plp_is_inactive_until_its_threshold_then_latched() {
    let params = Params::default();
    let mut c = DeratingController::new(Strategy::Plp, &params);
    let cold = c.limits(&measured(5000.0, 150.0));
    assert!(!cold.derating_active);
    assert_eq!(cold.positive, 250.0);
    assert_eq!(cold.limiter, Limiter::Envelope);
    c.record(&measured(5000.0, 176.5), &step(150.0), 0.01);
    let hot = c.limits(&measured(5000.0, 170.0));
    assert!(hot.derating_active, "latched after reaching 176 degC");
    assert!(hot.positive < 250.0 && hot.negative > -hot.positive);
    // the last resort overrules: zero torque at the critical temperature
    let limit = c.limits(&measured(5000.0, 180.0));
    assert_eq!(limit.positive, 0.0);
    assert_eq!(limit.negative, 0.0);
    assert!(limit.safety_limiting());
}

/// A latch releases once the end windings have stayed 30 K below the activation temperature
/// for a whole settling window, not at the first cool moment: on Monza with 70 % of the end
/// windings' heat capacity they swing 138-179 degC within a lap, and releasing at each cool
/// straight dropped PLP's curve and took it again every lap (3.6x calmer than basic instead
/// of 12.9x, docs/controller.md).
#[test]
fn a_latch_releases_once_the_motor_has_stayed_cool_for_a_settling_window() {
    let params = Params::default();
    let mut c = DeratingController::new(Strategy::Plp, &params);
    c.record(&measured(5000.0, 177.0), &step(100.0), 0.01);
    assert!(c.limits(&measured(5000.0, 170.0)).derating_active);
    c.record(&measured(5000.0, 145.0), &step(100.0), 0.01);
    assert!(c.limits(&measured(5000.0, 145.0)).derating_active, "a cool moment holds the latch");
    let dt = 0.1;
    let window_steps = (params.plp.settle.window_s / dt).round() as usize;
    for _ in 0..window_steps - 10 {
        c.record(&measured(5000.0, 145.0), &step(100.0), dt);
    }
    assert!(c.limits(&measured(5000.0, 145.0)).derating_active, "within the window the latch holds");
    for _ in 0..20 {
        c.record(&measured(5000.0, 145.0), &step(100.0), dt);
    }
    assert!(!c.limits(&measured(5000.0, 145.0)).derating_active, "a window 30 K below activation releases it");
}

#[test]
fn settling_lowers_the_factor_only_above_its_target_and_recovers_slowly() {
    let params = Params::default();
    let mut c = DeratingController::new(Strategy::Plp, &params);
    for _ in 0..1000 {
        c.record(&measured(5000.0, 177.0), &step(0.0), 0.01);
    }
    assert_eq!(c.settle_factor(), 1.0, "below the target (178 degC) nothing moves");
    for _ in 0..1000 {
        c.record(&measured(5000.0, 179.0), &step(0.0), 0.01);
    }
    let lowered = c.settle_factor();
    let expected = 1.0 - params.plp.settle.rate_down * 1.0 * 10.0;
    assert!((lowered - expected).abs() < 1e-9, "{lowered} vs {expected}");
    // back below the target, the window still holds the peak: no recovery yet
    for _ in 0..100 {
        c.record(&measured(5000.0, 170.0), &step(0.0), 0.01);
    }
    assert_eq!(c.settle_factor(), lowered);
}

/// The rotor at its limit, the car at standstill: torque does not heat a standing rotor, so
/// every strategy lets it pull away, and once it rolls the rotor's limits apply again.
#[test]
fn a_hot_rotor_never_keeps_the_car_from_pulling_away() {
    let mut params = Params::default();
    params.plp.rotor.critical_c = 140.0;
    params.plp.rotor.activation_c = 136.0;
    params.estimator.measured_rotor = true;
    for strategy in [Strategy::Basic, Strategy::Plp] {
        let mut c = DeratingController::new(strategy, &params);
        let hot = |n: f64| Measurements { speed_rpm: n, end_winding_c: 120.0, inlet_c: 90.0, rotor_c: Some(141.0) };
        for _ in 0..100 {
            c.record(&hot(9000.0), &step(100.0), 0.01);
        }
        let standing = c.limits(&hot(0.0));
        assert_eq!(standing.positive, standing.envelope, "{strategy:?} at standstill: {standing:?}");
        assert_eq!(c.limits(&hot(300.0)).positive, c.limits(&hot(300.0)).envelope, "{strategy:?} creeping");
    }
}

/// A long stop after a hot stint: the car starts again with the full envelope.
#[test]
fn after_a_long_stop_the_car_restarts_with_full_torque() {
    let mut params = Params::default();
    params.sim.coolant_inlet_c = 90.0;
    params.plp.rotor.critical_c = 140.0;
    params.plp.rotor.activation_c = 136.0;
    let mut plant = MotorThermal::new(&params);
    plant.temps = NodeTemps { end_winding_c: 179.0, stator_c: 150.0, rotor_c: 139.0 };
    let mut c = DeratingController::new(Strategy::Plp, &params);
    let at = |c: &mut DeratingController, plant: &mut MotorThermal, n: f64, seconds: f64| {
        let mut last = None;
        for _ in 0..(seconds * 100.0) as usize {
            let m = Measurements { speed_rpm: n, end_winding_c: plant.sensor.reading_c(), inlet_c: 90.0, rotor_c: None };
            let limits = c.limits(&m);
            let torque = limits.positive.min(100.0);
            c.record(&m, &step(torque), 0.01);
            plant.step(torque, n, 90.0, 0.01);
            last = Some(limits);
        }
        last.unwrap()
    };
    assert!(at(&mut c, &mut plant, 9000.0, 60.0).derating_active);
    let restart = at(&mut c, &mut plant, 0.0, 3600.0);
    assert_eq!(restart.positive, restart.envelope, "{restart:?}");
    assert!(!restart.derating_active, "after an hour every latch has released");
}

#[test]
fn the_guards_torque_puts_the_prediction_on_the_limit() {
    let params = Params::default();
    let c = DeratingController::new(Strategy::Plp, &params);
    let n = 4000.0;
    let envelope = c.motor.max_torque(n);
    let start = NodeTemps { end_winding_c: 178.0, stator_c: 130.0, rotor_c: 100.0 };
    let copper = CopperTemps { end_winding_c: 180.0, stator_c: 178.0 };
    let prediction = |start| Prediction { motor: &c.motor, net: &c.net, start, speed_rpm: n, inlet_c: 65.0, copper, mismatch_w: 0.0 };
    let limit = 179.5;
    let torque = prediction(start).largest_torque_below(Critical::EndWinding, envelope, 2.0, limit);
    assert!(torque > 0.0 && torque < envelope, "{torque}");
    // the same prediction by hand at that torque lands on the limit
    let mut temps = start;
    c.net.step(&mut temps, &c.motor.losses(torque, n, copper), n, 65.0, 2.0);
    assert!((temps.end_winding_c - limit).abs() < 1e-9, "{}", temps.end_winding_c);
    // cold: the whole envelope; past the limit already even without torque: none
    assert_eq!(prediction(NodeTemps::uniform(100.0)).largest_torque_below(Critical::EndWinding, envelope, 2.0, limit), envelope);
    let hot = NodeTemps { end_winding_c: 183.0, stator_c: 183.0, rotor_c: 150.0 };
    assert_eq!(prediction(hot).largest_torque_below(Critical::EndWinding, envelope, 2.0, limit), 0.0);
}

/// An importer may step the FMU as finely as it likes with the longest windows the
/// parameters allow: the controller's state (what an FMU state serializes) stays small,
/// because the windows merge steps shorter than their resolution.
#[test]
fn tiny_steps_with_long_windows_keep_the_state_small() {
    let mut params = Params::default();
    params.plp.window_long_s = 1e5;
    params.plp.window_short_s = 1e5;
    params.plp.settle.window_s = 1e5;
    params.validate().unwrap();
    let mut c = DeratingController::new(Strategy::Plp, &params);
    for k in 0..300_000 {
        c.record(&measured(5000.0, 170.0 + (k % 100) as f64 * 0.1), &step(200.0), 1e-4);
    }
    let bytes = serde_json::to_vec(&c.state).unwrap().len();
    // 30 s at a resolution of 1 s: tens of samples a window (unmerged: 300,000 each, ~30 MB).
    assert!(bytes < 100_000, "{bytes} bytes");
}

/// The transient headroom: a motor whose stator and rotor are still cool may endure more than
/// the table's steady state for a while; one at the table's steady state may not.
#[test]
fn the_headroom_is_what_a_cool_stator_allows_beyond_the_table() {
    let params = Params::default();
    let c = DeratingController::new(Strategy::Plp, &params);
    let (n, inlet) = (5000.0, 65.0);
    let m = Measurements { speed_rpm: n, end_winding_c: 176.0, inlet_c: inlet, rotor_c: None };
    // The table's own operating point: the end windings at critical, every node steady.
    let table = &c.tables().unwrap().end_winding;
    let torque =
        table.torque_nm[table.speeds_rpm.iter().position(|&s| s == n).unwrap()][table.inlets_c.iter().position(|&t| t == inlet).unwrap()];
    let steady = crate::thermal::steady_state(&c.motor, &c.net, torque, n, inlet).unwrap().temps;
    assert!((steady.end_winding_c - params.plp.critical_c).abs() < 1e-6);
    let cooler = |k: f64| NodeTemps { end_winding_c: 176.0, stator_c: steady.stator_c - k, rotor_c: steady.rotor_c - k };
    let headroom = |temps| {
        headroom::headroom_w(&c.motor, &c.net, &c.plp, table, &Estimate::exact(temps), &m).expect("the temperature bounds the torque")
    };
    let (slightly, much) = (headroom(cooler(10.0)), headroom(cooler(40.0)));
    assert!(slightly > 0.0 && much > 2.0 * slightly, "10 K cooler: {slightly} W, 40 K cooler: {much} W");
    assert_eq!(headroom(steady), 0.0);
}

/// Where the envelope keeps even a full-torque prediction below the target (high speed, power
/// limited), the headroom is not read there, and the held headroom stays what the speeds where
/// the temperature bounds the torque gave (session 19: such a sample's 0 W had become the
/// held minimum and applied at every speed).
#[test]
fn a_speed_where_the_envelope_bounds_the_torque_leaves_the_held_headroom() {
    let params = Params::default();
    let c = DeratingController::new(Strategy::Plp, &params);
    let table = &c.tables().unwrap().end_winding;
    let estimate = Estimate::exact(NodeTemps { end_winding_c: 150.0, stator_c: 95.0, rotor_c: 90.0 });
    let at = |speed_rpm: f64| {
        let m = Measurements { speed_rpm, end_winding_c: 150.0, inlet_c: 40.0, rotor_c: None };
        headroom::headroom_w(&c.motor, &c.net, &c.plp, table, &estimate, &m)
    };
    let low_speed = at(4000.0).expect("the temperature bounds the torque at 4000 rpm");
    assert!(low_speed > 0.0, "a cool stator leaves headroom: {low_speed} W");
    assert_eq!(at(11_000.0), None, "at 11000 rpm the envelope bounds the torque");
    let mut state = headroom::HeadroomState::new();
    state.record(&c.plp, true, false, 1.0, || Some(low_speed));
    state.record(&c.plp, true, false, 1.0, || at(11_000.0));
    assert_eq!(state.output(), low_speed);
}

/// Latched on a motor whose stator is still cool (full torque from a soak), PLP allows more
/// with the headroom than with the table alone (`plp.headroom_horizon_s = 0`).
#[test]
fn with_a_cool_stator_the_headroom_allows_more_than_the_table() {
    let run = |horizon_s: f64| {
        let mut params = Params::default();
        params.plp.headroom_horizon_s = horizon_s;
        let mut plant = MotorThermal::new(&params);
        let mut c = DeratingController::new(Strategy::Plp, &params);
        let mut latched_for = 0;
        loop {
            let m = Measurements { speed_rpm: 5000.0, end_winding_c: plant.sensor.reading_c(), inlet_c: 65.0, rotor_c: None };
            let limits = c.limits(&m);
            latched_for += usize::from(limits.derating_active);
            if latched_for == 500 {
                return (limits, plant.temps);
            }
            c.record(&m, &step(limits.positive), 0.01);
            plant.step(limits.positive, 5000.0, 65.0, 0.01);
        }
    };
    let ((with, temps), (table_alone, _)) = (run(90.0), run(0.0));
    assert!(temps.stator_c < 110.0, "the stator is still cool: {temps:?}");
    // 5.5 % more when this was written (185 against 175 N*m).
    assert!(with.positive > 1.03 * table_alone.positive, "{with:?} vs {table_alone:?}");
}

/// Recording a step with the limits kept from its start (as the lap simulation does) takes
/// their rotor prediction in; without them the prediction is made again: the same limits at
/// every instant, and a held rotor cap that acted.
#[test]
fn recording_with_the_kept_limits_is_recording_without_them() {
    let mut params = Params::default();
    params.plp.rotor.critical_c = 120.0;
    params.plp.guard.rotor_rise_per_s = 3e-4;
    let mut plant = MotorThermal::new(&params);
    let (mut kept, mut remade) = (DeratingController::new(Strategy::Plp, &params), DeratingController::new(Strategy::Plp, &params));
    let mut held_steps = 0;
    for k in 0..200_000 {
        // 60 s at speed, 20 s slow: the rotor heats, the cap holds, the band changes.
        let speed_rpm = if (k / 2000) % 4 == 3 { 3000.0 } else { 9000.0 + (k % 700) as f64 };
        let m = Measurements { speed_rpm, end_winding_c: plant.sensor.reading_c(), inlet_c: 90.0, rotor_c: None };
        let limits = kept.limits(&m);
        assert_eq!(limits, remade.limits(&m), "step {k}");
        held_steps += usize::from(kept.state.rotor_cap.share(kept.rotor_cap_band(speed_rpm)).is_some());
        kept.record(&m, &StepInputs { torque_nm: limits.positive, losses: None, limits: Some(limits) }, 0.01);
        remade.record(&m, &step(limits.positive), 0.01);
        plant.step(limits.positive, speed_rpm, 90.0, 0.01);
    }
    assert!(held_steps > 1000, "the cap held in {held_steps} steps");
}

/// The guard's limits keep room for the estimates being off: the end windings' two sigmas on
/// top of the margin, the rotor's the larger of its two sigmas and the margin; the rotor's
/// reserve is `plp.rotor.estimate_sigmas` (0: the margin alone).
#[test]
fn the_guard_keeps_room_for_each_estimates_uncertainty() {
    let mut params = Params::default();
    let limits = |params: &Params, sigma_k: f64| {
        let c = DeratingController::new(Strategy::Plp, params);
        let estimate = Estimate::exact(NodeTemps::uniform(100.0)).with_sigmas(sigma_k, sigma_k);
        (c.guard_limit_c(Critical::EndWinding, &estimate), c.guard_limit_c(Critical::Rotor, &estimate))
    };
    assert_eq!(limits(&params, 0.0), (179.5, 159.5));
    assert_eq!(limits(&params, 0.125), (179.25, 159.5), "the rotor's 0.25 K is within its margin");
    assert_eq!(limits(&params, 0.5), (178.5, 159.0));
    params.plp.rotor.estimate_sigmas = 0.0;
    assert_eq!(limits(&params, 0.5), (178.5, 159.5));
}

/// The rotor's linear curves (basic's and the last resort's) end the estimate's reserve lower:
/// with a sigma of 0.5 K (two sigmas, the default), as the curve of a perfect estimate ending
/// 1 K lower; with `plp.rotor.estimate_sigmas = 0`, where it was asked to end.
#[test]
fn the_rotor_curves_end_the_estimates_reserve_lower() {
    let mut params = Params::default();
    let c = DeratingController::new(Strategy::Basic, &params);
    let (speed_rpm, end_c) = (9000.0, 158.0);
    let envelope = c.motor.max_torque(speed_rpm);
    // A rotor as warm as the stator sheds nothing: the budget is the curve's share alone.
    let at = |rotor_c: f64, rotor_sigma_k: f64| Estimate::exact(NodeTemps::uniform(rotor_c)).with_sigmas(0.0, rotor_sigma_k);
    let torque =
        |c: &DeratingController, end_c: f64, estimate: &Estimate| c.rotor_curve_torque(&c.basic, end_c, estimate, speed_rpm, envelope);
    // Over the curve's fall at this speed (the rotor's speed loss leaves it steep).
    for rotor_c in [154.0, 154.5, 155.0] {
        let reserved = torque(&c, end_c, &at(rotor_c, 0.5));
        assert_eq!(reserved, torque(&c, end_c - 1.0, &at(rotor_c, 0.0)), "rotor at {rotor_c} degC");
        assert!(reserved < torque(&c, end_c, &at(rotor_c, 0.0)), "rotor at {rotor_c} degC: the reserve costs torque");
    }
    params.plp.rotor.estimate_sigmas = 0.0;
    let unreserved = DeratingController::new(Strategy::Basic, &params);
    assert_eq!(torque(&unreserved, end_c, &at(154.5, 0.5)), torque(&unreserved, end_c, &at(154.5, 0.0)));
}
