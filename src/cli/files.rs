//! Reading the user's parameter and track files, with one-line errors that name file and field.

use std::path::{Path, PathBuf};

use fmu_core::track::Track;
use fmu_core::Params;

/// A problem with something the user handed us: printed on one line, exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct InputError {
    pub path: PathBuf,
    pub message: String,
}

fn input_error(path: &Path, message: impl Into<String>) -> InputError {
    InputError { path: path.to_path_buf(), message: message.into() }
}

fn read(path: &Path) -> Result<String, InputError> {
    derating::text_file::read_text(path).map_err(|e| input_error(path, e))
}

/// Line and column (1-based) of a byte offset, for messages like a compiler's.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// Parameters from a TOML or JSON file (by extension); fields not given keep their defaults.
pub fn load_params(path: Option<&Path>) -> Result<Params, InputError> {
    let Some(path) = path else { return Ok(Params::default()) };
    let text = read(path)?;
    let params: Params = if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        serde_json::from_str(&text).map_err(|e| input_error(path, e.to_string()))?
    } else {
        toml::from_str(&text).map_err(|e| {
            let place = e.span().map(|s| line_column(&text, s.start)).map(|(l, c)| format!("line {l}, column {c}: ")).unwrap_or_default();
            input_error(path, format!("{place}{}", e.message().replace('\n', " ")))
        })?
    };
    params.validate().map_err(|e| input_error(path, e.to_string()))?;
    Ok(params)
}

/// A track: the embedded circuit, the project's JSON segments, or a TUMFTM CSV.
pub fn load_track(path: Option<&Path>) -> Result<Track, InputError> {
    let Some(path) = path else { return Ok(Track::default_circuit()) };
    let text = read(path)?;
    Track::from_file_text(&path.to_string_lossy(), &text).map_err(|e| input_error(path, e.to_string()))
}

/// The track files a `--tracks` entry names: `handling` (the embedded circuit, as None), a
/// file, or every .csv and .json file of a folder in name order.
pub fn track_files(path: &Path) -> Result<Vec<Option<PathBuf>>, InputError> {
    if path == Path::new("handling") {
        return Ok(vec![None]);
    }
    if !path.is_dir() {
        return Ok(vec![Some(path.to_path_buf())]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| input_error(path, e.to_string()))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv") || e.eq_ignore_ascii_case("json")))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(input_error(path, "holds no track file (.csv or .json)"));
    }
    Ok(files.into_iter().map(Some).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_field_names_file_line_and_field() {
        let dir = std::env::temp_dir().join(format!("derating-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.toml");
        std::fs::write(&path, "[thermal]\nr12 = 0.09\nr99 = 1.0\n").unwrap();
        let err = load_params(Some(&path)).unwrap_err().to_string();
        assert!(err.contains("p.toml") && err.contains("line 3") && err.contains("r99"), "{err}");
        std::fs::write(&path, "[thermal]\nr12 = -1.0\n").unwrap();
        let err = load_params(Some(&path)).unwrap_err().to_string();
        assert!(err.contains("thermal.r12"), "{err}");
        std::fs::write(&path, "[thermal]\nr12 = 0.09\n").unwrap();
        assert_eq!(load_params(Some(&path)).unwrap().thermal.r12, 0.09);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
