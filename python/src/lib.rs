//! `derating._native`: the Rust lap studies and master for Python. Arguments and results
//! cross as JSON text (parameters as the nested tree `derating params` prints, results as
//! `derating simulate --json` and `derating study --json` write them); the Python package
//! (`derating/__init__.py`) turns them into dicts and NumPy arrays. No model logic here:
//! every figure comes from fmu-core and the derating crate. The GIL is released while Rust
//! runs, so Python threads run studies in parallel.

use std::path::PathBuf;
use std::sync::Arc;

use derating::master::Interrupt;
use derating::study::{run_case, StudyCase};
use fmu_core::derating::{PlpTables, Strategy};
use fmu_core::sim::{simulate as simulate_laps, RunOptions};
use fmu_core::track::Track;
use fmu_core::Params;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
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

/// Laps with each strategy, in parallel: `{"summaries": [...], "series": {strategy: [rows]}}`.
#[pyfunction]
#[pyo3(signature = (params_json=None, track=None, laps=5, strategy="both", dt=0.01, record_every=1))]
fn simulate(
    py: Python<'_>,
    params_json: Option<&str>,
    track: Option<&str>,
    laps: u32,
    strategy: &str,
    dt: f64,
    record_every: usize,
) -> PyResult<String> {
    let mut params = params_from(params_json)?;
    params.sim.laps = laps;
    params.sim.dt = dt;
    params.validate().map_err(value_error)?;
    let track = track_from(track)?;
    fmu_core::sim::check_series_size(&params, &track, record_every).map_err(value_error)?;
    let strategies = strategies_from(strategy)?;
    let text = py.detach(move || {
        let results: Vec<_> = strategies
            .par_iter()
            .map(|&s| {
                let mut options = RunOptions::new(s);
                options.record_every = record_every;
                simulate_laps(&params, &track, &options, &mut |_| {})
            })
            .collect();
        if let Some(why) = results.iter().find_map(|r| r.summary.stopped.as_ref().map(|w| format!("{}: {w}", r.summary.strategy))) {
            return Err(why);
        }
        let summaries: Vec<_> = results.iter().map(|r| &r.summary).collect();
        let series: serde_json::Map<String, serde_json::Value> =
            results.iter().map(|r| (r.summary.strategy.clone(), serde_json::to_value(&r.series).unwrap_or_default())).collect();
        serde_json::to_string(&serde_json::json!({ "summaries": summaries, "series": series })).map_err(|e| e.to_string())
    });
    text.map_err(PyRuntimeError::new_err)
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

/// The cases of a study, one row each in the cases' order (`derating study`'s figures);
/// `threads` workers (all cores if None).
#[pyfunction]
#[pyo3(signature = (cases_json, params_json=None, threads=None))]
fn study(py: Python<'_>, cases_json: &str, params_json: Option<&str>, threads: Option<usize>) -> PyResult<String> {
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
    let text = interruptible(py, &interrupt, || -> Result<String, String> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        let tables = Arc::new(PlpTables::generate(&params));
        // Cases not started when Ctrl-C comes are skipped; the interrupt is what returns.
        let rows: Vec<_> =
            pool.install(|| cases.par_iter().map(|case| (!interrupt.is_raised()).then(|| run_case(&params, &tables, case))).collect());
        serde_json::to_string(&rows).map_err(|e| e.to_string())
    })?;
    text.map_err(PyRuntimeError::new_err)
}

/// The master on a system file (TOML, .ssd or .ssp): `{"header", "rows", "stopped"}`.
#[pyfunction]
#[pyo3(signature = (path, stop_time, step, record=None, fmu_dir=None))]
fn run_system(
    py: Python<'_>,
    path: PathBuf,
    stop_time: f64,
    step: f64,
    record: Option<Vec<String>>,
    fmu_dir: Option<PathBuf>,
) -> PyResult<String> {
    let interrupt = Interrupt::default();
    let text = interruptible(py, &interrupt, || -> Result<String, String> {
        let opened = derating::ssp::open_system(&path).map_err(|e| e.to_string())?;
        let base = fmu_dir.unwrap_or_else(|| opened.base.clone());
        let log = derating::importer::LogTarget::Memory(Default::default());
        let mut system = derating::master::System::new(&opened.file, &base, step, 0.0, log).map_err(|e| e.to_string())?;
        system.set_interrupt(interrupt.clone());
        let ports = record.unwrap_or_else(|| system.evaluation_order());
        let run = system.run(stop_time, &ports, 1).map_err(|e| e.to_string())?;
        system.terminate().map_err(|e| e.to_string())?;
        let header: Vec<String> = std::iter::once("time".to_string()).chain(ports).collect();
        serde_json::to_string(&serde_json::json!({ "header": header, "rows": run.rows, "stopped": run.stopped })).map_err(|e| e.to_string())
    })?;
    text.map_err(value_error)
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
    m.add_function(wrap_pyfunction!(run_system, m)?)?;
    m.add_function(wrap_pyfunction!(export, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    Ok(())
}
