//! The lap study run through the three FMUs by the master, with the same metrics code as
//! the in-process run. The FMUs are reached only through their modelDescription and C ABI:
//! parameters are matched by the FMUs' documented naming (a core path without its unit
//! suffix) and converted by the unit each variable declares.

use std::path::Path;

use fmu_core::derating::Strategy;
use fmu_core::params::{leaves, parameter_info, quantity_name};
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
            .ok_or_else(|| MasterError::System(format!("`{}` is in {unit}, which declares no display unit {other}", variable.name))),
    }
}

/// `value` in `from_unit` as a value of `variable` in the unit it declares.
fn to_declared_unit(description: &ModelDescription, variable: &ScalarVariable, value: f64, from_unit: &str) -> Result<f64> {
    let relative = matches!(&variable.kind, VariableKind::Real(r) if r.relative_quantity == Some(true));
    Ok(display_unit_for(description, variable, from_unit)?.map_or(value, |display| display.to_unit(value, relative)))
}

/// Start values for every FMU parameter that is a core parameter: matched by the one naming
/// rule (`quantity_name`), converted from the core's unit to the unit the FMU declares.
fn parameter_starts(description: &ModelDescription, params: &Params) -> Result<Vec<(String, toml::Value)>> {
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
                toml::Value::Float(to_declared_unit(description, v, n.as_f64().unwrap_or(f64::NAN), core_unit)?)
            }
            (VariableKind::Integer(_), serde_json::Value::Number(n)) => toml::Value::Integer(n.as_i64().unwrap_or(0)),
            (VariableKind::Boolean(_), serde_json::Value::Bool(b)) => toml::Value::Boolean(*b),
            _ => continue,
        };
        starts.push((v.name.clone(), start));
    }
    Ok(starts)
}

/// The enumeration value of `item` in the type `type_name`, from the description.
pub struct FmuRunOptions<'a> {
    pub fmu_dir: &'a Path,
    /// The track file the vehicle FMU should read (None: its embedded circuit).
    pub track_file: Option<&'a Path>,
    pub record_every: usize,
    pub log: LogTarget,
}

/// The outputs a lap study reads at each communication point, in the order of `row`, with
/// the unit `Sample` has them in (converted from the unit each FMU declares).
const WATCHED: [(&str, &str); 24] = [
    ("vehicle.distance", "m"),
    ("vehicle.vehicle_speed", "km/h"),
    ("vehicle.desired_speed", "km/h"),
    ("vehicle.motor_speed", "rpm"),
    ("vehicle.motor_torque", "N.m"),
    ("controller.max_torque", "N.m"),
    ("controller.allowed_torque_positive", "N.m"),
    ("controller.allowed_torque_negative", "N.m"),
    ("controller.normalised_torque_motor", "1"),
    ("controller.normalised_torque_generator", "1"),
    ("controller.derating_active", "1"),
    ("controller.load_ratio", "1"),
    ("controller.table_factor", "1"),
    ("motor.end_winding_temperature", "degC"),
    ("motor.stator_temperature", "degC"),
    ("motor.rotor_temperature", "degC"),
    ("motor.end_winding_copper_loss", "W"),
    ("motor.total_loss", "W"),
    ("motor.electrical_power", "W"),
    ("controller.safety_limiting", "1"),
    ("controller.mismatch_heat", "W"),
    ("motor.end_winding_sensor_temperature", "degC"),
    ("controller.estimated_end_winding_temperature", "degC"),
    ("controller.estimated_rotor_temperature", "degC"),
];

/// The display unit each watched output is converted to, if its declared unit is another.
fn watched_conversions(system: &mut System) -> Result<Vec<Option<DisplayUnit>>> {
    WATCHED
        .iter()
        .map(|&(port, wanted)| {
            let (component, name) = port.split_once('.').expect("component.variable");
            let instance = system.component(component).ok_or_else(|| MasterError::System(format!("no component `{component}`")))?;
            let fmu = instance.fmu();
            Ok(display_unit_for(&fmu.description, fmu.variable(name)?, wanted)?.cloned())
        })
        .collect()
}

/// The row of a communication point from the watched outputs, in `Sample`'s units.
fn row(time_s: f64, w: &[f64; WATCHED.len()]) -> Sample {
    Sample {
        time_s,
        distance_m: w[0],
        speed_kmh: w[1],
        desired_speed_kmh: w[2],
        motor_speed_rpm: w[3],
        motor_torque_nm: w[4],
        max_torque_nm: w[5],
        allowed_positive_nm: w[6],
        allowed_negative_nm: w[7],
        normalised_motor: w[8],
        normalised_generator: w[9],
        derating_active: w[10] != 0.0,
        safety_limiting: w[19] != 0.0,
        load_ratio: w[11],
        table_factor: w[12],
        mismatch_heat_w: w[20],
        sensor_end_winding_c: w[21],
        estimated_end_winding_c: w[22],
        estimated_rotor_c: w[23],
        end_winding_c: w[13],
        stator_c: w[14],
        rotor_c: w[15],
        end_winding_loss_w: w[16],
        total_loss_w: w[17],
        electrical_power_w: w[18],
        fluctuation_motor: 0.0,
        fluctuation_generator: 0.0,
    }
}

/// Loads the lap system with the parameters applied, ready at t = 0.
pub fn lap_system(params: &Params, strategy: Strategy, options: &FmuRunOptions) -> Result<System> {
    let file = SystemFile::parse(LAP_SYSTEM_TOML)?;
    let track_file = options
        .track_file
        .map(|t| std::fs::canonicalize(t).map_err(|e| MasterError::System(format!("{}: {e}", t.display()))))
        .transpose()?;
    let starts = |component: &str, fmu: &Fmu| -> Result<Vec<(String, toml::Value)>> {
        let description = &fmu.description;
        let mut starts = parameter_starts(description, params)?;
        let inlet = || -> Result<toml::Value> {
            let variable = fmu.variable("coolant_inlet_temperature")?;
            Ok(toml::Value::Float(to_declared_unit(description, variable, params.sim.coolant_inlet_c, "degC")?))
        };
        match component {
            "controller" => {
                let value = description
                    .enumeration_value("Strategy", strategy.name())
                    .ok_or_else(|| MasterError::System(format!("{}: no strategy `{}`", fmu.path.display(), strategy.name())))?;
                starts.push(("strategy".into(), toml::Value::Integer(value.into())));
                // The lap system names the strategy by its code, which overrides the enumeration.
                starts.push(("strategy_code".into(), toml::Value::Integer(value.into())));
                starts.push(("coolant_inlet_temperature".into(), inlet()?));
            }
            "motor" => starts.push(("coolant_inlet_temperature".into(), inlet()?)),
            "vehicle" => {
                starts.push(("nominal_step".into(), toml::Value::Float(params.sim.dt)));
                if let Some(track) = &track_file {
                    starts.push(("track_file".into(), toml::Value::String(track.to_string_lossy().into_owned())));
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
    progress: &mut dyn FnMut(f64),
) -> Result<SimResult> {
    let mut system = lap_system(params, strategy, options)?;
    let limit = time_limit_s(&Vehicle::new(params, track), params.sim.laps);
    let ports: Vec<&str> = WATCHED.iter().map(|(port, _)| *port).collect();
    let handles = system.watch(&ports)?;
    let conversions = watched_conversions(&mut system)?;
    let mut watched = [0.0; WATCHED.len()];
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
