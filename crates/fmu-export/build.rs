//! Generates the build fingerprint: a hash of every source the FMU binary is made from.
//! The binary carries it as an exported symbol and the exporter compares it with its own,
//! so a packaged FMU can never hold a binary older than the XML written beside it.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs" || e == "toml" || e == "json") {
            out.push(path);
        }
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let root = manifest.join("../..");
    let dirs = [
        manifest.join("src"),
        manifest.join("Cargo.toml"),
        root.join("crates/fmu-core/src"),
        root.join("crates/fmu-core/Cargo.toml"),
        root.join("crates/modelDescription/src"),
        root.join("crates/fmi2/src"),
        root.join("assets"),
    ];
    let mut files = Vec::new();
    for dir in &dirs {
        println!("cargo:rerun-if-changed={}", dir.display());
        if dir.is_file() {
            files.push(dir.clone());
        } else {
            sources(dir, &mut files);
        }
    }
    files.sort();
    let mut hasher = DefaultHasher::new();
    for file in &files {
        file.strip_prefix(&root).unwrap_or(file).hash(&mut hasher);
        std::fs::read(file).unwrap_or_default().hash(&mut hasher);
    }
    let fingerprint = format!("{:016x}", hasher.finish());
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("fingerprint.rs");
    std::fs::write(out, format!("pub const FINGERPRINT: &str = \"{fingerprint}\";\n")).unwrap();
}
