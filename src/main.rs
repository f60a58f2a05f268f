//! `derating`: lap studies of derating strategies for an electric sports car.

mod files;
mod plots;
mod report;
mod results;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use derating::fmu_laps::{simulate_through_fmus, FmuRunOptions};
use derating::importer::LogTarget;
use derating::master::{System, SystemFile};
use derating::run_fmu::{csv_text, run_fmu, RunFmuOptions};
use fmu_core::derating::{EnduranceTable, Strategy};
use fmu_core::metrics::Summary;
use fmu_core::motor::Motor;
use fmu_core::sim::{simulate, RunOptions, SimResult};
use fmu_core::thermal::{steady_state, ThermalNetwork};
use fmu_core::track::Track;
use fmu_core::Params;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::Serialize;

#[derive(Parser)]
#[command(
    name = "derating",
    version,
    about = "Derating strategies for electric sports cars: five-lap studies, steady states, the PLP table"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Circuit {
    Handling,
    TestTrack,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum StrategyChoice {
    Basic,
    Plp,
    None,
    Both,
}

impl StrategyChoice {
    fn strategies(self) -> Vec<Strategy> {
        match self {
            StrategyChoice::Basic => vec![Strategy::Basic],
            StrategyChoice::Plp => vec![Strategy::Plp],
            StrategyChoice::None => vec![Strategy::None],
            StrategyChoice::Both => vec![Strategy::Basic, Strategy::Plp],
        }
    }
}

/// Options shared by the commands that drive laps.
#[derive(clap::Args)]
struct LapArgs {
    /// Number of laps [default: from the parameters, 5].
    #[arg(long)]
    laps: Option<u32>,
    /// Time step in seconds [default: from the parameters, 0.01].
    #[arg(long)]
    dt: Option<f64>,
    /// Parameter file (TOML or JSON); fields left out keep their defaults (see `derating params`).
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Track file: the project's JSON segments, or a TUMFTM racetrack-database CSV.
    #[arg(long, value_name = "FILE")]
    track: Option<PathBuf>,
    /// Print the summary as JSON instead of a table (and show no progress bar).
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Five laps (by default) with both strategies: a table, a CSV per strategy and plots.
    Simulate {
        #[command(flatten)]
        laps: LapArgs,
        #[arg(long, value_enum, default_value = "both")]
        strategy: StrategyChoice,
        /// Results folder.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Skip the PNG figures.
        #[arg(long)]
        no_plots: bool,
        /// Run fmu-core directly instead of the three FMUs through the master.
        #[arg(long)]
        in_process: bool,
        /// Take the FMUs from this folder [default: export them on the fly].
        #[arg(long, value_name = "DIR", conflicts_with = "in_process")]
        fmus: Option<PathBuf>,
        /// Write FMU log messages to this file instead of stderr.
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
    },
    /// Steady node temperatures and losses per node at a constant operating point.
    SteadyState {
        /// Motor speed [rpm].
        #[arg(long)]
        speed: f64,
        /// Motor torque [N*m].
        #[arg(long)]
        torque: f64,
        /// Coolant inlet temperature [degC].
        #[arg(long, default_value_t = 65.0)]
        coolant: f64,
        #[arg(long, value_name = "FILE")]
        params: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// The PLP table of endurable end-winding losses over speed and inlet temperature.
    Lut {
        #[arg(long, value_name = "FILE")]
        params: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// PLP on an aged motor (R12 higher than the table assumes), without and with learning.
    Aging {
        #[command(flatten)]
        laps: LapArgs,
        /// Factor on the plant's R12 [-].
        #[arg(long, default_value_t = 1.2)]
        r12_factor: f64,
    },
    /// Stints over circuits, coolant temperatures and aged motors, every case with each
    /// strategy, in parallel: one row per case, a CSV and a plot.
    Study {
        /// Track files or folders of them (TUMFTM CSV or JSON segments); `handling` is the
        /// embedded handling circuit.
        #[arg(long, value_delimiter = ',', num_args = 1.., default_value = "handling")]
        tracks: Vec<PathBuf>,
        /// Laps of each stint.
        #[arg(long, default_value_t = 10)]
        laps: u32,
        /// Coolant inlet temperatures [degC].
        #[arg(long, value_delimiter = ',', default_value = "65")]
        coolant: Vec<f64>,
        /// Factors on the plant's R12 (an aged motor; the controller keeps its parameters).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        r12_factor: Vec<f64>,
        /// Factors on the plant's C2.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        c2_factor: Vec<f64>,
        #[arg(long, value_enum, default_value = "both")]
        strategy: StrategyChoice,
        /// Parameter file (TOML or JSON) of the controller and the nominal motor.
        #[arg(long, value_name = "FILE")]
        params: Option<PathBuf>,
        /// Results folder (study.csv, study.png).
        #[arg(long, default_value = "results/study")]
        out: PathBuf,
        /// Print the rows as JSON instead of a table (and show no progress bar).
        #[arg(long)]
        json: bool,
    },
    /// Print the default parameters as TOML: a starting point for `--params`.
    Params,
    /// Write a virtual test-bench log (synthetic: a finer thermal network with sensor lag and noise).
    BenchData {
        /// Circuit of the load cycle: the handling circuit (fit) or the test track (validation).
        #[arg(long, value_enum, default_value = "handling")]
        circuit: Circuit,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_name = "CSV")]
        out: PathBuf,
    },
    /// Fit the nine thermal parameters to bench data with NSGA-II and validate on a second log.
    Fit {
        #[arg(long, value_name = "CSV")]
        measurements: PathBuf,
        #[arg(long, value_name = "CSV")]
        validation: Option<PathBuf>,
        #[arg(long, default_value_t = 60)]
        population: usize,
        #[arg(long, default_value_t = 80)]
        generations: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value = "results/fit")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// NSGA-II over the PLP windows and negative power factor: lap time against drivability.
    Optimize {
        #[command(flatten)]
        laps: LapArgs,
        #[arg(long, default_value_t = 40)]
        population: usize,
        #[arg(long, default_value_t = 25)]
        generations: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Optimise against several circuits at once (files or folders, `handling` for the
        /// embedded circuit) instead of `--track`: the mean lap time and the worst circuit's
        /// fluctuation number.
        #[arg(long, value_delimiter = ',', num_args = 1..)]
        tracks: Vec<PathBuf>,
        /// Results folder (pareto.csv, pareto.png).
        #[arg(long, default_value = "results/optimize")]
        out: PathBuf,
    },
    /// Simulate a system of FMUs (a system file, see assets/lap-system.toml) with the master.
    RunSystem {
        system: PathBuf,
        #[arg(long, required_unless_present = "print_plan")]
        stop_time: Option<f64>,
        #[arg(long, required_unless_present = "print_plan")]
        step: Option<f64>,
        /// Print the master's calls for one communication point (with the recorded variables) and stop.
        #[arg(long)]
        print_plan: bool,
        /// Variables to record, `component.variable`, comma separated [default: every connected output].
        #[arg(long, value_delimiter = ',')]
        record: Vec<String>,
        /// Record every N-th communication point.
        #[arg(long, default_value_t = 1)]
        interval: u64,
        /// FMU paths in the system file are relative to this folder [default: the file's folder].
        #[arg(long, value_name = "DIR")]
        fmus: Option<PathBuf>,
        #[arg(long, value_name = "CSV")]
        out: Option<PathBuf>,
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
    },
    /// Simulate any FMI 2.0 Co-Simulation FMU with fixed steps.
    RunFmu {
        fmu: PathBuf,
        #[arg(long)]
        stop_time: f64,
        #[arg(long)]
        step: f64,
        /// Inputs: a CSV with `time` and one column per input (linear between rows).
        #[arg(long, value_name = "CSV")]
        input: Option<PathBuf>,
        /// Outputs: time and every output, one row per communication point [default: stdout].
        #[arg(long, value_name = "CSV")]
        out: Option<PathBuf>,
        /// Write FMU log messages to this file instead of stderr.
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
    },
    /// Write MotorThermal.fmu, DeratingController.fmu and Vehicle.fmu (FMI 2.0 Co-Simulation).
    Export {
        /// Output folder.
        #[arg(long, default_value = "fmus")]
        out: PathBuf,
        /// The shared library to package [default: libfmu_export.so built beside this program].
        #[arg(long, value_name = "FILE")]
        binary: Option<PathBuf>,
    },
}

/// Failures in what the user gave us exit with 2, everything else with 1.
fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            if error.downcast_ref::<files::InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate { laps, strategy, out, no_plots, in_process, fmus, log } => {
            let engine = if in_process { Engine::InProcess } else { Engine::Fmus { dir: fmus, log: log_target(log.as_deref())? } };
            simulate_command(&laps, strategy, &out, no_plots, &engine)
        }
        Command::RunSystem { system, stop_time, step, print_plan, record, interval, fmus, out, log } => {
            let opened =
                derating::ssp::open_system(&system).map_err(|e| files::InputError { path: system.clone(), message: e.to_string() })?;
            let base = fmus.unwrap_or_else(|| opened.base.clone());
            let mut master = System::new(&opened.file, &base, step.unwrap_or(1.0), 0.0, log_target(log.as_deref())?)?;
            let ports: Vec<String> = if record.is_empty() { master.evaluation_order() } else { record };
            if print_plan {
                master.watch(&ports)?;
                return emit(&(master.describe_plan().join("\n") + "\n"));
            }
            let stop_time = stop_time.context("--stop-time is required unless --print-plan is given")?;
            let run = master.run(stop_time, &ports, interval)?;
            master.terminate()?;
            let header: Vec<String> = std::iter::once("time".to_string()).chain(ports).collect();
            let text = csv_text(&header, &run.rows);
            match out {
                Some(path) => std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?,
                None => emit(&text)?,
            }
            if let Some(reason) = run.stopped {
                eprintln!("stopped early: {reason}");
            }
            Ok(())
        }
        Command::RunFmu { fmu, stop_time, step, input, out, log } => {
            let options = RunFmuOptions { fmu, stop_time, step, input, output: out.clone(), log: log_target(log.as_deref())? };
            let run = run_fmu(&options)?;
            if out.is_none() {
                emit(&csv_text(&run.header, &run.rows))?;
            }
            if let Some(reason) = run.stopped {
                eprintln!("stopped early: {reason}");
            }
            Ok(())
        }
        Command::SteadyState { speed, torque, coolant, params, json } => {
            steady_state_command(speed, torque, coolant, params.as_deref(), json)
        }
        Command::Lut { params, json } => lut_command(params.as_deref(), json),
        Command::Aging { laps, r12_factor } => aging_command(&laps, r12_factor),
        Command::Export { out, binary } => {
            for path in export_fmus(&out, binary.as_deref())? {
                println!("{}", path.display());
            }
            // The lap system as one SSP file, the FMUs just written inside it.
            let ssp = out.join("LapSystem.ssp");
            derating::ssp::write_ssp(
                "LapSystem",
                &SystemFile::parse(derating::master::LAP_SYSTEM_TOML)?,
                &out,
                &ssp,
                LAP_SYSTEM_STOP_TIME_S,
            )?;
            println!("{}", ssp.display());
            Ok(())
        }
        Command::Optimize { laps, population, generations, seed, tracks, out } => {
            optimize_command(&laps, &tracks, population, generations, seed, &out)
        }
        Command::BenchData { circuit, seed, out } => {
            let track = match circuit {
                Circuit::Handling => Track::default_circuit(),
                Circuit::TestTrack => Track::test_track(),
            };
            let rows = derating::fit::bench_log(&Params::default(), &track, seed);
            let mut writer = csv::Writer::from_path(&out).with_context(|| format!("cannot write {}", out.display()))?;
            for row in &rows {
                writer.serialize(row)?;
            }
            writer.flush()?;
            eprintln!(
                "{} rows ({:.0} s) of synthetic bench data on {} written to {}",
                rows.len(),
                rows.last().map_or(0.0, |r| r.time_s),
                track.name,
                out.display()
            );
            Ok(())
        }
        Command::Fit { measurements, validation, population, generations, seed, out, json } => {
            fit_command(&measurements, validation.as_deref(), population, generations, seed, &out, json)
        }
        Command::Study { tracks, laps, coolant, r12_factor, c2_factor, strategy, params, out, json } => {
            let grid =
                StudyGrid { tracks: &tracks, laps, coolants_c: &coolant, r12_factors: &r12_factor, c2_factors: &c2_factor, strategy };
            study_command(&grid, params.as_deref(), &out, json)
        }
        Command::Params => {
            print!("{}", toml::to_string_pretty(&Params::default())?);
            Ok(())
        }
    }
}

