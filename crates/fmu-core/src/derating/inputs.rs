//! What the controller reads: the measurements of an instant and what the motor did over the
//! step that follows.

use super::estimator::{MeasuredLosses, Readings};
use super::limits::TorqueLimits;

/// What the controller reads at an instant: its inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements {
    pub speed_rpm: f64,
    /// The end-winding sensor \[degC\].
    pub end_winding_c: f64,
    pub inlet_c: f64,
    /// A rotor sensor's reading, used where `estimator.measured_rotor` says the motor has one.
    pub rotor_c: Option<f64>,
}

impl Measurements {
    pub(super) fn readings(&self) -> Readings {
        Readings { end_winding_c: self.end_winding_c, rotor_c: self.rotor_c }
    }
}

/// What the motor did over the step that starts at a measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInputs {
    /// The motor torque (actual, or the one commanded) \[N*m\].
    pub torque_nm: f64,
    /// Measured losses, used where `estimator.measured_losses` says the motor has them.
    pub losses: Option<MeasuredLosses>,
    /// The limits computed from the same measurements at the step's start, where the caller
    /// kept them: recording takes their rotor prediction instead of making it again (None:
    /// it is made again, to the same result).
    pub limits: Option<TorqueLimits>,
}
