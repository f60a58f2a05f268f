//! `study`: stints over circuits, coolant temperatures and aged motors, every case with each
//! strategy, in parallel.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use fmu_core::track::Track;

use super::args::StrategyChoice;
use super::session::{emit, tell, Session};
use super::{files, plots, report};

/// What `derating study` is asked besides the grid's axes.
pub struct StudyRequest<'a> {
    pub track_paths: &'a [PathBuf],
    pub strategy: StrategyChoice,
    pub params: Option<&'a Path>,
    pub out: &'a Path,
    pub json: bool,
    pub max_cases: usize,
}

/// Runs `grid` (its tracks and strategies left empty) over the circuits the request names
/// with the strategies it stands for.
pub fn study_command(session: &Session, request: &StudyRequest, grid: derating::study::Grid) -> Result<()> {
    let StudyRequest { track_paths, strategy, params, out, json, max_cases } = *request;
    let params = files::load_params(params)?;
    let files_and_tracks = load_tracks(track_paths)?;
    let track_of = |circuit: &str| files_and_tracks.iter().find(|(_, track)| track.name == circuit).and_then(|(file, _)| file.clone());
    let tracks: Vec<Arc<Track>> = files_and_tracks.iter().map(|(_, track)| Arc::new(track.clone())).collect();
    let strategies = strategy.strategies();
    let cases = derating::study::Grid { tracks: &tracks, strategies: &strategies, ..grid }.cases();
    for case in &cases {
        case.check(&params).map_err(|message| files::InputError { path: "command line".into(), message })?;
    }
    if cases.len() > max_cases {
        return Err(files::InputError {
            path: "command line".into(),
            message: format!(
                "{} cases (about {}) is more than --max-cases {max_cases}: raise it to run them",
                cases.len(),
                duration_words(derating::study::estimate_s(&cases, &params, rayon::current_num_threads()))
            ),
        }
        .into());
    }
    if !json {
        tell!(
            "{} cases, about {}",
            cases.len(),
            duration_words(derating::study::estimate_s(&cases, &params, rayon::current_num_threads()))
        );
    }
    let bar = session.bar(json, "cases");
    bar.set_length(cases.len() as u64);
    let stop = || session.interrupt.is_raised();
    let rows = derating::study::run_study_until(&params, &cases, &|done| bar.show_position(done as u64), &stop);
    bar.finish_and_clear();
    // Cases not started when Ctrl-C came were skipped: the run ends as interrupted runs do.
    let Some(rows) = rows else { return Err(super::session::Cancelled.into()) };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    report::write_rows_csv(&out.join("study.csv"), &rows)?;
    plots::register_font();
    plots::study(&out.join("study.png"), &rows, params.plp.critical_c)?;
    if json {
        emit(&serde_json::to_string_pretty(&rows)?)?;
        return Ok(());
    }
    emit(&report::study_table(&rows, params.plp.critical_c - 1.0))?;
    emit(&report::promise_breaks(&derating::study::promise_breaks(&rows, &params), &track_of))?;
    emit(&format!("\nresults in {}/\n", out.display()))
}

/// A duration as a person says it: seconds, minutes or hours.
fn duration_words(seconds: f64) -> String {
    match seconds {
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.0} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

/// The tracks `--tracks` names, in order (a folder's files in name order), each with its
/// file (None: the embedded handling circuit).
pub fn load_tracks(paths: &[PathBuf]) -> Result<Vec<(Option<PathBuf>, Track)>> {
    let mut tracks = Vec::new();
    for path in paths {
        for file in files::track_files(path)? {
            let track = files::load_track(file.as_deref())?;
            tracks.push((file, track));
        }
    }
    Ok(tracks)
}
