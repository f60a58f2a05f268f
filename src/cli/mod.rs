//! The `derating` command line: `args` declares the commands, one module runs each family
//! of them, `session` holds what they share. Everything here is the program's; the library
//! (`derating::*`, fmu-core) knows nothing of it.

mod args;
mod files;
mod laps;
mod optimize;
mod plots;
mod report;
mod results;
mod session;
mod study;
mod systems;
mod thermal;

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;
use derating::master::MasterError;

use args::{Cli, Command};
use laps::Engine;
use session::{log_target, tell, Cancelled, Session, INTERRUPTED_EXIT_CODE};

/// Failures in what the user gave us (a file or value refused, a system file that does not
/// hold, a run too large) exit with 2, a run the user interrupted with 130, everything else
/// (an FMU that fails, a disk that is full) with 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let session = Session::start();
    match run(&session, cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) if matches!(error.downcast_ref::<MasterError>(), Some(MasterError::Interrupted(_))) || error.is::<Cancelled>() => {
            tell!("{error:#}");
            ExitCode::from(INTERRUPTED_EXIT_CODE)
        }
        Err(error) => {
            tell!("error: {error:#}");
            let user_input = error.downcast_ref::<files::InputError>().is_some()
                || error.downcast_ref::<MasterError>().is_some_and(MasterError::is_users_input);
            if user_input {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run(session: &Session, cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate {
            laps,
            strategy,
            out,
            no_plots,
            in_process,
            fmus,
            log,
            r12_factor,
            c2_factor,
            coolant,
            sensor_noise,
            sensor_lag,
        } => {
            let engine = if in_process { Engine::InProcess } else { Engine::Fmus { dir: fmus, log: log_target(log.as_deref())? } };
            let case = laps::CaseArgs { r12_factor, c2_factor, coolant_c: coolant, sensor_noise_k: sensor_noise, sensor_lag_s: sensor_lag };
            laps::simulate_command(session, &laps, strategy, &out, no_plots, &engine, &case)
        }
        Command::Aging { laps, r12_factor } => laps::aging_command(session, &laps, r12_factor),
        Command::RunSystem { system, stop_time, step, print_plan, record, interval, fmus, out, log } => {
            let args = systems::RunSystemArgs { system, stop_time, step, print_plan, record, interval, fmus, out, log };
            systems::run_system_command(session, args)
        }
        Command::RunFmu { fmu, stop_time, step, input, start, out, log } => {
            systems::run_fmu_command(session, systems::RunFmuArgs { fmu, stop_time, step, input, starts: start, out, log })
        }
        Command::Export { out, fmi, binary } => systems::export_command(&out, fmi, binary.as_deref()),
        Command::SteadyState { speed, torque, coolant, params, json } => {
            thermal::steady_state_command(speed, torque, coolant, params.as_deref(), json)
        }
        Command::Lut { params, json } => thermal::lut_command(params.as_deref(), json),
        Command::BenchData { circuit, seed, out } => thermal::bench_data_command(circuit, seed, &out),
        Command::Fit { measurements, validation, population, generations, seed, out, json } => {
            let settings = nsga2::Settings { population, generations, seed, ..nsga2::Settings::default() };
            thermal::fit_command(session, &measurements, validation.as_deref(), &settings, &out, json)
        }
        Command::Optimize { laps, population, generations, seed, tracks, out } => {
            optimize::optimize_command(session, &laps, &tracks, population, generations, seed, &out)
        }
        Command::Study {
            tracks,
            laps,
            coolant,
            r12_factor,
            c2_factor,
            sensor_noise,
            sensor_lag,
            dt,
            max_cases,
            strategy,
            params,
            out,
            json,
        } => {
            let grid = derating::study::Grid {
                coolants_c: &coolant,
                r12_factors: &r12_factor,
                c2_factors: &c2_factor,
                sensor_noise_k: &sensor_noise,
                sensor_lag_s: &sensor_lag,
                dt_s: &dt,
                ..derating::study::Grid::new(&[], laps, &[])
            };
            let request = study::StudyRequest { track_paths: &tracks, strategy, params: params.as_deref(), out: &out, json, max_cases };
            study::study_command(session, &request, grid)
        }
        Command::Params => session::emit(&toml::to_string_pretty(&fmu_core::Params::default())?),
    }
}
