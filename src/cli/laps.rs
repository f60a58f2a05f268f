//! The lap commands: `simulate` (the main job: both strategies, a table, CSVs and plots) and
//! `aging` (PLP on a motor whose plant aged while the controller kept its parameters).

use fmu_export::package::FmiVersion;
use std::path::{Path, PathBuf};

use anyhow::Result;
use derating::fmu_laps::{simulate_through_fmus, FmuRunOptions};
use derating::importer::LogTarget;
use fmu_core::derating::Strategy;
use fmu_core::metrics::Summary;
use fmu_core::motor::Motor;
use fmu_core::sim::{simulate, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use indicatif::MultiProgress;
use serde::Serialize;

use super::args::{LapArgs, StrategyChoice};
use super::session::{say, unless_cancelled, Session};
use super::{files, plots, report, results};

/// The parameters and the track of a lap command: the file's parameters, then the command
/// line's laps and step, checked as a whole.
pub fn load(args: &LapArgs) -> Result<(Params, Track)> {
    let mut params = files::load_params(args.params.as_deref())?;
    if let Some(laps) = args.laps {
        params.sim.laps = laps;
    }
    if let Some(dt) = args.dt {
        params.sim.dt = dt;
    }
    params.validate().map_err(|e| files::InputError { path: "command line".into(), message: e.to_string() })?;
    let track = files::load_track(args.track.as_deref())?;
    // Every command on laps records the series (one row a step).
    fmu_core::sim::check_series_size(&params, &track, 1)
        .map_err(|e| files::InputError { path: "command line".into(), message: e.to_string() })?;
    Ok((params, track))
}

/// Exports the three FMI 2.0 FMUs; the binary must come from the same sources as this program.
pub fn export_fmus(out: &Path, binary: Option<&Path>) -> Result<Vec<PathBuf>> {
    export_fmus_of(out, FmiVersion::V2, binary)
}

/// Exports the three FMUs of one FMI version.
pub fn export_fmus_of(out: &Path, version: FmiVersion, binary: Option<&Path>) -> Result<Vec<PathBuf>> {
    let binary = match binary {
        Some(path) => path.to_path_buf(),
        None => fmu_export::package::locate_binary(&std::env::current_exe()?)?,
    };
    Ok(fmu_export::package::export_all_of(&binary, version, out)?)
}

/// How the laps are driven.
pub enum Engine {
    InProcess,
    /// Through the three FMUs: from a folder, or exported on the fly.
    Fmus {
        dir: Option<PathBuf>,
        log: LogTarget,
    },
}

/// What `derating simulate` takes of a study case beyond the laps: the plant's factors (an
/// aged motor; 1 and 1: the controller's), and the coolant and sensor where given.
pub struct CaseArgs {
    pub r12_factor: f64,
    pub c2_factor: f64,
    pub coolant_c: Option<f64>,
    pub sensor_noise_k: Option<f64>,
    pub sensor_lag_s: Option<f64>,
}

pub fn simulate_command(
    session: &Session,
    args: &LapArgs,
    choice: StrategyChoice,
    out: &Path,
    no_plots: bool,
    engine: &Engine,
    case: &CaseArgs,
) -> Result<()> {
    let (mut params, track) = load(args)?;
    let command_line = |message: String| files::InputError { path: "command line".into(), message };
    for (field, value) in [
        (&mut params.sim.coolant_inlet_c, case.coolant_c),
        (&mut params.sensor.noise_k, case.sensor_noise_k),
        (&mut params.sensor.time_constant_s, case.sensor_lag_s),
    ] {
        if let Some(value) = value {
            *field = value;
        }
    }
    params.validate().map_err(|e| command_line(e.to_string()))?;
    let plant_thermal = derating::study::aged_plant(&params, case.r12_factor, case.c2_factor).map_err(command_line)?;
    let plant_thermal = plant_thermal.as_ref();
    let results = results::ResultsFolder::new(out)?;
    let written = results.path();
    // FMUs exported on the fly live in a temporary folder for this run only.
    let exported;
    let fmu_dir: Option<PathBuf> = match engine {
        Engine::InProcess => None,
        Engine::Fmus { dir: Some(dir), .. } => Some(dir.clone()),
        Engine::Fmus { dir: None, .. } => {
            exported = tempfile::Builder::new().prefix(&derating::scratch::prefix("derating-fmus")).tempdir()?;
            export_fmus(exported.path(), None)?;
            Some(exported.path().to_path_buf())
        }
    };
    plots::register_font();
    let motor = Motor::new(params.motor.clone());
    // The strategies are independent runs: each in its own thread, with its own FMU
    // instances (the FMUs keep no global state), its CSV and its plots.
    let bars = MultiProgress::new();
    let one = |strategy: Strategy| -> Result<Summary> {
        let bar = session.bar_in(Some(&bars), args.json, strategy.name());
        let mut progress = |fraction: f64| bar.set_fraction(fraction);
        let mut options = RunOptions::new(strategy);
        options.plant_thermal = plant_thermal.cloned();
        let result = match (engine, &fmu_dir) {
            (Engine::Fmus { log, .. }, Some(dir)) => {
                let fmu_options = FmuRunOptions {
                    fmu_dir: dir,
                    track_file: args.track.as_deref(),
                    record_every: options.record_every,
                    log: log.clone(),
                    plant_thermal,
                };
                simulate_through_fmus(&params, &track, strategy, &fmu_options, &mut progress)?
            }
            _ => simulate(&params, &track, &options, &mut progress),
        };
        bar.finish_and_clear();
        unless_cancelled(result.cancelled)?;
        let name = strategy.name();
        if let Some(why) = &result.summary.stopped {
            anyhow::bail!("{name}: {why}");
        }
        report::write_series_csv(&written.join(format!("{name}.csv")), &result.series)?;
        if !no_plots {
            // Lap ends: the cumulative lap times.
            let laps_s: Vec<f64> =
                result.summary.lap_times_s.iter().scan(0.0, |end, lap| Some(std::mem::replace(end, *end + lap) + lap)).collect();
            plots::velocity(&written.join(format!("{name}_velocity.png")), name, &result.series, &laps_s)?;
            plots::overview(&written.join(format!("{name}_overview.png")), name, &result.series, &laps_s, params.plp.critical_c)?;
            plots::operating_points(&written.join(format!("{name}_operating_points.png")), name, &result.series, &motor)?;
        }
        Ok(result.summary)
    };
    let summaries = std::thread::scope(|scope| {
        let runs: Vec<_> = choice.strategies().into_iter().map(|strategy| scope.spawn(move || one(strategy))).collect();
        runs.into_iter().map(|run| run.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))).collect::<Result<Vec<_>>>()
    })?;
    std::fs::write(written.join("summary.json"), serde_json::to_string_pretty(&summaries)?)?;
    results.commit()?;
    if args.json {
        return say!("{}", serde_json::to_string_pretty(&summaries)?);
    }
    let how = if fmu_dir.is_some() { "through MotorThermal, DeratingController and Vehicle FMUs" } else { "in-process (fmu-core)" };
    let plant = if plant_thermal.is_some() {
        format!(", the plant's R12 x {} and C2 x {}", case.r12_factor, case.c2_factor)
    } else {
        String::new()
    };
    say!("{} laps of {} ({:.1} m), dt = {} s, {how}{plant}", params.sim.laps, track.name, track.length(), params.sim.dt)?;
    say!("{}", report::summary_table(&summaries))?;
    say!("results in {}/", out.display())
}

