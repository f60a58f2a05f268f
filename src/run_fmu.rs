//! `derating run-fmu`: simulates any FMI 2.0 or 3.0 Co-Simulation FMU with fixed steps (a shorter
//! last one lands on the stop time), inputs from a CSV and outputs to a CSV (cross-check
//! style: a header of names, one row per communication point, feedthrough seeing that
//! point's inputs). Real inputs are linear between rows; Integer, Boolean, Enumeration and
//! String inputs hold the last row at or before the time, as fmpy does; outside the table
//! the end values hold.

use crate::master::StartValue;
use std::path::{Path, PathBuf};

use model_description::{Causality, ScalarVariable, VariableKind};

use crate::importer::{Fmu, Instance, LogTarget, StepStatus};
use crate::master::{check_step, check_work, fixed_step_refusal, set_start, step_plan, Interrupt, MasterError, Result, RowSink};

/// One input column: numbers (Real, Integer, Boolean as 0/1, Enumeration) or text (String).
pub enum Signal {
    Numbers(Vec<f64>),
    Text(Vec<String>),
}

/// Input signals: times and one column per input variable.
pub struct InputTable {
    pub times: Vec<f64>,
    pub columns: Vec<(ScalarVariable, Signal)>,
}

impl InputTable {
    pub fn read(path: &Path, fmu: &Fmu) -> Result<InputTable> {
        let bad = |m: String| MasterError::InputFile(format!("{}: {m}", path.display()));
        let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let header = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
        if header.get(0) != Some("time") {
            return Err(bad("the first column must be `time`".into()));
        }
        let mut variables = Vec::new();
        for name in header.iter().skip(1) {
            let v = fmu.variable(name).map_err(|_| bad(format!("column `{name}` is no variable of the FMU")))?;
            if v.causality() != Causality::Input {
                return Err(bad(format!("column `{name}` is not an input")));
            }
            variables.push(v.clone());
        }
        let mut times = Vec::new();
        let mut columns: Vec<Signal> = variables
            .iter()
            .map(|v| if matches!(v.kind, VariableKind::String(_)) { Signal::Text(Vec::new()) } else { Signal::Numbers(Vec::new()) })
            .collect();
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| bad(e.to_string()))?;
            let number = |i: usize| record.get(i).and_then(|f| f.trim().parse::<f64>().ok()).filter(|v| v.is_finite());
            let t = number(0).ok_or_else(|| bad(format!("line {}: time is not a number", line + 2)))?;
            if times.last().is_some_and(|&last| t < last) {
                return Err(bad(format!("line {}: time goes backwards", line + 2)));
            }
            times.push(t);
            for (i, column) in columns.iter_mut().enumerate() {
                match column {
                    Signal::Numbers(values) => values
                        .push(number(i + 1).ok_or_else(|| bad(format!("line {}: `{}` is not a number", line + 2, variables[i].name)))?),
                    Signal::Text(values) => values.push(record.get(i + 1).unwrap_or_default().to_string()),
                }
            }
        }
        if times.is_empty() {
            return Err(bad("no rows".into()));
        }
        Ok(InputTable { times, columns: variables.into_iter().zip(columns).collect() })
    }

    /// The row at or before `t` and the next one (the first row before the table).
    fn rows_around(&self, t: f64) -> (usize, usize) {
        let after = self.times.partition_point(|&x| x <= t);
        let at = after.saturating_sub(1);
        (at, after.min(self.times.len() - 1))
    }

    /// Column `column` at `t`: Real linear between rows, anything else held.
    pub fn value(&self, column: usize, t: f64) -> f64 {
        let (variable, Signal::Numbers(values)) = &self.columns[column] else { return f64::NAN };
        let (i, j) = self.rows_around(t);
        let continuous = matches!(variable.kind, VariableKind::Real(_));
        let (t0, t1) = (self.times[i], self.times[j]);
        if !continuous || j == i || t1 == t0 || t < t0 {
            return values[i];
        }
        values[i] + (values[j] - values[i]) * (t - t0) / (t1 - t0)
    }

    fn apply(&self, instance: &mut Instance, t: f64) -> Result<()> {
        for (i, (variable, signal)) in self.columns.iter().enumerate() {
            match signal {
                Signal::Numbers(_) => instance.set_number(variable, self.value(i, t))?,
                Signal::Text(values) => instance.set_string(&[variable.value_reference], &[values[self.rows_around(t).0].as_str()])?,
            }
        }
        Ok(())
    }
}

