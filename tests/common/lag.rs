//! The hand-written C lag FMU (tests/fixtures/lag) and the systems built from it, shared by
//! the master tests and the master benchmark (`#\[path\]`-included by both).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use derating::master::SystemFile;
use zip::write::SimpleFileOptions;

pub const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/lag");

pub fn zip_fmu(path: &Path, entries: &[(&str, &[u8])]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, bytes) in entries {
        zip.start_file(*name, SimpleFileOptions::default()).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

pub fn compile(source: &Path, out: &Path, extra: &[&str]) {
    let status = Command::new("cc")
        .args(["-shared", "-fPIC", "-O2", "-o"])
        .arg(out)
        .arg(source)
        .args(extra)
        .arg("-lm")
        .status()
        .expect("a C compiler (cc)");
    assert!(status.success());
}

/// The lag FMU, built from its C source and hand-written modelDescription.xml.
/// The FMU of a hand-written fixture (`tests/fixtures/<name>`: `<name>.c` and
/// modelDescription.xml), compiled and zipped into `dir` with its binary under `platform`
/// (`linux64` for FMI 2.0, `x86_64-linux` for FMI 3.0).
pub fn fixture_fmu(name: &str, platform: &str, dir: &Path) -> PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name);
    let so = dir.join(format!("{name}.so"));
    compile(&fixture.join(format!("{name}.c")), &so, &[]);
    let path = dir.join(format!("{name}.fmu"));
    zip_fmu(
        &path,
        &[
            ("modelDescription.xml", &std::fs::read(fixture.join("modelDescription.xml")).unwrap()),
            (&format!("binaries/{platform}/{name}.so"), &std::fs::read(&so).unwrap()),
        ],
    );
    path
}

pub fn lag_fmu(dir: &Path) -> PathBuf {
    let so = dir.join("lag.so");
    compile(&Path::new(FIXTURE).join("lag.c"), &so, &[]);
    let path = dir.join("lag.fmu");
    zip_fmu(
        &path,
        &[
            ("modelDescription.xml", &std::fs::read(Path::new(FIXTURE).join("modelDescription.xml")).unwrap()),
            ("binaries/linux64/lag.so", &std::fs::read(&so).unwrap()),
        ],
    );
    path
}

/// Three lag FMUs a, b, c with a.u = 1 (gain 2), connected in the order given.
pub fn lag_chain(algorithm: &str, connections: &[(&str, &str)]) -> SystemFile {
    let connections: String = connections.iter().map(|(from, to)| format!("[[connections]]\nfrom = \"{from}\"\nto = \"{to}\"\n")).collect();
    SystemFile::parse(&format!(
        "algorithm = \"{algorithm}\"\n[[components]]\nname = \"a\"\nfmu = \"lag.fmu\"\nstart = {{ u = 1.0 }}\n[[components]]\nname = \"b\"\nfmu = \"lag.fmu\"\n[[components]]\nname = \"c\"\nfmu = \"lag.fmu\"\n{connections}"
    ))
    .unwrap()
}
