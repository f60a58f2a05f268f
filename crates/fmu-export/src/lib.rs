//! FMI 2.0 and 3.0 Co-Simulation FMUs over the fmu-core models: one cdylib serves
//! MotorThermal, DeratingController and Vehicle in both versions (the GUID given to
//! fmi2Instantiate, the same string as the instantiation token given to
//! fmi3InstantiateCoSimulation, selects the model), and `package` writes the `.fmu` archives.

pub mod abi;
pub mod fsm;
pub mod instance;
pub mod models;
pub mod package;
pub mod spec;

include!(concat!(env!("OUT_DIR"), "/fingerprint.rs"));

/// Marker + fingerprint, exported so that the linker keeps it in the shared library, where
/// the exporter finds it by scanning the file's bytes.
#[no_mangle]
#[used]
pub static DERATING_FMU_BUILD: [u8; 36] = build_marker();

pub const BUILD_MARKER_PREFIX: &[u8; 20] = b"DERATING-FMU-BUILD:[";

const fn build_marker() -> [u8; 36] {
    let mut out = [0u8; 36];
    let mut i = 0;
    while i < 20 {
        out[i] = BUILD_MARKER_PREFIX[i];
        i += 1;
    }
    let hex = FINGERPRINT.as_bytes();
    let mut j = 0;
    while j < 16 {
        out[20 + j] = hex[j];
        j += 1;
    }
    out
}

/// The fingerprint's computation, as build.rs runs it (tested here).
#[cfg(test)]
mod fingerprint_of;

#[cfg(test)]
mod fingerprint_tests {
    use super::fingerprint_of::{fingerprint, FINGERPRINTED};
    use std::path::Path;

    fn copy(from: &Path, to: &Path) {
        if from.is_file() {
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::copy(from, to).unwrap();
            return;
        }
        for entry in std::fs::read_dir(from).unwrap().flatten() {
            copy(&entry.path(), &to.join(entry.file_name()));
        }
    }

    /// The same sources in another folder give the same fingerprint (an export from a second
    /// checkout of one commit was refused as stale), and a changed source another.
    #[test]
    fn the_fingerprint_depends_on_the_sources_not_their_folder() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().parent().unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        for dir in FINGERPRINTED {
            copy(&root.join(dir), &elsewhere.path().join(dir));
        }
        assert_eq!(fingerprint(root), fingerprint(elsewhere.path()));
        assert_eq!(fingerprint(root), crate::FINGERPRINT);
        std::fs::write(elsewhere.path().join("assets/lap-system.toml"), "changed").unwrap();
        assert_ne!(fingerprint(root), fingerprint(elsewhere.path()));
    }
}
