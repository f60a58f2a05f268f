//! A virtual test bench, documented as synthetic: there is no public bench data for this
//! motor, so "measurements" come from a finer thermal network than the 4-node model (end
//! winding split into hot spot and outer part, slot winding, stator teeth and yoke, housing,
//! rotor core and magnets), with first-order sensor lag and Gaussian sensor noise. Fitting
//! the 4-node model to it has to compensate the model error, as in paper 2.3.2.

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::motor::{CopperTemps, Motor};
use crate::thermal::exact_step;

const NODES: usize = 8;
// node indices
const EW_HOT: usize = 0;
const EW_OUTER: usize = 1;
const SLOT: usize = 2;
const TEETH: usize = 3;
const YOKE: usize = 4;
const HOUSING: usize = 5;
const ROTOR: usize = 6;
const MAGNETS: usize = 7;

/// The bench's network and sensors. Values are invented to be plausible for a 206 kW PMSM
/// and to differ in structure from the 4-node model.
#[derive(Debug, Clone)]
pub struct BenchParams {
    pub capacities: [f64; NODES],
    /// (node a, node b, resistance K/W); `None` for b is the coolant.
    pub resistances: Vec<(usize, Option<usize>, f64)>,
    /// Air gap teeth-rotor: at 0 rpm and at maximum speed \[K/W\].
    pub air_gap: (f64, f64),
    /// Share of the end-winding copper loss at the hot spot.
    pub hot_spot_share: f64,
    /// Share of the stator iron loss in the teeth (the rest in the yoke).
    pub teeth_iron_share: f64,
    /// Sensor time constants \[s\] and noise standard deviations \[K\]: end winding, rotor.
    pub sensor_lag_s: (f64, f64),
    pub sensor_noise_k: (f64, f64),
}

impl Default for BenchParams {
    fn default() -> Self {
        Self {
            capacities: [600.0, 1000.0, 3000.0, 3500.0, 5500.0, 8000.0, 5600.0, 2000.0],
            resistances: vec![
                (EW_HOT, Some(EW_OUTER), 0.015),
                (EW_OUTER, Some(HOUSING), 0.05),
                (EW_HOT, Some(SLOT), 0.06),
                (EW_OUTER, Some(SLOT), 0.08),
                (SLOT, Some(TEETH), 0.012),
                (TEETH, Some(YOKE), 0.005),
                (YOKE, Some(HOUSING), 0.004),
                (HOUSING, None, 0.004),
                (ROTOR, Some(MAGNETS), 0.008),
                (ROTOR, Some(HOUSING), 0.5),
            ],
            air_gap: (0.075, 0.028),
            hot_spot_share: 0.45,
            teeth_iron_share: 0.6,
            sensor_lag_s: (2.0, 4.0),
            sensor_noise_k: (0.3, 0.5),
        }
    }
}

/// One sample of the bench log.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct BenchRow {
    pub time_s: f64,
    pub speed_rpm: f64,
    pub torque_nm: f64,
    pub coolant_c: f64,
    pub end_winding_c: f64,
    pub rotor_c: f64,
}

