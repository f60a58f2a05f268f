//! Compiles the importer's variadic FMI logger (src/fmi2_logger.c): C-variadic functions
//! cannot be defined in stable Rust.
fn main() {
    println!("cargo:rerun-if-changed=src/fmi2_logger.c");
    cc::Build::new().file("src/fmi2_logger.c").warnings(true).compile("fmi2_logger");
}