/// Exports the three FMUs; the binary must come from the same sources as this program.
fn export_fmus(out: &Path, binary: Option<&Path>) -> Result<Vec<PathBuf>> {
    let binary = match binary {
        Some(path) => path.to_path_buf(),
        None => fmu_export::package::locate_binary(&std::env::current_exe()?)?,
    };
    Ok(fmu_export::package::export_all(&binary, out)?)
}

fn load(args: &LapArgs) -> Result<(Params, Track)> {
    let mut params = files::load_params(args.params.as_deref())?;
    if let Some(laps) = args.laps {
        params.sim.laps = laps;
    }
    if let Some(dt) = args.dt {
        params.sim.dt = dt;
    }
    params.validate().map_err(|e| files::InputError { path: "command line".into(), message: e.to_string() })?;
    let track = files::load_track(args.track.as_deref())?;
    Ok((params, track))
}

fn progress_bar(hidden: bool, label: String) -> ProgressBar {
    progress_bar_in(None, hidden, label)
}

/// A bar of its own, or one line of `group` (bars of runs that go on side by side).
fn progress_bar_in(group: Option<&MultiProgress>, hidden: bool, label: String) -> ProgressBar {
    if hidden || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(1000);
    let bar = match group {
        Some(group) => group.add(bar),
        None => bar,
    };
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {percent:>3}% {elapsed}").expect("valid template").progress_chars("=> "),
    );
    bar.set_message(label);
    bar
}

