//! The controller's state estimator: what an ECU knows of its motor's temperatures.
//!
//! A car measures the end windings through a lagging, noisy sensor and has no rotor sensor.
//! The estimator runs the controller's own thermal network on its own loss model (the
//! torque, the speed and the estimated copper temperatures) and corrects it with each
//! reading through a Kalman filter. Its state is
//!
//! | index | what | unit |
//! | --- | --- | --- |
//! | 0, 1, 2 | end windings, stator, rotor | degC |
//! | 3 | the sensor's own (lagged) temperature | degC |
//! | 4 | the heat the plant's end windings get beyond the model: the heat mismatch | W |
//! | 5 | the relative error of the model's end-winding heat capacity: the plant's is the model's times (1 + this) | 1 |
//!
//! Together they are the one estimate of how the motor differs from the controller's model:
//! the table, the guard and the headroom all use it. The capacity error has a state of its
//! own because as heat it would be a heat that goes with the warming rate: a plant of 70 %
//! of the model's capacity warming at 1 K/s reads as some 350 W more heat, which a table (a
//! steady state) must not be corrected by. The two are told apart by the sign of the
//! warming: extra heat stays when the end windings cool, a smaller capacity turns into less
//! heat then. The mean is stepped exactly (the network's exact step with the estimated
//! capacity, the sensor's exact lag); the covariance with the transition at the mid speed
//! and the capacity rounded to `CAPACITY_TRANSITION_STEP` (recomputed when either changes),
//! the capacity's column linearised at each step's warming rate
//! (an extended Kalman filter). With a noise-free sensor without lag the estimate of the end
//! windings is the reading.

use nalgebra::{SMatrix, SVector, U5};
use serde::{Deserialize, Serialize};

use crate::motor::{CopperTemps, Motor, NodeLosses};
use crate::params::{EstimatorParams, SensorParams};
use crate::sensor::first_order_lag;
use crate::thermal::{exact_step, NodeTemps, ThermalNetwork};

/// The estimator's state size: the network's three nodes, the sensor, the two mismatches.
const STATES: usize = 6;
type Vector = SVector<f64, STATES>;
type Matrix = SMatrix<f64, STATES, STATES>;
/// The linear part of the state: every state but the capacity error.
type LinearMatrix = SMatrix<f64, 5, 5>;

const END_WINDING: usize = 0;
const STATOR: usize = 1;
const ROTOR: usize = 2;
const SENSOR: usize = 3;
const MISMATCH: usize = 4;
const CAPACITY: usize = 5;

/// The capacity error stays within these bounds: a plant with a quarter of the model's
/// end-winding capacity or three times it is another motor, not an aged one.
const CAPACITY_ERROR_RANGE: (f64, f64) = (-0.75, 2.0);

/// The covariance's transition is computed for the estimated capacity factor rounded to this.
const CAPACITY_TRANSITION_STEP: f64 = 0.02;

/// How uncertain the initial temperatures are: the motor is assumed soaked at its initial
/// temperature, within a few kelvin \[K^2\].
const INITIAL_VARIANCE_K2: f64 = 4.0;

/// What the controller reads at an instant besides speed and coolant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readings {
    /// The end-winding sensor \[degC\].
    pub end_winding_c: f64,
    /// A rotor sensor, where the motor has one \[degC\].
    pub rotor_c: Option<f64>,
}

/// The losses of a step, where the motor measures them \[W\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredLosses {
    pub end_winding_w: f64,
    pub rotor_w: f64,
}

/// The estimate at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub temps: NodeTemps,
    /// Heat the plant's end windings get beyond the model \[W\].
    pub mismatch_w: f64,
    /// Standard deviation of the end windings' estimate \[K\]: how far the truth may be.
    pub end_winding_sigma_k: f64,
    /// Standard deviation of the rotor's estimate \[K\] (it has no sensor: this is how well
    /// the end windings' readings pin it down through the model).
    pub rotor_sigma_k: f64,
    /// The plant's end-winding heat capacity over the model's \[-\].
    pub end_winding_capacity_factor: f64,
}

impl Estimate {
    /// The controller's thermal network `model` with the end-winding capacity the estimate
    /// believes the plant has: what the estimator steps and the predictions run on.
    pub fn believed_plant(&self, model: &ThermalNetwork) -> ThermalNetwork {
        model.with_end_winding_capacity(self.end_winding_capacity_factor)
    }
}

