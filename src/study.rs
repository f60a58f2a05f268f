//! Lap studies: stints over circuits, coolant temperatures and aged motors, each case with
//! the chosen strategies, run in parallel in-process (fmu-core), one row per case.
//!
//! An aged motor is a change of the plant only: the controller keeps the parameters it was
//! given, as a controller in a car whose motor aged would (`derating aging` does the same).

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One stint to run.
#[derive(Debug, Clone)]
pub struct StudyCase {
    pub track: Arc<Track>,
    pub laps: u32,
    pub coolant_c: f64,
    /// The plant's R12 over the controller's \[-\].
    pub r12_factor: f64,
    /// The plant's C2 over the controller's \[-\].
    pub c2_factor: f64,
    /// The end-winding sensor's noise (sigma) \[K\] and lag (time constant) \[s\]; the
    /// controller knows its sensor's figures, as an ECU's calibration would.
    pub sensor_noise_k: f64,
    pub sensor_lag_s: f64,
    /// Communication step \[s\] (None: the parameters').
    pub dt_s: Option<f64>,
    pub strategy: Strategy,
}

/// The figures of one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    pub circuit: String,
    pub length_m: f64,
    pub laps: u32,
    pub coolant_c: f64,
    pub r12_factor: f64,
    pub c2_factor: f64,
    pub sensor_noise_k: f64,
    pub sensor_lag_s: f64,
    pub dt_s: f64,
    pub strategy: String,
    pub completed: bool,
    pub mean_lap_s: f64,
    pub fluctuation_motor: f64,
    pub fluctuation_generator: f64,
    /// The least motor fluctuation number a run with the same lowest and highest normalised
    /// torque at every speed could have: what the depth of the derating alone costs (0 in
    /// rows written before it was: unknown).
    #[serde(default)]
    pub fluctuation_motor_floor: f64,
    pub energy_kwh_per_100km: f64,
    pub max_end_winding_c: f64,
    pub max_rotor_c: f64,
    /// Time the end windings spent above critical - 1 K \[s\].
    pub time_above_warning_s: f64,
    /// Time the guard or the last resort limited the torque \[s\].
    pub time_safety_limiting_s: f64,
}

/// What a study varies: every combination of these is a case.
#[derive(Debug, Clone)]
pub struct Grid<'a> {
    pub tracks: &'a [Arc<Track>],
    pub laps: u32,
    pub coolants_c: &'a [f64],
    pub r12_factors: &'a [f64],
    pub c2_factors: &'a [f64],
    pub sensor_noise_k: &'a [f64],
    pub sensor_lag_s: &'a [f64],
    /// Communication steps \[s\]; empty: the parameters' step.
    pub dt_s: &'a [f64],
    pub strategies: &'a [Strategy],
}

impl<'a> Grid<'a> {
    /// The circuits and stint with the nominal everything else: coolant 65 degC, the plant as
    /// the controller knows it, an ideal sensor, the parameters' step.
    pub fn new(tracks: &'a [Arc<Track>], laps: u32, strategies: &'a [Strategy]) -> Self {
        Self {
            tracks,
            laps,
            coolants_c: &[65.0],
            r12_factors: &[1.0],
            c2_factors: &[1.0],
            sensor_noise_k: &[0.0],
            sensor_lag_s: &[0.0],
            dt_s: &[],
            strategies,
        }
    }

