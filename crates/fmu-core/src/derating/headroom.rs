//! PLP's transient headroom over its table (docs/controller.md, "Why the table gets a
//! transient headroom"): the table is a steady state, and while the stator and the rotor are
//! still cooler than at steady state the end windings endure more for a while.

use serde::{Deserialize, Serialize};

use super::guard::Prediction;
use super::table::EnduranceTable;
use super::{Critical, Estimate, Measurements};
use crate::motor::{CopperTemps, Motor};
use crate::params::PlpParams;
use crate::thermal::ThermalNetwork;

/// How often the headroom is predicted \[s\]: a prediction over the horizon costs about as
/// much as the rest of a step, and the headroom changes over minutes.
const SAMPLE_S: f64 = 1.0;

/// Relative tolerance of the sampling time: an importer that computes its communication step
/// as a difference of times passes 0.1 s as 0.100000000000009 s or 0.099999999999994 s (fmpy
/// does), and ten of those must still make a second on the same step as ten exact ones.
const SAMPLE_TOLERANCE: f64 = 1e-9;

/// The headroom's evolving part (what an FMU state captures).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HeadroomState {
    /// The headroom PLP derates by while latched (None before a derating phase): the first
    /// prediction of the phase, then the lowest since \[W\]. Within a phase it only falls: the
    /// headroom shrinks as the motor warms, a rise is a noisy estimate or a cooler stretch
    /// (where the table alone is safe), so neither moves the curve back and forth.
    held_w: Option<f64>,
    /// Time since the last prediction \[s\].
    age_s: f64,
}

impl HeadroomState {
    pub fn new() -> Self {
        Self { held_w: None, age_s: 0.0 }
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.held_w.is_none_or(|w| w.is_finite() && w >= 0.0) && self.age_s.is_finite()) {
            return Err("the transient headroom is not a finite loss".into());
        }
        Ok(())
    }

    /// The headroom PLP derates by \[W\] (0 outside a derating phase and with
    /// `plp.headroom_horizon_s = 0`).
    pub fn output(&self) -> f64 {
        self.held_w.unwrap_or(0.0)
    }

    /// Takes a step in: while latched, a prediction (`predict`) once a second, which the held
    /// headroom follows down; a new derating phase starts from its own first prediction.
    pub fn record(&mut self, plp: &PlpParams, latched: bool, dt: f64, predict: impl FnOnce() -> f64) {
        if plp.headroom_horizon_s <= 0.0 {
            return;
        }
        self.age_s += dt;
        if !latched {
            self.held_w = None;
        } else if self.held_w.is_none() || self.age_s >= SAMPLE_S * (1.0 - SAMPLE_TOLERANCE) {
            let predicted = predict();
            self.held_w = Some(self.held_w.map_or(predicted, |held| held.min(predicted)));
            self.age_s = 0.0;
        }
    }
}

/// How much more than the table's steady state the end windings endure over the next
/// `plp.headroom_horizon_s` (the model's loss, without mismatch): the constant torque whose
/// prediction from the estimate reaches the settling target at the horizon, as a loss, less
/// the table's. Positive while the stator and the rotor are cooler than at steady state; it
/// vanishes as they warm (over an infinite horizon the prediction is the table's steady state).
pub fn headroom_w(
    motor: &Motor,
    net: &ThermalNetwork,
    plp: &PlpParams,
    table: &EnduranceTable,
    estimate: &Estimate,
    m: &Measurements,
) -> f64 {
    let envelope = motor.max_torque(m.speed_rpm);
    let critical = plp.critical_c;
    let prediction = Prediction {
        motor,
        net,
        start: estimate.temps,
        speed_rpm: m.speed_rpm,
        inlet_c: m.inlet_c,
        // As the table: the copper at its critical temperature.
        copper: CopperTemps { end_winding_c: critical, stator_c: critical },
        mismatch_w: 0.0,
    };
    let torque = prediction.largest_torque_below(Critical::EndWinding, envelope, plp.headroom_horizon_s, plp.settling_target_c());
    (motor.end_winding_loss(torque, m.speed_rpm, critical) - table.endurable_loss(m.speed_rpm, m.inlet_c)).max(0.0)
}
