//! Fitting the 4-node thermal network to test-bench data (paper 2.3.2, eqs. 1-3): NSGA-II
//! over p = (R12, R13, R23, R34_l, R34_h, C2, C3, C4, f_fe) for y = (F_ew, F_rt), and the
//! validation figures of the paper's Table 1 on a second load cycle.

use std::path::Path;

use fmu_core::bench::BenchRow;
use fmu_core::motor::Motor;
use fmu_core::params::{MotorParams, ThermalParams};
use fmu_core::thermal::{NodeTemps, ThermalNetwork};
use nsga2::{Evaluation, Problem};
use serde::Serialize;

/// Documented bounds of the nine parameters: (name, lower, upper).
pub const BOUNDS: [(&str, f64, f64); 9] = [
    ("r12", 0.02, 0.3),
    ("r13", 0.003, 0.05),
    ("r23", 0.01, 0.2),
    ("r34_low", 0.01, 0.3),
    ("r34_high", 0.005, 0.2),
    ("c2", 300.0, 6000.0),
    ("c3", 3000.0, 40000.0),
    ("c4", 2000.0, 30000.0),
    ("iron_stator_share", 0.5, 1.0),
];

/// One bench log: columns time_s, speed_rpm, torque_nm, coolant_c, end_winding_c, rotor_c.
#[derive(Debug, Clone, Default)]
pub struct Measurements {
    pub time_s: Vec<f64>,
    pub speed_rpm: Vec<f64>,
    pub torque_nm: Vec<f64>,
    pub coolant_c: Vec<f64>,
    pub end_winding_c: Vec<f64>,
    pub rotor_c: Vec<f64>,
}

impl Measurements {
    pub fn push(&mut self, r: &BenchRow) {
        self.time_s.push(r.time_s);
        self.speed_rpm.push(r.speed_rpm);
        self.torque_nm.push(r.torque_nm);
        self.coolant_c.push(r.coolant_c);
        self.end_winding_c.push(r.end_winding_c);
        self.rotor_c.push(r.rotor_c);
    }

    pub fn read(path: &Path) -> Result<Self, String> {
        let mut reader = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut m = Measurements::default();
        for (line, row) in reader.deserialize::<BenchRow>().enumerate() {
            let r = row.map_err(|e| format!("{}: line {}: {e}", path.display(), line + 2))?;
            let values = [r.time_s, r.speed_rpm, r.torque_nm, r.coolant_c, r.end_winding_c, r.rotor_c];
            if values.iter().any(|v| !v.is_finite()) || m.time_s.last().is_some_and(|&t| r.time_s <= t) {
                return Err(format!("{}: line {}: values must be finite and time increasing", path.display(), line + 2));
            }
            m.push(&r);
        }
        if m.time_s.len() < 2 {
            return Err(format!("{}: fewer than two rows", path.display()));
        }
        Ok(m)
    }
}

/// The nine fit parameters applied to thermal and motor parameters.
pub fn apply(p: &[f64], motor: &MotorParams) -> (ThermalParams, MotorParams) {
    (
        ThermalParams { r12: p[0], r13: p[1], r23: p[2], r34_low: p[3], r34_high: p[4], c2: p[5], c3: p[6], c4: p[7] },
        MotorParams { iron_stator_share: p[8], ..motor.clone() },
    )
}

/// The 4-node model's end-winding and rotor temperatures at each row, driven by the logged
/// speed, torque and coolant temperature (held over each interval), from the first row's
/// coolant temperature.
pub fn simulate(m: &Measurements, thermal: &ThermalParams, motor: &MotorParams) -> (Vec<f64>, Vec<f64>) {
    let motor = Motor::new(motor.clone());
    let net = ThermalNetwork::new(thermal.clone(), motor.p.max_speed_rpm);
    let mut temps = NodeTemps::uniform(m.coolant_c[0]);
    let n = m.time_s.len();
    let (mut ew, mut rt) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        ew.push(temps.end_winding_c);
        rt.push(temps.rotor_c);
        if k + 1 < n {
            let losses = motor.losses(m.torque_nm[k], m.speed_rpm[k], temps.copper());
            net.step(&mut temps, &losses, m.speed_rpm[k], m.coolant_c[k], m.time_s[k + 1] - m.time_s[k]);
        }
    }
    (ew, rt)
}