/// How the laps are driven.
enum Engine {
    InProcess,
    /// Through the three FMUs: from a folder, or exported on the fly.
    Fmus {
        dir: Option<PathBuf>,
        log: LogTarget,
    },
}

fn log_target(path: Option<&Path>) -> Result<LogTarget> {
    Ok(match path {
        Some(p) => {
            LogTarget::File(Arc::new(Mutex::new(std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?)))
        }
        None => LogTarget::Stderr,
    })
}

fn run_laps(
    params: &Params,
    track: &Track,
    track_file: Option<&Path>,
    options: &RunOptions,
    json: bool,
    engine: &Engine,
    fmu_dir: Option<&Path>,
) -> Result<SimResult> {
    run_laps_in(None, params, track, track_file, options, json, engine, fmu_dir)
}

#[allow(clippy::too_many_arguments)]
fn run_laps_in(
    group: Option<&MultiProgress>,
    params: &Params,
    track: &Track,
    track_file: Option<&Path>,
    options: &RunOptions,
    json: bool,
    engine: &Engine,
    fmu_dir: Option<&Path>,
) -> Result<SimResult> {
    let bar = progress_bar_in(group, json, options.strategy.name().to_string());
    let mut progress = |fraction: f64| bar.set_position((fraction * 1000.0) as u64);
    let result = match (engine, fmu_dir) {
        (Engine::Fmus { log, .. }, Some(dir)) => {
            let fmu_options = FmuRunOptions { fmu_dir: dir, track_file, record_every: options.record_every, log: log.clone() };
            simulate_through_fmus(params, track, options.strategy, &fmu_options, &mut progress)?
        }
        _ => simulate(params, track, options, &mut progress),
    };
    bar.finish_and_clear();
    Ok(result)
}

