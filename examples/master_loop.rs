//! The Rust master's side of `benches/master_vs_fmpy.py`: the lap system through the three
//! FMUs with the eight outputs the fmpy loop records, rows kept in memory, as that loop does.
//! `cargo run --release --example master_loop -- FMU_DIR STEPS \[REPEATS\]` prints JSON:
//! setup (unpack, dlopen, instantiate, initialise) and stepping, each the median of REPEATS.
use std::time::Instant;

use derating::fmu_laps::{lap_system, FmuRunOptions};
use derating::importer::LogTarget;
use fmu_core::derating::Strategy;
use fmu_core::Params;

const RECORDED: [&str; 8] = [
    "vehicle.distance",
    "vehicle.vehicle_speed",
    "vehicle.motor_speed",
    "vehicle.motor_torque",
    "controller.allowed_torque_positive",
    "controller.normalised_torque_motor",
    "motor.end_winding_temperature",
    "motor.end_winding_copper_loss",
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().expect("FMU folder"));
    let steps: usize = args.next().expect("number of steps").parse()?;
    let repeats: usize = args.next().map_or(Ok(5), |r| r.parse())?;
    let params = Params::default();
    let options = FmuRunOptions { fmu_dir: &dir, track_file: None, record_every: 0, log: LogTarget::Stderr, plant_thermal: None };
    let (mut setups, mut loops) = (Vec::new(), Vec::new());
    let mut last = 0.0;
    for _ in 0..repeats {
        let start = Instant::now();
        let mut system = lap_system(&params, Strategy::Plp, &options)?;
        let slots = system.watch(&RECORDED)?;
        setups.push(start.elapsed().as_secs_f64());
        let start = Instant::now();
        let mut rows: Vec<[f64; 9]> = Vec::with_capacity(steps);
        for _ in 0..steps {
            system.propagate()?;
            let mut row = [system.time(); 9];
            for (value, &slot) in row[1..].iter_mut().zip(&slots) {
                *value = system.value(slot);
            }
            rows.push(row);
            system.advance()?;
        }
        loops.push(start.elapsed().as_secs_f64());
        last = rows.last().map_or(0.0, |r| r[7]);
        system.terminate()?;
    }
    println!("{{\"setup_s\": {}, \"stepping_s\": {}, \"steps\": {steps}, \"last_end_winding_k\": {last}}}", median(setups), median(loops));
    Ok(())
}
