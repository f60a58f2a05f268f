//! What the PLP mechanisms cost in a five-lap in-process run: tables, then stepping with
//! each mechanism switched on in turn (BENCHMARKS.md). `cargo run --release --example plp_cost`
use std::sync::Arc;
use std::time::Instant;

use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;

/// A name and the change of the default parameters it makes.
type Variant = (&'static str, fn(&mut Params));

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
    let variants: [Variant; 7] = [
        ("basic", |_| {}),
        ("plp: windows alone", |p| {
            p.estimator.learn_mismatch = false;
            p.plp.settle.enabled = false;
            p.plp.guard.enabled = false;
            p.plp.hold_band = 0.0;
            p.plp.headroom_horizon_s = 0.0;
        }),
        ("plp: + mismatch estimate", |p| {
            p.plp.settle.enabled = false;
            p.plp.guard.enabled = false;
            p.plp.hold_band = 0.0;
            p.plp.headroom_horizon_s = 0.0;
        }),
        ("plp: + settling", |p| {
            p.plp.guard.enabled = false;
            p.plp.hold_band = 0.0;
            p.plp.headroom_horizon_s = 0.0;
        }),
        ("plp: + guard", |p| {
            p.plp.hold_band = 0.0;
            p.plp.headroom_horizon_s = 0.0;
        }),
        ("plp: + hold", |p| p.plp.headroom_horizon_s = 0.0),
        ("plp: + headroom (default)", |_| {}),
    ];
    for (name, change) in variants {
        let mut p = params.clone();
        change(&mut p);
        let mut options = RunOptions::new(if name == "basic" { Strategy::Basic } else { Strategy::Plp });
        options.record_every = 0;
        options.tables = Some(tables.clone());
        println!("{name:<26} {:.2} ms", median_ms(|| drop(simulate(&p, &track, &options, &mut fmu_core::sim::keep_going))));
    }
}
