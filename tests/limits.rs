//! The controller's promise (issues 10 and 18): whatever the circuit, stint (8 to 30 laps),
//! coolant inlet temperature (40-90 degC), ageing of the motor (R12 up to x2, C2 down to
//! x0.7, which the controller does not know), motor (which both know), end-winding sensor
//! (1 K noise, 4 s lag) or communication step (1, 10 and 100 ms), neither strategy lets the
//! true end windings or the rotor pass their limits by more than 0.05 K, and every stint
//! completes, also with a rotor limit that binds; on the known motor PLP is faster and
//! calmer than basic,
//! and a noisy sensor does not make its torque chatter. The circuits are the embedded ones,
//! an oval of long straights at full power and a circuit of full-torque accelerations out
//! of hairpins: not the example circuits the strategies were looked at on. Where the
//! fluctuation promise does not hold is in docs/controller.md.

use std::sync::Arc;

use derating::study::{promise_breaks, run_study, Grid, StudyRow, PROMISE_TOLERANCE_K};
use fmu_core::derating::Strategy;
use fmu_core::track::Track;
use fmu_core::Params;

/// Two 1.2 km straights joined by hairpins of 60 m radius: long sections at full power.
fn full_load_oval() -> Track {
    Track::from_json(include_str!("../assets/promise-tracks/full-load-oval.json")).unwrap()
}

/// Four 400 m straights joined by hairpins of 15 m radius: full-torque accelerations.
fn hairpins() -> Track {
    Track::from_json(include_str!("../assets/promise-tracks/hairpins.json")).unwrap()
}

/// Ninety seconds of hairpin accelerations, then a 3 km sweeper at the grip limit and low
/// torque: phases longer than PLP's floating windows.
fn hot_and_cool() -> Track {
    Track::from_json(include_str!("../assets/stress-tracks/hot-and-cool.json")).unwrap()
}

fn tracks() -> Vec<Arc<Track>> {
    vec![Arc::new(Track::default_circuit()), Arc::new(Track::test_track()), Arc::new(full_load_oval()), Arc::new(hairpins())]
}

/// The plant the model knows least, read through the ECU's sensor: half the end windings'
/// cooling (R12 x2), 70 % of their heat capacity, 1 K of noise and a 4 s lag.
fn least_known_plant<'a>(tracks: &'a [Arc<Track>], laps: u32, coolants_c: &'a [f64], dt_s: &'a [f64]) -> Grid<'a> {
    Grid {
        coolants_c,
        r12_factors: &[2.0],
        c2_factors: &[0.7],
        sensor_noise_k: &[1.0],
        sensor_lag_s: &[4.0],
        dt_s,
        ..Grid::new(tracks, laps, BOTH)
    }
}

fn describe(r: &StudyRow) -> String {
    format!(
        "{} {} laps, coolant {} degC, R12 x{}, C2 x{}, sensor {} K / {} s, dt {} s, {}",
        r.circuit, r.laps, r.coolant_c, r.r12_factor, r.c2_factor, r.sensor_noise_k, r.sensor_lag_s, r.dt_s, r.strategy
    )
}

const BOTH: &[Strategy] = &[Strategy::Basic, Strategy::Plp];

/// Runs the grid's cases with `params` and asserts that every run finished its laps and kept
/// the true end windings and rotor within PROMISE_TOLERANCE_K of their limits (`what` names
/// the runs in a failure).
fn run_within_limits(params: &Params, grid: &Grid, what: &str) -> Vec<StudyRow> {
    let rows = run_study(params, &grid.cases(), &|_| {});
    for r in &rows {
        assert!(r.completed, "{what}, {}: did not finish", describe(r));
        assert!(
            r.max_end_winding_c <= params.plp.critical_c + PROMISE_TOLERANCE_K,
            "{what}, {}: end windings at {:.3} degC",
            describe(r),
            r.max_end_winding_c
        );
        assert!(
            r.max_rotor_c <= params.plp.rotor.critical_c + PROMISE_TOLERANCE_K,
            "{what}, {}: rotor at {:.3} degC",
            describe(r),
            r.max_rotor_c
        );
    }
    rows
}

