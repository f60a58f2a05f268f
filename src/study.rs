//! Lap studies: stints over circuits, coolant temperatures and aged motors, each case with
//! the chosen strategies, run in parallel in-process (fmu-core), one row per case.
//!
//! An aged motor is a change of the plant only: the controller keeps the parameters it was
//! given, as a controller in a car whose motor aged would (`derating aging` does the same).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use rayon::prelude::*;
use serde::Serialize;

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
    pub strategy: Strategy,
}

/// The figures of one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyRow {
    pub circuit: String,
    pub length_m: f64,
    pub laps: u32,
    pub coolant_c: f64,
    pub r12_factor: f64,
    pub c2_factor: f64,
    pub strategy: String,
    pub completed: bool,
    pub mean_lap_s: f64,
    pub fluctuation_motor: f64,
    pub fluctuation_generator: f64,
    pub energy_kwh_per_100km: f64,
    pub max_end_winding_c: f64,
    pub max_rotor_c: f64,
    /// Time the end windings spent above critical - 1 K \[s\].
    pub time_above_warning_s: f64,
    /// Time the guard or the last resort limited the torque \[s\].
    pub time_safety_limiting_s: f64,
}

/// Every combination, in the order circuit, coolant, R12, C2, strategy.
pub fn cases(
    tracks: &[Arc<Track>],
    laps: u32,
    coolants_c: &[f64],
    r12_factors: &[f64],
    c2_factors: &[f64],
    strategies: &[Strategy],
) -> Vec<StudyCase> {
    let mut out = Vec::new();
    for track in tracks {
        for &coolant_c in coolants_c {
            for &r12_factor in r12_factors {
                for &c2_factor in c2_factors {
                    for &strategy in strategies {
                        out.push(StudyCase { track: track.clone(), laps, coolant_c, r12_factor, c2_factor, strategy });
                    }
                }
            }
        }
    }
    out
}

/// The controller's parameters of a case: `params` with its stint and coolant.
fn case_params(params: &Params, case: &StudyCase) -> Params {
    let mut p = params.clone();
    p.sim.laps = case.laps;
    p.sim.coolant_inlet_c = case.coolant_c;
    p
}

impl StudyCase {
    /// Whether the case can run: its stint and coolant within the parameters' ranges, its
    /// plant factors positive. A message naming the field otherwise.
    pub fn check(&self, params: &Params) -> Result<(), String> {
        case_params(params, self).validate().map_err(|e| e.to_string())?;
        for (name, factor) in [("r12_factor", self.r12_factor), ("c2_factor", self.c2_factor)] {
            if !(factor.is_finite() && factor > 0.0) {
                return Err(format!("{name} {factor} is not a positive factor"));
            }
        }
        Ok(())
    }
}

/// One case: the controller's parameters are `params` with the case's stint and coolant; the
/// plant's thermal parameters are aged by the case's factors. `tables` must be made from
/// `params` (the coolant does not enter them).
pub fn run_case(params: &Params, tables: &Arc<PlpTables>, case: &StudyCase) -> StudyRow {
    let p = case_params(params, case);
    let mut options = RunOptions::new(case.strategy);
    options.record_every = 0;
    options.tables = Some(tables.clone());
    if case.r12_factor != 1.0 || case.c2_factor != 1.0 {
        let mut plant = p.thermal.clone();
        plant.r12 *= case.r12_factor;
        plant.c2 *= case.c2_factor;
        options.plant_thermal = Some(plant);
    }
    let s = simulate(&p, &case.track, &options, &mut |_| {}).summary;
    let laps_done = s.lap_times_s.len().max(1) as f64;
    StudyRow {
        circuit: case.track.name.clone(),
        length_m: case.track.length(),
        laps: case.laps,
        coolant_c: case.coolant_c,
        r12_factor: case.r12_factor,
        c2_factor: case.c2_factor,
        strategy: case.strategy.name().into(),
        completed: s.completed,
        mean_lap_s: s.lap_times_s.iter().sum::<f64>() / laps_done,
        fluctuation_motor: s.fluctuation_motor,
        fluctuation_generator: s.fluctuation_generator,
        energy_kwh_per_100km: s.energy_kwh_per_100km,
        max_end_winding_c: s.max_temp_c.end_winding,
        max_rotor_c: s.max_temp_c.rotor,
        time_above_warning_s: s.time_above_warning_s,
        time_safety_limiting_s: s.time_safety_limiting_s,
    }
}

/// Runs the cases in parallel; rows come back in the cases' order. `progress` is told the
/// number of finished cases after each one (from any thread).
pub fn run_study(params: &Params, cases: &[StudyCase], progress: &(dyn Fn(usize) + Sync)) -> Vec<StudyRow> {
    let tables = Arc::new(PlpTables::generate(params));
    let done = AtomicUsize::new(0);
    cases
        .par_iter()
        .map(|case| {
            let row = run_case(params, &tables, case);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            row
        })
        .collect()
}
