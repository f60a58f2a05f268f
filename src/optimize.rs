//! PLP optimisation (paper 3.3.4, eqs. 6-8): NSGA-II over (dt_fl, dt_fl,s, f_pv,gen) for
//! (lap time, motor-mode fluctuation number) under energy <= 85 kWh/100 km (paper 4), on one
//! circuit or several at once: the mean lap time over the circuits and the worst circuit's
//! fluctuation number, every circuit within the energy limit and below the critical
//! temperature.

use std::sync::Arc;

use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::metrics::Summary;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use nsga2::{Evaluation, Problem};
use serde::Serialize;

/// Documented search bounds: (name, lower, upper).
pub const BOUNDS: [(&str, f64, f64); 3] =
    [("window_long_s", 10.0, 300.0), ("window_short_s", 1.0, 60.0), ("negative_power_factor", 0.05, 1.0)];

/// The energy limit of paper 4 \[kWh/100 km\].
pub const ENERGY_LIMIT: f64 = 85.0;

/// PLP settings against one or more circuits at once.
pub struct PlpProblem<'a> {
    pub params: &'a Params,
    pub tracks: &'a [Track],
    pub tables: Arc<PlpTables>,
}

/// What one setting gives over all circuits.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Per circuit, in the order of the tracks.
    pub summaries: Vec<Summary>,
    /// Mean over the circuits of their mean lap time \[s\].
    pub mean_lap_s: f64,
    /// Sum of the circuits' total times \[s\] (one circuit: its total time).
    pub total_time_s: f64,
    /// The worst circuit's motor-mode fluctuation number.
    pub worst_fluctuation_motor: f64,
    /// The highest energy use of the circuits \[kWh/100 km\].
    pub max_energy_kwh_per_100km: f64,
    /// The highest end-winding temperature of the circuits \[degC\].
    pub max_end_winding_c: f64,
    pub completed: bool,
}

impl<'a> PlpProblem<'a> {
    pub fn new(params: &'a Params, tracks: &'a [Track]) -> Self {
        Self { params, tracks, tables: Arc::new(PlpTables::generate(params)) }
    }

    /// The parameters with a setting x = (dt_fl, dt_fl,s, f_pv,gen).
    pub fn params_at(&self, x: &[f64]) -> Params {
        let mut params = self.params.clone();
        params.plp.window_long_s = x[0];
        params.plp.window_short_s = x[1];
        params.plp.negative_power_factor = x[2];
        params
    }

    /// How far the setting `x` with its outcome `o` is from feasible (0: feasible): every
    /// circuit within the energy limit and never above the critical temperature, the short
    /// window within the long one, the laps completed.
    pub fn violation(&self, x: &[f64], o: &Outcome) -> f64 {
        let energy: f64 = o.summaries.iter().map(|s| (s.energy_kwh_per_100km - ENERGY_LIMIT).max(0.0)).sum();
        let overheat = (o.max_end_winding_c - self.params.plp.critical_c).max(0.0);
        energy + overheat + (x[1] - x[0]).max(0.0) + if o.completed { 0.0 } else { 1e3 }
    }

    /// The parameters' laps with PLP at the setting, on every circuit.
    pub fn run(&self, x: &[f64]) -> Outcome {
        let params = self.params_at(x);
        let mut options = RunOptions::new(Strategy::Plp);
        options.record_every = 0;
        options.tables = Some(self.tables.clone());
        let summaries: Vec<Summary> =
            self.tracks.iter().map(|track| simulate(&params, track, &options, &mut fmu_core::sim::keep_going).summary).collect();
        let fold = |f: fn(&Summary) -> f64| summaries.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        Outcome {
            mean_lap_s: summaries.iter().map(|s| s.total_time_s / s.lap_times_s.len().max(1) as f64).sum::<f64>()
                / summaries.len().max(1) as f64,
            total_time_s: summaries.iter().map(|s| s.total_time_s).sum(),
            worst_fluctuation_motor: fold(|s| s.fluctuation_motor),
            max_energy_kwh_per_100km: fold(|s| s.energy_kwh_per_100km),
            max_end_winding_c: fold(|s| s.max_temp_c.end_winding),
            completed: summaries.iter().all(|s| s.completed),
            summaries,
        }
    }
}

impl Problem for PlpProblem<'_> {
    fn bounds(&self) -> Vec<(f64, f64)> {
        BOUNDS.iter().map(|&(_, lo, hi)| (lo, hi)).collect()
    }

    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let o = self.run(x);
        let violation = self.violation(x, &o);
        Evaluation {
            objectives: vec![o.mean_lap_s, o.worst_fluctuation_motor],
            violation,
            data: vec![o.max_energy_kwh_per_100km, o.total_time_s, o.max_end_winding_c],
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FrontPoint {
    pub window_long_s: f64,
    pub window_short_s: f64,
    pub negative_power_factor: f64,
    /// Mean over the circuits of their mean lap time \[s\].
    pub mean_lap_s: f64,
    /// Sum of the circuits' total times \[s\].
    pub total_time_s: f64,
    /// The worst circuit's motor-mode fluctuation number.
    pub fluctuation_motor: f64,
    /// The highest energy use of the circuits \[kWh/100 km\].
    pub energy_kwh_per_100km: f64,
    pub max_end_winding_c: f64,
}

/// The knee of a two-objective front: the point farthest from the line through its extremes
/// (objectives normalised to the front's range).
pub fn knee(front: &[FrontPoint]) -> Option<usize> {
    if front.len() < 3 {
        return (!front.is_empty()).then_some(0);
    }
    let (t0, t1) = (front.first()?.mean_lap_s, front.last()?.mean_lap_s);
    let (f_lo, f_hi) =
        front.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.fluctuation_motor), hi.max(p.fluctuation_motor)));
    let norm = |p: &FrontPoint| ((p.mean_lap_s - t0) / (t1 - t0).max(1e-12), (p.fluctuation_motor - f_lo) / (f_hi - f_lo).max(1e-12));
    let (a, b) = (norm(&front[0]), norm(&front[front.len() - 1]));
    let distance =
        |p: (f64, f64)| ((b.1 - a.1) * p.0 - (b.0 - a.0) * p.1 + b.0 * a.1 - b.1 * a.0).abs() / (b.0 - a.0).hypot(b.1 - a.1).max(1e-12);
    (0..front.len()).max_by(|&i, &j| distance(norm(&front[i])).total_cmp(&distance(norm(&front[j]))))
}
