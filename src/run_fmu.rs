//! `derating run-fmu`: simulates any FMI 2.0 Co-Simulation FMU with fixed steps (a shorter
//! last one lands on the stop time), inputs from a CSV and outputs to a CSV (cross-check
//! style: a header of names, one row per communication point, feedthrough seeing that
//! point's inputs). Real inputs are linear between rows; Integer, Boolean, Enumeration and
//! String inputs hold the last row at or before the time, as fmpy does; outside the table
//! the end values hold.

use std::path::{Path, PathBuf};

use model_description::{Causality, ScalarVariable, VariableKind};

use crate::importer::{Fmu, Instance, LogTarget, StepStatus};
use crate::master::{check_work, step_plan, MasterError, Result};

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
        let bad = |m: String| MasterError::System(format!("{}: {m}", path.display()));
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
    pub output: Option<PathBuf>,
    pub log: LogTarget,
}

/// What a run gave: the header (time first, then every numeric output), the rows, and why
/// it ended before the stop time, if it did (the FMU discarded a step or asked to terminate).
pub struct FmuRun {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub stopped: Option<String>,
}

/// Runs the FMU. The CSV, if asked for, holds every row computed, also when the FMU fails
/// part way (the error is returned after it is written).
pub fn run_fmu(options: &RunFmuOptions) -> Result<FmuRun> {
    if !(options.step.is_finite() && options.step > 0.0 && options.stop_time.is_finite() && options.stop_time >= 0.0) {
        return Err(MasterError::System(format!("step {} and stop time {} must be positive", options.step, options.stop_time)));
    }
    let (full, last) = step_plan(options.stop_time, options.step);
    check_work(full + last.is_some() as u64, 1)?;
    let fmu = Fmu::load(&options.fmu)?;
    let inputs = options.input.as_deref().map(|p| InputTable::read(p, &fmu)).transpose()?;
    let outputs: Vec<ScalarVariable> = fmu.outputs().filter(|v| !matches!(v.kind, VariableKind::String(_))).cloned().collect();
    let header: Vec<String> = std::iter::once("time".to_string()).chain(outputs.iter().map(|v| v.name.clone())).collect();
    let mut run = FmuRun { header, rows: Vec::new(), stopped: None };
    let result = simulate(&fmu, inputs.as_ref(), &outputs, options, &mut run);
    if let Some(path) = &options.output {
        std::fs::write(path, csv_text(&run.header, &run.rows)).map_err(|e| MasterError::System(format!("{}: {e}", path.display())))?;
    }
    result.map(|()| run)
}

fn simulate(
    fmu: &std::sync::Arc<Fmu>,
    inputs: Option<&InputTable>,
    outputs: &[ScalarVariable],
    options: &RunFmuOptions,
    run: &mut FmuRun,
) -> Result<()> {
    let mut instance = Instance::new(fmu, "run-fmu", false, options.log.clone())?;
    instance.setup_experiment(0.0, Some(options.stop_time))?;
    instance.enter_initialization_mode()?;
    if let Some(inputs) = inputs {
        inputs.apply(&mut instance, 0.0)?;
    }
    instance.exit_initialization_mode()?;
    let (full, last) = step_plan(options.stop_time, options.step);
    let steps = full + last.is_some() as u64;
    let mut t = 0.0;
    for k in 0..=steps {
        if let Some(inputs) = inputs {
            inputs.apply(&mut instance, t)?;
        }
        let mut row = vec![t];
        for v in outputs {
            row.push(instance.get_number(v)?);
        }
        run.rows.push(row);
        if k == steps {
            break;
        }
        let h = if k < full { options.step } else { last.unwrap_or(options.step) };
        if instance.do_step(t, h)? == StepStatus::Discarded {
            run.stopped = Some(instance.discard_reason(t));
            break;
        }
        // Points on the grid, not a running sum; the last one is the stop time itself.
        t = if k + 1 == steps { options.stop_time } else { (k + 1) as f64 * options.step };
    }
    instance.terminate()?;
    Ok(())
}

/// Cross-check style CSV: a header of quoted names, then one row of numbers per point
/// (shortest representation that reads back exactly).
pub fn csv_text(header: &[String], rows: &[Vec<f64>]) -> String {
    let mut writer = csv::WriterBuilder::new().quote_style(csv::QuoteStyle::NonNumeric).from_writer(Vec::new());
    // Writing into memory cannot fail.
    let _ = writer.write_record(header);
    for row in rows {
        let _ = writer.write_record(row.iter().map(|v| format!("{v:?}")));
    }
    String::from_utf8(writer.into_inner().unwrap_or_default()).unwrap_or_default()
}