fn simulate_command(args: &LapArgs, choice: StrategyChoice, out: &Path, no_plots: bool, engine: &Engine) -> Result<()> {
    let (params, track) = load(args)?;
    let results = results::ResultsFolder::new(out)?;
    let written = results.path();
    // FMUs exported on the fly live in a temporary folder for this run only.
    let exported;
    let fmu_dir: Option<PathBuf> = match engine {
        Engine::InProcess => None,
        Engine::Fmus { dir: Some(dir), .. } => Some(dir.clone()),
        Engine::Fmus { dir: None, .. } => {
            exported = tempfile::Builder::new().prefix("derating-fmus-").tempdir()?;
            export_fmus(exported.path(), None)?;
            Some(exported.path().to_path_buf())
        }
    };
    plots::register_font();
    let motor = Motor::new(params.motor.clone());
    // The strategies are independent runs: each in its own thread, with its own FMU
    // instances (the FMUs keep no global state), its CSV and its plots.
    let bars = MultiProgress::new();
    let one = |strategy: Strategy| -> Result<fmu_core::metrics::Summary> {
        let result = run_laps_in(
            Some(&bars),
            &params,
            &track,
            args.track.as_deref(),
            &RunOptions::new(strategy),
            args.json,
            engine,
            fmu_dir.as_deref(),
        )?;
        let name = strategy.name();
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
        println!("{}", serde_json::to_string_pretty(&summaries)?);
    } else {
        let how = if fmu_dir.is_some() { "through MotorThermal, DeratingController and Vehicle FMUs" } else { "in-process (fmu-core)" };
        println!("{} laps of {} ({:.1} m), dt = {} s, {how}", params.sim.laps, track.name, track.length(), params.sim.dt);
        print!("{}", report::summary_table(&summaries));
        println!("\nresults in {}/", out.display());
    }
    Ok(())
}

