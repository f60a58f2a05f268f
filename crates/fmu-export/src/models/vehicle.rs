//! Vehicle: the forward-backward longitudinal model on a closed circuit.

use std::cell::Cell;
use std::path::{Path, PathBuf};

use fmu_core::metrics::LapCounter;
use fmu_core::params::rpm_to_rad_s;
use fmu_core::track::Track;
use fmu_core::vehicle::{StepPlan, Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use super::{declare_variables, FmuModel, ModelError, Values};
use crate::spec::{core_parameters, Kind, ModelSpec, Variable};

const LIMITS: &[&str] = &["allowed_torque_positive", "allowed_torque_negative"];

declare_variables!(V {
    AllowedPositive => Variable::input("allowed_torque_positive", "N.m", 250.0, "Allowed motoring torque (>= 0)"),
    AllowedNegative => Variable::input("allowed_torque_negative", "N.m", -250.0, "Allowed regenerating torque (<= 0)"),
    MotorTorque => Variable::output("motor_torque", "N.m", LIMITS, "Motor torque over the coming step"),
    MotorSpeed => Variable::output("motor_speed", "rad/s", &[], "Motor speed"),
    VehicleSpeed => Variable::output("vehicle_speed", "m/s", &[], "Vehicle speed"),
    DesiredSpeed => Variable::output("desired_speed", "m/s", &[], "Desired speed of the profile at the current distance"),
    Distance => Variable::output("distance", "m", &[], "Distance driven since the start"),
    CompletedLaps => Variable::discrete_output("completed_laps", Kind::Integer, &[], "Start-line crossings so far"),
    LastLapTime => Variable::output("last_lap_time", "s", &[], "Time of the last completed lap (0 before the first)"),
    TrackFile => Variable::string_parameter("track_file", "", "Track file (JSON segments or TUMFTM CSV); empty: the embedded handling circuit; relative paths are taken from the FMU's resources/"),
    NominalStep => Variable::parameter("nominal_step", Kind::Real, 0.01, "Step the motor-torque output is planned for until the first doStep; then the last step's size").with_unit("s").with_min(1e-6),
});

#[derive(Clone, Serialize, Deserialize)]
pub struct VehicleFmuState {
    vehicle: VehicleState,
    laps: LapCounter,
    planned_step: f64,
}

#[derive(Clone)]
pub struct VehicleFmu {
    vehicle: Vehicle,
    laps: LapCounter,
    planned_step: f64,
    /// The plan the motor-torque output was computed from, reused by the step that follows.
    last_plan: Cell<Option<(f64, f64, StepPlan)>>,
}

/// The largest track file the FMU reads \[bytes\].
const MAX_TRACK_FILE_BYTES: u64 = 64 << 20;

fn load_track(file: &str, resources: Option<&Path>) -> Result<Track, ModelError> {
    if file.is_empty() {
        return Ok(Track::default_circuit());
    }
    let path = PathBuf::from(file);
    let path = if path.is_absolute() {
        path
    } else {
        resources
            .ok_or_else(|| ModelError::Resource(format!("track_file `{file}` is relative but the FMU got no resource location")))?
            .join(path)
    };
    // A regular file of at most 64 MiB (as the importer's text files): a device or a FIFO
    // would fill the memory or block the importer's thread for ever.
    let unreadable = |e: &dyn std::fmt::Display| ModelError::Resource(format!("track_file {}: {e}", path.display()));
    let meta = std::fs::metadata(&path).map_err(|e| unreadable(&e))?;
    if !meta.is_file() || meta.len() > MAX_TRACK_FILE_BYTES {
        return Err(ModelError::Resource(format!(
            "track_file {}: not a regular file of at most {MAX_TRACK_FILE_BYTES} bytes",
            path.display()
        )));
    }
    let text = std::fs::read_to_string(&path).map_err(|e| unreadable(&e))?;
    Track::from_file_text(&path.to_string_lossy(), &text).map_err(|e| unreadable(&e))
}

impl VehicleFmu {
    /// The plan for the current state and allowed torques over `planned_step`.
    fn plan(&self, values: &Values) -> StepPlan {
        let (positive, negative) = (values.get(V::AllowedPositive), values.get(V::AllowedNegative));
        match self.last_plan.get() {
            Some((p, n, plan)) if p == positive && n == negative && plan.dt == self.planned_step => plan,
            _ => {
                let plan = self.vehicle.plan(positive, negative, self.planned_step);
                self.last_plan.set(Some((positive, negative, plan)));
                plan
            }
        }
    }
}

impl FmuModel for VehicleFmu {
    type State = VehicleFmuState;

    fn spec() -> ModelSpec {
        let mut variables = V::declarations();
        variables.extend(core_parameters(&["vehicle.", "profile.", "motor.max_speed_rpm"]));
        ModelSpec {
            identifier: "Vehicle",
            description:
                "Forward-backward longitudinal model of a 1250 kg electric sports car following a desired-speed profile on a closed circuit",
            variables,
            stop_time: 430.0,
            step_size: 0.01,
        }
    }

    fn build(spec: &ModelSpec, values: &Values, resources: Option<&Path>) -> Result<Self, ModelError> {
        let params = values.params(spec)?;
        let track = load_track(values.string(V::TrackFile), resources)?;
        let vehicle = Vehicle::new(&params, &track);
        let laps = LapCounter::new(vehicle.lap_length());
        Ok(Self { vehicle, laps, planned_step: values.get(V::NominalStep), last_plan: Cell::new(None) })
    }

    fn feedthrough_outputs(&self, values: &mut Values) {
        values.set(V::MotorTorque, self.plan(values).motor_torque);
    }

    fn state_outputs(&self, values: &mut Values) {
        values.set(V::MotorSpeed, rpm_to_rad_s(self.vehicle.motor_speed_rpm()));
        values.set(V::VehicleSpeed, self.vehicle.state().speed);
        values.set(V::DesiredSpeed, self.vehicle.desired_speed());
        values.set(V::Distance, self.vehicle.state().distance);
        values.set(V::CompletedLaps, self.laps.completed() as f64);
        values.set(V::LastLapTime, self.laps.last_lap_time(0.0));
    }

    fn do_step(&mut self, values: &Values, time: f64, h: f64) -> Result<Option<String>, ModelError> {
        let planned_before = std::mem::replace(&mut self.planned_step, h);
        let plan = self.plan(values);
        let start = self.vehicle.state().distance;
        let lines = self.laps.lines_in(start, self.vehicle.distance_after(&plan));
        if lines > fmu_core::metrics::MAX_LAPS_PER_STEP as f64 {
            // Refused, and nothing changed (the standard's state stays as it was).
            self.planned_step = planned_before;
            return Err(ModelError::Step(format!(
                "a step of {h:e} s would drive {lines:e} laps, more than {} a step",
                fmu_core::metrics::MAX_LAPS_PER_STEP
            )));
        }
        self.vehicle.apply(&plan);
        self.last_plan.set(None);
        let laps_before = self.laps.completed();
        self.laps.record(time, h, start, self.vehicle.state().distance);
        let completed = self.laps.completed();
        Ok((completed > laps_before)
            .then(|| format!("lap {completed} completed at t = {:.3} s", self.laps.crossings().last().copied().unwrap_or(time))))
    }

    fn state(&self) -> VehicleFmuState {
        VehicleFmuState { vehicle: self.vehicle.state(), laps: self.laps.clone(), planned_step: self.planned_step }
    }

    fn set_state(&mut self, state: VehicleFmuState) -> Result<(), ModelError> {
        let v = &state.vehicle;
        if !(v.distance.is_finite() && v.distance >= 0.0 && v.speed.is_finite() && v.speed >= 0.0 && state.planned_step > 0.0) {
            return Err(ModelError::State(format!(
                "vehicle state (distance {} m, speed {} m/s, planned step {} s) is impossible",
                v.distance, v.speed, state.planned_step
            )));
        }
        self.vehicle.set_state(state.vehicle);
        self.laps = state.laps;
        self.planned_step = state.planned_step;
        self.last_plan.set(None);
        Ok(())
    }
}
