//! `optimize`: NSGA-II over the PLP windows and the negative power factor, lap time against
//! drivability, on one circuit or the worst of several.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use fmu_core::derating::Strategy;
use fmu_core::metrics::Summary;
use fmu_core::sim::{simulate, RunOptions};
use serde::Serialize;

use derating::optimize::{knee, FrontPoint, PlpProblem, BOUNDS, ENERGY_LIMIT};

use super::args::LapArgs;
use super::laps::load;
use super::session::{say, Session};
use super::study::load_tracks;
use super::{plots, report};

pub fn optimize_command(
    session: &Session,
    args: &LapArgs,
    track_paths: &[PathBuf],
    population: usize,
    generations: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    let (params, track) = load(args)?;
    let tracks = if track_paths.is_empty() { vec![track] } else { load_tracks(track_paths)?.into_iter().map(|(_, track)| track).collect() };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let problem = PlpProblem::new(&params, &tracks);
    let settings = nsga2::Settings { population, generations, seed, ..nsga2::Settings::default() };
    let bar = session.bar(args.json, "generation");
    bar.set_length(generations as u64);
    let started = std::time::Instant::now();
    let outcome = nsga2::optimize(&problem, &settings, &mut |g| bar.set_position(g as u64));
    super::session::unless_cancelled(outcome.cancelled)?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let front: Vec<FrontPoint> = outcome.archive.iter().map(front_point).collect();
    let given = [params.plp.window_long_s, params.plp.window_short_s, params.plp.negative_power_factor];
    let defaults = problem.run(&given);
    let basic_options = RunOptions { record_every: 0, ..RunOptions::new(Strategy::Basic) };
    let basic: Vec<Summary> = tracks.iter().map(|t| simulate(&params, t, &basic_options, &mut fmu_core::sim::keep_going).summary).collect();
    let basic_mean_lap = basic.iter().map(|s| s.total_time_s / s.lap_times_s.len().max(1) as f64).sum::<f64>() / basic.len() as f64;
    let basic_worst = basic.iter().map(|s| s.fluctuation_motor).fold(0.0, f64::max);
    report::write_rows_csv(&out.join("pareto.csv"), &front)?;
    plots::register_font();
    // The given setting may break a constraint the front keeps (energy over longer stints).
    let given_feasible = problem.violation(&given, &defaults) == 0.0;
    let given_label = format!(
        "PLP as given ({} s, {} s, {}){}",
        given[0],
        given[1],
        given[2],
        if given_feasible { String::new() } else { format!(": infeasible, up to {:.1} kWh/100 km", defaults.max_energy_kwh_per_100km) }
    );
    plots::pareto(
        &out.join("pareto.png"),
        &front,
        (basic_mean_lap, basic_worst),
        (defaults.mean_lap_s, defaults.worst_fluctuation_motor),
        &given_label,
    )?;
    let k = knee(&front);
    if args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            front: &'a [FrontPoint],
            knee: Option<&'a FrontPoint>,
            evaluations: usize,
            seconds: f64,
        }
        let report = Report { front: &front, knee: k.map(|i| &front[i]), evaluations: population * (generations + 1), seconds };
        say!("{}", serde_json::to_string_pretty(&report)?)?;
        return Ok(());
    }
    let names: Vec<&str> = tracks.iter().map(|t| t.name.as_str()).collect();
    say!(
        "NSGA-II: population {population} x {generations} generations ({} evaluations) in {seconds:.1} s over {} ({} laps each); bounds {}; energy <= {ENERGY_LIMIT} kWh/100 km and end windings <= {} °C on every circuit",
        population * (generations + 1),
        names.join(", "),
        params.sim.laps,
        BOUNDS.iter().map(|(n, lo, hi)| format!("{n} [{lo}, {hi}]")).collect::<Vec<_>>().join(", "),
        params.plp.critical_c
    )?;
    print_front(&front, k)?;
    say!(
        "given ({} s, {} s, {}): mean lap {:.3} s, worst fluct. {:.1}{}; basic: mean lap {basic_mean_lap:.3} s, worst fluct. {basic_worst:.1}",
        given[0],
        given[1],
        given[2],
        defaults.mean_lap_s,
        defaults.worst_fluctuation_motor,
        if given_feasible { "" } else { " (infeasible)" }
    )?;
    if let (Some(i), true) = (k, tracks.len() > 1) {
        // How the chosen setting does on each circuit, beside the given one and basic.
        let knee_point = &front[i];
        let chosen = problem.run(&[knee_point.window_long_s, knee_point.window_short_s, knee_point.negative_power_factor]);
        print_per_circuit(&names, &basic, &defaults.summaries, &chosen.summaries)?;
    }
    say!("results in {}/", out.display())?;
    Ok(())
}

fn front_point(i: &nsga2::Individual) -> FrontPoint {
    FrontPoint {
        window_long_s: i.x[0],
        window_short_s: i.x[1],
        negative_power_factor: i.x[2],
        mean_lap_s: i.evaluation.objectives[0],
        total_time_s: i.evaluation.data[1],
        fluctuation_motor: i.evaluation.objectives[1],
        energy_kwh_per_100km: i.evaluation.data[0],
        max_end_winding_c: i.evaluation.data[2],
    }
}

/// The Pareto set as a table, the knee marked.
fn print_front(front: &[FrontPoint], knee: Option<usize>) -> Result<()> {
    say!(
        "{:>9} {:>10} {:>9} {:>11} {:>13} {:>17} {:>18}",
        "dt_fl/s",
        "dt_fl,s/s",
        "f_pv,gen",
        "mean lap/s",
        "total time/s",
        "worst fl. motor",
        "max kWh/100km"
    )?;
    for (i, p) in front.iter().enumerate() {
        let mark = if Some(i) == knee { "  <- knee" } else { "" };
        say!(
            "{:>9.2} {:>10.2} {:>9.3} {:>11.3} {:>13.2} {:>17.1} {:>18.1}{mark}",
            p.window_long_s,
            p.window_short_s,
            p.negative_power_factor,
            p.mean_lap_s,
            p.total_time_s,
            p.fluctuation_motor,
            p.energy_kwh_per_100km
        )?;
    }
    Ok(())
}

/// Lap time and fluctuation per circuit: basic, the given setting, the knee.
fn print_per_circuit(names: &[&str], basic: &[Summary], given: &[Summary], knee: &[Summary]) -> Result<()> {
    say!("\nper circuit: {:<18} {:>22} {:>22} {:>22}", "", "basic (lap s / fl.)", "given (lap s / fl.)", "knee (lap s / fl.)")?;
    let cell = |s: &Summary| format!("{:.2} / {:.1}", s.total_time_s / s.lap_times_s.len().max(1) as f64, s.fluctuation_motor);
    for (j, name) in names.iter().enumerate() {
        say!("             {name:<18} {:>22} {:>22} {:>22}", cell(&basic[j]), cell(&given[j]), cell(&knee[j]))?;
    }
    Ok(())
}
