//! What the PLP mechanisms cost in a five-lap in-process run: tables, then stepping with
//! each mechanism switched on in turn (BENCHMARKS.md). `cargo run --release --example plp_cost`
use std::sync::Arc;
use std::time::Instant;

use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;

/// A mechanism's name and how it is switched on (to its default, the second argument).
type Rung = (&'static str, fn(&mut Params, &Params));

/// The median time of a five-lap in-process run \[ms\].
fn run_ms(params: &Params, strategy: Strategy, tables: &Arc<PlpTables>, track: &Track) -> f64 {
    let mut options = RunOptions::new(strategy);
    options.record_every = 0;
    options.tables = Some(tables.clone());
    median_ms(|| drop(simulate(params, track, &options, &mut fmu_core::sim::keep_going)))
}

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..15)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() {
    let track = Track::default_circuit();
    let params = Params::default();
    println!("tables (end windings): {:.2} ms", median_ms(|| drop(PlpTables::generate(&params))));
    let tables = Arc::new(PlpTables::generate(&params));
    println!("{:<42} {:.2} ms", "basic", run_ms(&params, Strategy::Basic, &tables, &track));
    // PLP with every mechanism off, then each switched on in turn (the last is the default).
    let defaults = params.clone();
    let mut p = params.clone();
    p.estimator.learn_mismatch = false;
    p.estimator.learn_capacity = false;
    p.plp.settle.enabled = false;
    p.plp.guard.enabled = false;
    p.plp.hold_band = 0.0;
    p.plp.headroom_horizon_s = 0.0;
    p.plp.slow_mean_share = 0.0;
    p.plp.headroom_restarts_when_cooled = false;
    p.plp.hold_start_lowered = false;
    let ladder: [Rung; 10] = [
        ("plp: windows alone", |_, _| {}),
        ("plp: + mismatch estimate", |p, _| p.estimator.learn_mismatch = true),
        ("plp: + settling", |p, _| p.plp.settle.enabled = true),
        ("plp: + guard", |p, _| p.plp.guard.enabled = true),
        ("plp: + hold", |p, d| p.plp.hold_band = d.plp.hold_band),
        ("plp: + headroom", |p, d| p.plp.headroom_horizon_s = d.plp.headroom_horizon_s),
        ("plp: + capacity state", |p, _| p.estimator.learn_capacity = true),
        ("plp: + slow mean", |p, d| p.plp.slow_mean_share = d.plp.slow_mean_share),
        ("plp: + first cool-down restart", |p, _| p.plp.headroom_restarts_when_cooled = true),
        ("plp: + hold started low (default)", |p, _| p.plp.hold_start_lowered = true),
    ];
    for (name, switch_on) in ladder {
        switch_on(&mut p, &defaults);
        println!("{name:<42} {:.2} ms", run_ms(&p, Strategy::Plp, &tables, &track));
    }
}
