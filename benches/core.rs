//! `cargo bench --bench core`: the floating windows' per-sample cost at two window lengths,
//! one exact thermal step, and whole five-lap runs per strategy (10 ms step).

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use fmu_core::derating::{EnduranceTable, PlpTables, Strategy};
use fmu_core::motor::{Motor, NodeLosses};
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::thermal::{NodeTemps, ThermalNetwork};
use fmu_core::track::Track;
use fmu_core::windows::LossWindows;
use fmu_core::Params;

fn windows(c: &mut Criterion) {
    let mut group = c.benchmark_group("floating_windows_per_sample");
    // A recorded-like loss signal: saw-tooth with plateaus, so the max deque is exercised.
    let signal: Vec<f64> = (0..100_000).map(|i| ((i % 977) as f64 * 3.1).min(2500.0) + (i % 13) as f64).collect();
    for long_s in [10.0, 600.0] {
        group.bench_function(format!("dt_fl={long_s}s"), |b| {
            b.iter_batched(
                || {
                    // pre-filled so every push also evicts, the steady-state cost
                    let mut w = LossWindows::new(long_s, 10.0);
                    for &v in signal.iter().cycle().take((long_s / 0.01) as usize + 10) {
                        w.push(v, 0.01);
                    }
                    w
                },
                |mut w| {
                    for &v in &signal {
                        w.push(v, 0.01);
                    }
                    black_box(w.load_ratio())
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

fn thermal_step(c: &mut Criterion) {
    let params = Params::default();
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let losses = NodeLosses { end_winding: 3000.0, stator: 4000.0, rotor: 500.0 };
    let mut temps = NodeTemps::uniform(65.0);
    c.bench_function("thermal_exact_step", |b| {
        b.iter(|| {
            net.step(&mut temps, black_box(&losses), black_box(9000.0), 65.0, 0.01);
            black_box(temps.end_winding_c)
        })
    });
}

fn five_laps(c: &mut Criterion) {
    let params = Params::default();
    let track = Track::default_circuit();
    let motor = Motor::new(params.motor.clone());
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let tables = Arc::new(PlpTables::generate(&params));
    let mut group = c.benchmark_group("five_laps_10ms");
    group.sample_size(20);
    for strategy in [Strategy::Basic, Strategy::Plp] {
        let mut options = RunOptions::new(strategy);
        options.record_every = 0;
        options.tables = Some(tables.clone());
        group.bench_function(strategy.name(), |b| {
            b.iter(|| black_box(simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary.total_time_s))
        });
    }
    let mut options = RunOptions::new(Strategy::Plp);
    options.record_every = 0;
    group.bench_function("plp_including_table", |b| {
        b.iter(|| black_box(simulate(&params, &track, &options, &mut fmu_core::sim::keep_going).summary.total_time_s))
    });
    group.finish();
    c.bench_function("plp_tables_generate", |b| b.iter(|| black_box(PlpTables::generate(&params).end_winding.loss_w[0][0])));
    c.bench_function("endurance_table_generate", |b| {
        b.iter(|| black_box(EnduranceTable::generate(&motor, &net, &params.plp).loss_w[0][0]))
    });
}

criterion_group!(benches, windows, thermal_step, five_laps);
criterion_main!(benches);
