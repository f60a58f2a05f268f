//! The lap study run through the three FMUs by the master, with the same metrics code as
//! the in-process run. The FMUs are reached only through their modelDescription and C ABI:
//! parameters are matched by the FMUs' documented naming (a core path without its unit
//! suffix) and converted by the unit each variable declares.

use std::path::Path;

use fmu_core::derating::Strategy;
use fmu_core::params::{leaves, rad_s_to_rpm};
use fmu_core::sim::{time_limit_s, LapRecorder, SimResult, Sample};
use fmu_core::thermal::NodeTemps;
use fmu_core::track::Track;
use fmu_core::vehicle::Vehicle;
use fmu_core::Params;
use model_description::{Causality, ModelDescription, SimpleTypeKind, VariableKind};

use crate::importer::{Fmu, Instance, LogTarget};
use crate::master::{MasterError, Result, System, SystemFile, LAP_SYSTEM_TOML};

const KELVIN: f64 = 273.15;

/// The core value of an FMU parameter, converted to the unit the FMU declares.
fn fmu_value(unit: Option<&str>, core_path: &str, core: f64) -> f64 {
    match (unit, core_path) {
        (Some("K"), p) if p.ends_with("_c") => core + KELVIN,
        (Some("rad/s"), p) if p.ends_with("_rpm") => fmu_core::params::rpm_to_rad_s(core),
        (Some("m/s"), p) if p.ends_with("_kmh") => core / 3.6,
        _ => core,
    }
}

/// Start values for every FMU parameter that corresponds to a core parameter.
fn parameter_starts(description: &ModelDescription, params: &Params) -> Vec<(String, toml::Value)> {
    let tree = serde_json::to_value(params).expect("parameters serialise");
    let core = leaves(&tree);
    let mut starts = Vec::new();
    for v in description.model_variables.variables.iter().filter(|v| v.causality() == Causality::Parameter) {
        let Some((path, value)) = core.iter().find(|(p, _)| [p.as_str(), p.trim_end_matches("_c"), p.trim_end_matches("_rpm"), p.trim_end_matches("_kmh")].contains(&v.name.as_str()))
        else {
            continue;
        };
        let start = match (&v.kind, value) {
            (VariableKind::Real(r), serde_json::Value::Number(n)) => toml::Value::Float(fmu_value(r.unit.as_deref(), path, n.as_f64().unwrap_or(f64::NAN))),
            (VariableKind::Integer(_), serde_json::Value::Number(n)) => toml::Value::Integer(n.as_i64().unwrap_or(0)),
            (VariableKind::Boolean(_), serde_json::Value::Bool(b)) => toml::Value::Boolean(*b),
            _ => continue,
        };
        starts.push((v.name.clone(), start));
    }
    starts
}

/// The enumeration value of `item` in the type `type_name`, from the description.
fn enumeration_value(description: &ModelDescription, type_name: &str, item: &str) -> Option<i64> {
    description.type_definitions.as_ref()?.simple_types.iter().find(|t| t.name == type_name).and_then(|t| match &t.kind {
        SimpleTypeKind::Enumeration(e) => e.items.iter().find(|i| i.name == item).map(|i| i.value as i64),
        _ => None,
    })
}

pub struct FmuRunOptions<'a> {
    pub fmu_dir: &'a Path,
    /// The track file the vehicle FMU should read (None: its embedded circuit).
    pub track_file: Option<&'a Path>,
    pub record_every: usize,
    pub log: LogTarget,
}

/// Indices into the value buffers read each step.
const VEHICLE: [&str; 5] = ["distance", "vehicle_speed", "desired_speed", "motor_speed", "motor_torque"];
const CONTROLLER: [&str; 7] = ["max_torque", "allowed_torque_positive", "allowed_torque_negative", "normalised_torque_motor", "normalised_torque_generator", "load_ratio", "learning_factor"];
const MOTOR: [&str; 6] = ["end_winding_temperature", "stator_temperature", "rotor_temperature", "end_winding_copper_loss", "total_loss", "electrical_power"];

fn value_references(instance: &Instance, names: &[&str]) -> Result<Vec<u32>> {
    names.iter().map(|n| Ok(instance.fmu().variable(n)?.value_reference)).collect()
}