#[derive(Serialize)]
struct SteadyReport {
    speed_rpm: f64,
    torque_nm: f64,
    coolant_c: f64,
    temperature_c: NodeValues,
    loss_w: NodeValues,
    iterations: usize,
}

#[derive(Serialize)]
struct NodeValues {
    end_winding: f64,
    stator: f64,
    rotor: f64,
}

fn steady_state_command(speed: f64, torque: f64, coolant: f64, params: Option<&Path>, json: bool) -> Result<()> {
    let params = files::load_params(params)?;
    let motor = Motor::new(params.motor.clone());
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let ss = steady_state(&motor, &net, torque, speed, coolant)?;
    let report = SteadyReport {
        speed_rpm: speed,
        torque_nm: torque,
        coolant_c: coolant,
        temperature_c: NodeValues { end_winding: ss.temps.end_winding_c, stator: ss.temps.stator_c, rotor: ss.temps.rotor_c },
        loss_w: NodeValues { end_winding: ss.losses.end_winding, stator: ss.losses.stator, rotor: ss.losses.rotor },
        iterations: ss.iterations,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("steady state at {speed} rpm, {torque} N*m, coolant {coolant} degC");
        println!("{:<12} {:>16} {:>10}", "node", "temperature/degC", "loss/W");
        for (name, t, p) in [
            ("end winding", ss.temps.end_winding_c, ss.losses.end_winding),
            ("stator", ss.temps.stator_c, ss.losses.stator),
            ("rotor", ss.temps.rotor_c, ss.losses.rotor),
        ] {
            println!("{name:<12} {t:>16.3} {p:>10.1}");
        }
        println!("{:<12} {:>16} {:>10.1}", "total", "", ss.losses.total());
    }
    Ok(())
}

fn lut_command(params: Option<&Path>, json: bool) -> Result<()> {
    let params = files::load_params(params)?;
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let table = EnduranceTable::generate(&Motor::new(params.motor.clone()), &net, &params.plp);
    if json {
        return emit(&serde_json::to_string_pretty(&table)?);
    }
    let mut text = format!("endurable end-winding loss / W (torque / N*m) at T_crit = {} degC\n", table.critical_c);
    text += &format!("{:>9}", "rpm \\ °C");
    for inlet in &table.inlets_c {
        text += &format!(" {:>14}", format!("{inlet:.0}"));
    }
    text.push('\n');
    for (i, n) in table.speeds_rpm.iter().enumerate() {
        text += &format!("{n:>9.0}");
        for j in 0..table.inlets_c.len() {
            text += &format!(" {:>14}", format!("{:.0} ({:.0})", table.loss_w[i][j], table.torque_nm[i][j]));
        }
        text.push('\n');
    }
    emit(&text)
}

