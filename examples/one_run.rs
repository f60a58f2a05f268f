//! One five-lap run, nothing else (no CSV, no plots): the unit `valgrind --tool=callgrind`
//! counts for BENCHMARKS.md.
//! `cargo run --release --example one_run -- in-process|FMU_DIR basic|plp`
use derating::fmu_laps::{simulate_through_fmus, FmuRunOptions};
use derating::importer::LogTarget;
use fmu_core::derating::Strategy;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;

fn main() {
    let mut args = std::env::args().skip(1);
    let (path, strategy) = (args.next().expect("in-process or an FMU folder"), args.next().unwrap_or_else(|| "basic".into()));
    let strategy = if strategy == "plp" { Strategy::Plp } else { Strategy::Basic };
    let (params, track) = (Params::default(), Track::default_circuit());
    let summary = if path == "in-process" {
        let mut options = RunOptions::new(strategy);
        options.record_every = 0;
        simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary
    } else {
        let options = FmuRunOptions {
            fmu_dir: std::path::Path::new(&path),
            track_file: None,
            record_every: 0,
            log: LogTarget::Stderr,
            plant_thermal: None,
        };
        simulate_through_fmus(&params, &track, strategy, &options, &mut fmu_core::sim::keep_going).unwrap().summary
    };
    println!("{} s", summary.total_time_s);
}
