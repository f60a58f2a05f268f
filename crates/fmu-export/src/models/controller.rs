//! DeratingController: basic or PLP derating; the PLP table is generated at initialisation
//! from the thermal and loss parameters, so it always fits them.

use std::path::Path;

use fmu_core::derating::{ControllerState, DeratingController, MeasuredLosses, Measurements, StepInputs, Strategy};
use fmu_core::params::rad_s_to_rpm;

use super::{declare_variables, FmuModel, ModelError, Values};
use crate::spec::{core_parameters, Conversion, Kind, ModelSpec, Variable};

const K: Conversion = Conversion::CelsiusToKelvin;
const LIMIT_INPUTS: &[&str] = &["motor_speed", "end_winding_temperature", "rotor_temperature", "coolant_inlet_temperature"];
const READINGS: &[&str] = &["end_winding_temperature", "rotor_temperature"];
pub const STRATEGY_ITEMS: &[(&str, &str)] = &[
    ("basic", "Linear temperature derating (paper 3.1)"),
    ("plp", "Power-Loss-Prediction with the basic curve as last resort (paper 3.3)"),
    ("none", "No derating: the full torque envelope"),
];
const STRATEGY: Kind = Kind::Enumeration("Strategy", STRATEGY_ITEMS);

declare_variables!(V {
    MotorSpeed => Variable::input("motor_speed", "rad/s", 0.0, "Motor speed"),
    MotorTorque => Variable::input("motor_torque", "N.m", 0.0, "Motor torque over the coming step (actual or commanded): the controller's loss model works from it"),
    EndWinding => Variable::input("end_winding_temperature", "K", K.to_fmu(65.0), "End-winding temperature sensor (its lag and noise are the sensor.* parameters)").with_min(0.0),
    CoolantInlet => Variable::input("coolant_inlet_temperature", "K", K.to_fmu(65.0), "Coolant inlet temperature").with_min(0.0),
    Rotor => Variable::input("rotor_temperature", "K", K.to_fmu(65.0), "Rotor temperature sensor, where the motor has one: used only with estimator.measured_rotor = true").with_min(0.0),
    EndWindingLoss => Variable::input("end_winding_loss", "W", 0.0, "Measured end-winding copper loss over the coming step: used only with estimator.measured_losses = true"),
    RotorLoss => Variable::input("rotor_loss", "W", 0.0, "Measured heat into the rotor over the coming step: used only with estimator.measured_losses = true"),
    AllowedPositive => Variable::output("allowed_torque_positive", "N.m", LIMIT_INPUTS, "Allowed motoring torque (>= 0)"),
    AllowedNegative => Variable::output("allowed_torque_negative", "N.m", LIMIT_INPUTS, "Allowed regenerating torque (<= 0)"),
    MaxTorque => Variable::output("max_torque", "N.m", &["motor_speed"], "Torque envelope T_max(n)"),
    NormalisedMotor => Variable::output("normalised_torque_motor", "1", LIMIT_INPUTS, "Allowed motoring torque / T_max(n)"),
    NormalisedGenerator => Variable::output("normalised_torque_generator", "1", LIMIT_INPUTS, "Allowed regenerating torque magnitude / T_max(n)"),
    DeratingActive => Variable::discrete_output("derating_active", Kind::Boolean, LIMIT_INPUTS, "Derating is active"),
    SafetyLimiting => Variable::discrete_output("safety_limiting", Kind::Boolean, LIMIT_INPUTS, "The predictive guard or the closed-loop last resort limits the motoring torque"),
    LoadRatio => Variable::output("load_ratio", "1", &[], "Load ratio tau of the floating windows (eq. 5)"),
    TableFactor => Variable::output("table_factor", "1", &[], "The settling loop's factor on the end windings' endurable-loss table (1 = as generated)"),
    MismatchHeat => Variable::output("mismatch_heat", "W", READINGS, "Heat the plant's end windings get beyond the controller's model: the estimated plant-model mismatch"),
    EstimatedEndWinding => Variable::output("estimated_end_winding_temperature", "K", READINGS, "The estimator's end-winding temperature"),
    EstimatedRotor => Variable::output("estimated_rotor_temperature", "K", READINGS, "The estimator's rotor temperature"),
    StrategyParameter => Variable::parameter("strategy", STRATEGY, 2.0, "Derating strategy"),
    StrategyCode => Variable::parameter("strategy_code", Kind::Integer, 0.0, "The strategy as an Integer, for tools that cannot set Enumerations (libcosim): 0 takes `strategy`; 1 basic, 2 plp, 3 none override it").with_min(0.0).with_max(3.0),
});