fn optimize_command(args: &LapArgs, track_paths: &[PathBuf], population: usize, generations: usize, seed: u64, out: &Path) -> Result<()> {
    use derating::optimize::{knee, FrontPoint, PlpProblem, BOUNDS, ENERGY_LIMIT};
    let (params, track) = load(args)?;
    let tracks = if track_paths.is_empty() { vec![track] } else { load_tracks(track_paths)? };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let problem = PlpProblem::new(&params, &tracks);
    let settings = nsga2::Settings { population, generations, seed, ..nsga2::Settings::default() };
    let bar = progress_bar(args.json, "generation".into());
    bar.set_length(generations as u64);
    let started = std::time::Instant::now();
    let outcome = nsga2::optimize(&problem, &settings, &mut |g| bar.set_position(g as u64));
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let front: Vec<FrontPoint> = outcome
        .archive
        .iter()
        .map(|i| FrontPoint {
            window_long_s: i.x[0],
            window_short_s: i.x[1],
            negative_power_factor: i.x[2],
            mean_lap_s: i.evaluation.objectives[0],
            total_time_s: i.evaluation.data[1],
            fluctuation_motor: i.evaluation.objectives[1],
            energy_kwh_per_100km: i.evaluation.data[0],
            max_end_winding_c: i.evaluation.data[2],
        })
        .collect();
    let given = [params.plp.window_long_s, params.plp.window_short_s, params.plp.negative_power_factor];
    let defaults = problem.run(&given);
    let basic_options = RunOptions { record_every: 0, ..RunOptions::new(Strategy::Basic) };
    let basic: Vec<Summary> = tracks.iter().map(|t| simulate(&params, t, &basic_options, &mut |_| {}).summary).collect();
    let basic_mean_lap = basic.iter().map(|s| s.total_time_s / s.lap_times_s.len().max(1) as f64).sum::<f64>() / basic.len() as f64;
    let basic_worst = basic.iter().map(|s| s.fluctuation_motor).fold(0.0, f64::max);
    report::write_rows_csv(&out.join("pareto.csv"), &front)?;
    plots::register_font();
    plots::pareto(
        &out.join("pareto.png"),
        &front,
        (basic_mean_lap, basic_worst),
        (defaults.mean_lap_s, defaults.worst_fluctuation_motor),
        &given,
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
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let names: Vec<&str> = tracks.iter().map(|t| t.name.as_str()).collect();
    println!(
        "NSGA-II: population {population} x {generations} generations ({} evaluations) in {seconds:.1} s over {} ({} laps each); bounds {}; energy <= {ENERGY_LIMIT} kWh/100 km and end windings <= {} °C on every circuit",
        population * (generations + 1),
        names.join(", "),
        params.sim.laps,
        BOUNDS.iter().map(|(n, lo, hi)| format!("{n} [{lo}, {hi}]")).collect::<Vec<_>>().join(", "),
        params.plp.critical_c
    );
    println!(
        "{:>9} {:>10} {:>9} {:>11} {:>13} {:>17} {:>18}",
        "dt_fl/s", "dt_fl,s/s", "f_pv,gen", "mean lap/s", "total time/s", "worst fl. motor", "max kWh/100km"
    );
    for (i, p) in front.iter().enumerate() {
        let mark = if Some(i) == k { "  <- knee" } else { "" };
        println!(
            "{:>9.2} {:>10.2} {:>9.3} {:>11.3} {:>13.2} {:>17.1} {:>18.1}{mark}",
            p.window_long_s,
            p.window_short_s,
            p.negative_power_factor,
            p.mean_lap_s,
            p.total_time_s,
            p.fluctuation_motor,
            p.energy_kwh_per_100km
        );
    }
    println!(
        "given ({} s, {} s, {}): mean lap {:.3} s, worst fluct. {:.1}; basic: mean lap {basic_mean_lap:.3} s, worst fluct. {basic_worst:.1}",
        given[0], given[1], given[2], defaults.mean_lap_s, defaults.worst_fluctuation_motor
    );
    if let (Some(i), true) = (k, tracks.len() > 1) {
        // How the chosen setting does on each circuit, beside the given one and basic.
        let knee_point = &front[i];
        let chosen = problem.run(&[knee_point.window_long_s, knee_point.window_short_s, knee_point.negative_power_factor]);
        println!("\nper circuit: {:<18} {:>22} {:>22} {:>22}", "", "basic (lap s / fl.)", "given (lap s / fl.)", "knee (lap s / fl.)");
        for (j, name) in names.iter().enumerate() {
            let cell = |s: &Summary| format!("{:.2} / {:.1}", s.total_time_s / s.lap_times_s.len().max(1) as f64, s.fluctuation_motor);
            println!(
                "             {name:<18} {:>22} {:>22} {:>22}",
                cell(&basic[j]),
                cell(&defaults.summaries[j]),
                cell(&chosen.summaries[j])
            );
        }
    }
    println!("results in {}/", out.display());
    Ok(())
}

fn fit_command(
    measurements: &Path,
    validation: Option<&Path>,
    population: usize,
    generations: usize,
    seed: u64,
    out: &Path,
    json: bool,
) -> Result<()> {
    use derating::fit::{apply, compromise, validate, FitProblem, Measurements, BOUNDS};
    let input_error = |message: String| files::InputError { path: measurements.to_path_buf(), message };
    let fit_data = Measurements::read(measurements).map_err(input_error)?;
    let check_data =
        validation.map(|p| Measurements::read(p).map_err(|message| files::InputError { path: p.to_path_buf(), message })).transpose()?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let defaults = Params::default();
    let problem = FitProblem { measurements: &fit_data, motor: defaults.motor.clone() };
    let settings = nsga2::Settings { population, generations, seed, ..nsga2::Settings::default() };
    let bar = progress_bar(json, "generation".into());
    bar.set_length(generations as u64);
    let started = std::time::Instant::now();
    let outcome = nsga2::optimize(&problem, &settings, &mut |g| bar.set_position(g as u64));
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let front: Vec<(Vec<f64>, [f64; 2])> =
        outcome.archive.iter().map(|i| (i.x.clone(), [i.evaluation.objectives[0], i.evaluation.objectives[1]])).collect();
    let chosen = compromise(&front).context("the fit found no solution")?;
    let (thermal, motor) = apply(&front[chosen].0, &defaults.motor);
    let mut writer = csv::Writer::from_path(out.join("fit_front.csv"))?;
    let mut header: Vec<String> = BOUNDS.iter().map(|b| b.0.to_string()).collect();
    header.extend(["rms_end_winding_k".into(), "rms_rotor_k".into(), "chosen".into()]);
    writer.write_record(&header)?;
    for (i, (p, f)) in front.iter().enumerate() {
        let mut record: Vec<String> = p.iter().map(|v| v.to_string()).collect();
        record.extend([f[0].sqrt().to_string(), f[1].sqrt().to_string(), (i == chosen).to_string()]);
        writer.write_record(&record)?;
    }
    writer.flush()?;
    let fitted = Params { thermal: thermal.clone(), motor: motor.clone(), ..Params::default() };
    std::fs::write(
        out.join("fitted.toml"),
        format!("# thermal fit of {} (use with --params)\n{}", measurements.display(), toml::to_string_pretty(&fitted)?),
    )?;
    plots::register_font();
    plots::fit_front(&out.join("fit_front.png"), &front, chosen)?;
    let table = match &check_data {
        Some(data) => {
            let (v, ew, rt) = validate(data, &thermal, &motor);
            plots::validation(&out.join("validation.png"), data, &ew, &rt)?;
            Some(v)
        }
        None => None,
    };
    if json {
        #[derive(Serialize)]
        struct Report<'a> {
            thermal: &'a fmu_core::params::ThermalParams,
            iron_stator_share: f64,
            rms_end_winding_k: f64,
            rms_rotor_k: f64,
            validation: Option<derating::fit::Validation>,
            front_size: usize,
            seconds: f64,
        }
        let f = front[chosen].1;
        let report = Report {
            thermal: &thermal,
            iron_stator_share: motor.iron_stator_share,
            rms_end_winding_k: f[0].sqrt(),
            rms_rotor_k: f[1].sqrt(),
            validation: table,
            front_size: front.len(),
            seconds,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("NSGA-II: population {population} x {generations} generations in {seconds:.1} s; {} points on the front", front.len());
    println!(
        "compromise (smallest RMS sum): RMS end windings {:.2} K, rotor {:.2} K on the fit data",
        front[chosen].1[0].sqrt(),
        front[chosen].1[1].sqrt()
    );
    for (name, value) in BOUNDS.iter().map(|b| b.0).zip(&front[chosen].0) {
        println!("  {name:<18} {value:.5}");
    }
    if let Some(v) = table {
        println!("\nvalidation on {} (the paper's Table 1):", validation.unwrap().display());
        println!(
            "{:>34} {:>27} {:>28} {:>20}",
            "deviation max. temp. end windings", "deviation max. temp. rotor", "mean deviation end windings", "mean deviation rotor"
        );
        println!(
            "{:>32.2} K {:>25.2} K {:>26.2} K {:>18.2} K",
            v.max_temp_deviation_end_winding_k, v.max_temp_deviation_rotor_k, v.mean_deviation_end_winding_k, v.mean_deviation_rotor_k
        );
        println!("(paper: 1.6 K, 3.8 K, 2.6 K, 2.0 K; tolerance 5 K)");
    }
    println!("results in {}/ (fitted.toml works as --params)", out.display());
    Ok(())
}

/// The tracks `--tracks` names, in order (a folder's files in name order).
fn load_tracks(paths: &[PathBuf]) -> Result<Vec<Track>> {
    let mut tracks = Vec::new();
    for path in paths {
        for file in files::track_files(path)? {
            tracks.push(files::load_track(file.as_deref())?);
        }
    }
    Ok(tracks)
}

/// The default experiment of the exported lap system: about five laps of the handling circuit.
const LAP_SYSTEM_STOP_TIME_S: f64 = 430.0;

/// What `derating study` varies.
struct StudyGrid<'a> {
    tracks: &'a [PathBuf],
    laps: u32,
    coolants_c: &'a [f64],
    r12_factors: &'a [f64],
    c2_factors: &'a [f64],
    strategy: StrategyChoice,
}

fn study_command(grid: &StudyGrid, params: Option<&Path>, out: &Path, json: bool) -> Result<()> {
    let params = files::load_params(params)?;
    let tracks: Vec<Arc<Track>> = load_tracks(grid.tracks)?.into_iter().map(Arc::new).collect();
    let cases = derating::study::cases(&tracks, grid.laps, grid.coolants_c, grid.r12_factors, grid.c2_factors, &grid.strategy.strategies());
    for case in &cases {
        case.check(&params).map_err(|message| files::InputError { path: "command line".into(), message })?;
    }
    let bar = progress_bar(json, "cases".into());
    bar.set_length(cases.len() as u64);
    let rows = derating::study::run_study(&params, &cases, &|done| bar.set_position(done as u64));
    bar.finish_and_clear();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    report::write_rows_csv(&out.join("study.csv"), &rows)?;
    plots::register_font();
    plots::study(&out.join("study.png"), &rows, params.plp.critical_c)?;
    if json {
        emit(&serde_json::to_string_pretty(&rows)?)?;
        return Ok(());
    }
    emit(&report::study_table(&rows, params.plp.critical_c - 1.0))?;
    emit(&format!("\nresults in {}/\n", out.display()))
}

/// Writes to stdout; a reader that went away (`| head`) is no error.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("cannot write to stdout"),
    }
}