pub struct RunFmuOptions {
    pub fmu: PathBuf,
    pub stop_time: f64,
    pub step: f64,
    pub input: Option<PathBuf>,
    /// Start values set after instantiation (parameters, inputs' first values).
    pub starts: Vec<(String, StartValue)>,
    pub log: LogTarget,
    /// Stops the run between two steps once raised.
    pub interrupt: Option<Interrupt>,
}

/// What a run gave: the header (time first, then every numeric output), the rows, and why
/// it ended before the stop time, if it did (the FMU discarded a step or asked to terminate).
pub struct FmuRun {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub stopped: Option<String>,
}

/// Runs the FMU and keeps its rows in memory.
pub fn run_fmu(options: &RunFmuOptions) -> Result<FmuRun> {
    struct Collect(Vec<String>, Vec<Vec<f64>>);
    impl RowSink for Collect {
        fn header(&mut self, names: &[String]) -> Result<()> {
            self.0 = names.to_vec();
            Ok(())
        }
        fn row(&mut self, row: &[f64]) -> Result<()> {
            self.1.push(row.to_vec());
            Ok(())
        }
    }
    let mut collected = Collect(Vec::new(), Vec::new());
    let stopped = run_fmu_into(options, &mut collected)?;
    Ok(FmuRun { header: collected.0, rows: collected.1, stopped })
}

/// Runs the FMU, each row handed to `sink` as it is computed; returns why the run ended
/// early, if it did. An error part way is `Stopped` with its time, the rows before it
/// delivered.
pub fn run_fmu_into(options: &RunFmuOptions, sink: &mut dyn RowSink) -> Result<Option<String>> {
    check_step(options.step)?;
    // Runs start at 0 s.
    if !(options.stop_time.is_finite() && options.stop_time >= 0.0) {
        return Err(MasterError::Argument(format!("the stop time ({} s) must be finite and not negative", options.stop_time)));
    }
    let (full, last) = step_plan(options.stop_time, options.step)?;
    check_work(full + last.is_some() as u64, 1)?;
    let fmu = Fmu::load(&options.fmu)?;
    if last.is_some() && fmu.fixed_step_only() {
        return Err(fixed_step_refusal(options.stop_time, options.step, "run-fmu", &fmu));
    }
    let inputs = options.input.as_deref().map(|p| InputTable::read(p, &fmu)).transpose()?;
    let outputs: Vec<ScalarVariable> = fmu.outputs().filter(|v| !matches!(v.kind, VariableKind::String(_))).cloned().collect();
    let header: Vec<String> = std::iter::once("time".to_string()).chain(outputs.iter().map(|v| v.name.clone())).collect();
    let mut instance = Instance::new(&fmu, "run-fmu", false, options.log.clone())?;
    let mut reached = None;
    let result = simulate(&fmu, &mut instance, inputs.as_ref(), (&header, &outputs), options, sink, &mut reached);
    match (result, reached) {
        (Ok(stopped), _) => Ok(stopped),
        // Rows were delivered: say up to where.
        (Err(e), Some(time_s)) if !matches!(e, MasterError::Interrupted(_)) => Err(MasterError::Stopped { time_s, cause: Box::new(e) }),
        (Err(e), _) => Err(e),
    }
}

