//! `derating run-fmu`: simulates any FMI 2.0 Co-Simulation FMU with fixed steps, inputs from
//! a CSV (linear between rows, held outside them), outputs to a CSV (cross-check style: a
//! header of names, one row per communication point, feedthrough seeing that point's inputs).

use std::path::{Path, PathBuf};

use model_description::{Causality, ScalarVariable, VariableKind};

use crate::importer::{Fmu, Instance, LogTarget};
use crate::master::{MasterError, Result};

/// Input signals: times and one column per input variable.
pub struct InputTable {
    pub times: Vec<f64>,
    pub columns: Vec<(ScalarVariable, Vec<f64>)>,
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
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); variables.len()];
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| bad(e.to_string()))?;
            let parse = |i: usize| record.get(i).and_then(|f| f.trim().parse::<f64>().ok()).filter(|v| v.is_finite());
            let t = parse(0).ok_or_else(|| bad(format!("line {}: time is not a number", line + 2)))?;
            if times.last().is_some_and(|&last| t < last) {
                return Err(bad(format!("line {}: time goes backwards", line + 2)));
            }
            times.push(t);
            for (i, column) in values.iter_mut().enumerate() {
                column.push(parse(i + 1).ok_or_else(|| bad(format!("line {}: `{}` is not a number", line + 2, variables[i].name)))?);
            }
        }
        if times.is_empty() {
            return Err(bad("no rows".into()));
        }
        Ok(InputTable { times, columns: variables.into_iter().zip(values).collect() })
    }

    /// Linear interpolation at `t`, the end values held outside the table.
    pub fn value(&self, column: usize, t: f64) -> f64 {
        let values = &self.columns[column].1;
        let i = self.times.partition_point(|&x| x <= t);
        if i == 0 {
            return values[0];
        }
        if i == self.times.len() {
            return values[i - 1];
        }
        let (t0, t1) = (self.times[i - 1], self.times[i]);
        if t1 == t0 {
            return values[i];
        }
        values[i - 1] + (values[i] - values[i - 1]) * (t - t0) / (t1 - t0)
    }

    fn apply(&self, instance: &mut Instance, t: f64) -> Result<()> {
        for (i, (variable, _)) in self.columns.iter().enumerate() {
            instance.set_number(variable, self.value(i, t))?;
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

/// Runs the FMU and returns the rows written (time first, then every output).
pub fn run_fmu(options: &RunFmuOptions) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    if !(options.step.is_finite() && options.step > 0.0 && options.stop_time.is_finite() && options.stop_time >= 0.0) {
        return Err(MasterError::System(format!("step {} and stop time {} must be positive", options.step, options.stop_time)));
    }
    let fmu = Fmu::load(&options.fmu)?;
    let inputs = options.input.as_deref().map(|p| InputTable::read(p, &fmu)).transpose()?;
    let outputs: Vec<ScalarVariable> = fmu.outputs().filter(|v| !matches!(v.kind, VariableKind::String(_))).cloned().collect();
    let mut instance = Instance::new(&fmu, "run-fmu", false, options.log.clone())?;
    instance.setup_experiment(0.0, Some(options.stop_time))?;
    instance.enter_initialization_mode()?;
    if let Some(inputs) = &inputs {
        inputs.apply(&mut instance, 0.0)?;
    }
    instance.exit_initialization_mode()?;
    let steps = (options.stop_time / options.step).round() as u64;
    let mut rows = Vec::with_capacity(steps as usize + 1);
    for k in 0..=steps {
        let t = k as f64 * options.step;
        if let Some(inputs) = &inputs {
            inputs.apply(&mut instance, t)?;
        }
        let mut row = vec![t];
        for v in &outputs {
            row.push(instance.get_number(v)?);
        }
        rows.push(row);
        if k < steps {
            instance.do_step(t, options.step)?;
        }
    }
    instance.terminate()?;
    let header: Vec<String> = std::iter::once("time".to_string()).chain(outputs.iter().map(|v| v.name.clone())).collect();
    if let Some(path) = &options.output {
        write_csv(path, &header, &rows).map_err(|e| MasterError::System(format!("{}: {e}", path.display())))?;
    }
    Ok((header, rows))
}

/// Cross-check style CSV: a header of quoted names, then one row of numbers per point
/// (shortest representation that reads back exactly).
pub fn csv_text(header: &[String], rows: &[Vec<f64>]) -> String {
    let mut text = header.iter().map(|h| format!("\"{h}\"")).collect::<Vec<_>>().join(",") + "\n";
    for row in rows {
        text += &(row.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(",") + "\n");
    }
    text
}

fn write_csv(path: &Path, header: &[String], rows: &[Vec<f64>]) -> std::io::Result<()> {
    std::fs::write(path, csv_text(header, rows))
}
