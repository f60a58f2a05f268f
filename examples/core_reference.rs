//! fmu-core driven directly, without any FMI layer: the reference the fmpy harness compares
//! each FMU with. Default parameters; FMU units (K, rad/s) at the edges.
//!
//! `core_reference MODEL INPUT.csv STEP OUTPUT.csv`, MODEL one of MotorThermal,
//! DeratingController, Vehicle. Row k of the input holds time t_k and the inputs applied over
//! \[t_k, t_k + STEP\]; row k of the output holds t_k + STEP and the outputs there, with the
//! feedthrough outputs still seeing the inputs of row k (as an importer records them).

use std::error::Error;

use fmu_core::derating::{DeratingController, MeasuredLosses, Measurements, StepInputs, Strategy};
use fmu_core::metrics::LapCounter;
use fmu_core::params::{rad_s_to_rpm, rpm_to_rad_s};
use fmu_core::thermal::MotorThermal;
use fmu_core::track::Track;
use fmu_core::vehicle::Vehicle;
use fmu_core::Params;

const K: f64 = 273.15;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, model, input, step, output] = args.as_slice() else {
        return Err("usage: core_reference MODEL INPUT.csv STEP OUTPUT.csv".into());
    };
    let h: f64 = step.parse()?;
    let mut reader = csv::Reader::from_path(input)?;
    let header = reader.headers()?.clone();
    let rows: Vec<Vec<f64>> =
        reader.records().map(|r| r.map(|r| r.iter().map(|f| f.parse::<f64>().unwrap()).collect())).collect::<Result<_, _>>()?;
    let column = |name: &str| header.iter().position(|h| h == name).ok_or_else(|| format!("input has no column {name}"));
    let params = Params::default();
    let mut writer = csv::Writer::from_path(output)?;
    match model.as_str() {
        "MotorThermal" => {
            let (t, n, inlet) = (column("motor_torque")?, column("motor_speed")?, column("coolant_inlet_temperature")?);
            writer.write_record([
                "time",
                "end_winding_temperature",
                "end_winding_sensor_temperature",
                "stator_temperature",
                "rotor_temperature",
                "heat_end_winding",
                "heat_stator",
                "heat_rotor",
                "total_loss",
                "end_winding_copper_loss",
                "electrical_power",
            ])?;
            let mut motor = MotorThermal::new(&params);
            for row in &rows {
                let speed_rpm = rad_s_to_rpm(row[n]);
                motor.step(row[t], speed_rpm, row[inlet] - K, h);
                let l = motor.losses(row[t], speed_rpm);
                let temps = motor.temps;
                let power = motor.motor.electrical_power(row[t], speed_rpm, &l);
                let values = [
                    row[0] + h,
                    temps.end_winding_c + K,
                    motor.sensor.reading_c() + K,
                    temps.stator_c + K,
                    temps.rotor_c + K,
                    l.end_winding,
                    l.stator,
                    l.rotor,
                    l.total(),
                    l.end_winding,
                    power,
                ];
                writer.write_record(values.iter().map(|v| format!("{v:e}")))?;
            }
        }
        "DeratingController" => {
            let (n, ew, inlet) = (column("motor_speed")?, column("end_winding_temperature")?, column("coolant_inlet_temperature")?);
            writer.write_record([
                "time",
                "allowed_torque_positive",
                "allowed_torque_negative",
                "max_torque",
                "normalised_torque_motor",
                "normalised_torque_generator",
                "derating_active",
                "load_ratio",
                "table_factor",
            ])?;
            // The torque, rotor and loss inputs are optional: without them, the FMU's start values.
            let optional = |name: &str| column(name).ok();
            let (torque, rotor, loss, rotor_loss) =
                (optional("motor_torque"), optional("rotor_temperature"), optional("end_winding_loss"), optional("rotor_loss"));
            let mut controller = DeratingController::new(Strategy::Plp, &params);
            for row in &rows {
                let m = Measurements {
                    speed_rpm: rad_s_to_rpm(row[n]),
                    end_winding_c: row[ew] - K,
                    // the FMU's start value goes through K and back, as an importer's would
                    rotor_c: Some(rotor.map_or(params.sim.initial_temp_c + K, |c| row[c]) - K),
                    inlet_c: row[inlet] - K,
                };
                let losses = MeasuredLosses { end_winding_w: loss.map_or(0.0, |c| row[c]), rotor_w: rotor_loss.map_or(0.0, |c| row[c]) };
                controller.record(&m, &StepInputs { torque_nm: torque.map_or(0.0, |c| row[c]), losses: Some(losses), limits: None }, h);
                let l = controller.limits(&m);
                let values = [
                    row[0] + h,
                    l.positive,
                    l.negative,
                    l.envelope,
                    l.normalised_motor(),
                    l.normalised_generator(),
                    l.derating_active as u8 as f64,
                    l.load_ratio,
                    controller.settle_factor(),
                ];
                writer.write_record(values.iter().map(|v| format!("{v:e}")))?;
            }
        }
        "Vehicle" => {
            let (pos, neg) = (column("allowed_torque_positive")?, column("allowed_torque_negative")?);
            writer.write_record([
                "time",
                "motor_torque",
                "motor_speed",
                "vehicle_speed",
                "desired_speed",
                "distance",
                "completed_laps",
                "last_lap_time",
            ])?;
            let mut vehicle = Vehicle::new(&params, &Track::default_circuit());
            let mut laps = LapCounter::new(vehicle.lap_length());
            for row in &rows {
                let plan = vehicle.plan(row[pos], row[neg], h);
                let start = vehicle.state().distance;
                vehicle.apply(&plan);
                laps.record(row[0], h, start, vehicle.state().distance);
                let next = vehicle.plan(row[pos], row[neg], h);
                let values = [
                    row[0] + h,
                    next.motor_torque,
                    rpm_to_rad_s(vehicle.motor_speed_rpm()),
                    vehicle.state().speed,
                    vehicle.desired_speed(),
                    vehicle.state().distance,
                    laps.completed() as f64,
                    laps.last_lap_time(0.0),
                ];
                writer.write_record(values.iter().map(|v| format!("{v:e}")))?;
            }
        }
        other => return Err(format!("unknown model {other}").into()),
    }
    writer.flush()?;
    Ok(())
}
