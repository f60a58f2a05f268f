//! The end-winding temperature sensor of a real motor: a first-order lag (the thermistor
//! sits in the winding's insulation) and Gaussian noise, reproducible from a seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::params::SensorParams;

/// A first-order lag y' = (u - y) / tau over a step of `h` whose input moves linearly from
/// `u_start` to `u_end`: the exact solution, so the sensor and the controller's model of it
/// agree whatever the step. `tau = 0` follows the input.
pub fn first_order_lag(y: f64, u_start: f64, u_end: f64, h: f64, tau: f64) -> f64 {
    if tau <= 0.0 || h <= 0.0 {
        return if tau <= 0.0 { u_end } else { y };
    }
    let decay = (-h / tau).exp();
    // y(h) = u_end + (y - u_start) e^(-h/tau) - (u_end - u_start) (tau/h) (1 - e^(-h/tau))
    u_end + (y - u_start) * decay - (u_end - u_start) * (tau / h) * (1.0 - decay)
}

/// What a reading depends on besides the parameters: what an FMU state captures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorState {
    /// The lagged temperature \[degC\].
    pub lagged_c: f64,
    /// Readings taken so far: the index of the next noise sample.
    pub readings: u64,
    /// The noise on the current reading \[K\].
    pub noise_k: f64,
}

#[derive(Debug, Clone)]
pub struct EndWindingSensor {
    p: SensorParams,
    pub state: SensorState,
}

impl EndWindingSensor {
    /// A sensor that has settled at `initial_c`.
    pub fn new(p: &SensorParams, initial_c: f64) -> Self {
        let mut sensor = Self { p: p.clone(), state: SensorState { lagged_c: initial_c, readings: 0, noise_k: 0.0 } };
        sensor.state.noise_k = sensor.noise(0);
        sensor
    }

    /// The reading now \[degC\].
    pub fn reading_c(&self) -> f64 {
        self.state.lagged_c + self.state.noise_k
    }

    /// Follows the true temperature over a step from `true_start_c` to `true_end_c`.
    pub fn step(&mut self, true_start_c: f64, true_end_c: f64, h: f64) {
        self.state.lagged_c = first_order_lag(self.state.lagged_c, true_start_c, true_end_c, h, self.p.time_constant_s);
        self.state.readings += 1;
        self.state.noise_k = self.noise(self.state.readings);
    }

    /// The noise of reading `index`: one stream per seed, one sample per reading, so a
    /// restored state reads on as the run it came from.
    fn noise(&self, index: u64) -> f64 {
        if self.p.noise_k == 0.0 {
            return 0.0;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(u64::from(self.p.seed));
        rng.set_stream(index);
        let z: f64 = StandardNormal.sample(&mut rng);
        self.p.noise_k * z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lag_is_exact_for_a_ramp_and_noise_repeats_by_seed() {
        // A ramp of 1 K/s through a lag of 4 s settles 4 K behind it.
        let mut y = 0.0;
        for k in 0..10_000 {
            let t = k as f64 * 0.01;
            y = first_order_lag(y, t, t + 0.01, 0.01, 4.0);
        }
        assert!((100.0 - y - 4.0).abs() < 1e-6, "{y}");
        let p = SensorParams { time_constant_s: 0.0, noise_k: 1.0, seed: 7 };
        let run = |p: &SensorParams| {
            let mut s = EndWindingSensor::new(p, 65.0);
            (0..2000)
                .map(|_| {
                    s.step(65.0, 65.0, 0.01);
                    s.reading_c() - 65.0
                })
                .collect::<Vec<f64>>()
        };
        let (a, b) = (run(&p), run(&p));
        assert_eq!(a, b);
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let sigma = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        assert!(mean.abs() < 0.1 && (sigma - 1.0).abs() < 0.05, "mean {mean}, sigma {sigma}");
        assert_ne!(a, run(&SensorParams { seed: 8, ..p }));
    }
}
