//! Generates the build fingerprint: a hash of every source the FMU binary is made from.
//! The binary carries it as an exported symbol and the exporter compares it with its own,
//! so a packaged FMU can never hold a binary older than the XML written beside it.

use std::path::{Path, PathBuf};

include!("src/fingerprint_of.rs");

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    // The workspace root as a plain prefix of every path (`manifest/../..` was none, so
    // fmu-export's own files were hashed with their absolute paths: another checkout of the
    // same commit got another fingerprint).
    let root = manifest.parent().and_then(Path::parent).expect("crates/fmu-export sits two levels below the workspace").to_path_buf();
    for dir in FINGERPRINTED {
        println!("cargo:rerun-if-changed={}", root.join(dir).display());
    }
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("fingerprint.rs");
    std::fs::write(out, format!("pub const FINGERPRINT: &str = \"{}\";\n", fingerprint(&root))).unwrap();
}
