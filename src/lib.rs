//! The `derating` package: the FMU importer and co-simulation master, and the lap study
//! run through the FMUs. The command line (src/main.rs) sits on top.

pub mod columns;
pub mod fit;
pub mod fmu_laps;
pub mod importer;
pub mod master;
pub mod optimize;
pub mod run_fmu;
pub mod scratch;
pub mod ssp;
pub mod study;
pub mod text_file;
