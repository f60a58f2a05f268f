//! The paper's outcome for our car, seen from outside the models: five laps, both strategies.

use fmu_core::derating::Strategy;
use fmu_core::metrics::Summary;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;

fn run(params: &Params, strategy: Strategy) -> Summary {
    let mut options = RunOptions::new(strategy);
    options.record_every = 0;
    simulate(params, &Track::default_circuit(), &options, &mut fmu_core::sim::keep_going).summary
}

#[test]
fn five_laps_reproduce_the_papers_findings() {
    let params = Params::default();
    let basic = run(&params, Strategy::Basic);
    let plp = run(&params, Strategy::Plp);
    for s in [&basic, &plp] {
        assert!(s.completed && s.lap_times_s.len() == 5, "{s:?}");
        // derating first active early in lap 3: within its first half
        let lap3_start: f64 = s.lap_times_s[..2].iter().sum();
        let since = s.derating_active_since_s.expect("derating becomes active");
        assert!(
            since > lap3_start && since < lap3_start + 0.5 * s.lap_times_s[2],
            "{}: derating from {since} s, lap 3 from {lap3_start} s",
            s.strategy
        );
        assert!(s.max_temp_c.end_winding <= 181.0, "{}: {}", s.strategy, s.max_temp_c.end_winding);
    }
    assert!(plp.total_time_s < basic.total_time_s, "PLP {} s vs basic {} s", plp.total_time_s, basic.total_time_s);
    assert!(plp.fluctuation_motor <= basic.fluctuation_motor / 5.0, "PLP {} vs basic {}", plp.fluctuation_motor, basic.fluctuation_motor);
    assert!(plp.energy_kwh_per_100km > basic.energy_kwh_per_100km);
    // without derating the motor would overheat: derating is needed at all
    let free = run(&params, Strategy::None);
    assert!(free.max_temp_c.end_winding > 190.0);
}

#[test]
fn a_ten_times_finer_step_moves_the_total_time_by_less_than_a_permille() {
    let mut params = Params::default();
    for strategy in [Strategy::Basic, Strategy::Plp] {
        params.sim.dt = 0.01;
        let coarse = run(&params, strategy).total_time_s;
        params.sim.dt = 0.001;
        let fine = run(&params, strategy).total_time_s;
        assert!(((coarse - fine) / fine).abs() < 1e-3, "{strategy:?}: {coarse} vs {fine}");
    }
}

#[test]
fn the_learnt_mismatch_keeps_an_aged_motor_off_the_last_resort() {
    let nominal_params = Params::default();
    let mut aged = nominal_params.thermal.clone();
    aged.r12 *= 1.2;
    let run_aged = |learning: bool| {
        let mut params = nominal_params.clone();
        params.estimator.set_learning(learning);
        let mut options = RunOptions::new(Strategy::Plp);
        options.plant_thermal = Some(aged.clone());
        simulate(&params, &Track::default_circuit(), &options, &mut fmu_core::sim::keep_going)
    };
    let nominal = run(&nominal_params, Strategy::Plp);
    let without = run_aged(false);
    let with = run_aged(true);
    let last_resort = nominal_params.plp.last_resort.start_c;
    assert!(without.summary.max_temp_c.end_winding >= last_resort, "{}", without.summary.max_temp_c.end_winding);
    assert!(with.summary.max_temp_c.end_winding < last_resort, "{}", with.summary.max_temp_c.end_winding);
    // Learning also keeps it calmer: without it the last resort's closed loop makes the torque
    // fluctuate more (1.25x since the transient headroom, which leaves the unlearnt motor
    // less time on the last resort: 3.8 s instead of 9.4; 1.9x before it).
    assert!(without.summary.fluctuation_motor > 1.1 * with.summary.fluctuation_motor);
    assert!(with.summary.fluctuation_motor < 2.0 * nominal.fluctuation_motor);
    // The aged plant sheds less heat than the model: the estimator finds the heat it lacks.
    let mismatch = with.series.last().unwrap().mismatch_heat_w;
    assert!(mismatch > 50.0, "{mismatch} W");
}
