//! The three components coupled in-process, in the same order as the FMU master couples
//! them within a communication step:
//!
//! 1. the vehicle's motor speed and the motor's end-winding temperature are states at t;
//! 2. the controller's limits follow from them (direct feedthrough);
//! 3. the vehicle's motor torque follows from the limits (direct feedthrough);
//! 4. the motor's losses follow from torque and speed at the node temperatures at t;
//! 5. every component then steps from t to t + dt.

use std::sync::Arc;

use serde::Serialize;

use crate::derating::{DeratingController, MeasuredLosses, Measurements, PlpTables, StepInputs, Strategy};
use std::ops::ControlFlow;

use crate::metrics::{MetricsRecorder, StepRecord, Summary};
use crate::thermal::MotorThermal;
use crate::track::Track;
use crate::vehicle::Vehicle;
use crate::Params;

/// One row of the time series (the state at a communication point and the step it starts).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Sample {
    pub time_s: f64,
    pub distance_m: f64,
    pub speed_kmh: f64,
    pub desired_speed_kmh: f64,
    pub motor_speed_rpm: f64,
    pub motor_torque_nm: f64,
    pub max_torque_nm: f64,
    pub allowed_positive_nm: f64,
    pub allowed_negative_nm: f64,
    pub normalised_motor: f64,
    pub normalised_generator: f64,
    pub derating_active: bool,
    /// The predictive guard or the last resort limits the motoring torque.
    pub safety_limiting: bool,
    pub load_ratio: f64,
    /// The settling loop's factor on the end windings' table.
    pub table_factor: f64,
    /// Heat the controller estimates the plant's end windings get beyond its model \[W\].
    pub mismatch_heat_w: f64,
    /// What the end-winding sensor reads \[degC\].
    pub sensor_end_winding_c: f64,
    /// The controller's estimates \[degC\].
    pub estimated_end_winding_c: f64,
    pub estimated_rotor_c: f64,
    pub end_winding_c: f64,
    pub stator_c: f64,
    pub rotor_c: f64,
    pub end_winding_loss_w: f64,
    pub total_loss_w: f64,
    pub electrical_power_w: f64,
    pub fluctuation_motor: f64,
    pub fluctuation_generator: f64,
}

#[derive(Debug, Clone)]
pub struct SimResult {
    pub summary: Summary,
    pub series: Vec<Sample>,
    /// The progress callback asked the run to stop (it ended early, not completed).
    pub cancelled: bool,
}

/// A progress callback that never asks to stop.
pub fn keep_going(_: f64) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

/// Options of one run besides the parameters.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub strategy: Strategy,
    /// Keep every `record_every`-th step in the time series (0 keeps none).
    pub record_every: usize,
    /// Tables made beforehand for the same motor and thermal parameters.
    pub tables: Option<Arc<PlpTables>>,
    /// Motor parameters of the plant, if it differs from what the controller assumes
    /// (e.g. an aged motor); the controller's table always comes from `params`.
    pub plant_thermal: Option<crate::params::ThermalParams>,
}

impl RunOptions {
    pub fn new(strategy: Strategy) -> Self {
        Self { strategy, record_every: 1, tables: None, plant_thermal: None }
    }
}

/// The coupled lap system.
pub struct LapSystem {
    pub vehicle: Vehicle,
    pub motor: MotorThermal,
    pub controller: DeratingController,
    inlet_c: f64,
    dt: f64,
    ticks: u64,
}

impl LapSystem {
    pub fn new(params: &Params, track: &Track, options: &RunOptions) -> Self {
        let controller = DeratingController::with_tables(options.strategy, params, options.tables.clone());
        let mut plant = params.clone();
        if let Some(thermal) = &options.plant_thermal {
            plant.thermal = thermal.clone();
        }
        Self {
            vehicle: Vehicle::new(params, track),
            motor: MotorThermal::new(&plant),
            controller,
            inlet_c: params.sim.coolant_inlet_c,
            dt: params.sim.dt,
            ticks: 0,
        }
    }

    pub fn time(&self) -> f64 {
        self.ticks as f64 * self.dt
    }