#[derive(Clone)]
pub struct DeratingControllerFmu {
    core: DeratingController,
}

fn strategy_from(value: f64) -> Result<Strategy, ModelError> {
    match value as i32 {
        1 => Ok(Strategy::Basic),
        2 => Ok(Strategy::Plp),
        3 => Ok(Strategy::None),
        other => Err(ModelError::Parameter(format!("strategy {other} is not one of 1 (basic), 2 (plp), 3 (none)"))),
    }
}

/// The inputs in the core's units.
fn measurements(values: &Values) -> Measurements {
    Measurements {
        speed_rpm: rad_s_to_rpm(values.get(V::MotorSpeed)),
        end_winding_c: K.to_core(values.get(V::EndWinding)),
        rotor_c: Some(K.to_core(values.get(V::Rotor))),
        inlet_c: K.to_core(values.get(V::CoolantInlet)),
    }
}

impl FmuModel for DeratingControllerFmu {
    type State = ControllerState;

    fn spec() -> ModelSpec {
        let mut variables = V::declarations();
        variables.extend(core_parameters(&[
            "basic.",
            "plp.",
            "motor.",
            "thermal.",
            "estimator.",
            "sensor.time_constant_s",
            "sensor.noise_k",
            "sim.initial_temp_c",
        ]));
        ModelSpec {
            identifier: "DeratingController",
            description: "Torque derating of an electric motor: Power-Loss-Prediction (PLP) with floating windows, negative power factor, last resort and learning factor, or the basic linear curve",
            variables,
            stop_time: 600.0,
            step_size: 0.01,
        }
    }

    fn build(spec: &ModelSpec, values: &Values, _resources: Option<&Path>) -> Result<Self, ModelError> {
        let params = values.params(spec)?;
        // The Integer alternative, where a tool set it, overrides the enumeration.
        let code = values.get(V::StrategyCode);
        let strategy = strategy_from(if code != 0.0 { code } else { values.get(V::StrategyParameter) })?;
        Ok(Self { core: DeratingController::new(strategy, &params) })
    }

    fn state_outputs(&self, values: &mut Values) {
        values.set(V::LoadRatio, self.core.load_ratio());
        values.set(V::TableFactor, self.core.settle_factor());
    }

    fn feedthrough_outputs(&self, values: &mut Values) {
        let m = measurements(values);
        let estimate = self.core.estimate(&m);
        values.set(V::MismatchHeat, estimate.mismatch_w);
        values.set(V::EstimatedEndWinding, K.to_fmu(estimate.temps.end_winding_c));
        values.set(V::EstimatedRotor, K.to_fmu(estimate.temps.rotor_c));
        let limits = self.core.limits_from(&m, &estimate);
        values.set(V::AllowedPositive, limits.positive);
        values.set(V::AllowedNegative, limits.negative);
        values.set(V::MaxTorque, limits.envelope);
        values.set(V::NormalisedMotor, limits.normalised_motor());
        values.set(V::NormalisedGenerator, limits.normalised_generator());
        values.set(V::DeratingActive, if limits.derating_active { 1.0 } else { 0.0 });
        values.set(V::SafetyLimiting, if limits.safety_limiting() { 1.0 } else { 0.0 });
    }

    fn do_step(&mut self, values: &Values, time: f64, h: f64) -> Result<Option<String>, ModelError> {
        let was_active = self.core.state.active_since_s.is_some();
        let losses = MeasuredLosses { end_winding_w: values.get(V::EndWindingLoss), rotor_w: values.get(V::RotorLoss) };
        self.core.record(
            &measurements(values),
            &StepInputs { torque_nm: values.get(V::MotorTorque), losses: Some(losses), limits: None },
            h,
        );
        let became_active = !was_active && self.core.state.active_since_s.is_some();
        Ok(became_active.then(|| format!("{} derating became active at t = {time} s", self.core.strategy().name())))
    }

    fn state(&self) -> ControllerState {
        self.core.state.clone()
    }

    fn set_state(&mut self, state: ControllerState) -> Result<(), ModelError> {
        self.core.set_state(state).map_err(ModelError::State)
    }
}
