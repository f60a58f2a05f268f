//! The importer's commands: `run-system` (a system of FMUs with the master), `run-fmu` (any
//! FMI 2.0 Co-Simulation FMU alone) and `export` (our three FMUs and the lap system as SSP).
//! Rows are written as they are computed: a run that fails or is interrupted part way keeps
//! every row before it.

use derating::master::StartValue;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use derating::master::{MasterError, System, SystemFile, LAP_SYSTEM_TOML};
use derating::run_fmu::{run_fmu_into, CsvRows, RunFmuOptions};

use super::args::FmiChoice;
use super::laps::{export_fmus, export_fmus_of};
use super::session::{log_target, say, tell, Session};
use fmu_export::package::FmiVersion;

/// The default experiment of the exported lap system: about five laps of the handling circuit.
const LAP_SYSTEM_STOP_TIME_S: f64 = 430.0;

/// A file created at its first write: a run that fails before its first row leaves no file
/// (and an older one of that name untouched).
struct CreatedOnWrite {
    path: PathBuf,
    file: Option<std::fs::File>,
}

impl Write for CreatedOnWrite {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        if self.file.is_none() {
            let file =
                std::fs::File::create(&self.path).map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", self.path.display())))?;
            self.file = Some(file);
        }
        self.file.as_mut().expect("created above").write(bytes)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().map_or(Ok(()), Write::flush)
    }
}

/// Where `--out` sends the rows: the file, or stdout.
fn csv_destination(out: Option<&Path>) -> CsvRows<Box<dyn Write>> {
    CsvRows::new(match out {
        Some(path) => Box::new(CreatedOnWrite { path: path.to_path_buf(), file: None }),
        None => Box::new(std::io::stdout()),
    })
}

/// Flushes the rows whatever the run's outcome, then reports the outcome: why the run ended
/// early if it did, or its error (a reader that went away is none).
fn finish_rows(mut rows: CsvRows<Box<dyn Write>>, outcome: std::result::Result<Option<String>, MasterError>) -> Result<()> {
    let flushed = rows.flush();
    if rows.reader_gone() {
        return Ok(());
    }
    let stopped = outcome?;
    flushed?;
    if let Some(reason) = stopped {
        tell!("stopped early: {reason}");
    }
    Ok(())
}

pub struct RunSystemArgs {
    pub system: PathBuf,
    pub stop_time: Option<f64>,
    pub step: Option<f64>,
    pub print_plan: bool,
    pub record: Vec<String>,
    pub interval: u64,
    pub fmus: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub log: Option<PathBuf>,
}

pub fn run_system_command(session: &Session, args: RunSystemArgs) -> Result<()> {
    let opened = derating::ssp::open_system(&args.system)?;
    let base = args.fmus.unwrap_or_else(|| opened.base.clone());
    let mut master = System::new(&opened.file, &base, args.step.unwrap_or(1.0), 0.0, log_target(args.log.as_deref())?)?;
    master.set_interrupt(session.interrupt.clone());
    let ports: Vec<String> = if args.record.is_empty() { master.evaluation_order() } else { args.record };
    if args.print_plan {
        master.watch(&ports)?;
        return say!("{}", master.describe_plan().join("\n"));
    }
    let stop_time = args.stop_time.context("--stop-time is required unless --print-plan is given")?;
    let mut rows = csv_destination(args.out.as_deref());
    let outcome = master.run_into(stop_time, &ports, args.interval, &mut rows).and_then(|stopped| {
        master.terminate()?;
        Ok(stopped)
    });
    finish_rows(rows, outcome)
}

pub struct RunFmuArgs {
    pub fmu: PathBuf,
    pub stop_time: f64,
    pub step: f64,
    pub input: Option<PathBuf>,
    pub starts: Vec<(String, StartValue)>,
    pub out: Option<PathBuf>,
    pub log: Option<PathBuf>,
}

pub fn run_fmu_command(session: &Session, args: RunFmuArgs) -> Result<()> {
    let RunFmuArgs { fmu, stop_time, step, input, starts, out, log } = args;
    let log = log_target(log.as_deref())?;
    let options = RunFmuOptions { fmu, stop_time, step, input, starts, log, interrupt: Some(session.interrupt.clone()) };
    let mut rows = csv_destination(out.as_deref());
    let outcome = run_fmu_into(&options, &mut rows);
    finish_rows(rows, outcome)
}

pub fn export_command(out: &Path, fmi: FmiChoice, binary: Option<&Path>) -> Result<()> {
    if fmi != FmiChoice::V2 {
        let fmi3 = out.join("fmi3");
        for path in export_fmus_of(&fmi3, FmiVersion::V3, binary)? {
            say!("{}", path.display())?;
        }
        write_lap_system(&fmi3)?;
    }
    if fmi == FmiChoice::V3 {
        return Ok(());
    }
    for path in export_fmus(out, binary)? {
        say!("{}", path.display())?;
    }
    write_lap_system(out)
}

/// The lap system as one SSP file beside the FMUs just written, with them inside it.
fn write_lap_system(dir: &Path) -> Result<()> {
    let ssp = dir.join("LapSystem.ssp");
    let step = fmu_core::Params::default().sim.dt;
    derating::ssp::write_ssp("LapSystem", &SystemFile::parse(LAP_SYSTEM_TOML)?, dir, &ssp, LAP_SYSTEM_STOP_TIME_S, step)?;
    say!("{}", ssp.display())
}