/// Runs the bench over a load cycle of (speed rpm, torque N*m) samples `dt` apart, logging
/// every `sample_every`-th step. Deterministic for a seed.
pub fn run_bench(
    bench: &BenchParams,
    motor: &Motor,
    cycle: &[(f64, f64)],
    dt: f64,
    coolant_c: f64,
    sample_every: usize,
    seed: u64,
) -> Vec<BenchRow> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise_ew = Normal::new(0.0, bench.sensor_noise_k.0).expect("finite sigma");
    let noise_rt = Normal::new(0.0, bench.sensor_noise_k.1).expect("finite sigma");
    let c = SVector::<f64, NODES>::from_row_slice(&bench.capacities);
    let mut x = SVector::<f64, NODES>::repeat(coolant_c);
    let (mut sensor_ew, mut sensor_rt) = (coolant_c, coolant_c);
    let lag = |tau: f64| 1.0 - (-dt / tau).exp();
    let (lag_ew, lag_rt) = (lag(bench.sensor_lag_s.0), lag(bench.sensor_lag_s.1));
    let mut rows = Vec::with_capacity(cycle.len() / sample_every.max(1) + 1);
    for (k, &(speed_rpm, torque)) in cycle.iter().enumerate() {
        if k % sample_every.max(1) == 0 {
            rows.push(BenchRow {
                time_s: k as f64 * dt,
                speed_rpm,
                torque_nm: torque,
                coolant_c,
                end_winding_c: sensor_ew + noise_ew.sample(&mut rng),
                rotor_c: sensor_rt + noise_rt.sample(&mut rng),
            });
        }
        // The same loss model, spread over the finer nodes, copper at each node's temperature:
        // end_winding_loss is share * R(T) * I^2, so slot copper is (1 - share) / share of it.
        let share = motor.p.end_winding_share;
        let slot_copper = (1.0 - share) / share * motor.end_winding_loss(torque, speed_rpm, x[SLOT]);
        let all = motor.losses(torque, speed_rpm, CopperTemps { end_winding_c: x[EW_HOT], stator_c: x[SLOT] });
        let magnets = motor.magnet_loss(torque, speed_rpm);
        let stator_iron = all.stator - slot_copper;
        let mut p = SVector::<f64, NODES>::zeros();
        p[EW_HOT] = bench.hot_spot_share * motor.end_winding_loss(torque, speed_rpm, x[EW_HOT]);
        p[EW_OUTER] = (1.0 - bench.hot_spot_share) * motor.end_winding_loss(torque, speed_rpm, x[EW_OUTER]);
        p[SLOT] = slot_copper;
        p[TEETH] = bench.teeth_iron_share * stator_iron;
        p[YOKE] = (1.0 - bench.teeth_iron_share) * stator_iron;
        p[ROTOR] = all.rotor - magnets;
        p[MAGNETS] = magnets;
        let (g, coupling) = conductances(bench, speed_rpm / motor.p.max_speed_rpm);
        exact_step(&g, &(coupling * coolant_c + p), &c, &mut x, dt);
        sensor_ew += lag_ew * (x[EW_HOT] - sensor_ew);
        sensor_rt += lag_rt * (x[MAGNETS] - sensor_rt);
    }
    rows
}

fn conductances(bench: &BenchParams, speed_fraction: f64) -> (SMatrix<f64, NODES, NODES>, SVector<f64, NODES>) {
    let mut g = SMatrix::<f64, NODES, NODES>::zeros();
    let mut coupling = SVector::<f64, NODES>::zeros();
    let air_gap = bench.air_gap.0 + (bench.air_gap.1 - bench.air_gap.0) * speed_fraction.clamp(0.0, 1.0);
    let links = bench.resistances.iter().copied().chain(std::iter::once((TEETH, Some(ROTOR), air_gap)));
    for (a, b, r) in links {
        let k = 1.0 / r;
        g[(a, a)] += k;
        match b {
            Some(b) => {
                g[(b, b)] += k;
                g[(a, b)] -= k;
                g[(b, a)] -= k;
            }
            None => coupling[a] += k,
        }
    }
    (g, coupling)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::MotorParams;

    #[test]
    fn bench_heats_under_load_and_is_deterministic() {
        let motor = Motor::new(MotorParams::default());
        let cycle: Vec<(f64, f64)> = (0..30_000).map(|k| if (k / 1000) % 2 == 0 { (6000.0, 220.0) } else { (12000.0, -80.0) }).collect();
        let a = run_bench(&BenchParams::default(), &motor, &cycle, 0.01, 65.0, 10, 1);
        let b = run_bench(&BenchParams::default(), &motor, &cycle, 0.01, 65.0, 10, 1);
        assert_eq!(a.len(), 3000);
        assert_eq!(a.last().unwrap().end_winding_c, b.last().unwrap().end_winding_c);
        assert!(a.last().unwrap().end_winding_c > 120.0 && a.last().unwrap().rotor_c > 70.0);
        // heat balance: with no load the bench stays at the coolant temperature (+ noise)
        let idle = run_bench(&BenchParams::default(), &motor, &vec![(0.0, 0.0); 1000], 0.01, 65.0, 10, 2);
        assert!(idle.iter().all(|r| (r.end_winding_c - 65.0).abs() < 3.0));
    }
}