pub fn aging_command(session: &Session, args: &LapArgs, r12_factor: f64) -> Result<()> {
    let (params, track) = load(args)?;
    let aged = derating::study::aged_plant(&params, r12_factor, 1.0)
        .map_err(|message| files::InputError { path: "command line".into(), message })?;
    let cases: [(&str, bool, bool); 3] = [("nominal", false, false), ("aged", true, false), ("aged+learn", true, true)];
    let mut rows: Vec<(Summary, f64, f64)> = Vec::new();
    for (label, is_aged, learning) in cases {
        let mut p = params.clone();
        p.estimator.set_learning(learning);
        let mut options = RunOptions::new(Strategy::Plp);
        options.plant_thermal = if is_aged { aged.clone() } else { None };
        let bar = session.bar(args.json, label);
        let result = simulate(&p, &track, &options, &mut |fraction| bar.set_fraction(fraction));
        bar.finish_and_clear();
        unless_cancelled(result.cancelled)?;
        let last_resort_s = result.series.iter().filter(|s| s.end_winding_c > p.plp.last_resort.start_c).count() as f64 * p.sim.dt;
        let mismatch_w = result.series.last().map_or(0.0, |s| s.mismatch_heat_w);
        let mut summary = result.summary;
        summary.strategy = label.into();
        rows.push((summary, last_resort_s, mismatch_w));
    }
    if args.json {
        #[derive(Serialize)]
        struct Row<'a> {
            summary: &'a Summary,
            time_above_last_resort_start_s: f64,
            final_mismatch_heat_w: f64,
        }
        let out: Vec<Row> =
            rows.iter().map(|(s, t, f)| Row { summary: s, time_above_last_resort_start_s: *t, final_mismatch_heat_w: *f }).collect();
        return say!("{}", serde_json::to_string_pretty(&out)?);
    }
    say!("PLP with the plant's R12 x {r12_factor} (the table assumes x 1.0)")?;
    let above = format!("time above {:.0} °C / s", params.plp.last_resort.start_c);
    say!(
        "{:<11} {:>13} {:>13} {:>13} {:>12} {:>22} {:>15}",
        "case",
        "total time/s",
        "fluct. motor",
        "fluct. gen.",
        "max T_ew/°C",
        above,
        "mismatch/W"
    )?;
    for (s, t, f) in &rows {
        say!(
            "{:<11} {:>13.2} {:>13.1} {:>13.1} {:>12.2} {:>22.2} {:>15.1}",
            s.strategy,
            s.total_time_s,
            s.fluctuation_motor,
            s.fluctuation_generator,
            s.max_temp_c.end_winding,
            t,
            f
        )?;
    }
    Ok(())
}