fn mean_squared(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len() as f64
}

pub struct FitProblem<'a> {
    pub measurements: &'a Measurements,
    /// The loss model (all but f_fe is taken as known from the bench).
    pub motor: MotorParams,
}

impl Problem for FitProblem<'_> {
    fn bounds(&self) -> Vec<(f64, f64)> {
        BOUNDS.iter().map(|&(_, lo, hi)| (lo, hi)).collect()
    }

    /// F_ew and F_rt as mean squared deviations \[K^2\] (eq. 3; the mean only scales the sum).
    fn evaluate(&self, p: &[f64]) -> Evaluation {
        let (thermal, motor) = apply(p, &self.motor);
        let (ew, rt) = simulate(self.measurements, &thermal, &motor);
        let f_ew = mean_squared(&ew, &self.measurements.end_winding_c);
        let f_rt = mean_squared(&rt, &self.measurements.rotor_c);
        let objectives = if f_ew.is_finite() && f_rt.is_finite() { vec![f_ew, f_rt] } else { vec![f64::MAX, f64::MAX] };
        Evaluation::feasible(objectives)
    }
}

/// The front point the fit settles on: the smallest sum of the two RMS deviations \[K\].
pub fn compromise(front: &[(Vec<f64>, [f64; 2])]) -> Option<usize> {
    (0..front.len()).min_by(|&a, &b| {
        let score = |i: usize| front[i].1[0].sqrt() + front[i].1[1].sqrt();
        score(a).total_cmp(&score(b))
    })
}

/// The paper's Table 1: deviations at the maximum temperature and mean deviations \[K\].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Validation {
    pub max_temp_deviation_end_winding_k: f64,
    pub max_temp_deviation_rotor_k: f64,
    pub mean_deviation_end_winding_k: f64,
    pub mean_deviation_rotor_k: f64,
}

pub fn validate(m: &Measurements, thermal: &ThermalParams, motor: &MotorParams) -> (Validation, Vec<f64>, Vec<f64>) {
    let (ew, rt) = simulate(m, thermal, motor);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean_abs = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64;
    let v = Validation {
        max_temp_deviation_end_winding_k: (max(&ew) - max(&m.end_winding_c)).abs(),
        max_temp_deviation_rotor_k: (max(&rt) - max(&m.rotor_c)).abs(),
        mean_deviation_end_winding_k: mean_abs(&ew, &m.end_winding_c),
        mean_deviation_rotor_k: mean_abs(&rt, &m.rotor_c),
    };
    (v, ew, rt)
}

/// A virtual-bench log: the vehicle model drives `laps` PLP laps of `track` in-process (10 ms
/// steps), its motor speed and torque drive the bench, which logs every 0.1 s.
pub fn bench_log(params: &fmu_core::Params, track: &fmu_core::track::Track, seed: u64) -> Vec<fmu_core::bench::BenchRow> {
    use fmu_core::derating::Strategy;
    use fmu_core::sim::{simulate as run_laps, RunOptions};
    let result = run_laps(params, track, &RunOptions::new(Strategy::Plp), &mut fmu_core::sim::keep_going);
    let cycle: Vec<(f64, f64)> = result.series.iter().map(|s| (s.motor_speed_rpm, s.motor_torque_nm)).collect();
    let motor = Motor::new(params.motor.clone());
    let every = (0.1 / params.sim.dt).round().max(1.0) as usize;
    fmu_core::bench::run_bench(
        &fmu_core::bench::BenchParams::default(),
        &motor,
        &cycle,
        params.sim.dt,
        params.sim.coolant_inlet_c,
        every,
        seed,
    )
}
