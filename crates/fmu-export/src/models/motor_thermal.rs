//! MotorThermal: the motor's losses and its 4-node thermal network.

use std::path::Path;

use fmu_core::params::rad_s_to_rpm;
use std::cell::Cell;

use fmu_core::motor::NodeLosses;
use fmu_core::sensor::SensorState;
use fmu_core::thermal::{MotorThermal, NodeTemps};

use super::{declare_variables, FmuModel, ModelError, Values};
use crate::spec::{core_parameters, Conversion, ModelSpec, Variable};

const K: Conversion = Conversion::CelsiusToKelvin;
use fmu_core::thermal::MAX_TEMPERATURE_C;
const OPERATING_POINT: &[&str] = &["motor_torque", "motor_speed"];
/// The inputs' ranges are the largest motor's the parameters allow (`motor.max_torque` and
/// `motor.max_speed_rpm` at their maxima), so that no in-range motor drives them past theirs.
const MAX_TORQUE_NM: f64 = 1e5;
const MAX_SPEED_RAD_S: f64 = 1e6 * std::f64::consts::PI / 30.0;

declare_variables!(V {
    MotorTorque => Variable::input("motor_torque", "N.m", 0.0, "Motor torque").with_min(-MAX_TORQUE_NM).with_max(MAX_TORQUE_NM),
    MotorSpeed => Variable::input("motor_speed", "rad/s", 0.0, "Motor speed").with_min(-MAX_SPEED_RAD_S).with_max(MAX_SPEED_RAD_S),
    CoolantInlet => Variable::input("coolant_inlet_temperature", "K", K.to_fmu(65.0), "Coolant inlet temperature").with_min(0.0),
    EndWinding => Variable::output("end_winding_temperature", "K", &[], "End-winding temperature (true)"),
    EndWindingSensor => Variable::output("end_winding_sensor_temperature", "K", &[], "What the end-winding sensor reads: the true temperature through a first-order lag, with seeded Gaussian noise (sensor.* parameters)"),
    Stator => Variable::output("stator_temperature", "K", &[], "Stator (iron and slot copper) temperature"),
    Rotor => Variable::output("rotor_temperature", "K", &[], "Rotor (iron and magnets) temperature"),
    HeatEndWinding => Variable::output("heat_end_winding", "W", OPERATING_POINT, "Heat into the end windings: their copper loss"),
    HeatStator => Variable::output("heat_stator", "W", OPERATING_POINT, "Heat into the stator: slot copper and the stator's share of the iron loss"),
    HeatRotor => Variable::output("heat_rotor", "W", OPERATING_POINT, "Heat into the rotor: its share of the iron loss and the magnet loss"),
    TotalLoss => Variable::output("total_loss", "W", OPERATING_POINT, "All losses"),
    EndWindingCopperLoss => Variable::output("end_winding_copper_loss", "W", OPERATING_POINT, "End-winding copper loss (the PLP controller's input)"),
    ElectricalPower => Variable::output("electrical_power", "W", OPERATING_POINT, "Electrical power: mechanical power plus all losses"),
});

/// What an FMU state of the motor holds: its nodes and its sensor.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MotorState {
    temps: NodeTemps,
    sensor: SensorState,
}

#[derive(Clone)]
pub struct MotorThermalFmu {
    core: MotorThermal,
    /// The losses the outputs were computed from (torque, speed in rpm), reused by the step.
    last_losses: Cell<Option<(f64, f64, NodeLosses)>>,
}

impl MotorThermalFmu {
    fn losses(&self, torque: f64, speed_rpm: f64) -> NodeLosses {
        match self.last_losses.get() {
            Some((t, n, losses)) if t == torque && n == speed_rpm => losses,
            _ => {
                let losses = self.core.losses(torque, speed_rpm);
                self.last_losses.set(Some((torque, speed_rpm, losses)));
                losses
            }
        }
    }
}

impl FmuModel for MotorThermalFmu {
    type State = MotorState;

    fn spec() -> ModelSpec {
        let mut variables = V::declarations();
        variables.extend(core_parameters(&["motor.", "thermal.", "sensor.", "sim.initial_temp_c"]));
        ModelSpec {
            identifier: "MotorThermal",
            description: "Losses and 4-node lumped-parameter thermal network of a 206 kW PMSM (coolant, end windings, stator, rotor)",
            variables,
            stop_time: 600.0,
            step_size: 0.01,
        }
    }

    fn build(spec: &ModelSpec, values: &Values, _resources: Option<&Path>) -> Result<Self, ModelError> {
        Ok(Self { core: MotorThermal::new(&values.params(spec)?), last_losses: Cell::new(None) })
    }

    fn state_outputs(&self, values: &mut Values) {
        let temps = self.core.temps;
        values.set(V::EndWinding, K.to_fmu(temps.end_winding_c));
        values.set(V::EndWindingSensor, K.to_fmu(self.core.sensor.reading_c()));
        values.set(V::Stator, K.to_fmu(temps.stator_c));
        values.set(V::Rotor, K.to_fmu(temps.rotor_c));
    }

    fn feedthrough_outputs(&self, values: &mut Values) {
        let speed_rpm = rad_s_to_rpm(values.get(V::MotorSpeed));
        let torque = values.get(V::MotorTorque);
        let losses = self.losses(torque, speed_rpm);
        values.set(V::HeatEndWinding, losses.end_winding);
        values.set(V::HeatStator, losses.stator);
        values.set(V::HeatRotor, losses.rotor);
        values.set(V::TotalLoss, losses.total());
        values.set(V::EndWindingCopperLoss, losses.end_winding);
        values.set(V::ElectricalPower, self.core.motor.electrical_power(torque, speed_rpm, &losses));
    }

    fn do_step(&mut self, values: &Values, _time: f64, h: f64) -> Result<Option<String>, ModelError> {
        let speed_rpm = rad_s_to_rpm(values.get(V::MotorSpeed));
        let losses = self.losses(values.get(V::MotorTorque), speed_rpm);
        let mut next = self.core.clone();
        next.advance(&losses, speed_rpm, K.to_core(values.get(V::CoolantInlet)), h);
        // An operating point far outside the motor's (or a runaway) is refused, not stepped
        // into NaN: the state stays where it was.
        let temps = next.temps;
        let all = [temps.end_winding_c, temps.stator_c, temps.rotor_c, next.sensor.reading_c()];
        if !all.iter().all(|t| t.is_finite() && t.abs() < MAX_TEMPERATURE_C) {
            return Err(ModelError::Step(format!(
                "the node temperatures would leave the model's range (|T| < {MAX_TEMPERATURE_C} degC): {all:?}"
            )));
        }
        self.core = next;
        self.last_losses.set(None);
        Ok(None)
    }

    fn state(&self) -> MotorState {
        MotorState { temps: self.core.temps, sensor: self.core.sensor.state }
    }

    fn set_state(&mut self, state: MotorState) -> Result<(), ModelError> {
        let t = state.temps;
        let all = [t.end_winding_c, t.stator_c, t.rotor_c, state.sensor.lagged_c, state.sensor.noise_k];
        if !all.iter().all(|t| t.is_finite() && t.abs() < MAX_TEMPERATURE_C) {
            return Err(ModelError::State(format!("node or sensor temperatures {all:?} are outside the model's range")));
        }
        self.core.temps = state.temps;
        self.core.sensor.state = state.sensor;
        self.last_losses.set(None);
        Ok(())
    }
}
