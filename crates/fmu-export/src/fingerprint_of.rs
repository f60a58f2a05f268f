// The build fingerprint's computation, `include!`d by build.rs and tested as a module of
// the crate (see lib.rs): one definition for both.

/// The sources the FMU binary is made from, relative to the workspace root.
pub const FINGERPRINTED: [&str; 7] = [
    "crates/fmu-export/src",
    "crates/fmu-export/Cargo.toml",
    "crates/fmu-core/src",
    "crates/fmu-core/Cargo.toml",
    "crates/modelDescription/src",
    "crates/fmi2/src",
    "assets",
];

fn fingerprinted_files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    if dir.is_file() {
        out.push(dir.to_path_buf());
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            fingerprinted_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs" || e == "toml" || e == "json") {
            out.push(path);
        }
    }
}

/// A hash of every fingerprinted file's path inside `root` and its bytes: the same sources
/// give the same fingerprint wherever the workspace is checked out.
pub fn fingerprint(root: &std::path::Path) -> String {
    use std::hash::{Hash, Hasher};
    let mut files = Vec::new();
    for dir in FINGERPRINTED {
        fingerprinted_files(&root.join(dir), &mut files);
    }
    files.sort();
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    for file in &files {
        let inside = file.strip_prefix(root).expect("every source lies under the root");
        inside.to_string_lossy().hash(&mut hasher);
        std::fs::read(file).unwrap_or_default().hash(&mut hasher);
    }
    format!("{:016x}", hasher.finish())
}
