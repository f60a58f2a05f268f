//! Five laps with each strategy on the default circuit, printed as JSON summaries.
//! `cargo run --release --example five_laps`
use fmu_core::derating::Strategy;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;

fn main() {
    let params = Params::default();
    let track = Track::default_circuit();
    for strategy in [Strategy::None, Strategy::Basic, Strategy::Plp] {
        let start = std::time::Instant::now();
        let mut options = RunOptions::new(strategy);
        options.record_every = 0;
        let result = simulate(&params, &track, &options, &mut fmu_core::sim::keep_going);
        println!("{} ({:.1} ms)", serde_json::to_string(&result.summary).unwrap(), start.elapsed().as_secs_f64() * 1e3);
    }
}
