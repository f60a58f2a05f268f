//! PLP optimisation (paper 3.3.4, eqs. 6-8): NSGA-II over (dt_fl, dt_fl,s, f_pv,gen) for
//! (total time, motor-mode fluctuation number) under energy <= 85 kWh/100 km (paper 4).

use std::sync::Arc;

use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::metrics::Summary;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use nsga2::{Evaluation, Problem};
use serde::Serialize;

/// Documented search bounds: (name, lower, upper).
pub const BOUNDS: [(&str, f64, f64); 3] = [("window_long_s", 10.0, 300.0), ("window_short_s", 1.0, 60.0), ("negative_power_factor", 0.05, 1.0)];

/// The energy limit of paper 4 [kWh/100 km].
pub const ENERGY_LIMIT: f64 = 85.0;

pub struct PlpProblem<'a> {
    pub params: &'a Params,
    pub track: &'a Track,
    pub tables: Arc<PlpTables>,
}

impl<'a> PlpProblem<'a> {
    pub fn new(params: &'a Params, track: &'a Track) -> Self {
        Self { params, track, tables: Arc::new(PlpTables::generate(params)) }
    }

    /// Five laps (or the parameters' number) with PLP at the given settings.
    pub fn run(&self, x: &[f64]) -> Summary {
        let mut params = self.params.clone();
        params.plp.window_long_s = x[0];
        params.plp.window_short_s = x[1];
        params.plp.negative_power_factor = x[2];
        let mut options = RunOptions::new(Strategy::Plp);
        options.record_every = 0;
        options.tables = Some(self.tables.clone());
        simulate(&params, self.track, &options, &mut |_| {}).summary
    }
}

impl Problem for PlpProblem<'_> {
    fn bounds(&self) -> Vec<(f64, f64)> {
        BOUNDS.iter().map(|&(_, lo, hi)| (lo, hi)).collect()
    }

    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let s = self.run(x);
        // the short window must fit in the long one; the laps must be completed
        let violation = (s.energy_kwh_per_100km - ENERGY_LIMIT).max(0.0) + (x[1] - x[0]).max(0.0) + if s.completed { 0.0 } else { 1e3 };
        Evaluation { objectives: vec![s.total_time_s, s.fluctuation_motor], violation, data: vec![s.energy_kwh_per_100km] }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FrontPoint {
    pub window_long_s: f64,
    pub window_short_s: f64,
    pub negative_power_factor: f64,
    pub total_time_s: f64,
    pub fluctuation_motor: f64,
    pub energy_kwh_per_100km: f64,
}

/// The knee of a two-objective front: the point farthest from the line through its extremes
/// (objectives normalised to the front's range).
pub fn knee(front: &[FrontPoint]) -> Option<usize> {
    if front.len() < 3 {
        return (!front.is_empty()).then_some(0);
    }
    let (t0, t1) = (front.first()?.total_time_s, front.last()?.total_time_s);
    let (f_lo, f_hi) = front.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.fluctuation_motor), hi.max(p.fluctuation_motor)));
    let norm = |p: &FrontPoint| ((p.total_time_s - t0) / (t1 - t0).max(1e-12), (p.fluctuation_motor - f_lo) / (f_hi - f_lo).max(1e-12));
    let (a, b) = (norm(&front[0]), norm(&front[front.len() - 1]));
    let distance = |p: (f64, f64)| ((b.1 - a.1) * p.0 - (b.0 - a.0) * p.1 + b.0 * a.1 - b.1 * a.0).abs() / (b.0 - a.0).hypot(b.1 - a.1).max(1e-12);
    (0..front.len()).max_by(|&i, &j| distance(norm(&front[i])).total_cmp(&distance(norm(&front[j]))))
}