    /// One communication step; returns the row at its start.
    pub fn step(&mut self) -> Sample {
        let dt = self.dt;
        let time_s = self.time();
        let speed_rpm = self.vehicle.motor_speed_rpm();
        let temps = self.motor.temps;
        // The controller reads the sensor; a rotor sensor and measured losses are offered
        // too and used only where the estimator's parameters say the motor has them.
        let measured =
            Measurements { speed_rpm, end_winding_c: self.motor.sensor.reading_c(), inlet_c: self.inlet_c, rotor_c: Some(temps.rotor_c) };
        let estimate = self.controller.estimate(&measured);
        let limits = self.controller.limits_from(&measured, &estimate);
        let plan = self.vehicle.plan(limits.positive, limits.negative, dt);
        let losses = self.motor.losses(plan.motor_torque, speed_rpm);
        let electrical_power_w = self.motor.motor.electrical_power(plan.motor_torque, speed_rpm, &losses);
        let sample = Sample {
            time_s,
            distance_m: self.vehicle.state().distance,
            speed_kmh: self.vehicle.state().speed * 3.6,
            desired_speed_kmh: self.vehicle.desired_speed() * 3.6,
            motor_speed_rpm: speed_rpm,
            motor_torque_nm: plan.motor_torque,
            max_torque_nm: limits.envelope,
            allowed_positive_nm: limits.positive,
            allowed_negative_nm: limits.negative,
            normalised_motor: limits.normalised_motor(),
            normalised_generator: limits.normalised_generator(),
            derating_active: limits.derating_active,
            safety_limiting: limits.safety_limiting(),
            load_ratio: limits.load_ratio,
            table_factor: self.controller.settle_factor(),
            mismatch_heat_w: estimate.mismatch_w,
            sensor_end_winding_c: measured.end_winding_c,
            estimated_end_winding_c: estimate.temps.end_winding_c,
            estimated_rotor_c: estimate.temps.rotor_c,
            end_winding_c: temps.end_winding_c,
            stator_c: temps.stator_c,
            rotor_c: temps.rotor_c,
            end_winding_loss_w: losses.end_winding,
            total_loss_w: losses.total(),
            electrical_power_w,
            fluctuation_motor: 0.0,
            fluctuation_generator: 0.0,
        };
        let measured_losses = MeasuredLosses { end_winding_w: losses.end_winding, rotor_w: losses.rotor };
        self.controller.record(
            &measured,
            &StepInputs { torque_nm: plan.motor_torque, losses: Some(measured_losses), limits: Some(limits) },
            dt,
        );
        self.motor.advance(&losses, speed_rpm, self.inlet_c, dt);
        self.vehicle.apply(&plan);
        self.ticks += 1;
        sample
    }
}

/// The recorder's view of a row: one mapping serves every path that produces rows.
pub fn step_record(row: &Sample, dt: f64, distance_end_m: f64) -> StepRecord {
    StepRecord {
        time_s: row.time_s,
        dt,
        motor_speed_rpm: row.motor_speed_rpm,
        normalised_motor: row.normalised_motor,
        normalised_generator: row.normalised_generator,
        derating_active: row.derating_active,
        safety_limiting: row.safety_limiting,
        electrical_power_w: row.electrical_power_w,
        temps: crate::thermal::NodeTemps { end_winding_c: row.end_winding_c, stator_c: row.stator_c, rotor_c: row.rotor_c },
        distance_start_m: row.distance_m,
        distance_end_m,
    }
}

/// The most rows a lap run's time series may keep (at 184 bytes a row, about 3.7 GB: 1000
/// laps of the handling circuit at 10 ms still fit).
pub const MAX_SERIES_ROWS: f64 = 2e7;

/// Refuses, before it starts, a run whose series would keep more than `MAX_SERIES_ROWS`
/// rows: `laps` of about 1.2 times the profile car's lap time (a derating car is slower)
/// at `dt`, every `record_every`-th step (0 keeps none). The message says the figure and
/// what to change (1000 laps at 0.1 ms once tried to allocate 160 GB).
pub fn check_series_size(params: &Params, track: &Track, record_every: usize) -> Result<(), crate::Error> {
    if record_every == 0 {
        return Ok(());
    }
    let profile = crate::profile::SpeedProfile::new(track, &params.profile, &params.vehicle);
    let rows = 1.2 * profile.lap_time() * params.sim.laps as f64 / params.sim.dt / record_every as f64;
    if rows > MAX_SERIES_ROWS {
        return Err(crate::Error::InvalidParameter {
            name: "sim.laps".into(),
            reason: format!(
                "with sim.dt = {} s this run would record about {rows:.2e} rows, more than {MAX_SERIES_ROWS:e}: fewer laps, a larger step or recording every n-th step",
                params.sim.dt
            ),
        });
    }
    Ok(())
}