    /// Every combination, in the order circuit, coolant, R12, C2, noise, lag, step, strategy.
    pub fn cases(&self) -> Vec<StudyCase> {
        let steps: Vec<Option<f64>> = if self.dt_s.is_empty() { vec![None] } else { self.dt_s.iter().map(|&d| Some(d)).collect() };
        let mut out = Vec::new();
        for track in self.tracks {
            for &coolant_c in self.coolants_c {
                for &r12_factor in self.r12_factors {
                    for &c2_factor in self.c2_factors {
                        for &sensor_noise_k in self.sensor_noise_k {
                            for &sensor_lag_s in self.sensor_lag_s {
                                for &dt_s in &steps {
                                    for &strategy in self.strategies {
                                        out.push(StudyCase {
                                            track: track.clone(),
                                            laps: self.laps,
                                            coolant_c,
                                            r12_factor,
                                            c2_factor,
                                            sensor_noise_k,
                                            sensor_lag_s,
                                            dt_s,
                                            strategy,
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// The controller's parameters of a case: `params` with its stint and coolant.
fn case_params(params: &Params, case: &StudyCase) -> Params {
    let mut p = params.clone();
    p.sim.laps = case.laps;
    p.sim.coolant_inlet_c = case.coolant_c;
    p.sensor.noise_k = case.sensor_noise_k;
    p.sensor.time_constant_s = case.sensor_lag_s;
    if let Some(dt) = case.dt_s {
        p.sim.dt = dt;
    }
    p
}

impl StudyCase {
    /// Whether the case can run: its stint and coolant within the parameters' ranges, its
    /// plant factors positive. A message naming the field otherwise.
    pub fn check(&self, params: &Params) -> Result<(), String> {
        let params = case_params(params, self);
        params.validate().map_err(|e| e.to_string())?;
        aged_plant(&params, self.r12_factor, self.c2_factor).map(|_| ())
    }
}

/// The plant's thermal parameters where they differ from the controller's: `params.thermal`
/// aged by these factors (`ThermalParams::aged`); None where both factors are 1, so that such
/// a run is the nominal one bit for bit.
fn plant_if_aged(params: &Params, r12_factor: f64, c2_factor: f64) -> Option<fmu_core::params::ThermalParams> {
    (r12_factor != 1.0 || c2_factor != 1.0).then(|| params.thermal.aged(r12_factor, c2_factor))
}

/// `plant_if_aged`, checked: a message naming the factor where it is not positive or the aged
/// plant is no motor the model could mean.
pub fn aged_plant(params: &Params, r12_factor: f64, c2_factor: f64) -> Result<Option<fmu_core::params::ThermalParams>, String> {
    for (name, factor) in [("r12_factor", r12_factor), ("c2_factor", c2_factor)] {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(format!("{name} {factor} is not a positive factor"));
        }
    }
    let plant = Params { thermal: params.thermal.aged(r12_factor, c2_factor), ..params.clone() };
    plant.validate().map_err(|e| format!("the aged plant (r12_factor {r12_factor}, c2_factor {c2_factor}): {e}"))?;
    Ok(plant_if_aged(params, r12_factor, c2_factor))
}

/// One case: the controller's parameters are `params` with the case's stint and coolant; the
/// plant's thermal parameters are aged by the case's factors. `tables` must be made from
/// `params` (the coolant does not enter them). None once `stop` says so (it is asked every
/// 2048 steps, milliseconds): a row of part of a stint would not be the case's.
pub fn run_case(params: &Params, tables: &Arc<PlpTables>, case: &StudyCase, stop: &dyn Fn() -> bool) -> Option<StudyRow> {
    // A case queued behind an interrupt is not even built.
    if stop() {
        return None;
    }
    let p = case_params(params, case);
    let mut options = RunOptions::new(case.strategy);
    options.record_every = 0;
    options.tables = Some(tables.clone());
    options.plant_thermal = plant_if_aged(&p, case.r12_factor, case.c2_factor);
    let result = simulate(&p, &case.track, &options, &mut |_| if stop() { ControlFlow::Break(()) } else { ControlFlow::Continue(()) });
    if result.cancelled {
        return None;
    }
    let s = result.summary;
    let laps_done = s.lap_times_s.len().max(1) as f64;
    Some(StudyRow {
        circuit: case.track.name.clone(),
        length_m: case.track.length(),
        laps: case.laps,
        coolant_c: case.coolant_c,
        r12_factor: case.r12_factor,
        c2_factor: case.c2_factor,
        sensor_noise_k: case.sensor_noise_k,
        sensor_lag_s: case.sensor_lag_s,
        dt_s: p.sim.dt,
        strategy: case.strategy.name().into(),
        completed: s.completed,
        mean_lap_s: s.lap_times_s.iter().sum::<f64>() / laps_done,
        fluctuation_motor: s.fluctuation_motor,
        fluctuation_generator: s.fluctuation_generator,
        fluctuation_motor_floor: s.fluctuation_motor_floor,
        energy_kwh_per_100km: s.energy_kwh_per_100km,
        max_end_winding_c: s.max_temp_c.end_winding,
        max_rotor_c: s.max_temp_c.rotor,
        time_above_warning_s: s.time_above_warning_s,
        time_safety_limiting_s: s.time_safety_limiting_s,
    })
}

/// Runs the cases in parallel; rows come back in the cases' order. `progress` is told the
/// number of finished cases after each one (from any thread).
pub fn run_study(params: &Params, cases: &[StudyCase], progress: &(dyn Fn(usize) + Sync)) -> Vec<StudyRow> {
    run_study_until(params, cases, progress, &|| false).expect("never stopped")
}

/// As `run_study`, but once `stop` says so the cases under way stop and those not started are
/// skipped, and then None is returned: an interrupted study ends within milliseconds (it once
/// ran every queued case first, 12 s after Ctrl-C, and then the cases under way, 13 s in
/// the Python test's study of 1000-lap cases).
pub fn run_study_until(
    params: &Params,
    cases: &[StudyCase],
    progress: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Option<Vec<StudyRow>> {
    let tables = Arc::new(PlpTables::generate(params));
    let done = AtomicUsize::new(0);
    let rows: Vec<Option<StudyRow>> = cases
        .par_iter()
        .map(|case| {
            let row = run_case(params, &tables, case, stop)?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            Some(row)
        })
        .collect();
    rows.into_iter().collect()
}

/// The most cases a study runs unless asked for more (`derating study --max-cases`): a
/// 1000 x 1000 grid (2e6 runs, about 20 hours) once started without a word.
pub const DEFAULT_MAX_CASES: usize = 10_000;

/// A rough wall-time estimate of a study \[s\]: about 3 ms a lap of a few kilometres at 10 ms
/// steps on one core of this project's 2-core machine, scaled by step and circuit length.
pub fn estimate_s(cases: &[StudyCase], params: &Params, threads: usize) -> f64 {
    let lap_s: f64 =
        cases.iter().map(|c| 3e-3 * f64::from(c.laps) * (c.track.length() / 3000.0) * (0.01 / c.dt_s.unwrap_or(params.sim.dt))).sum();
    lap_s / threads.max(1) as f64
}

/// How many cases break each promise of the controller (docs/controller.md): the true end
/// windings or rotor more than `PROMISE_TOLERANCE_K` above their limits, a stint not completed, and
/// of the basic/PLP pairs of the same case, PLP slower or, where basic derates (its
/// motor fluctuation number above 100), less than 5x calmer.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PromiseBreaks {
    pub cases: usize,
    pub end_winding_above_limit: usize,
    pub rotor_above_limit: usize,
    pub not_completed: usize,
    pub pairs: usize,
    /// PLP's mean lap slower than basic's (a tie, where neither derates and both drive the
    /// same laps, is none). Serialized under its first name, which Python callers read.
    #[serde(rename = "plp_not_faster")]
    pub plp_slower: usize,
    /// Of those, the most PLP's mean lap is slower \[s\] and that relative to basic's \[%\].
    pub largest_plp_slowdown_s: Option<f64>,
    pub largest_plp_slowdown_percent: Option<f64>,
    /// Of those, the pairs where basic derates (`BASIC_DERATES_ABOVE`); in the others basic
    /// hardly derates, and PLP's predictive cut has no later lap that needs it.
    pub plp_slower_where_basic_derates: usize,
    pub pairs_where_basic_derates: usize,
    pub fluctuation_ratio_below_5: usize,
    /// Of those, the pairs where 5x asks PLP for less than its own floor (basic's number over
    /// 5 below PLP's `fluctuation_motor_floor`): only a shallower cut could meet the promise.
    pub fluctuation_ratio_below_5_under_floor: usize,
    /// Below the promise's aim, 10x.
    pub fluctuation_ratio_below_10: usize,
    /// The smallest basic/PLP motor fluctuation ratio where basic derates.
    pub worst_fluctuation_ratio: Option<f64>,
    /// The PLP rows of the pair with that ratio and of the pair where PLP is slowest against
    /// basic: the cases to run again with their series (`derating simulate`).
    pub least_calm_pair: Option<StudyRow>,
    pub slowest_pair: Option<StudyRow>,
}

/// Cases whose figures put basic and PLP side by side: everything but the strategy equal.
fn same_case(a: &StudyRow, b: &StudyRow) -> bool {
    a.circuit == b.circuit
        && a.laps == b.laps
        && a.coolant_c == b.coolant_c
        && a.r12_factor == b.r12_factor
        && a.c2_factor == b.c2_factor
        && a.sensor_noise_k == b.sensor_noise_k
        && a.sensor_lag_s == b.sensor_lag_s
        && a.dt_s == b.dt_s
}

/// How far above a limit a temperature may go before the promise counts as broken \[K\].
pub const PROMISE_TOLERANCE_K: f64 = 0.05;

/// A basic row's motor fluctuation above this means it derated.
pub const BASIC_DERATES_ABOVE: f64 = 100.0;

/// How many times calmer than basic PLP is promised to be where basic derates, and aims to be.
pub const CALM_PROMISE_RATIO: f64 = 5.0;
pub const CALM_AIM_RATIO: f64 = 10.0;

pub fn promise_breaks(rows: &[StudyRow], params: &Params) -> PromiseBreaks {
    let mut breaks = PromiseBreaks { cases: rows.len(), ..PromiseBreaks::default() };
    for r in rows {
        breaks.end_winding_above_limit += usize::from(r.max_end_winding_c > params.plp.critical_c + PROMISE_TOLERANCE_K);
        breaks.rotor_above_limit += usize::from(r.max_rotor_c > params.plp.rotor.critical_c + PROMISE_TOLERANCE_K);
        breaks.not_completed += usize::from(!r.completed);
    }
    for plp in rows.iter().filter(|r| r.strategy == "plp") {
        let Some(basic) = rows.iter().find(|b| b.strategy == "basic" && same_case(b, plp)) else { continue };
        breaks.pairs += 1;
        let basic_derates = basic.fluctuation_motor > BASIC_DERATES_ABOVE;
        // Where neither derates both drive the same laps: slower is what breaks it.
        if plp.mean_lap_s > basic.mean_lap_s * (1.0 + 1e-9) {
            breaks.plp_slower += 1;
            breaks.plp_slower_where_basic_derates += usize::from(basic_derates);
            let slowdown_s = plp.mean_lap_s - basic.mean_lap_s;
            if breaks.largest_plp_slowdown_s.is_none_or(|largest| slowdown_s > largest) {
                breaks.largest_plp_slowdown_s = Some(slowdown_s);
                breaks.largest_plp_slowdown_percent = Some(100.0 * slowdown_s / basic.mean_lap_s);
                breaks.slowest_pair = Some(plp.clone());
            }
        }
        if basic_derates {
            breaks.pairs_where_basic_derates += 1;
            let ratio = basic.fluctuation_motor / plp.fluctuation_motor;
            breaks.fluctuation_ratio_below_5 += usize::from(ratio < CALM_PROMISE_RATIO);
            breaks.fluctuation_ratio_below_5_under_floor +=
                usize::from(ratio < CALM_PROMISE_RATIO && basic.fluctuation_motor / CALM_PROMISE_RATIO < plp.fluctuation_motor_floor);
            breaks.fluctuation_ratio_below_10 += usize::from(ratio < CALM_AIM_RATIO);
            if breaks.worst_fluctuation_ratio.is_none_or(|worst| ratio < worst) {
                breaks.worst_fluctuation_ratio = Some(ratio);
                breaks.least_calm_pair = Some(plp.clone());
            }
        }
    }
    breaks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(circuit: &str, strategy: &str, mean_lap_s: f64, fluctuation_motor: f64) -> StudyRow {
        StudyRow {
            circuit: circuit.into(),
            length_m: 3000.0,
            laps: 10,
            coolant_c: 65.0,
            r12_factor: 1.0,
            c2_factor: 1.0,
            sensor_noise_k: 0.0,
            sensor_lag_s: 0.0,
            dt_s: 0.01,
            strategy: strategy.into(),
            completed: true,
            mean_lap_s,
            fluctuation_motor,
            fluctuation_generator: fluctuation_motor,
            fluctuation_motor_floor: 0.0,
            energy_kwh_per_100km: 70.0,
            max_end_winding_c: 178.0,
            max_rotor_c: 140.0,
            time_above_warning_s: 0.0,
            time_safety_limiting_s: 0.0,
        }
    }

    /// The breaks name how far the worst pair is off, not only how many pairs are.
    #[test]
    fn promise_breaks_count_and_measure_the_slower_and_less_calm_pairs() {
        let rows = [
            // PLP 2 ms a lap slower, 8x calmer: slower, under the aim of 10.
            row("a", "basic", 60.000, 800.0),
            row("a", "plp", 60.002, 100.0),
            // PLP 1 ms a lap slower, 4x calmer.
            row("b", "basic", 50.000, 400.0),
            row("b", "plp", 50.001, 100.0),
            // Neither derates: the same laps are no break.
            row("c", "basic", 40.0, 0.0),
            row("c", "plp", 40.0, 0.0),
            // 4.5x calmer, and 5x (90) asks less than the depth of PLP's cut alone (95).
            row("d", "basic", 70.0, 450.0),
            StudyRow { fluctuation_motor_floor: 95.0, ..row("d", "plp", 69.0, 100.0) },
            // Basic hardly derates, PLP 1 ms a lap slower: slower, not where basic derates.
            row("e", "basic", 45.000, 40.0),
            row("e", "plp", 45.001, 10.0),
        ];
        let breaks = promise_breaks(&rows, &Params::default());
        assert_eq!((breaks.pairs, breaks.plp_slower, breaks.pairs_where_basic_derates), (5, 3, 3));
        assert_eq!(breaks.plp_slower_where_basic_derates, 2);
        assert!((breaks.largest_plp_slowdown_s.unwrap() - 0.002).abs() < 1e-9);
        assert!((breaks.largest_plp_slowdown_percent.unwrap() - 100.0 * 0.002 / 60.0).abs() < 1e-9);
        assert_eq!((breaks.fluctuation_ratio_below_5, breaks.fluctuation_ratio_below_10), (2, 3));
        assert_eq!(breaks.fluctuation_ratio_below_5_under_floor, 1, "b's PLP (floor 0) could meet 5x");
        assert_eq!(breaks.worst_fluctuation_ratio, Some(4.0));
        // The pairs to run again are PLP's rows of those cases.
        let circuit_of = |row: &Option<StudyRow>| row.as_ref().map(|r| (r.circuit.clone(), r.strategy.clone()));
        assert_eq!(circuit_of(&breaks.slowest_pair), Some(("a".into(), "plp".into())));
        assert_eq!(circuit_of(&breaks.least_calm_pair), Some(("b".into(), "plp".into())));
        let calm = promise_breaks(&rows[4..6], &Params::default());
        assert_eq!((calm.slowest_pair, calm.least_calm_pair), (None, None));
    }
}
