//! The command line: commands, their options and their help texts (clap shows the doc
//! comments as they are). A leaf of the cli modules: it uses none of them.

use derating::master::StartValue;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use fmu_core::derating::Strategy;

#[derive(Parser)]
#[command(
    name = "derating",
    version,
    about = "Derating strategies for electric sports cars: five-lap studies, steady states, the PLP table"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Circuit {
    Handling,
    TestTrack,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StrategyChoice {
    Basic,
    Plp,
    None,
    Both,
}

impl StrategyChoice {
    pub fn strategies(self) -> Vec<Strategy> {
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
pub struct LapArgs {
    /// Number of laps [default: from the parameters, 5].
    #[arg(long)]
    pub laps: Option<u32>,
    /// Time step in seconds [default: from the parameters, 0.01].
    #[arg(long)]
    pub dt: Option<f64>,
    /// Parameter file (TOML or JSON); fields left out keep their defaults (see `derating params`).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Track file: the project's JSON segments, or a TUMFTM racetrack-database CSV.
    #[arg(long, value_name = "FILE")]
    pub track: Option<PathBuf>,
    /// Print the summary as JSON instead of a table (and show no progress bar).
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand)]
pub enum Command {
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
        /// Factor on the plant's R12, end windings to coolant (an aged motor: MotorThermal
        /// changes, the controller keeps its parameters) [-].
        #[arg(long, default_value_t = 1.0)]
        r12_factor: f64,
        /// Factor on the plant's C2, the end windings' heat capacity (an aged motor) [-].
        #[arg(long, default_value_t = 1.0)]
        c2_factor: f64,
        /// Coolant inlet temperature [degC; default: from the parameters, 65].
        #[arg(long, value_name = "DEGC")]
        coolant: Option<f64>,
        /// End-winding sensor noise, its standard deviation [K; default: from the parameters, 0].
        #[arg(long, value_name = "K")]
        sensor_noise: Option<f64>,
        /// End-winding sensor lag, its time constant [s; default: from the parameters, 0].
        #[arg(long, value_name = "S")]
        sensor_lag: Option<f64>,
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
    /// PLP on an aged motor (R12 higher than the table assumes), without and with the estimator's learnt heat mismatch.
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
        /// Noise of the end-winding sensor, its standard deviation [K].
        #[arg(long, value_delimiter = ',', default_value = "0")]
        sensor_noise: Vec<f64>,
        /// Lag of the end-winding sensor, its first-order time constant [s].
        #[arg(long, value_delimiter = ',', default_value = "0")]
        sensor_lag: Vec<f64>,
        /// Communication steps [s] (default: the parameters' sim.dt).
        #[arg(long, value_delimiter = ',')]
        dt: Vec<f64>,
        /// The most cases to run: a larger grid is refused (with its case count and an
        /// estimate of its time) unless this is raised.
        #[arg(long, default_value_t = derating::study::DEFAULT_MAX_CASES)]
        max_cases: usize,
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
    /// Simulate any FMI 2.0 or 3.0 Co-Simulation FMU with fixed steps.
    RunFmu {
        fmu: PathBuf,
        #[arg(long)]
        stop_time: f64,
        #[arg(long)]
        step: f64,
        /// Inputs: a CSV with `time` and one column per input (linear between rows).
        #[arg(long, value_name = "CSV")]
        input: Option<PathBuf>,
        /// A start value, NAME=VALUE (a parameter, or an input's first value); repeat for more.
        #[arg(long, value_name = "NAME=VALUE", value_parser = parse_start)]
        start: Vec<(String, StartValue)>,
        /// Outputs: time and every output, one row per communication point [default: stdout].
        #[arg(long, value_name = "CSV")]
        out: Option<PathBuf>,
        /// Write FMU log messages to this file instead of stderr.
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
    },
    /// Write MotorThermal.fmu, DeratingController.fmu and Vehicle.fmu as FMI 2.0 (in OUT) and
    /// FMI 3.0 (in OUT/fmi3) Co-Simulation FMUs, and the lap system of the FMI 2.0 ones as
    /// OUT/LapSystem.ssp.
    Export {
        /// Output folder.
        #[arg(long, default_value = "fmus")]
        out: PathBuf,
        /// Which FMI versions to write.
        #[arg(long, value_enum, default_value_t = FmiChoice::Both)]
        fmi: FmiChoice,
        /// The shared library to package [default: libfmu_export.so built beside this program].
        #[arg(long, value_name = "FILE")]
        binary: Option<PathBuf>,
    },
}

/// FMI versions of `derating export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FmiChoice {
    /// FMI 2.0 only (OUT/*.fmu and OUT/LapSystem.ssp).
    #[value(name = "2")]
    V2,
    /// FMI 3.0 only (OUT/fmi3/*.fmu).
    #[value(name = "3")]
    V3,
    /// Both.
    Both,
}

/// `NAME=VALUE` of `--start`: the value as TOML (`1.5`, `nan`, `true`, `"text"`), or else the
/// text itself.
pub fn parse_start(text: &str) -> std::result::Result<(String, StartValue), String> {
    let (name, value) = text.split_once('=').ok_or_else(|| format!("`{text}` is not NAME=VALUE"))?;
    #[derive(serde::Deserialize)]
    struct Wrapped {
        v: StartValue,
    }
    let parsed = toml::from_str::<Wrapped>(&format!("v = {value}")).ok().map(|w| w.v);
    Ok((name.trim().to_string(), parsed.unwrap_or_else(|| StartValue::String(value.to_string()))))
}