fn simulate(
    fmu: &std::sync::Arc<Fmu>,
    instance: &mut Instance,
    inputs: Option<&InputTable>,
    (header, outputs): (&[String], &[ScalarVariable]),
    options: &RunFmuOptions,
    sink: &mut dyn RowSink,
    reached_time: &mut Option<f64>,
) -> Result<Option<String>> {
    for (name, value) in &options.starts {
        set_start(instance, fmu, name, value)?;
    }
    instance.setup_experiment(0.0, Some(options.stop_time))?;
    instance.enter_initialization_mode()?;
    if let Some(inputs) = inputs {
        inputs.apply(instance, 0.0)?;
    }
    instance.exit_initialization_mode()?;
    sink.header(header)?;
    let (full, last) = step_plan(options.stop_time, options.step)?;
    let steps = full + last.is_some() as u64;
    let mut row = vec![0.0; outputs.len() + 1];
    let mut stopped = None;
    let mut t = 0.0;
    for k in 0..=steps {
        *reached_time = Some(t);
        if let Some(inputs) = inputs {
            inputs.apply(instance, t)?;
        }
        row[0] = t;
        for (value, v) in row[1..].iter_mut().zip(outputs) {
            *value = instance.get_number(v)?;
        }
        sink.row(&row)?;
        if k == steps {
            break;
        }
        if let Some(interrupt) = &options.interrupt {
            interrupt.check(t)?;
        }
        let h = if k < full { options.step } else { last.unwrap_or(options.step) };
        if instance.do_step(t, h)? == StepStatus::Discarded {
            // FMI 2.0 lets the outputs be read after a discarded step, at the last successful
            // time: where the FMU got past t, the rows end there, with its values.
            let reached = instance.reached_time(t, h);
            if reached > t {
                *reached_time = Some(reached);
                row[0] = reached;
                for (value, v) in row[1..].iter_mut().zip(outputs) {
                    *value = instance.get_number(v)?;
                }
                sink.row(&row)?;
            }
            stopped = Some(instance.discard_reason(t, h));
            break;
        }
        // Points on the grid, not a running sum; the last one is the stop time itself.
        t = if k + 1 == steps { options.stop_time } else { (k + 1) as f64 * options.step };
    }
    instance.terminate()?;
    Ok(stopped)
}

/// Rows written as CSV as they come, cross-check style: a header of quoted names, then one
/// row of numbers per point (the shortest representation that reads back exactly). The csv
/// writer buffers; `flush` writes out what is left, also after an error part way.
pub struct CsvRows<W: std::io::Write> {
    writer: csv::Writer<W>,
    reader_gone: bool,
}

impl<W: std::io::Write> CsvRows<W> {
    pub fn new(destination: W) -> Self {
        Self { writer: csv::WriterBuilder::new().quote_style(csv::QuoteStyle::NonNumeric).from_writer(destination), reader_gone: false }
    }

    /// Whether writing failed because the reader went away (a pipe into `head`): no error
    /// of the run's.
    pub fn reader_gone(&self) -> bool {
        self.reader_gone
    }

    pub fn flush(&mut self) -> Result<()> {
        let flushed = self.writer.flush();
        flushed.map_err(|e| self.failed(e.into()))
    }

    /// The destination, everything flushed into it.
    pub fn into_inner(self) -> Result<W> {
        self.writer.into_inner().map_err(|e| MasterError::Rows(e.error().to_string()))
    }

    fn failed(&mut self, error: csv::Error) -> MasterError {
        if matches!(error.kind(), csv::ErrorKind::Io(e) if e.kind() == std::io::ErrorKind::BrokenPipe) {
            self.reader_gone = true;
        }
        MasterError::Rows(error.to_string())
    }
}

impl<W: std::io::Write> RowSink for CsvRows<W> {
    fn header(&mut self, names: &[String]) -> Result<()> {
        let written = self.writer.write_record(names);
        written.map_err(|e| self.failed(e))
    }

    fn row(&mut self, row: &[f64]) -> Result<()> {
        let written = self.writer.write_record(row.iter().map(|v| format!("{v:?}")));
        written.map_err(|e| self.failed(e))
    }
}