#[test]
fn end_windings_stay_below_critical_on_any_circuit_coolant_and_aged_motor() {
    let params = Params::default();
    let tracks = tracks();
    let grid =
        Grid { coolants_c: &[40.0, 65.0, 90.0], r12_factors: &[1.0, 1.5, 2.0], c2_factors: &[1.0, 0.7], ..Grid::new(&tracks, 8, BOTH) };
    let rows = run_within_limits(&params, &grid, "nominal motor");
    assert_eq!(rows.len(), 4 * 3 * 3 * 2 * 2);
}

/// A different motor, which plant and controller both know (its tables are made from its own
/// parameters): weaker cooling, a smaller winding heat capacity, more copper resistance, a
/// smaller and a stronger machine. The promise holds for each.
#[test]
fn a_different_motor_that_both_know_stays_below_critical() {
    type Variant = (&'static str, fn(&mut Params));
    let variants: [Variant; 5] = [
        ("R12 and R13 x1.5", |p| {
            p.thermal.r12 *= 1.5;
            p.thermal.r13 *= 1.5;
        }),
        ("C2 x0.6", |p| p.thermal.c2 *= 0.6),
        ("copper resistance x1.3", |p| p.motor.resistance_20c *= 1.3),
        ("torque and power x0.8", |p| {
            p.motor.max_torque *= 0.8;
            p.motor.max_power *= 0.8;
        }),
        ("torque and power x1.2", |p| {
            p.motor.max_torque *= 1.2;
            p.motor.max_power *= 1.2;
        }),
    ];
    for (name, change) in variants {
        let mut params = Params::default();
        change(&mut params);
        params.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        let tracks = tracks();
        let grid = Grid { coolants_c: &[65.0, 90.0], ..Grid::new(&tracks, 8, BOTH) };
        let rows = run_within_limits(&params, &grid, name);
        // Where basic derates, PLP's torque curve is the calmer one (by 4.6x or more when this
        // test was written; a third is asked).
        let derating_basic: Vec<_> = rows.iter().filter(|r| r.strategy == "basic" && r.fluctuation_motor > 100.0).collect();
        assert!(!derating_basic.is_empty(), "{name}: basic never derates, so the comparison below would check nothing");
        for basic in derating_basic {
            let plp = rows.iter().find(|r| r.strategy == "plp" && r.circuit == basic.circuit && r.coolant_c == basic.coolant_c).unwrap();
            assert!(
                plp.fluctuation_motor * 3.0 < basic.fluctuation_motor,
                "{name}, {}: fluctuation {:.1} against basic's {:.1}",
                describe(plp),
                plp.fluctuation_motor,
                basic.fluctuation_motor
            );
        }
    }
}

#[test]
fn a_long_stint_on_an_aged_motor_stays_below_critical() {
    let params = Params::default();
    let tracks = [Arc::new(Track::default_circuit())];
    let grid = Grid { r12_factors: &[1.0, 2.0], c2_factors: &[1.0, 0.7], ..Grid::new(&tracks, 30, BOTH) };
    run_within_limits(&params, &grid, "aged motor");
}

/// A 110 degC rotor limit at hot coolant, on the model's plant and on one with half the end
/// windings' cooling (R12 x2), where the rotor's estimate (it has no sensor) runs below the
/// truth: its limits keep the estimate's reserve (without it the true rotor passed its limit
/// by 0.11 K on the test track when this was written).
#[test]
fn a_low_rotor_limit_binds_and_holds() {
    let mut params = Params::default();
    params.plp.rotor.critical_c = 110.0;
    params.plp.rotor.activation_c = 106.0;
    let tracks = tracks();
    let grid = Grid { coolants_c: &[80.0, 90.0], r12_factors: &[1.0, 2.0], ..Grid::new(&tracks, 8, BOTH) };
    let unlimited = run_study(&Params::default(), &grid.cases(), &|_| {});
    for free in &unlimited {
        // The aged plant's end windings derate earlier and hold some of its rotors near 110 degC.
        let binds_above_c = if free.r12_factor == 1.0 { 112.0 } else { 110.0 };
        assert!(free.max_rotor_c > binds_above_c, "{}: the rotor limit would not bind ({:.2} degC)", describe(free), free.max_rotor_c);
    }
    // Both strategies keep both limits, and neither strands the car: every lap completes.
    run_within_limits(&params, &grid, "rotor limit 110 degC");
}

/// The rotor limits of issue 18 (140 degC at 90 degC coolant stranded PLP for good): every
/// stint completes, on every circuit, with both strategies, and PLP is not the slower one;
/// so too with the rotor's cap held near its limit (`plp.guard.rotor_rise_per_s`; held
/// wherever the rotor's guard ran, it made PLP 2.4 % a lap slower here).
#[test]
fn a_binding_rotor_limit_never_strands_the_car() {
    for (critical, rotor_rise_per_s) in [(120.0, 0.0), (140.0, 0.0), (120.0, 3e-4), (140.0, 3e-4)] {
        let mut params = Params::default();
        params.plp.rotor.critical_c = critical;
        params.plp.rotor.activation_c = critical - 4.0;
        params.plp.guard.rotor_rise_per_s = rotor_rise_per_s;
        let tracks = tracks();
        let grid = Grid { coolants_c: &[90.0], ..Grid::new(&tracks, 10, BOTH) };
        let what = format!("rotor limit {critical} degC, its cap rising {rotor_rise_per_s}/s");
        let rows = run_within_limits(&params, &grid, &what);
        let breaks = promise_breaks(&rows, &params);
        assert_eq!(breaks.plp_slower, 0, "{what}: {breaks:?}");
    }
}

/// A stint the rotor limits (a magnet limit of 150 degC, activation 146 degC, on the oval's
/// full-load straights over 30 laps at 90 degC coolant): in the stint's second half the
/// rotor, not the end windings, decides. PLP's rotor part makes the cut at its latch the
/// lasting one and its cap is held per speed band; it stays faster and calmer than basic,
/// whose rotor curve follows every wobble of the rotor's temperature (4.34x at worst when
/// this was written; 3.0x without the rotor part, `plp.rotor.derates_by_load = false`, and
/// 0.85x, PLP the rougher, without either, `plp.guard.rotor_rise_per_s = 0` too). Not the
/// promise's 5x everywhere: the latch's first cut still costs PLP most of what 5x would
/// leave it (docs/controller.md, "Where it breaks").
#[test]
fn a_stint_the_rotor_limits_keeps_plp_faster_and_calmer_than_basic() {
    let mut params = Params::default();
    params.plp.rotor.critical_c = 150.0;
    params.plp.rotor.activation_c = 146.0;
    let tracks = [Arc::new(full_load_oval())];
    let grid = Grid { coolants_c: &[90.0], r12_factors: &[1.0, 2.0], c2_factors: &[1.0, 0.7], ..Grid::new(&tracks, 30, BOTH) };
    let rows = run_within_limits(&params, &grid, "rotor-limited stint");
    let breaks = promise_breaks(&rows, &params);
    assert_eq!(breaks.pairs_where_basic_derates, 4, "{breaks:?}");
    assert_eq!(breaks.plp_slower, 0, "{breaks:?}");
    assert!(breaks.worst_fluctuation_ratio.unwrap() >= 4.0, "{breaks:?}");
}

/// The ECU's view at the grid's extremes (issue 18's 30-lap and 1 ms axes): 30 laps of the
/// two harshest circuits at 90 degC coolant on the most aged plant, through the noisy,
/// lagging sensor, at 1 ms and 100 ms steps. Both limits hold, every lap completes, and PLP
/// stays 10x calmer than basic, the promise's aim (14.2x at worst when this was written;
/// 12x in session 8, 7.7x at worst on the 30-lap grid before settling kept the estimate's
/// uncertainty below its target).
#[test]
fn a_long_stint_at_fine_and_coarse_steps_through_the_ecu_sensor_keeps_the_limits() {
    let params = Params::default();
    let tracks = [Arc::new(full_load_oval()), Arc::new(hairpins())];
    let grid = least_known_plant(&tracks, 30, &[90.0], &[0.001, 0.1]);
    let rows = run_within_limits(&params, &grid, "30 laps, ECU sensor");
    assert_eq!(rows.len(), 8);
    let breaks = promise_breaks(&rows, &params);
    assert_eq!(breaks.pairs_where_basic_derates, 4, "{breaks:?}");
    assert!(breaks.worst_fluctuation_ratio.unwrap() >= 10.0, "{breaks:?}");
}

/// The ECU's view: a noisy (1 K) and lagging (4 s) end-winding sensor, no rotor sensor, the
/// controller's own losses, communication steps of 10 and 100 ms, on aged motors. The true
/// temperatures stay within the limits and every stint completes.
#[test]
fn a_noisy_lagging_sensor_on_aged_motors_keeps_the_limits() {
    let params = Params::default();
    let tracks = tracks();
    let grid = Grid {
        coolants_c: &[40.0, 65.0, 90.0],
        r12_factors: &[1.0, 2.0],
        c2_factors: &[1.0, 0.7],
        sensor_noise_k: &[1.0],
        sensor_lag_s: &[4.0],
        dt_s: &[0.01, 0.1],
        ..Grid::new(&tracks, 8, BOTH)
    };
    let rows = run_within_limits(&params, &grid, "noisy sensor");
    assert_eq!(rows.len(), 4 * 3 * 2 * 2 * 2 * 2);
}

/// On the motor the controller knows, read through the noisy, lagging sensor: PLP is never
/// slower than basic and, wherever basic derates, at least 5x calmer (9.5x or more when this
/// was written; 4.6x before PLP held its load ratio and mismatch; the aged plants of the test
/// above break the 5x on their harshest corners, see docs/controller.md).
#[test]
fn on_a_noisy_sensor_plp_stays_faster_and_calmer() {
    let params = Params::default();
    let tracks = tracks();
    let grid = Grid { coolants_c: &[65.0, 90.0], sensor_noise_k: &[1.0], sensor_lag_s: &[4.0], ..Grid::new(&tracks, 8, BOTH) };
    let rows = run_within_limits(&params, &grid, "noisy sensor, known motor");
    let breaks = promise_breaks(&rows, &params);
    assert_eq!(breaks.pairs, rows.len() / 2);
    assert_eq!(breaks.plp_slower, 0, "{breaks:?}");
    assert!(breaks.pairs_where_basic_derates >= 4, "{breaks:?}");
    assert!(breaks.worst_fluctuation_ratio.unwrap() >= 5.0, "{breaks:?}");
}

/// The plant the model knows least, over a short stint: end windings of 70 % of the model's
/// heat capacity and half its cooling (R12 x2), read through the noisy, lagging sensor. PLP
/// is never slower than basic (0.35 % a lap slower on the hairpin circuit at 90 degC and 100 ms
/// before the estimator learnt the capacity, which it read as heat) and stays 5x calmer
/// (7.4x at worst when this was written; 4.66x before settling aimed the estimated peak below
/// its target by the estimate's uncertainty, docs/controller.md).
#[test]
fn a_plant_of_smaller_capacity_does_not_make_plp_slower() {
    let params = Params::default();
    let tracks = [Arc::new(full_load_oval()), Arc::new(hairpins())];
    let grid = least_known_plant(&tracks, 10, &[65.0, 90.0], &[0.01, 0.1]);
    let rows = run_within_limits(&params, &grid, "smaller capacity");
    let breaks = promise_breaks(&rows, &params);
    assert_eq!(breaks.pairs, 8, "{breaks:?}");
    assert_eq!(breaks.plp_slower, 0, "{breaks:?}");
    assert!(breaks.pairs_where_basic_derates >= 4, "{breaks:?}");
    assert!(breaks.worst_fluctuation_ratio.unwrap() >= 5.0, "{breaks:?}");
}

#[test]
fn plp_settles_faster_and_calmer_than_basic_over_long_stints() {
    let params = Params::default();
    let handling = [Arc::new(Track::default_circuit())];
    let mut rows = run_within_limits(&params, &Grid::new(&handling, 20, BOTH), "20 laps");
    let others = [Arc::new(Track::test_track()), Arc::new(hairpins())];
    rows.extend(run_within_limits(&params, &Grid::new(&others, 10, BOTH), "10 laps"));
    for pair in rows.chunks(2) {
        let (basic, plp) = (&pair[0], &pair[1]);
        assert!(plp.mean_lap_s < basic.mean_lap_s, "{}: PLP {:.2} s, basic {:.2} s a lap", describe(plp), plp.mean_lap_s, basic.mean_lap_s);
        let ratio = basic.fluctuation_motor / plp.fluctuation_motor;
        assert!(ratio >= 5.0, "{}: motor fluctuation only {ratio:.1}x below basic's", describe(plp));
    }
}

/// What the allowed torque does over 30 minutes at 9000 rpm and 90 degC coolant, the driver
/// asking for full torque 60 s on, 10 s off: (total variation per minute \[N*m\], drops to
/// zero while the driver asks, the true end windings' maximum \[degC\]).
fn full_load_cycles(noise_k: f64, lag_s: f64) -> (f64, usize, f64) {
    use fmu_core::derating::{DeratingController, Measurements, StepInputs};
    use fmu_core::thermal::MotorThermal;
    let mut params = Params::default();
    params.sim.coolant_inlet_c = 90.0;
    params.sensor.noise_k = noise_k;
    params.sensor.time_constant_s = lag_s;
    let mut plant = MotorThermal::new(&params);
    let mut controller = DeratingController::new(Strategy::Plp, &params);
    let (dt, n, minutes) = (0.01, 9000.0, 30.0);
    let (mut variation, mut drops, mut hottest) = (0.0, 0, 0.0f64);
    let mut previous: Option<f64> = None;
    for k in 0..(minutes * 60.0 / dt) as usize {
        let asking = k % 7000 < 6000;
        let m = Measurements { speed_rpm: n, end_winding_c: plant.sensor.reading_c(), inlet_c: 90.0, rotor_c: None };
        let allowed = controller.limits(&m).positive;
        if let Some(p) = previous {
            variation += (allowed - p).abs();
            drops += usize::from(asking && allowed == 0.0 && p > 0.0);
        }
        previous = Some(allowed);
        let torque = if asking { allowed } else { 0.0 };
        controller.record(&m, &StepInputs { torque_nm: torque, losses: None, limits: None }, dt);
        plant.step(torque, n, 90.0, dt);
        hottest = hottest.max(plant.temps.end_winding_c);
    }
    (variation / minutes, drops, hottest)
}

/// Calm on a noisy sensor (issue 18): with 1 K of noise and a 4 s lag the allowed torque
/// varies at most twice as much as with a perfect sensor, never drops to zero while the
/// driver asks, and the true end windings stay within the limit.
#[test]
fn a_noisy_lagging_sensor_does_not_make_the_torque_chatter() {
    let (calm, calm_drops, calm_hottest) = full_load_cycles(0.0, 0.0);
    let (noisy, drops, hottest) = full_load_cycles(1.0, 4.0);
    let critical = Params::default().plp.critical_c + PROMISE_TOLERANCE_K;
    assert!(calm_hottest <= critical && hottest <= critical, "end windings at {calm_hottest:.3} / {hottest:.3} degC");
    assert_eq!((calm_drops, drops), (0, 0), "drops to zero under load");
    assert!(noisy <= 2.0 * calm, "total variation {noisy:.0} N*m a minute against {calm:.0} without noise");
}

/// A stint that ends within two laps of the first derating (docs/controller.md, "Where the
/// held load ratio starts"): on the hairpin circuit at 40 degC both latch in lap 9, and
/// basic's cut never binds. The latch reads the windows' load ratio at the lap's most loaded
/// moment; held there, PLP's curve takes up to 1.5 % off three accelerations and PLP is slower
/// by about 2 ms a lap. Started at the windows' lowest before the latch (within the hold band,
/// all of which a plant the model knows may use), PLP is no slower.
#[test]
fn a_stint_ending_just_after_the_first_derating_does_not_make_plp_slower() {
    let tracks = [Arc::new(hairpins())];
    let grid = Grid { coolants_c: &[40.0], c2_factors: &[1.0, 0.7], ..Grid::new(&tracks, 10, BOTH) };
    let breaks = |params: &Params| {
        let rows = run_within_limits(params, &grid, "hairpins at 40 degC");
        // Both strategies derate in these stints (not stints neither derates in).
        assert!(rows.iter().all(|r| r.max_end_winding_c >= params.plp.activation_c), "{rows:?}");
        promise_breaks(&rows, params)
    };
    let default = breaks(&Params::default());
    assert_eq!(default.pairs, 2, "{default:?}");
    assert_eq!(default.plp_slower, 0, "{default:?}");
    let mut at_the_windows = Params::default();
    at_the_windows.plp.hold_start_lowered = false;
    let held = breaks(&at_the_windows);
    assert!(held.plp_slower >= 1, "held from the windows' ratio at the latch, PLP is slower: {held:?}");
}

/// A lap of phases longer than the floating windows (the end windings swing 40 K within it):
/// both limits hold for both strategies and every stint completes, and PLP is 5x calmer than
/// basic wherever basic derates because its load ratio blends in the mean over the stator's
/// time constant (docs/controller.md, "Why the load ratio remembers the cool phase"). With the
/// paper's ratio alone the held ratio is lowered at the sweeper's exit, the guard and settling
/// do the derating, and the calm breaks in 5 of these 7 pairs. PLP is faster than basic in
/// every pair, and over 10 laps at 40 degC on R12 x2, where basic barely derates, because the
/// held headroom restarts in a derating phase's first cool-down (docs/controller.md, "A
/// derating phase's first cool-down"); held from the latch on, PLP is slower there (with 1 K
/// of sensor noise, 8.9 ms a lap). Through the lagging sensor at 100 ms it is not slower
/// either, because the headroom is not read where the envelope bounds the torque.
#[test]
fn on_a_lap_of_long_hot_and_cool_phases_both_limits_hold() {
    let tracks = [Arc::new(hot_and_cool())];
    let nominal = Grid { coolants_c: &[65.0, 90.0], r12_factors: &[1.0, 2.0], ..Grid::new(&tracks, 8, BOTH) };
    let least_known = least_known_plant(&tracks, 8, &[65.0, 90.0], &[0.01, 0.1]);
    let breaks = |params: &Params| {
        let mut rows = run_within_limits(params, &nominal, "hot and cool, nominal motor");
        rows.extend(run_within_limits(params, &least_known, "hot and cool, least-known plant"));
        assert_eq!(rows.len(), 16);
        promise_breaks(&rows, params)
    };
    let default = breaks(&Params::default());
    assert_eq!(default.fluctuation_ratio_below_5, 0, "{default:?}");
    assert_eq!(default.plp_slower, 0, "{default:?}");
    assert!(default.pairs_where_basic_derates >= 6, "{default:?}");
    let first_cool_down = Grid { coolants_c: &[40.0], r12_factors: &[2.0], sensor_noise_k: &[1.0], ..Grid::new(&tracks, 10, BOTH) };
    let first_cool_down_breaks =
        |params: &Params| promise_breaks(&run_within_limits(params, &first_cool_down, "hot and cool at 40 degC, R12 x2"), params);
    let restarted = first_cool_down_breaks(&Params::default());
    assert_eq!((restarted.pairs, restarted.plp_slower), (1, 0), "{restarted:?}");
    // With a lagging sensor at 100 ms steps PLP was slower (by 0.08 ms a lap) while a sample at
    // high speed, where the envelope bounds the torque, was held as a headroom of 0 W.
    let ecu_sensor = Grid { sensor_lag_s: &[4.0], dt_s: &[0.1], ..first_cool_down };
    let ecu = promise_breaks(
        &run_within_limits(&Params::default(), &ecu_sensor, "hot and cool at 40 degC, R12 x2, ECU sensor"),
        &Params::default(),
    );
    assert_eq!((ecu.pairs, ecu.plp_slower), (1, 0), "{ecu:?}");
    let mut held_from_the_latch = Params::default();
    held_from_the_latch.plp.headroom_restarts_when_cooled = false;
    let held = first_cool_down_breaks(&held_from_the_latch);
    assert_eq!(held.plp_slower, 1, "held from the latch on, PLP is slower: {held:?}");
    let mut paper_ratio = Params::default();
    paper_ratio.plp.slow_mean_share = 0.0;
    let paper = breaks(&paper_ratio);
    assert!(paper.fluctuation_ratio_below_5 >= 3, "the paper's ratio alone breaks the calm here: {paper:?}");
}
