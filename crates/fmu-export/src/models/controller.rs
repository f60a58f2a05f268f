//! DeratingController: basic or PLP derating; the PLP table is generated at initialisation
//! from the thermal and loss parameters, so it always fits them.

use std::path::Path;

use fmu_core::derating::{ControllerState, DeratingController, MeasuredLosses, Measurements, Strategy};
use fmu_core::params::rad_s_to_rpm;

use super::{declare_variables, FmuModel, Values};
use crate::spec::{core_parameters, Conversion, Kind, ModelSpec, Variable};

const K: Conversion = Conversion::CelsiusToKelvin;
const LIMIT_INPUTS: &[&str] = &["motor_speed", "end_winding_temperature", "rotor_temperature", "coolant_inlet_temperature"];
pub const STRATEGY_ITEMS: &[(&str, &str)] = &[
    ("basic", "Linear temperature derating (paper 3.1)"),
    ("plp", "Power-Loss-Prediction with the basic curve as last resort (paper 3.3)"),
    ("none", "No derating: the full torque envelope"),
];
const STRATEGY: Kind = Kind::Enumeration("Strategy", STRATEGY_ITEMS);

declare_variables!(V {
    MotorSpeed => Variable::input("motor_speed", "rad/s", 0.0, "Motor speed"),
    EndWinding => Variable::input("end_winding_temperature", "K", K.to_fmu(65.0), "End-winding temperature (sensor or model)").with_min(0.0),
    EndWindingLoss => Variable::input("end_winding_loss", "W", 0.0, "End-winding copper loss, recorded into the floating windows at each step"),
    CoolantInlet => Variable::input("coolant_inlet_temperature", "K", K.to_fmu(65.0), "Coolant inlet temperature").with_min(0.0),
    Rotor => Variable::input("rotor_temperature", "K", K.to_fmu(65.0), "Rotor (magnet) temperature (sensor or model)").with_min(0.0),
    RotorLoss => Variable::input("rotor_loss", "W", 0.0, "Heat into the rotor (iron share and magnet loss), recorded into the rotor's floating windows at each step"),
    AllowedPositive => Variable::output("allowed_torque_positive", "N.m", LIMIT_INPUTS, "Allowed motoring torque (>= 0)"),
    AllowedNegative => Variable::output("allowed_torque_negative", "N.m", LIMIT_INPUTS, "Allowed regenerating torque (<= 0)"),
    MaxTorque => Variable::output("max_torque", "N.m", &["motor_speed"], "Torque envelope T_max(n)"),
    NormalisedMotor => Variable::output("normalised_torque_motor", "1", LIMIT_INPUTS, "Allowed motoring torque / T_max(n)"),
    NormalisedGenerator => Variable::output("normalised_torque_generator", "1", LIMIT_INPUTS, "Allowed regenerating torque magnitude / T_max(n)"),
    DeratingActive => Variable::discrete_output("derating_active", Kind::Boolean, LIMIT_INPUTS, "Derating is active"),
    SafetyLimiting => Variable::discrete_output("safety_limiting", Kind::Boolean, LIMIT_INPUTS, "The predictive guard or the closed-loop last resort limits the motoring torque"),
    LoadRatio => Variable::output("load_ratio", "1", &[], "Load ratio tau of the floating windows (eq. 5)"),
    LearningFactor => Variable::output("learning_factor", "1", &[], "Factor on the end windings' table: learning times settling (1 when both are off)"),
    PredictedEndWinding => Variable::output("predicted_end_winding_temperature", "K", &[], "The nominal model's end-winding temperature (learning's prediction)"),
    StrategyParameter => Variable::parameter("strategy", STRATEGY, 2.0, "Derating strategy"),
});

#[derive(Clone)]
pub struct DeratingControllerFmu {
    core: DeratingController,
}

fn strategy_from(value: f64) -> Result<Strategy, String> {
    match value as i32 {
        1 => Ok(Strategy::Basic),
        2 => Ok(Strategy::Plp),
        3 => Ok(Strategy::None),
        other => Err(format!("strategy {other} is not one of 1 (basic), 2 (plp), 3 (none)")),
    }
}

/// The inputs in the core's units.
fn measurements(values: &Values) -> Measurements {
    Measurements {
        speed_rpm: rad_s_to_rpm(values.get(V::MotorSpeed)),
        end_winding_c: K.to_core(values.get(V::EndWinding)),
        rotor_c: K.to_core(values.get(V::Rotor)),
        inlet_c: K.to_core(values.get(V::CoolantInlet)),
    }
}

impl FmuModel for DeratingControllerFmu {
    type State = ControllerState;

    fn spec() -> ModelSpec {
        let mut variables = V::declarations();
        variables.extend(core_parameters(&["basic.", "plp.", "motor.", "thermal.", "sim.initial_temp_c"]));
        ModelSpec {
            identifier: "DeratingController",
            description: "Torque derating of an electric motor: Power-Loss-Prediction (PLP) with floating windows, negative power factor, last resort and learning factor, or the basic linear curve",
            variables,
            stop_time: 600.0,
            step_size: 0.01,
        }
    }

    fn build(spec: &ModelSpec, values: &Values, _resources: Option<&Path>) -> Result<Self, String> {
        let params = values.params(spec)?;
        Ok(Self { core: DeratingController::new(strategy_from(values.get(V::StrategyParameter))?, &params) })
    }

    fn state_outputs(&self, values: &mut Values) {
        values.set(V::LoadRatio, self.core.load_ratio());
        values.set(V::LearningFactor, self.core.learning_factor());
        values.set(V::PredictedEndWinding, K.to_fmu(self.core.predicted_end_winding_c()));
    }

    fn feedthrough_outputs(&self, values: &mut Values) {
        let limits = self.core.limits(&measurements(values));
        values.set(V::AllowedPositive, limits.positive);
        values.set(V::AllowedNegative, limits.negative);
        values.set(V::MaxTorque, limits.envelope);
        values.set(V::NormalisedMotor, limits.normalised_motor());
        values.set(V::NormalisedGenerator, limits.normalised_generator());
        values.set(V::DeratingActive, if limits.derating_active { 1.0 } else { 0.0 });
        values.set(V::SafetyLimiting, if limits.safety_limiting() { 1.0 } else { 0.0 });
    }

    fn do_step(&mut self, values: &Values, time: f64, h: f64) -> Result<Option<String>, String> {
        let was_active = self.core.state.active_since_s.is_some();
        let losses = MeasuredLosses { end_winding_w: values.get(V::EndWindingLoss), rotor_w: values.get(V::RotorLoss) };
        self.core.record(&measurements(values), &losses, h);
        let became_active = !was_active && self.core.state.active_since_s.is_some();
        Ok(became_active.then(|| format!("{} derating became active at t = {time} s", self.core.strategy().name())))
    }

    fn state(&self) -> ControllerState {
        self.core.state.clone()
    }

    fn set_state(&mut self, state: ControllerState) -> Result<(), String> {
        state.validate()?;
        self.core.state = state;
        Ok(())
    }
}
