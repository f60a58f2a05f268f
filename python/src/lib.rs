//! `derating._native`: the Rust lap studies and master for Python. Parameters and study
//! cases come in as JSON text (the nested tree `derating params` prints); results go out as
//! Python objects built here: time series as NumPy arrays that own the vectors Rust computed
//! (no copy, no text), summaries and study rows as dicts (pythonize, from the same serde
//! types `--json` writes). No model logic here: every figure comes from fmu-core and the
//! derating crate. The GIL is released while Rust runs, so Python threads run studies in
//! parallel.

use std::path::PathBuf;
use std::sync::Arc;

use derating::columns::{columns, Column};
use derating::master::{Interrupt, RowSink};
use derating::study::{run_case, StudyCase, StudyRow};
use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::sim::{simulate as simulate_laps, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

/// Runs `work` on a thread of its own while the calling thread (Python's main thread, as a
/// rule, where signal handlers run) looks for Ctrl-C every 50 ms without the GIL held the rest
/// of the time. A KeyboardInterrupt raises `interrupt`, at which the work stops, and reaches
/// Python once the work has returned (its temporary folders removed).
fn interruptible<T: Send>(py: Python<'_>, interrupt: &Interrupt, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    let mut signal: Option<PyErr> = None;
    let outcome = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(work);
            while !worker.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        interrupt.raise();
                        signal = Some(e);
                    }
                }
            }
            worker.join()
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    outcome.map_err(|_| PyRuntimeError::new_err("the run panicked"))
}

/// A master's error as Python sees it: ValueError for what the caller gave (a system file, a
/// name, a value, an argument), RuntimeError for what an FMU or the machine did.
fn master_error(e: derating::master::MasterError) -> PyErr {
    if e.is_users_input() {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Parameters from a JSON tree (fields left out keep their defaults), validated.
fn params_from(json: Option<&str>) -> PyResult<Params> {
    let params: Params = match json {
        None => Params::default(),
        Some(text) => serde_json::from_str(text).map_err(|e| value_error(format!("parameters: {e}")))?,
    };
    params.validate().map_err(value_error)?;
    Ok(params)
}

/// A track: `None` or "handling" for the embedded circuit, "test-track", or a file (a
/// TUMFTM CSV or the project's JSON segments).
fn track_from(name: Option<&str>) -> PyResult<Track> {
    match name {
        None | Some("handling") => Ok(Track::default_circuit()),
        Some("test-track") => Ok(Track::test_track()),
        Some(path) => {
            let text = derating::text_file::read_text(std::path::Path::new(path)).map_err(|e| value_error(format!("{path}: {e}")))?;
            Track::from_file_text(path, &text).map_err(|e| value_error(format!("{path}: {e}")))
        }
    }
}

fn strategies_from(name: &str) -> PyResult<Vec<Strategy>> {
    match name {
        "basic" => Ok(vec![Strategy::Basic]),
        "plp" => Ok(vec![Strategy::Plp]),
        "none" => Ok(vec![Strategy::None]),
        "both" => Ok(vec![Strategy::Basic, Strategy::Plp]),
        other => Err(value_error(format!("strategy `{other}` is not one of basic, plp, none, both"))),
    }
}

/// A series as {column: NumPy array}, each array owning its column's vector.
fn series_dict<'py>(py: Python<'py>, series: Vec<(&'static str, Column)>) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (name, column) in series {
        match column {
            Column::Numbers(values) => dict.set_item(name, values.into_pyarray(py))?,
            Column::Flags(values) => dict.set_item(name, values.into_pyarray(py))?,
        }
    }
    Ok(dict)
}

/// Laps with each strategy, in parallel: `{"summaries": {strategy: dict}, "series":
/// {strategy: {column: array}}}`. The plant's R12 and C2 times the factors (an aged motor),
/// the controller keeping `params`.
#[pyfunction]
#[pyo3(signature = (params_json=None, track=None, laps=5, strategy="both", dt=0.01, record_every=1, r12_factor=1.0, c2_factor=1.0))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    params_json: Option<&str>,
    track: Option<&str>,
    laps: u32,
    strategy: &str,
    dt: f64,
    record_every: usize,
    r12_factor: f64,
    c2_factor: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let mut params = params_from(params_json)?;
    params.sim.laps = laps;
    params.sim.dt = dt;
    params.validate().map_err(value_error)?;
    let plant_thermal = derating::study::aged_plant(&params, r12_factor, c2_factor).map_err(value_error)?;
    let track = track_from(track)?;
    fmu_core::sim::check_series_size(&params, &track, record_every).map_err(value_error)?;
    let strategies = strategies_from(strategy)?;
    let results = py.detach(move || {
        let results: Vec<_> = strategies
            .par_iter()
            .map(|&s| {
                let mut options = RunOptions::new(s);
                options.record_every = record_every;
                options.plant_thermal = plant_thermal.clone();
                simulate_laps(&params, &track, &options, &mut fmu_core::sim::keep_going)
            })
            .collect();
        if let Some(why) = results.iter().find_map(|r| r.summary.stopped.as_ref().map(|w| format!("{}: {w}", r.summary.strategy))) {
            return Err(why);
        }
        // The columns are made here, without the GIL; only the arrays' wrappers need it.
        results.into_iter().map(|r| Ok((r.summary, columns(&r.series).map_err(|e| e.to_string())?))).collect::<Result<Vec<_>, String>>()
    });
    let results = results.map_err(PyRuntimeError::new_err)?;
    let (summaries, series) = (PyDict::new(py), PyDict::new(py));
    for (summary, columns) in results {
        summaries.set_item(&summary.strategy, pythonize::pythonize(py, &summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))?)?;
        series.set_item(&summary.strategy, series_dict(py, columns)?)?;
    }
    let out = PyDict::new(py);
    out.set_item("summaries", summaries)?;
    out.set_item("series", series)?;
    Ok(out)
}

