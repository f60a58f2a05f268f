//! Linear temperature curves: the basic strategy (paper 3.1) and the closed-loop last
//! resort, for the end windings as a torque factor and for the rotor as a loss budget.

use crate::motor::Motor;
use crate::params::BasicParams;
use crate::thermal::{NodeTemps, ThermalNetwork};

/// Normalised torque of a linear temperature curve: 1 below `start_c`, 0 from `end_c`.
pub fn linear_curve(curve: &BasicParams, temperature_c: f64) -> f64 {
    ((curve.end_c - temperature_c) / (curve.end_c - curve.start_c)).clamp(0.0, 1.0)
}

/// The same curve moved to end at `end_c` (the rotor's: one width for both components).
pub fn shifted(curve: &BasicParams, end_c: f64) -> BasicParams {
    BasicParams { start_c: end_c - (curve.end_c - curve.start_c), end_c }
}

/// The torque magnitude a rotor curve's factor allows: a loss budget between the heat the
/// rotor sheds now (factor 0: the rotor warms no further) and its loss at the full envelope
/// (factor 1). Where the torque hardly heats the rotor (low speed, standstill) the budget
/// allows the whole envelope, so a hot rotor never keeps a car from pulling away.
pub fn rotor_torque(motor: &Motor, net: &ThermalNetwork, factor: f64, temps: &NodeTemps, speed_rpm: f64, envelope: f64) -> f64 {
    if factor >= 1.0 {
        return envelope;
    }
    let shed = ((temps.rotor_c - temps.stator_c) / net.r34(speed_rpm)).max(0.0);
    let full = motor.rotor_loss(envelope, speed_rpm);
    let budget = (1.0 - factor) * shed + factor * full;
    motor.torque_for_rotor_loss(budget, speed_rpm).min(envelope)
}