fn aging_command(args: &LapArgs, r12_factor: f64) -> Result<()> {
    let (params, track) = load(args)?;
    let mut aged = params.thermal.clone();
    aged.r12 *= r12_factor;
    let cases: [(&str, bool, bool); 3] = [("nominal", false, false), ("aged", true, false), ("aged+learn", true, true)];
    let mut rows: Vec<(Summary, f64, f64)> = Vec::new();
    for (label, is_aged, learning) in cases {
        let mut p = params.clone();
        p.plp.learning.enabled = learning;
        let mut options = RunOptions::new(Strategy::Plp);
        options.plant_thermal = is_aged.then(|| aged.clone());
        let result = run_laps(&p, &track, None, &options, args.json, &Engine::InProcess, None)?;
        let last_resort_s = result.series.iter().filter(|s| s.end_winding_c > p.plp.last_resort.start_c).count() as f64 * p.sim.dt;
        let factor = result.series.last().map_or(1.0, |s| s.learning_factor);
        let mut summary = result.summary;
        summary.strategy = label.into();
        rows.push((summary, last_resort_s, factor));
    }
    if args.json {
        #[derive(Serialize)]
        struct Row<'a> {
            summary: &'a Summary,
            time_above_last_resort_start_s: f64,
            final_learning_factor: f64,
        }
        let out: Vec<Row> =
            rows.iter().map(|(s, t, f)| Row { summary: s, time_above_last_resort_start_s: *t, final_learning_factor: *f }).collect();
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("PLP with the plant's R12 x {r12_factor} (the table assumes x 1.0)");
    let above = format!("time above {:.0} °C / s", params.plp.last_resort.start_c);
    println!(
        "{:<11} {:>13} {:>13} {:>13} {:>12} {:>22} {:>15}",
        "case", "total time/s", "fluct. motor", "fluct. gen.", "max T_ew/°C", above, "table factor"
    );
    for (s, t, f) in &rows {
        println!(
            "{:<11} {:>13.2} {:>13.1} {:>13.1} {:>12.2} {:>22.2} {:>15.3}",
            s.strategy, s.total_time_s, s.fluctuation_motor, s.fluctuation_generator, s.max_temp_c.end_winding, t, f
        );
    }
    Ok(())
}
