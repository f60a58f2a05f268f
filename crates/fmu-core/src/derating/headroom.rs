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
    /// (where the table alone is safe), so neither moves the curve back and forth; only the
    /// phase's first cool-down may restart it (`plp.headroom_restarts_when_cooled`).
    held_w: Option<f64>,
    /// Time since the last prediction \[s\].
    age_s: f64,
    /// Time since the derating phase began \[s\] (0 outside one).
    phase_s: f64,
}

impl HeadroomState {
    pub fn new() -> Self {
        Self { held_w: None, age_s: 0.0, phase_s: 0.0 }
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.held_w.is_none_or(|w| w.is_finite() && w >= 0.0) && self.age_s.is_finite() && self.phase_s.is_finite()) {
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
    /// headroom follows down; a new derating phase starts from its own first prediction, and
    /// so does a moment of its first settling window at which the end windings have `cooled`
    /// (their estimate `release_hysteresis_k` below the activation temperature). A prediction
    /// of None (no headroom to read, `headroom_w`) leaves the held headroom as it is.
    pub fn record(&mut self, plp: &PlpParams, latched: bool, cooled: bool, dt: f64, predict: impl FnOnce() -> Option<f64>) {
        if plp.headroom_horizon_s <= 0.0 {
            return;
        }
        self.age_s += dt;
        if !latched {
            self.held_w = None;
            self.phase_s = 0.0;
            return;
        }
        // A restart later in the phase would move the curve with every lap's cool stretch (a
        // sawtooth: the stress circuit's median calm ratio fell from 22.8x to 10.0x with it).
        let restart = plp.headroom_restarts_when_cooled && cooled && self.phase_s < plp.settle.window_s;
        let phase_starts = self.phase_s == 0.0;
        self.phase_s += dt;
        if phase_starts || self.age_s >= SAMPLE_S * (1.0 - SAMPLE_TOLERANCE) {
            if let Some(predicted) = predict() {
                self.held_w = Some(match self.held_w {
                    Some(held) if !restart => held.min(predicted),
                    _ => predicted,
                });
            }
            self.age_s = 0.0;
        }
    }
}

/// How much more than the table's steady state the end windings endure over the next
/// `plp.headroom_horizon_s` (the model's loss, without mismatch): the constant torque whose
/// prediction from the estimate reaches the settling target at the horizon, as a loss, less
/// the table's. Positive while the stator and the rotor are cooler than at steady state; it
/// vanishes as they warm (over an infinite horizon the prediction is the table's steady state).
/// None where the envelope keeps the prediction below the target: no headroom to read there.
pub fn headroom_w(
    motor: &Motor,
    net: &ThermalNetwork,
    plp: &PlpParams,
    table: &EnduranceTable,
    estimate: &Estimate,
    m: &Measurements,
) -> Option<f64> {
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
    // Where even the envelope stays below the target (high speed, power-limited), the
    // temperature does not bound the torque: the sample says the end windings endure all the
    // motor gives there, nothing about the headroom at speeds where it matters. Its loss less
    // the table's (0 W, or less) would become the held minimum and apply at every speed
    // (session 19: on the stress circuit it took the held headroom from 302 W to 0 W within
    // two seconds at 11 000-12 000 rpm, and PLP slower than basic).
    if torque >= envelope {
        return None;
    }
    Some((motor.end_winding_loss(torque, m.speed_rpm, critical) - table.endurable_loss(m.speed_rpm, m.inlet_c)).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Predictions once a second, latched throughout: the held headroom only falls, except
    /// at a cool moment of the phase's first settling window, which restarts it from its
    /// prediction; a cool moment later, or with the restart off, leaves it.
    #[test]
    fn only_the_phases_first_cool_down_restarts_the_held_headroom() {
        let run = |restarts: bool| {
            let plp = PlpParams { headroom_restarts_when_cooled: restarts, ..PlpParams::default() };
            let mut state = HeadroomState::new();
            let mut at = |predicted_w: f64, cooled: bool| {
                state.record(&plp, true, cooled, SAMPLE_S, || Some(predicted_w));
                state.output()
            };
            let latch = at(100.0, false);
            let warm_rise = at(500.0, false);
            let first_cool_down = at(800.0, true);
            let warming = at(300.0, false);
            for _ in 0..(plp.settle.window_s / SAMPLE_S) as usize {
                at(1000.0, false);
            }
            let later_cool_down = at(900.0, true);
            (latch, warm_rise, first_cool_down, warming, later_cool_down)
        };
        assert_eq!(run(true), (100.0, 100.0, 800.0, 300.0, 300.0));
        assert_eq!(run(false), (100.0, 100.0, 100.0, 100.0, 100.0));
        // A new phase counts its window afresh.
        let plp = PlpParams::default();
        let mut state = HeadroomState::new();
        for _ in 0..(2.0 * plp.settle.window_s) as usize {
            state.record(&plp, true, false, SAMPLE_S, || Some(100.0));
        }
        state.record(&plp, false, false, SAMPLE_S, || Some(100.0));
        state.record(&plp, true, false, SAMPLE_S, || Some(100.0));
        state.record(&plp, true, true, SAMPLE_S, || Some(700.0));
        assert_eq!(state.output(), 700.0);
    }
}
