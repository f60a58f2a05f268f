//! The lap study run through the three FMUs by the master, with the same metrics code as
//! the in-process run. The FMUs are reached only through their modelDescription and C ABI:
//! parameters are matched by the FMUs' documented naming (a core path without its unit
//! suffix) and converted by the unit each variable declares.

use crate::master::StartValue;
use std::path::Path;

use fmu_core::derating::Strategy;
use fmu_core::params::{leaves, parameter_info, quantity_name, ThermalParams};
use fmu_core::sim::{time_limit_s, LapRecorder, Sample, SimResult};
use fmu_core::thermal::NodeTemps;
use fmu_core::track::Track;
use fmu_core::vehicle::Vehicle;
use fmu_core::Params;
use model_description::{Causality, DisplayUnit, ModelDescription, ScalarVariable, VariableKind};

use crate::importer::{Fmu, LogTarget};
use crate::master::{MasterError, Result, System, SystemFile, LAP_SYSTEM_TOML};

/// The display unit `other` of the unit `variable` declares, through which values go between
/// the two; None when the variable is in `other` itself or declares no unit.
fn display_unit_for<'a>(description: &'a ModelDescription, variable: &ScalarVariable, other: &str) -> Result<Option<&'a DisplayUnit>> {
    let VariableKind::Real(real) = &variable.kind else { return Ok(None) };
    match real.unit.as_deref() {
        None => Ok(None),
        Some(unit) if unit == other => Ok(None),
        Some(unit) => description
            .display_unit(unit, other)
            .map(Some)
            .ok_or_else(|| MasterError::StartValue(format!("`{}` is in {unit}, which declares no display unit {other}", variable.name))),
    }
}

/// `value` in `from_unit` as a value of `variable` in the unit it declares.
fn to_declared_unit(description: &ModelDescription, variable: &ScalarVariable, value: f64, from_unit: &str) -> Result<f64> {
    let relative = matches!(&variable.kind, VariableKind::Real(r) if r.relative_quantity == Some(true));
    Ok(display_unit_for(description, variable, from_unit)?.map_or(value, |display| display.to_unit(value, relative)))
}

/// Start values for every FMU parameter that is a core parameter: matched by the one naming
/// rule (`quantity_name`), converted from the core's unit to the unit the FMU declares.
fn parameter_starts(description: &ModelDescription, params: &Params) -> Result<Vec<(String, StartValue)>> {
    let tree = serde_json::to_value(params).expect("parameters serialise");
    let core = leaves(&tree);
    let by_name: std::collections::HashMap<&str, (&str, &serde_json::Value)> =
        core.iter().map(|(path, value)| (quantity_name(path), (path.as_str(), value))).collect();
    let mut starts = Vec::new();
    for v in description.model_variables.variables.iter().filter(|v| v.causality() == Causality::Parameter) {
        let Some(&(path, value)) = by_name.get(v.name.as_str()) else {
            continue;
        };
        let start = match (&v.kind, value) {
            (VariableKind::Real(_), serde_json::Value::Number(n)) => {
                let core_unit = parameter_info(path).map_or("1", |info| info.unit);
                StartValue::Float(to_declared_unit(description, v, n.as_f64().unwrap_or(f64::NAN), core_unit)?)
            }
            (VariableKind::Integer(_), serde_json::Value::Number(n)) => StartValue::Integer(n.as_i64().unwrap_or(0)),
            (VariableKind::Boolean(_), serde_json::Value::Bool(b)) => StartValue::Boolean(*b),
            _ => continue,
        };
        starts.push((v.name.clone(), start));
    }
    Ok(starts)
}

pub struct FmuRunOptions<'a> {
    pub fmu_dir: &'a Path,
    /// The track file the vehicle FMU should read (None: its embedded circuit).
    pub track_file: Option<&'a Path>,
    pub record_every: usize,
    pub log: LogTarget,
    /// The plant's (MotorThermal's) thermal parameters where they differ from the
    /// controller's (an aged motor); None: both are `params.thermal`.
    pub plant_thermal: Option<&'a ThermalParams>,
}