/// One study case as Python gives it.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseIn {
    #[serde(default)]
    track: Option<String>,
    #[serde(default = "default_laps")]
    laps: u32,
    #[serde(default = "default_coolant")]
    coolant_c: f64,
    #[serde(default = "one")]
    r12_factor: f64,
    #[serde(default = "one")]
    c2_factor: f64,
    #[serde(default)]
    sensor_noise_k: f64,
    #[serde(default)]
    sensor_lag_s: f64,
    #[serde(default)]
    dt_s: Option<f64>,
    #[serde(default = "default_strategy")]
    strategy: String,
}

fn default_laps() -> u32 {
    10
}
fn default_coolant() -> f64 {
    65.0
}
fn one() -> f64 {
    1.0
}
fn default_strategy() -> String {
    "plp".into()
}

/// The cases of a study, one row (a dict, None for a case skipped by Ctrl-C) each in the
/// cases' order (`derating study`'s figures); `threads` workers (all cores if None).
#[pyfunction]
#[pyo3(signature = (cases_json, params_json=None, threads=None))]
fn study<'py>(py: Python<'py>, cases_json: &str, params_json: Option<&str>, threads: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
    let params = params_from(params_json)?;
    let given: Vec<CaseIn> = serde_json::from_str(cases_json).map_err(|e| value_error(format!("cases: {e}")))?;
    let mut cases = Vec::with_capacity(given.len());
    let mut tracks: Vec<(Option<String>, Arc<Track>)> = Vec::new();
    for (i, c) in given.into_iter().enumerate() {
        let track = match tracks.iter().find(|(name, _)| *name == c.track) {
            Some((_, t)) => t.clone(),
            None => {
                let t = Arc::new(track_from(c.track.as_deref())?);
                tracks.push((c.track.clone(), t.clone()));
                t
            }
        };
        let [strategy] = strategies_from(&c.strategy)?[..] else {
            return Err(value_error(format!("case {i}: one strategy per case, not `{}`", c.strategy)));
        };
        let case = StudyCase {
            track,
            laps: c.laps,
            coolant_c: c.coolant_c,
            r12_factor: c.r12_factor,
            c2_factor: c.c2_factor,
            sensor_noise_k: c.sensor_noise_k,
            sensor_lag_s: c.sensor_lag_s,
            dt_s: c.dt_s,
            strategy,
        };
        case.check(&params).map_err(|e| value_error(format!("case {i}: {e}")))?;
        cases.push(case);
    }
    let threads = threads.unwrap_or(0);
    let interrupt = Interrupt::default();
    let rows = interruptible(py, &interrupt, || -> Result<Vec<_>, String> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        let tables = Arc::new(PlpTables::generate(&params));
        // Once Ctrl-C comes the cases under way stop and the others are skipped; the
        // interrupt is what returns.
        let stop = || interrupt.is_raised();
        Ok(pool.install(|| cases.par_iter().map(|case| run_case(&params, &tables, case, &stop)).collect()))
    })?;
    let rows = rows.map_err(PyRuntimeError::new_err)?;
    pythonize::pythonize(py, &rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The counts `derating study` ends with, over rows `study` returned (None, a case skipped by
/// Ctrl-C, left out): cases breaking each promise, and of the basic/PLP pairs, PLP slower
/// (and by how much at most) and under 5x and 10x calmer where basic derates.
#[pyfunction]
#[pyo3(signature = (rows, params_json=None))]
fn promise_breaks<'py>(py: Python<'py>, rows: &Bound<'py, PyAny>, params_json: Option<&str>) -> PyResult<Bound<'py, PyAny>> {
    let params = params_from(params_json)?;
    let rows: Vec<Option<StudyRow>> = pythonize::depythonize(rows).map_err(|e| value_error(format!("rows: {e}")))?;
    let rows: Vec<StudyRow> = rows.into_iter().flatten().collect();
    let breaks = derating::study::promise_breaks(&rows, &params);
    pythonize::pythonize(py, &breaks).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Rows kept as columns: a vector per column, reserved for the rows the run plans, so that
/// the arrays handed to Python are these vectors, never a copy.
struct ColumnRows {
    columns: Vec<Vec<f64>>,
}

impl RowSink for ColumnRows {
    fn row(&mut self, row: &[f64]) -> derating::master::Result<()> {
        for (column, &value) in self.columns.iter_mut().zip(row) {
            column.push(value);
        }
        Ok(())
    }
}

/// What a run keeps, as the Python wrapper receives it: (header, columns or None when
/// streamed to a file, why it stopped early).
type SystemRun = (Vec<String>, Option<Vec<Vec<f64>>>, Option<String>);

/// The master on a system file (TOML, .ssd or .ssp): {"time": array, "component.variable":
/// array, ...}, or {"out": path} when the rows were streamed to `out`, and "stopped": why the
/// run ended early, if it did. A run whose columns would take more than `max_bytes` is
/// refused before it starts (nothing written).
#[pyfunction]
#[pyo3(signature = (path, stop_time, step, record=None, fmu_dir=None, interval=1, out=None, max_bytes=None))]
#[allow(clippy::too_many_arguments)]
fn run_system<'py>(
    py: Python<'py>,
    path: PathBuf,
    stop_time: f64,
    step: f64,
    record: Option<Vec<String>>,
    fmu_dir: Option<PathBuf>,
    interval: u64,
    out: Option<PathBuf>,
    max_bytes: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let interrupt = Interrupt::default();
    let out_path = out.as_ref().map(|p| p.display().to_string());
    let run = interruptible(py, &interrupt, || -> Result<SystemRun, PyErr> {
        let opened = derating::ssp::open_system(&path).map_err(master_error)?;
        let base = fmu_dir.unwrap_or_else(|| opened.base.clone());
        let log = derating::importer::LogTarget::Memory(Default::default());
        // Loading is about what the caller gave (the system, its FMUs): ValueError, as before.
        let mut system = derating::master::System::new(&opened.file, &base, step, 0.0, log).map_err(value_error)?;
        system.set_interrupt(interrupt.clone());
        let ports = record.unwrap_or_else(|| system.evaluation_order());
        let header: Vec<String> = std::iter::once("time".to_string()).chain(ports.iter().cloned()).collect();
        let rows = system.planned_rows(stop_time, interval).map_err(master_error)?;
        let failed = master_error;
        if let Some(out) = out {
            let file = std::fs::File::create(&out).map_err(|e| value_error(format!("{}: {e}", out.display())))?;
            let mut csv = derating::run_fmu::CsvRows::new(std::io::BufWriter::new(file));
            let stopped = system.run_into(stop_time, &ports, interval, &mut csv).map_err(failed)?;
            csv.flush().map_err(failed)?;
            system.terminate().map_err(failed)?;
            return Ok((header, None, stopped));
        }
        let bytes = rows.saturating_mul(header.len() as u64).saturating_mul(8);
        if let Some(limit) = max_bytes.filter(|&limit| bytes > limit) {
            return Err(value_error(format!(
                "the rows of this run would take {} MB, more than the {} MB it may use: pass out=\"rows.csv\" to stream them to a file, record fewer variables, or a larger interval",
                bytes / 1_000_000,
                limit / 1_000_000
            )));
        }
        // Reserved up front, fallibly: a reservation the machine cannot give is a ValueError,
        // not an abort of the Python process.
        let mut columns = Vec::with_capacity(header.len());
        for _ in 0..header.len() {
            let mut column: Vec<f64> = Vec::new();
            column.try_reserve_exact(rows as usize).map_err(|_| {
                value_error(format!("cannot reserve {} MB for the rows: pass out=\"rows.csv\" to stream them to a file", bytes / 1_000_000))
            })?;
            columns.push(column);
        }
        let mut sink = ColumnRows { columns };
        let stopped = system.run_into(stop_time, &ports, interval, &mut sink).map_err(failed)?;
        system.terminate().map_err(failed)?;
        Ok((header, Some(sink.columns), stopped))
    })?;
    let (header, columns, stopped) = run?;
    let result = PyDict::new(py);
    match columns {
        Some(columns) => {
            for (name, column) in header.iter().zip(columns) {
                result.set_item(name, column.into_pyarray(py))?;
            }
        }
        None => result.set_item("out", out_path)?,
    }
    if let Some(why) = stopped {
        result.set_item("stopped", why)?;
    }
    Ok(result)
}

/// Writes the three FMUs and LapSystem.ssp into `out`, with `binary` (the exporter's shared
/// library, `target/release/libfmu_export.so` of a cargo build) as their binary.
#[pyfunction]
fn export(py: Python<'_>, out: PathBuf, binary: PathBuf) -> PyResult<Vec<String>> {
    py.detach(move || -> Result<Vec<String>, String> {
        let mut written = fmu_export::package::export_all(&binary, &out).map_err(|e| e.to_string())?;
        let file = derating::master::SystemFile::parse(derating::master::LAP_SYSTEM_TOML).map_err(|e| e.to_string())?;
        let ssp = out.join("LapSystem.ssp");
        derating::ssp::write_ssp("LapSystem", &file, &out, &ssp, 430.0, fmu_core::Params::default().sim.dt).map_err(|e| e.to_string())?;
        written.push(ssp);
        Ok(written.iter().map(|p| p.display().to_string()).collect())
    })
    .map_err(value_error)
}

/// The default parameters as JSON.
#[pyfunction]
fn default_params() -> PyResult<String> {
    serde_json::to_string(&Params::default()).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(promise_breaks, m)?)?;
    m.add_function(wrap_pyfunction!(run_system, m)?)?;
    m.add_function(wrap_pyfunction!(export, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    Ok(())
}
