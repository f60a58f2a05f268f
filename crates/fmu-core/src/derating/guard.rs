//! The predictive guard: the controller's thermal model, from the estimated temperatures
//! with the estimated heat mismatch, run over a horizon at constant torque; the largest
//! torque whose prediction stays below a limit.

use serde::{Deserialize, Serialize};

use super::Critical;
use crate::motor::{CopperTemps, Motor};
use crate::thermal::{NodeTemps, ThermalNetwork};

/// One prediction problem: where it starts and what is held over the horizon.
pub struct Prediction<'a> {
    pub motor: &'a Motor,
    pub net: &'a ThermalNetwork,
    pub start: NodeTemps,
    pub speed_rpm: f64,
    pub inlet_c: f64,
    /// The copper temperatures the losses are taken at: the worst case over the horizon.
    pub copper: CopperTemps,
    /// Heat the plant's end windings get beyond the model \[W\].
    pub mismatch_w: f64,
}

impl Prediction<'_> {
    fn temperature(&self, component: Critical, torque: f64, horizon: f64) -> f64 {
        let mut losses = self.motor.losses(torque, self.speed_rpm, self.copper);
        losses.end_winding += self.mismatch_w;
        let mut temps = self.start;
        self.net.step(&mut temps, &losses, self.speed_rpm, self.inlet_c, horizon);
        component.temperature(&temps)
    }

    /// Solves prediction(T) = limit on \[0, envelope\]. With the copper at fixed temperatures
    /// every loss is a quadratic in |T| and, the network being linear, so is the predicted
    /// temperature: three predictions give it. Where the torque does not change the
    /// prediction (the rotor at standstill), capping it would only strand the car.
    pub fn largest_torque_below(&self, component: Critical, envelope: f64, horizon: f64, limit: f64) -> f64 {
        let full = self.temperature(component, envelope, horizon);
        if full <= limit {
            return envelope;
        }
        let none = self.temperature(component, 0.0, horizon);
        if (full - none).abs() <= 1e-9 * full.abs().max(1.0) {
            return envelope;
        }
        // Already past the limit without torque (or a NaN prediction): no torque.
        if none >= limit || none.is_nan() {
            return 0.0;
        }
        // q(x) = a + b x + c x^2 for x = T / envelope, through q(0), q(1/2), q(1).
        let half = self.temperature(component, 0.5 * envelope, horizon);
        let a = none;
        let c = 2.0 * (full - 2.0 * half + none);
        let b = full - none - c;
        let room = limit - a;
        // The root of c x^2 + b x - room in (0, 1), written without cancellation.
        let x = 2.0 * room / (b + (b * b + 4.0 * c * room).max(0.0).sqrt());
        if x.is_finite() {
            envelope * x.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The rotor's cap as a share of the envelope, held (`plp.guard.rotor_rise_per_s`): the
/// guard's rotor prediction at the speed of the moment differs from corner to corner while
/// the rotor, minutes slow, hardly moves, and a cap that followed it would change with every
/// visit of a speed. Held, it goes down with the prediction at once (and applies as the
/// minimum with it, so the limit stays as hard) and up only at its rate; it lets go once the
/// held share has risen to 1, or the rotor's guard stops running, or the controller clears
/// it (the rotor has cooled away from its limit).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct HeldRotorCap {
    share: Option<f64>,
}

impl HeldRotorCap {
    /// The held share of the envelope, if one is held.
    pub fn share(&self) -> Option<f64> {
        self.share
    }

    pub fn clear(&mut self) {
        self.share = None;
    }

    /// Whether a run with this rate could hold this cap (none is held at a rate of 0: the
    /// cap would never move again).
    pub fn validate(&self, rise_per_s: f64) -> Result<(), String> {
        match self.share {
            Some(share) if !(share.is_finite() && (0.0..1.0).contains(&share)) => {
                Err(format!("the held rotor cap {share} is outside [0, 1)"))
            }
            Some(_) if rise_per_s <= 0.0 => Err("a held rotor cap, but plp.guard.rotor_rise_per_s is 0".into()),
            _ => Ok(()),
        }
    }

    /// Takes a step's prediction in: the share of the envelope the rotor's guard allows now
    /// (None where it does not run).
    pub fn record(&mut self, predicted_share: Option<f64>, rise_per_s: f64, dt: f64) {
        self.share = match (predicted_share, self.share) {
            (None, _) => None,
            (Some(predicted), None) => (predicted < 1.0).then_some(predicted),
            (Some(predicted), Some(held)) => {
                let risen = held + rise_per_s * dt;
                if predicted <= held {
                    Some(predicted)
                } else if risen >= 1.0 {
                    None
                } else {
                    Some(risen.min(predicted))
                }
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::HeldRotorCap;

    /// Down at once, up at its rate and never above the prediction; let go at 1, when the
    /// guard stops, or cleared.
    #[test]
    fn the_held_rotor_cap_falls_at_once_and_rises_at_its_rate() {
        let mut cap = HeldRotorCap::default();
        let mut at = |predicted: Option<f64>| {
            cap.record(predicted, 0.01, 1.0);
            cap.share()
        };
        assert_eq!(at(Some(1.0)), None);
        assert_eq!(at(Some(0.5)), Some(0.5));
        assert_eq!(at(Some(0.9)), Some(0.51));
        assert_eq!(at(Some(0.505)), Some(0.505));
        assert_eq!(at(Some(0.4)), Some(0.4));
        assert_eq!(at(None), None);
        let mut cap = HeldRotorCap { share: Some(0.995) };
        cap.record(Some(1.0), 0.01, 1.0);
        assert_eq!(cap.share(), None);
        let mut cap = HeldRotorCap { share: Some(0.5) };
        cap.clear();
        assert_eq!(cap.share(), None);
        assert!(HeldRotorCap { share: Some(f64::NAN) }.validate(0.01).is_err());
        assert!(HeldRotorCap { share: Some(1.0) }.validate(0.01).is_err());
        assert!(HeldRotorCap { share: Some(0.5) }.validate(0.01).is_ok());
        assert!(HeldRotorCap { share: Some(0.5) }.validate(0.0).is_err());
        assert!(HeldRotorCap::default().validate(0.0).is_ok());
    }
}