/// Names the outputs a lap study reads at each communication point: `W::X` is the index
/// of output X in `WATCHED` and in the array `row` reads.
macro_rules! watched {
    ($($index:ident = $port:literal in $unit:literal,)*) => {
        #[derive(Clone, Copy)]
        enum W { $($index,)* }

        /// Each output with the unit `Sample` has it in (converted from the unit each FMU
        /// declares), in the order of `W`.
        const WATCHED: &[(&str, &str)] = &[$(($port, $unit),)*];
        const N_WATCHED: usize = [$(W::$index,)*].len();
    };
}

watched! {
    Distance = "vehicle.distance" in "m",
    VehicleSpeed = "vehicle.vehicle_speed" in "km/h",
    DesiredSpeed = "vehicle.desired_speed" in "km/h",
    MotorSpeed = "vehicle.motor_speed" in "rpm",
    MotorTorque = "vehicle.motor_torque" in "N.m",
    MaxTorque = "controller.max_torque" in "N.m",
    AllowedPositive = "controller.allowed_torque_positive" in "N.m",
    AllowedNegative = "controller.allowed_torque_negative" in "N.m",
    NormalisedMotor = "controller.normalised_torque_motor" in "1",
    NormalisedGenerator = "controller.normalised_torque_generator" in "1",
    DeratingActive = "controller.derating_active" in "1",
    LoadRatio = "controller.load_ratio" in "1",
    TableFactor = "controller.table_factor" in "1",
    EndWinding = "motor.end_winding_temperature" in "degC",
    Stator = "motor.stator_temperature" in "degC",
    Rotor = "motor.rotor_temperature" in "degC",
    EndWindingLoss = "motor.end_winding_copper_loss" in "W",
    TotalLoss = "motor.total_loss" in "W",
    ElectricalPower = "motor.electrical_power" in "W",
    SafetyLimiting = "controller.safety_limiting" in "1",
    MismatchHeat = "controller.mismatch_heat" in "W",
    Sensor = "motor.end_winding_sensor_temperature" in "degC",
    EstimatedEndWinding = "controller.estimated_end_winding_temperature" in "degC",
    EstimatedRotor = "controller.estimated_rotor_temperature" in "degC",
}

/// The display unit each watched output is converted to, if its declared unit is another.
fn watched_conversions(system: &mut System) -> Result<Vec<Option<DisplayUnit>>> {
    WATCHED
        .iter()
        .map(|&(port, wanted)| {
            let (component, name) = port.split_once('.').expect("component.variable");
            let instance = system.component(component).ok_or_else(|| MasterError::Port(format!("no component `{component}`")))?;
            let fmu = instance.fmu();
            Ok(display_unit_for(&fmu.description, fmu.variable(name)?, wanted)?.cloned())
        })
        .collect()
}

/// The row of a communication point from the watched outputs, in `Sample`'s units.
fn row(time_s: f64, w: &[f64; N_WATCHED]) -> Sample {
    let at = |index: W| w[index as usize];
    Sample {
        time_s,
        distance_m: at(W::Distance),
        speed_kmh: at(W::VehicleSpeed),
        desired_speed_kmh: at(W::DesiredSpeed),
        motor_speed_rpm: at(W::MotorSpeed),
        motor_torque_nm: at(W::MotorTorque),
        max_torque_nm: at(W::MaxTorque),
        allowed_positive_nm: at(W::AllowedPositive),
        allowed_negative_nm: at(W::AllowedNegative),
        normalised_motor: at(W::NormalisedMotor),
        normalised_generator: at(W::NormalisedGenerator),
        derating_active: at(W::DeratingActive) != 0.0,
        safety_limiting: at(W::SafetyLimiting) != 0.0,
        load_ratio: at(W::LoadRatio),
        table_factor: at(W::TableFactor),
        mismatch_heat_w: at(W::MismatchHeat),
        sensor_end_winding_c: at(W::Sensor),
        estimated_end_winding_c: at(W::EstimatedEndWinding),
        estimated_rotor_c: at(W::EstimatedRotor),
        end_winding_c: at(W::EndWinding),
        stator_c: at(W::Stator),
        rotor_c: at(W::Rotor),
        end_winding_loss_w: at(W::EndWindingLoss),
        total_loss_w: at(W::TotalLoss),
        electrical_power_w: at(W::ElectricalPower),
        fluctuation_motor: 0.0,
        fluctuation_generator: 0.0,
    }
}

