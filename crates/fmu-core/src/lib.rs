//! The models of "Derating Strategies for Electric Sports Cars": a forward-backward vehicle
//! on a closed circuit, a motor loss model, a 4-node thermal network, the basic and the
//! Power-Loss-Prediction derating strategies, and the metrics that judge them.
//!
//! Pure Rust: no FFI, no I/O. Inputs arrive as values or strings; results leave as values.

pub mod derating;
pub mod metrics;
pub mod motor;
pub mod params;
pub mod profile;
pub mod sensor;
pub mod sim;
pub mod thermal;
pub mod track;
pub mod vehicle;
pub mod windows;

pub use params::Params;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("parameter `{name}` {reason}")]
    InvalidParameter { name: String, reason: String },
    #[error("invalid track: {0}")]
    InvalidTrack(String),
    #[error("no steady state at {torque} N*m and {speed_rpm} rpm: thermal runaway")]
    ThermalRunaway { torque: f64, speed_rpm: f64 },
}
pub mod bench;
