//! Writing `.fmu` archives of either FMI version: modelDescription.xml generated from the
//! model's declaration, the shared library (one binary serves both versions) under
//! `binaries/linux64/` (FMI 2.0) or `binaries/x86_64-linux/` (FMI 3.0) as
//! `<modelIdentifier>.so`, documentation/index.html and resources/.

use std::io::Write;
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;

use crate::models::ModelKind;
use crate::spec::{Causality, Kind};
use crate::{BUILD_MARKER_PREFIX, FINGERPRINT};

#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Zip { path: PathBuf, source: zip::result::ZipError },
    #[error(transparent)]
    Description(#[from] model_description::Error),
    #[error("{path}: no FMU build fingerprint in this file; is it libfmu_export.so?")]
    NotOurBinary { path: PathBuf },
    #[error("{path} is stale: it was built from other sources (fingerprint {found}, this exporter {expected}); run `cargo build --release` and export again")]
    Stale { path: PathBuf, found: String, expected: String },
    #[error("cannot find libfmu_export.so next to {searched}; build it with `cargo build --release` or pass its path")]
    BinaryNotFound { searched: PathBuf },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PackageError + '_ {
    move |source| PackageError::Io { path: path.to_path_buf(), source }
}

/// The fingerprint a binary carries, if any.
pub fn binary_fingerprint(bytes: &[u8]) -> Option<String> {
    let at = bytes.windows(BUILD_MARKER_PREFIX.len()).position(|w| w == BUILD_MARKER_PREFIX)?;
    let hex = bytes.get(at + BUILD_MARKER_PREFIX.len()..at + BUILD_MARKER_PREFIX.len() + 16)?;
    std::str::from_utf8(hex).ok().map(str::to_owned)
}

/// Refuses a binary built from other sources than this exporter.
pub fn check_binary(path: &Path, bytes: &[u8]) -> Result<(), PackageError> {
    match binary_fingerprint(bytes) {
        None => Err(PackageError::NotOurBinary { path: path.to_path_buf() }),
        Some(found) if found != FINGERPRINT => Err(PackageError::Stale { path: path.to_path_buf(), found, expected: FINGERPRINT.into() }),
        Some(_) => Ok(()),
    }
}

/// The shared library cargo built beside `executable` (`target/<profile>/` or its `deps/`): the
/// first built from this exporter's sources, else the first found (which `check_binary`
/// then refuses as stale). `cargo test` refreshes only the deps/ copy, so a stale copy in
/// `target/<profile>/` must not hide a fresh one.
pub fn locate_binary(executable: &Path) -> Result<PathBuf, PackageError> {
    let dir = executable.parent().unwrap_or(Path::new("."));
    let found: Vec<PathBuf> = [dir.join("libfmu_export.so"), dir.join("deps/libfmu_export.so"), dir.join("../libfmu_export.so")]
        .into_iter()
        .filter(|p| p.is_file())
        .collect();
    let fresh = found.iter().find(|p| std::fs::read(p).is_ok_and(|bytes| binary_fingerprint(&bytes).as_deref() == Some(FINGERPRINT)));
    fresh.or(found.first()).cloned().ok_or_else(|| PackageError::BinaryNotFound { searched: dir.to_path_buf() })
}

/// The FMI version of an archive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    pub const ALL: [FmiVersion; 2] = [FmiVersion::V2, FmiVersion::V3];

    /// The platform folder under binaries/ the standard names for 64-bit Linux.
    fn platform(self) -> &'static str {
        match self {
            FmiVersion::V2 => "linux64",
            FmiVersion::V3 => "x86_64-linux",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            FmiVersion::V2 => "2.0",
            FmiVersion::V3 => "3.0",
        }
    }
}

pub fn model_description_xml(kind: ModelKind) -> Result<String, PackageError> {
    model_description_xml_of(kind, FmiVersion::V2)
}

pub fn model_description_xml_of(kind: ModelKind, version: FmiVersion) -> Result<String, PackageError> {
    let spec = &kind.registered().spec;
    Ok(match version {
        FmiVersion::V2 => spec.model_description().to_xml()?,
        FmiVersion::V3 => spec.model_description3().to_xml()?,
    })
}

fn html_escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// documentation/index.html: what the FMU models, its variables, where the method is from.
pub fn documentation_html(kind: ModelKind) -> String {
    documentation_html_of(kind, FmiVersion::V2)
}