/// Loads the lap system with the parameters applied, ready at t = 0.
pub fn lap_system(params: &Params, strategy: Strategy, options: &FmuRunOptions) -> Result<System> {
    let file = SystemFile::parse(LAP_SYSTEM_TOML)?;
    let track_file = options
        .track_file
        .map(|t| std::fs::canonicalize(t).map_err(|e| MasterError::InputFile(format!("{}: {e}", t.display()))))
        .transpose()?;
    let plant = options.plant_thermal.map(|thermal| Params { thermal: thermal.clone(), ..params.clone() });
    let starts = |component: &str, fmu: &Fmu| -> Result<Vec<(String, StartValue)>> {
        let description = &fmu.description;
        let component_params = match (component, &plant) {
            ("motor", Some(plant)) => plant,
            _ => params,
        };
        let mut starts = parameter_starts(description, component_params)?;
        let inlet = || -> Result<StartValue> {
            let variable = fmu.variable("coolant_inlet_temperature")?;
            Ok(StartValue::Float(to_declared_unit(description, variable, params.sim.coolant_inlet_c, "degC")?))
        };
        match component {
            "controller" => {
                let value = description
                    .enumeration_value("Strategy", strategy.name())
                    .ok_or_else(|| MasterError::StartValue(format!("{}: no strategy `{}`", fmu.path.display(), strategy.name())))?;
                starts.push(("strategy".into(), StartValue::Integer(value.into())));
                // The lap system names the strategy by its code, which overrides the enumeration.
                starts.push(("strategy_code".into(), StartValue::Integer(value.into())));
                starts.push(("coolant_inlet_temperature".into(), inlet()?));
            }
            "motor" => starts.push(("coolant_inlet_temperature".into(), inlet()?)),
            "vehicle" => {
                starts.push(("nominal_step".into(), StartValue::Float(params.sim.dt)));
                if let Some(track) = &track_file {
                    starts.push(("track_file".into(), StartValue::String(track.to_string_lossy().into_owned())));
                }
            }
            _ => {}
        }
        Ok(starts)
    };
    System::with_starts(&file, options.fmu_dir, params.sim.dt, 0.0, options.log.clone(), &starts)
}

/// Drives `params.sim.laps` laps through the FMUs. Each communication point's row also
/// completes the step before it (its distance is where that step ended), so the master
/// reads every output once per point, within the propagation's own calls.
pub fn simulate_through_fmus(
    params: &Params,
    track: &Track,
    strategy: Strategy,
    options: &FmuRunOptions,
    progress: &mut dyn FnMut(f64) -> std::ops::ControlFlow<()>,
) -> Result<SimResult> {
    let mut system = lap_system(params, strategy, options)?;
    let limit = time_limit_s(&Vehicle::new(params, track), params.sim.laps);
    let ports: Vec<&str> = WATCHED.iter().map(|(port, _)| *port).collect();
    let handles = system.watch(&ports)?;
    let conversions = watched_conversions(&mut system)?;
    let mut watched = [0.0; N_WATCHED];
    let mut recorder = LapRecorder::new(params, track.length(), limit, options.record_every, progress);
    let mut pending: Option<Sample> = None;
    let last = loop {
        for ((value, &handle), conversion) in watched.iter_mut().zip(&handles).zip(&conversions) {
            let declared = system.value(handle);
            *value = conversion.as_ref().map_or(declared, |display| display.to_display(declared, false));
        }
        let now = row(system.time(), &watched);
        if let Some(previous) = pending.take() {
            recorder.record(previous, now.distance_m);
        }
        if !recorder.running(now.time_s) {
            break now;
        }
        pending = Some(now);
        system.advance()?;
        system.propagate()?;
    };
    let last_temps = NodeTemps { end_winding_c: last.end_winding_c, stator_c: last.stator_c, rotor_c: last.rotor_c };
    system.terminate()?;
    Ok(recorder.finish(strategy, &last_temps))
}