/// Loads the lap system with the parameters applied, ready at t = 0.
pub fn lap_system(params: &Params, strategy: Strategy, options: &FmuRunOptions) -> Result<System> {
    let file = SystemFile::parse(LAP_SYSTEM_TOML)?;
    let track_file = options.track_file.map(|t| std::fs::canonicalize(t).map_err(|e| MasterError::System(format!("{}: {e}", t.display())))).transpose()?;
    let starts = |component: &str, fmu: &Fmu| -> Result<Vec<(String, toml::Value)>> {
        let description = &fmu.description;
        let mut starts = parameter_starts(description, params);
        let inlet = toml::Value::Float(params.sim.coolant_inlet_c + KELVIN);
        match component {
            "controller" => {
                let value = enumeration_value(description, "Strategy", strategy.name()).ok_or_else(|| MasterError::System(format!("{}: no strategy `{}`", fmu.path.display(), strategy.name())))?;
                starts.push(("strategy".into(), toml::Value::Integer(value)));
                starts.push(("coolant_inlet_temperature".into(), inlet));
            }
            "motor" => starts.push(("coolant_inlet_temperature".into(), inlet)),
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

/// Drives `params.sim.laps` laps through the FMUs.
pub fn simulate_through_fmus(params: &Params, track: &Track, strategy: Strategy, options: &FmuRunOptions, progress: &mut dyn FnMut(f64)) -> Result<SimResult> {
    let mut system = lap_system(params, strategy, options)?;
    let limit = time_limit_s(&Vehicle::new(params, track), params.sim.laps);
    let vrs = |system: &mut System, name: &str, names: &[&str]| value_references(system.component(name).expect("lap system component"), names);
    let (vehicle_vrs, controller_vrs, motor_vrs) = (vrs(&mut system, "vehicle", &VEHICLE)?, vrs(&mut system, "controller", &CONTROLLER)?, vrs(&mut system, "motor", &MOTOR)?);
    let active_vr = vrs(&mut system, "controller", &["derating_active"])?;
    let (mut v, mut c, mut m, mut active) = ([0.0; 5], [0.0; 7], [0.0; 6], [false]);
    let mut recorder = LapRecorder::new(params, track.length(), limit, options.record_every, progress);
    while recorder.running(system.time()) {
        system.propagate()?;
        let time_s = system.time();
        system.component("vehicle").unwrap().get_real(&vehicle_vrs, &mut v)?;
        let controller = system.component("controller").unwrap();
        controller.get_real(&controller_vrs, &mut c)?;
        controller.get_boolean(&active_vr, &mut active)?;
        system.component("motor").unwrap().get_real(&motor_vrs, &mut m)?;
        system.advance()?;
        let mut distance_end = [0.0];
        system.component("vehicle").unwrap().get_real(&vehicle_vrs[..1], &mut distance_end)?;
        let row = Sample {
            time_s,
            distance_m: v[0],
            speed_kmh: v[1] * 3.6,
            desired_speed_kmh: v[2] * 3.6,
            motor_speed_rpm: rad_s_to_rpm(v[3]),
            motor_torque_nm: v[4],
            max_torque_nm: c[0],
            allowed_positive_nm: c[1],
            allowed_negative_nm: c[2],
            normalised_motor: c[3],
            normalised_generator: c[4],
            derating_active: active[0],
            load_ratio: c[5],
            learning_factor: c[6],
            end_winding_c: m[0] - KELVIN,
            stator_c: m[1] - KELVIN,
            rotor_c: m[2] - KELVIN,
            end_winding_loss_w: m[3],
            total_loss_w: m[4],
            electrical_power_w: m[5],
            fluctuation_motor: 0.0,
            fluctuation_generator: 0.0,
        };
        recorder.record(row, distance_end[0]);
    }
    let mut end = [0.0; 3];
    system.component("motor").unwrap().get_real(&motor_vrs[..3], &mut end)?;
    let last_temps = NodeTemps { end_winding_c: end[0] - KELVIN, stator_c: end[1] - KELVIN, rotor_c: end[2] - KELVIN };
    system.terminate()?;
    Ok(recorder.finish(strategy, &last_temps))
}