pub fn documentation_html_of(kind: ModelKind, version: FmiVersion) -> String {
    let registered = kind.registered();
    let spec = &registered.spec;
    let mut rows = String::new();
    for (vr, v) in spec.variables.iter().enumerate() {
        let kind_name = match &v.kind {
            Kind::Real => "Real".to_string(),
            Kind::Integer => "Integer".into(),
            Kind::Boolean => "Boolean".into(),
            Kind::String => "String".into(),
            Kind::Enumeration(name, items) => {
                format!("{name} ({})", items.iter().enumerate().map(|(i, (n, _))| format!("{}={n}", i + 1)).collect::<Vec<_>>().join(", "))
            }
        };
        let start = v.start_string.clone().or(v.start.map(|s| format!("{s}"))).unwrap_or_default();
        rows.push_str(&format!(
            "<tr><td>{vr}</td><td><code>{}</code></td><td>{:?}</td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            html_escape(&v.name),
            v.causality,
            v.variability,
            kind_name,
            v.unit.unwrap_or(""),
            html_escape(&start),
            html_escape(&v.description)
        ));
    }
    let notes = match kind {
        ModelKind::MotorThermal => "Losses are evaluated at the node temperatures at the start of each step and held over it; the network is then stepped exactly (matrix exponential), so any step size is stable.",
        ModelKind::DeratingController => "The PLP table of endurable end-winding losses is generated at initialisation from this FMU's own thermal and loss parameters, so it always fits them (about 10 ms). The end-winding loss input is recorded into the floating windows at each doStep; the allowed torques depend on speed, end-winding and coolant temperature at the same instant (direct feedthrough), not on the loss.",
        ModelKind::Vehicle => "The motor-torque output is the torque of the coming step, planned with the last doStep's size (the nominal_step parameter before the first step); a doStep of another size replans. The track is the embedded handling circuit unless track_file names a JSON segment file or a TUMFTM CSV (relative paths from resources/).",
    };
    let interface = match version {
        FmiVersion::V2 => format!("FMI 2.0 Co-Simulation, GUID <code>{}</code>", registered.guid),
        FmiVersion::V3 => format!(
            "FMI 3.0 Co-Simulation (no event mode, clocks or arrays; Real variables as Float64, Integer as Int32, the independent variable <code>time</code> has value reference {}), instantiation token <code>{}</code>",
            spec.time_value_reference(),
            registered.guid
        ),
    };
    let inputs = spec.variables.iter().filter(|v| v.causality == Causality::Input).count();
    let outputs = spec.variables.iter().filter(|v| v.causality == Causality::Output).count();
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{id}</title>\n<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}td,th{{border-bottom:1px solid #ccc;padding:2px 6px;text-align:left}}</style></head><body>\n<h1>{id}</h1>\n<p>{desc}</p>\n<p>{interface}; {inputs} inputs, {outputs} outputs. Units are SI (temperatures in K, speeds in rad/s); display units degC and rpm are declared.</p>\n<p>{notes}</p>\n<h2>Where the method comes from</h2>\n<p>S. Oechslen et al., <i>Derating Strategies for Electric Sports Cars</i>: a forward-backward vehicle model, a 4-node lumped-parameter thermal network of the motor, a basic linear temperature derating and the Power-Loss-Prediction (PLP) derating with floating windows, load ratio, negative power factor, closed-loop last resort and learning factor.</p>\n<h2>Variables</h2>\n<table><tr><th>vr</th><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>start</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        id = spec.identifier,
        desc = html_escape(spec.description),
    )
}

/// Files under resources/ of an FMU.
fn resources(kind: ModelKind) -> Vec<(&'static str, &'static [u8])> {
    match kind {
        ModelKind::Vehicle => vec![("resources/handling-circuit.json", fmu_core::track::DEFAULT_TRACK_JSON.as_bytes())],
        _ => vec![],
    }
}

/// Writes `<out_dir>/<modelIdentifier>.fmu` (FMI 2.0) with the given shared library.
pub fn write_fmu(kind: ModelKind, binary: &[u8], out_dir: &Path) -> Result<PathBuf, PackageError> {
    write_fmu_of(kind, FmiVersion::V2, binary, out_dir)
}

/// Writes `<out_dir>/<modelIdentifier>.fmu` of the given FMI version.
pub fn write_fmu_of(kind: ModelKind, version: FmiVersion, binary: &[u8], out_dir: &Path) -> Result<PathBuf, PackageError> {
    let identifier = kind.registered().spec.identifier;
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let path = out_dir.join(format!("{identifier}.fmu"));
    // Written beside, then renamed: a reader never sees half an archive.
    let partial = out_dir.join(format!(".{identifier}.fmu.partial"));
    let file = std::fs::File::create(&partial).map_err(io(&partial))?;
    let mut zip = zip::ZipWriter::new(file);
    let zip_err = |source| PackageError::Zip { path: partial.clone(), source };
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated).unix_permissions(0o644);
    let mut entries: Vec<(String, Vec<u8>)> = vec![
        ("modelDescription.xml".into(), model_description_xml_of(kind, version)?.into_bytes()),
        (format!("binaries/{}/{identifier}.so", version.platform()), binary.to_vec()),
        ("documentation/index.html".into(), documentation_html_of(kind, version).into_bytes()),
    ];
    entries.extend(resources(kind).into_iter().map(|(name, bytes)| (name.to_string(), bytes.to_vec())));
    for (name, bytes) in &entries {
        // The binary is stored, not deflated: importers unpack it on every load, and inflating
        // it cost more than the rest of loading together.
        let options = if name.ends_with(".so") {
            options.compression_method(zip::CompressionMethod::Stored).unix_permissions(0o755)
        } else {
            options
        };
        zip.start_file(name.as_str(), options).map_err(zip_err)?;
        zip.write_all(bytes).map_err(io(&partial))?;
    }
    zip.finish().map_err(zip_err)?;
    std::fs::rename(&partial, &path).map_err(io(&path))?;
    Ok(path)
}

/// Exports all three FMUs with the shared library at `binary_path`, after checking that it
/// was built from the same sources as this exporter.
pub fn export_all(binary_path: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, PackageError> {
    export_all_of(binary_path, FmiVersion::V2, out_dir)
}

/// Exports all three FMUs of one FMI version, as `export_all`.
pub fn export_all_of(binary_path: &Path, version: FmiVersion, out_dir: &Path) -> Result<Vec<PathBuf>, PackageError> {
    let binary = std::fs::read(binary_path).map_err(io(binary_path))?;
    check_binary(binary_path, &binary)?;
    ModelKind::ALL.iter().map(|&kind| write_fmu_of(kind, version, &binary, out_dir)).collect()
}