/// Longest a run may take before it is called incomplete: ten times the profile car's laps.
pub fn time_limit_s(vehicle: &Vehicle, laps: u32) -> f64 {
    10.0 * vehicle.profile().lap_time() * laps as f64
}

/// Takes the rows of a lap run, whoever produces them (fmu-core in-process or FMUs through a
/// master): metrics, the kept time series, progress, and when to stop.
pub struct LapRecorder<'a> {
    metrics: MetricsRecorder,
    series: Vec<Sample>,
    record_every: usize,
    dt: f64,
    laps: usize,
    limit_s: f64,
    total_distance: f64,
    steps: usize,
    progress: &'a mut dyn FnMut(f64) -> ControlFlow<()>,
    /// The progress callback asked to stop.
    cancelled: bool,
}

impl<'a> LapRecorder<'a> {
    pub fn new(
        params: &Params,
        lap_length: f64,
        limit_s: f64,
        record_every: usize,
        progress: &'a mut dyn FnMut(f64) -> ControlFlow<()>,
    ) -> Self {
        let initial = crate::thermal::NodeTemps::uniform(params.sim.initial_temp_c);
        Self {
            metrics: MetricsRecorder::new(lap_length, params.sim.fluctuation_bin_rpm, initial, params.plp.critical_c - 1.0),
            series: Vec::new(),
            record_every,
            dt: params.sim.dt,
            laps: params.sim.laps as usize,
            limit_s,
            total_distance: lap_length * params.sim.laps as f64,
            steps: 0,
            progress,
            cancelled: false,
        }
    }

    /// True while laps remain, the time limit is not reached at `time_s` and the progress
    /// callback has not asked to stop.
    pub fn running(&self, time_s: f64) -> bool {
        !self.cancelled && self.metrics.completed_laps() < self.laps && time_s < self.limit_s
    }

    /// The row of a step that drove to `distance_end_m`.
    pub fn record(&mut self, mut row: Sample, distance_end_m: f64) {
        self.metrics.record(&step_record(&row, self.dt, distance_end_m));
        if self.record_every > 0 && self.steps.is_multiple_of(self.record_every) {
            row.fluctuation_motor = self.metrics.fluctuation_motor();
            row.fluctuation_generator = self.metrics.fluctuation_generator();
            self.series.push(row);
        }
        self.steps += 1;
        if self.steps.is_multiple_of(2048) && (self.progress)((distance_end_m / self.total_distance).min(1.0)).is_break() {
            self.cancelled = true;
        }
    }

    /// The result, with the temperatures after the last step counted for the maxima.
    pub fn finish(mut self, strategy: Strategy, final_temps: &crate::thermal::NodeTemps) -> SimResult {
        self.metrics.record_final_temps(final_temps);
        let completed = self.metrics.completed_laps() >= self.laps;
        SimResult { summary: self.metrics.summary(strategy.name(), completed), series: self.series, cancelled: self.cancelled }
    }
}

/// Drives `params.sim.laps` laps; `progress` is told the completed fraction now and then, and
/// stops the run by returning `ControlFlow::Break` (the result then says `cancelled`).
pub fn simulate(params: &Params, track: &Track, options: &RunOptions, progress: &mut dyn FnMut(f64) -> ControlFlow<()>) -> SimResult {
    let mut system = LapSystem::new(params, track, options);
    let limit = time_limit_s(&system.vehicle, params.sim.laps);
    let mut recorder = LapRecorder::new(params, system.vehicle.lap_length(), limit, options.record_every, progress);
    let mut stopped = None;
    while recorder.running(system.time()) {
        let row = system.step();
        recorder.record(row, system.vehicle.state().distance);
        // The rule the MotorThermal FMU applies to a step: a run that leaves the model's
        // range stops there and says so (it once reported 2e64 degC and exit 0).
        if let Some(why) = system.motor.temps.out_of_range() {
            stopped = Some(format!("stopped at t = {} s: {why}", system.time()));
            break;
        }
    }
    let mut result = recorder.finish(options.strategy, &system.motor.temps);
    if stopped.is_some() {
        result.summary.completed = false;
        result.summary.stopped = stopped;
    }
    result
}
