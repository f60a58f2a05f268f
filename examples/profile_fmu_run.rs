//! Times the phases of a five-lap run through the FMUs (setup vs stepping), for BENCHMARKS.md.
//! `cargo run --release --example profile_fmu_run -- FMU_DIR`
use std::time::Instant;

use derating::fmu_laps::{lap_system, simulate_through_fmus, FmuRunOptions};
use derating::importer::LogTarget;
use fmu_core::derating::Strategy;
use fmu_core::track::Track;
use fmu_core::Params;

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("FMU folder"));
    let params = Params::default();
    let options = FmuRunOptions { fmu_dir: &dir, track_file: None, record_every: 0, log: LogTarget::Stderr, plant_thermal: None };
    let n: usize = std::env::var("RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let loads: f64 = (0..n).map(|_| load_only(&dir)).sum::<f64>() / n as f64;
    println!("unpack + dlopen of the three FMUs (one shared library): {:.1} ms", loads * 1e3);
    for strategy in [Strategy::Basic, Strategy::Plp] {
        let start = Instant::now();
        for _ in 0..n {
            drop(lap_system(&params, strategy, &options).unwrap());
        }
        let setup = start.elapsed().as_secs_f64() / n as f64;
        let start = Instant::now();
        for _ in 0..n {
            simulate_through_fmus(&params, &Track::default_circuit(), strategy, &options, &mut fmu_core::sim::keep_going).unwrap();
        }
        let whole = start.elapsed().as_secs_f64() / n as f64;
        println!(
            "{}: setup {:.1} ms, whole run {:.1} ms, stepping {:.1} ms",
            strategy.name(),
            setup * 1e3,
            whole * 1e3,
            (whole - setup) * 1e3
        );
    }
}

fn load_only(dir: &std::path::Path) -> f64 {
    let start = Instant::now();
    // as a system loads them: each FMU unpacked and loaded on its own
    let mut loaded = Vec::new();
    for name in ["Vehicle", "DeratingController", "MotorThermal"] {
        loaded.push(derating::importer::Fmu::load(&dir.join(format!("{name}.fmu"))).unwrap());
    }
    drop(loaded);
    start.elapsed().as_secs_f64()
}