#[cfg(test)]
impl Estimate {
    /// An estimate of these temperatures that is certain and finds the plant to be the model
    /// (no heat mismatch, the model's capacity): what the parts' unit tests start from.
    pub fn exact(temps: NodeTemps) -> Self {
        Self { temps, mismatch_w: 0.0, end_winding_sigma_k: 0.0, rotor_sigma_k: 0.0, end_winding_capacity_factor: 1.0 }
    }

    /// This estimate with the standard deviations of its end windings and rotor \[K\].
    pub fn with_sigmas(self, end_winding_sigma_k: f64, rotor_sigma_k: f64) -> Self {
        Self { end_winding_sigma_k, rotor_sigma_k, ..self }
    }
}

/// The estimator's evolving part (what an FMU state captures): the prediction for the coming
/// reading and its covariance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorState {
    mean: [f64; STATES],
    covariance: [[f64; STATES]; STATES],
}

impl EstimatorState {
    pub fn validate(&self) -> Result<(), String> {
        let finite = self.mean.iter().chain(self.covariance.iter().flatten()).all(|v| v.is_finite());
        let variances = (0..STATES).all(|i| self.covariance[i][i] >= 0.0);
        if !(finite && variances) {
            return Err("the estimator's temperatures or covariance are not finite or not a covariance".into());
        }
        let (low, high) = CAPACITY_ERROR_RANGE;
        if !(low..=high).contains(&self.mean[CAPACITY]) {
            return Err(format!("the estimated capacity error {} is outside [{low}, {high}]", self.mean[CAPACITY]));
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
pub struct Estimator {
    motor: Motor,
    net: ThermalNetwork,
    p: EstimatorParams,
    sensor_tau_s: f64,
    /// Variance of a reading \[K^2\].
    reading_variance: f64,
    initial_c: f64,
    /// The covariance's transition and process noise for a step, and the step and capacity
    /// factor they are for.
    transition: Option<(f64, f64, Matrix, Matrix)>,
}

impl Estimator {
    pub fn new(motor: &Motor, net: &ThermalNetwork, p: &EstimatorParams, sensor: &SensorParams, initial_c: f64) -> Self {
        Self {
            motor: motor.clone(),
            net: net.clone(),
            p: p.clone(),
            sensor_tau_s: sensor.time_constant_s,
            reading_variance: sensor.noise_k * sensor.noise_k,
            initial_c,
            transition: None,
        }
    }

    /// The state before the first reading: the motor soaked at its initial temperature.
    pub fn initial_state(&self) -> EstimatorState {
        let t = self.initial_c;
        let mut covariance = [[0.0; STATES]; STATES];
        for (i, row) in covariance.iter_mut().enumerate().take(SENSOR + usize::from(self.sensor_tau_s > 0.0)) {
            row[i] = INITIAL_VARIANCE_K2;
        }
        if self.p.learn_capacity {
            covariance[CAPACITY][CAPACITY] = self.p.capacity_sigma * self.p.capacity_sigma;
        }
        EstimatorState { mean: [t, t, t, t, 0.0, 0.0], covariance }
    }

    /// The state the end-winding reading measures: the sensor's own temperature if it lags.
    fn reading_index(&self) -> usize {
        if self.sensor_tau_s > 0.0 {
            SENSOR
        } else {
            END_WINDING
        }
    }

    /// The readings' scalar updates in turn: (state index, reading, variance).
    fn updates(&self, readings: &Readings) -> impl Iterator<Item = (usize, f64, f64)> {
        let rotor = readings.rotor_c.filter(|_| self.p.measured_rotor).map(|r| (ROTOR, r, self.reading_variance));
        std::iter::once((self.reading_index(), readings.end_winding_c, self.reading_variance)).chain(rotor)
    }

    /// The estimate corrected by the readings at this instant (the prediction is not changed).
    pub fn estimate(&self, state: &EstimatorState, readings: &Readings) -> Estimate {
        let (mean, _) = self.corrected(state, readings, false);
        to_estimate(&mean, self.corrected_variances(state, readings))
    }

    /// The end windings' and the rotor's variances after the readings' updates \[K^2\]: the
    /// updates on the covariance's entries of these two and the read state only (a scalar
    /// update's entries on a set of states holding the states it reads depend on that set's
    /// alone), 9 where the whole covariance would be 36.
    fn corrected_variances(&self, state: &EstimatorState, readings: &Readings) -> [f64; 2] {
        let watched = [END_WINDING, ROTOR, self.reading_index()];
        let mut p = watched.map(|a| watched.map(|b| state.covariance[a][b]));
        for (index, reading, variance) in self.updates(readings) {
            let Some(read) = watched.iter().position(|&w| w == index) else { continue };
            let innovation_variance = p[read][read] + variance;
            if !(innovation_variance > 0.0 && reading.is_finite()) {
                continue;
            }
            let column = p.map(|row| row[read]);
            for (a, row) in p.iter_mut().enumerate() {
                for (b, entry) in row.iter_mut().enumerate() {
                    *entry -= column[a] * column[b] / innovation_variance;
                }
            }
        }
        [p[0][0], p[1][1]].map(|variance| variance.max(0.0))
    }

    /// The Kalman update of the prediction with the readings: the mean, and the covariance
    /// if asked (the limits of an instant need the mean only, and ask often).
    fn corrected(&self, state: &EstimatorState, readings: &Readings, with_covariance: bool) -> (Vector, Option<Matrix>) {
        let mut mean = Vector::from(state.mean);
        let mut p = with_covariance.then(|| Matrix::from_fn(|i, j| state.covariance[i][j]));
        // Without the covariance, the rotor reading's update needs the end-winding reading's
        // effect on the column it reads: kept here, O(5).
        let column_of = |index: usize, p: &Option<Matrix>, previous: &Option<(Vector, usize)>| -> Vector {
            match p {
                Some(p) => p.column(index).into_owned(),
                None => {
                    let mut column = Vector::from_fn(|i, _| state.covariance[i][index]);
                    if let Some((gain, read)) = previous {
                        column -= gain * state.covariance[*read][index];
                    }
                    column
                }
            }
        };
        let mut previous: Option<(Vector, usize)> = None;
        for (index, reading, variance) in self.updates(readings) {
            let column = column_of(index, &p, &previous);
            let innovation_variance = column[index] + variance;
            if !(innovation_variance > 0.0 && reading.is_finite()) {
                continue;
            }
            let gain: Vector = column / innovation_variance;
            mean += gain * (reading - mean[index]);
            if variance == 0.0 {
                // A reading without noise is the truth (and rounding must not say otherwise).
                mean[index] = reading;
            }
            if let Some(p) = p.as_mut() {
                let row = p.row(index).into_owned();
                *p -= gain * row;
                *p = (*p + p.transpose()) * 0.5;
            } else {
                previous = Some((gain, index));
            }
        }
        if self.sensor_tau_s <= 0.0 {
            mean[SENSOR] = mean[END_WINDING];
        }
        let (low, high) = CAPACITY_ERROR_RANGE;
        mean[CAPACITY] = mean[CAPACITY].clamp(low, high);
        (mean, p)
    }

    /// Takes the readings in, then predicts the next instant over a step of `h` at `torque`
    /// (the measured losses replace the loss model's where the motor has them). Returns the
    /// corrected estimate now and the losses the step was predicted with.
    #[allow(clippy::too_many_arguments)] // the step's inputs, each named
    pub fn update(
        &mut self,
        state: &mut EstimatorState,
        readings: &Readings,
        torque: f64,
        measured: Option<MeasuredLosses>,
        speed_rpm: f64,
        inlet_c: f64,
        h: f64,
    ) -> (Estimate, NodeLosses) {
        let (mean, p) = self.corrected(state, readings, true);
        let p = p.expect("asked for");
        let now = to_estimate(&mean, [END_WINDING, ROTOR].map(|i| p[(i, i)].max(0.0)));
        let mut losses = self.motor.losses(torque, speed_rpm, CopperTemps { end_winding_c: mean[END_WINDING], stator_c: mean[STATOR] });
        if let Some(m) = measured.filter(|_| self.p.measured_losses) {
            losses.end_winding = m.end_winding_w;
            losses.rotor = m.rotor_w;
        }
        let mut temps = now.temps;
        let heat = NodeLosses { end_winding: losses.end_winding + now.mismatch_w, ..losses };
        let factor = now.end_winding_capacity_factor;
        let plant = now.believed_plant(&self.net);
        plant.step(&mut temps, &heat, speed_rpm, inlet_c, h);
        let sensor = first_order_lag(mean[SENSOR], mean[END_WINDING], temps.end_winding_c, h, self.sensor_tau_s);
        state.mean = [temps.end_winding_c, temps.stator_c, temps.rotor_c, sensor, now.mismatch_w, mean[CAPACITY]];
        let (mut phi, noise) = self.transition_for(h, factor);
        if self.p.learn_capacity {
            // d(T_ew')/d(error) = -T_ew' / factor: a smaller capacity warms faster, at the
            // rate of this step (first order in h, as the step is short against the end
            // windings' time constant).
            let rate = plant.derivative(&now.temps, &heat, speed_rpm, inlet_c)[0];
            phi[(END_WINDING, CAPACITY)] = -h * rate / factor;
        }
        let next = phi * p * phi.transpose() + noise;
        for (i, row) in state.covariance.iter_mut().enumerate() {
            for (j, value) in row.iter_mut().enumerate() {
                *value = next[(i, j)];
            }
        }
        (now, losses)
    }

    /// The covariance's transition exp(A h) and process noise over `h`, kept for the step
    /// and capacity factor. The factor is rounded to `CAPACITY_TRANSITION_STEP` first, so the
    /// transition depends on the step and the estimate only, never on what was computed
    /// before (an importer whose steps differ in the last digit recomputes it every step and
    /// must get the same one).
    fn transition_for(&mut self, h: f64, factor: f64) -> (Matrix, Matrix) {
        let factor = (factor / CAPACITY_TRANSITION_STEP).round() * CAPACITY_TRANSITION_STEP;
        if let Some((step, for_factor, phi, noise)) = &self.transition {
            if *step == h && *for_factor == factor {
                return (*phi, *noise);
            }
        }
        let phi = self.transition_matrix(h, factor);
        let mut noise = Matrix::zeros();
        for node in [END_WINDING, STATOR, ROTOR] {
            noise[(node, node)] = self.p.model_drift * h;
        }
        if self.p.learn_mismatch {
            noise[(MISMATCH, MISMATCH)] = self.p.mismatch_drift * h;
        }
        if self.p.learn_capacity {
            noise[(CAPACITY, CAPACITY)] = self.p.capacity_drift * h;
        }
        self.transition = Some((h, factor, phi, noise));
        (phi, noise)
    }

    /// x' = A x of the estimator's linear state, at the mid speed (the air gap only couples
    /// the stator and the rotor; the covariance does not need it exactly) and this capacity
    /// factor, stepped exactly; the capacity error is constant (its column is the step's).
    fn transition_matrix(&self, h: f64, factor: f64) -> Matrix {
        let t = &self.net.with_end_winding_capacity(factor).p;
        let (g12, g13, g23) = (1.0 / t.r12, 1.0 / t.r13, 1.0 / t.r23);
        let g34 = 1.0 / self.net.r34(0.5 * self.motor.p.max_speed_rpm);
        let mut minus_a = LinearMatrix::zeros();
        minus_a[(END_WINDING, END_WINDING)] = (g12 + g23) / t.c2;
        minus_a[(END_WINDING, STATOR)] = -g23 / t.c2;
        minus_a[(END_WINDING, MISMATCH)] = -1.0 / t.c2;
        minus_a[(STATOR, END_WINDING)] = -g23 / t.c3;
        minus_a[(STATOR, STATOR)] = (g13 + g23 + g34) / t.c3;
        minus_a[(STATOR, ROTOR)] = -g34 / t.c3;
        minus_a[(ROTOR, STATOR)] = -g34 / t.c4;
        minus_a[(ROTOR, ROTOR)] = g34 / t.c4;
        if self.sensor_tau_s > 0.0 {
            minus_a[(SENSOR, END_WINDING)] = -1.0 / self.sensor_tau_s;
            minus_a[(SENSOR, SENSOR)] = 1.0 / self.sensor_tau_s;
        }
        let ones = SVector::<f64, 5>::repeat(1.0);
        let zero = SVector::<f64, 5>::zeros();
        let mut phi = Matrix::identity();
        for j in 0..5 {
            let mut column = SVector::<f64, 5>::zeros();
            column[j] = 1.0;
            exact_step::<U5>(&minus_a, &zero, &ones, &mut column, h);
            phi.fixed_view_mut::<5, 1>(0, j).copy_from(&column);
        }
        if self.sensor_tau_s <= 0.0 {
            // Without lag the sensor state is the end windings' copy, not a state of its own.
            phi.row_mut(SENSOR).fill(0.0);
        }
        phi
    }
}

/// The estimate of a corrected mean with the end windings' and the rotor's variances.
fn to_estimate(mean: &Vector, [end_winding_variance, rotor_variance]: [f64; 2]) -> Estimate {
    Estimate {
        temps: NodeTemps { end_winding_c: mean[END_WINDING], stator_c: mean[STATOR], rotor_c: mean[ROTOR] },
        mismatch_w: mean[MISMATCH],
        end_winding_sigma_k: end_winding_variance.sqrt(),
        rotor_sigma_k: rotor_variance.sqrt(),
        end_winding_capacity_factor: 1.0 + mean[CAPACITY],
    }
}

#[cfg(test)]
#[path = "estimator_tests.rs"]
mod tests;
