//! The lap study run through the three FMUs by the master, with the same metrics code as
//! the in-process run. The FMUs are reached only through their modelDescription and C ABI:
//! parameters are matched by the FMUs' documented naming (a core path without its unit
//! suffix) and converted by the unit each variable declares.

use std::path::Path;

use fmu_core::derating::Strategy;
use fmu_core::params::{leaves, rad_s_to_rpm};
use fmu_core::sim::{time_limit_s, LapRecorder, Sample, SimResult};
use fmu_core::thermal::NodeTemps;
use fmu_core::track::Track;
use fmu_core::vehicle::Vehicle;
use fmu_core::Params;
use model_description::{Causality, ModelDescription, VariableKind};

use crate::importer::{Fmu, LogTarget};
use crate::master::{MasterError, Result, System, SystemFile, LAP_SYSTEM_TOML};

const KELVIN: f64 = 273.15;

/// The core value of an FMU parameter, converted to the unit the FMU declares.
fn fmu_value(unit: Option<&str>, relative: bool, core_path: &str, core: f64) -> f64 {
    match (unit, core_path) {
        // A difference (relativeQuantity) in K is the same number in degC.
        (Some("K"), p) if p.ends_with("_c") && !relative => core + KELVIN,
        (Some("rad/s"), p) if p.ends_with("_rpm") => fmu_core::params::rpm_to_rad_s(core),
        (Some("m/s"), p) if p.ends_with("_kmh") => core / 3.6,
        _ => core,
    }
}

/// Start values for every FMU parameter that corresponds to a core parameter.
fn parameter_starts(description: &ModelDescription, params: &Params) -> Vec<(String, toml::Value)> {
    let tree = serde_json::to_value(params).expect("parameters serialise");
    let core = leaves(&tree);
    // Each core path under the names an FMU may give it (the path without its unit suffix).
    let mut by_name: std::collections::HashMap<&str, (&str, &serde_json::Value)> = std::collections::HashMap::new();
    for (path, value) in &core {
        for name in [path.as_str(), path.trim_end_matches("_c"), path.trim_end_matches("_rpm"), path.trim_end_matches("_kmh")] {
            by_name.entry(name).or_insert((path.as_str(), value));
        }
    }
    let mut starts = Vec::new();
    for v in description.model_variables.variables.iter().filter(|v| v.causality() == Causality::Parameter) {
        let Some(&(path, value)) = by_name.get(v.name.as_str()) else {
            continue;
        };
        let start = match (&v.kind, value) {
            (VariableKind::Real(r), serde_json::Value::Number(n)) => {
                toml::Value::Float(fmu_value(r.unit.as_deref(), r.relative_quantity == Some(true), path, n.as_f64().unwrap_or(f64::NAN)))
            }
            (VariableKind::Integer(_), serde_json::Value::Number(n)) => toml::Value::Integer(n.as_i64().unwrap_or(0)),
            (VariableKind::Boolean(_), serde_json::Value::Bool(b)) => toml::Value::Boolean(*b),
            _ => continue,
        };
        starts.push((v.name.clone(), start));
    }
    starts
}

/// The enumeration value of `item` in the type `type_name`, from the description.
pub struct FmuRunOptions<'a> {
    pub fmu_dir: &'a Path,
    /// The track file the vehicle FMU should read (None: its embedded circuit).
    pub track_file: Option<&'a Path>,
    pub record_every: usize,
    pub log: LogTarget,
}

/// The outputs a lap study reads at each communication point, in the order of `row`.
const WATCHED: [&str; 20] = [
    "vehicle.distance",
    "vehicle.vehicle_speed",
    "vehicle.desired_speed",
    "vehicle.motor_speed",
    "vehicle.motor_torque",
    "controller.max_torque",
    "controller.allowed_torque_positive",
    "controller.allowed_torque_negative",
    "controller.normalised_torque_motor",
    "controller.normalised_torque_generator",
    "controller.derating_active",
    "controller.load_ratio",
    "controller.learning_factor",
    "motor.end_winding_temperature",
    "motor.stator_temperature",
    "motor.rotor_temperature",
    "motor.end_winding_copper_loss",
    "motor.total_loss",
    "motor.electrical_power",
    "controller.safety_limiting",
];

/// The row of a communication point from the watched outputs (SI from the FMUs, the
/// units of `Sample` out).
fn row(time_s: f64, w: &[f64; WATCHED.len()]) -> Sample {
    Sample {
        time_s,
        distance_m: w[0],
        speed_kmh: w[1] * 3.6,
        desired_speed_kmh: w[2] * 3.6,
        motor_speed_rpm: rad_s_to_rpm(w[3]),
        motor_torque_nm: w[4],
        max_torque_nm: w[5],
        allowed_positive_nm: w[6],
        allowed_negative_nm: w[7],
        normalised_motor: w[8],
        normalised_generator: w[9],
        derating_active: w[10] != 0.0,
        safety_limiting: w[19] != 0.0,
        load_ratio: w[11],
        learning_factor: w[12],
        end_winding_c: w[13] - KELVIN,
        stator_c: w[14] - KELVIN,
        rotor_c: w[15] - KELVIN,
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
        let mut starts = parameter_starts(description, params);
        let inlet = toml::Value::Float(params.sim.coolant_inlet_c + KELVIN);
        match component {
            "controller" => {
                let value = description
                    .enumeration_value("Strategy", strategy.name())
                    .ok_or_else(|| MasterError::System(format!("{}: no strategy `{}`", fmu.path.display(), strategy.name())))?;
                starts.push(("strategy".into(), toml::Value::Integer(value.into())));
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
    let handles = system.watch(&WATCHED)?;
    let mut watched = [0.0; WATCHED.len()];
    let mut recorder = LapRecorder::new(params, track.length(), limit, options.record_every, progress);
    let mut pending: Option<Sample> = None;
    let last = loop {
        for (value, &handle) in watched.iter_mut().zip(&handles) {
            *value = system.value(handle);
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
