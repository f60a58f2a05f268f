//! FMI 2.0 Co-Simulation FMUs over the fmu-core models: one cdylib serves MotorThermal,
//! DeratingController and Vehicle (the GUID given to fmi2Instantiate selects the model),
//! and `package` writes the `.fmu` archives.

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
