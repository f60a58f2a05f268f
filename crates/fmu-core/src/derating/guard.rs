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

    /// Solves prediction(T) = limit on \[0, envelope\] (`largest_torque_within`): with the
    /// copper at fixed temperatures every loss is a quadratic in |T| and, the network being
    /// linear, so is the predicted temperature.
    pub fn largest_torque_below(&self, component: Critical, envelope: f64, horizon: f64, limit: f64) -> f64 {
        largest_torque_within(|torque| self.temperature(component, torque, horizon), envelope, limit)
    }
}

/// The largest torque in \[0, envelope\] whose `temperature` stays at most `limit`, for a
/// temperature quadratic in the torque: three evaluations give it. Where the torque does not
/// change the temperature (the rotor at standstill), capping it would only strand the car.
pub fn largest_torque_within(temperature: impl Fn(f64) -> f64, envelope: f64, limit: f64) -> f64 {
    let full = temperature(envelope);
    if full <= limit {
        return envelope;
    }
    let none = temperature(0.0);
    if (full - none).abs() <= 1e-9 * full.abs().max(1.0) {
        return envelope;
    }
    // Already past the limit without torque (or a NaN prediction): no torque.
    if none >= limit || none.is_nan() {
        return 0.0;
    }
    // q(x) = a + b x + c x^2 for x = T / envelope, through q(0), q(1/2), q(1).
    let half = temperature(0.5 * envelope);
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

/// How many bands of the speed range the rotor's held cap has, each its own share: one share
/// for every speed cut the slow corners' exits as deep as the fast straights' and made a
/// mixed circuit rougher than no hold (session 23); an oval's speeds share one band.
pub const ROTOR_CAP_BANDS: usize = 8;

/// The rotor's cap as a share of the envelope, held per band of the speed range
/// (`plp.guard.rotor_rise_per_s`): the guard's rotor prediction at the speed of the moment
/// differs from visit to visit of a speed while the rotor, minutes slow, hardly moves, and a
/// cap that followed it would change with every visit. Held, a band's share goes down with
/// the prediction at once (and applies as the minimum with it, so the limit stays as hard)
/// and up only at its rate, visited or not; it lets go once it has risen to 1, or the
/// rotor's guard stops running, or the controller clears it (the rotor has cooled away
/// from its limit).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct HeldRotorCap {
    shares: [Option<f64>; ROTOR_CAP_BANDS],
}

impl HeldRotorCap {
    /// The held share of the envelope in a band, if one is held.
    pub fn share(&self, band: usize) -> Option<f64> {
        self.shares.get(band).copied().flatten()
    }

    pub fn clear(&mut self) {
        self.shares = Default::default();
    }

    /// Whether a run with this rate could hold this cap (none is held at a rate of 0: the
    /// cap would never move again).
    pub fn validate(&self, rise_per_s: f64) -> Result<(), String> {
        for share in self.shares.iter().flatten() {
            if !(share.is_finite() && (0.0..1.0).contains(share)) {
                return Err(format!("a held rotor cap of {share} is outside [0, 1)"));
            }
            if rise_per_s <= 0.0 {
                return Err("a held rotor cap, but plp.guard.rotor_rise_per_s is 0".into());
            }
        }
        Ok(())
    }

    /// Takes a step's prediction in: the share of the envelope the rotor's guard allows now
    /// in the band of the speed of the moment (None where it does not run).
    pub fn record(&mut self, predicted_share: Option<f64>, band: usize, rise_per_s: f64, dt: f64) {
        let Some(predicted) = predicted_share else {
            return self.clear();
        };
        for (i, slot) in self.shares.iter_mut().enumerate() {
            let risen = slot.map(|held| held + rise_per_s * dt).filter(|&risen| risen < 1.0);
            *slot = match *slot {
                _ if i != band => risen,
                Some(held) if predicted > held => risen.map(|risen| risen.min(predicted)),
                _ => (predicted < 1.0).then_some(predicted),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{HeldRotorCap, ROTOR_CAP_BANDS};

    /// Down at once, up at its rate and never above the prediction, each band its own and
    /// rising visited or not; let go at 1, when the guard stops, or cleared.
    #[test]
    fn the_held_rotor_cap_falls_at_once_and_rises_at_its_rate() {
        // A rate of 1/64 keeps the sums exact.
        const RATE: f64 = 1.0 / 64.0;
        let mut cap = HeldRotorCap::default();
        let mut at = |predicted: Option<f64>, band: usize| {
            cap.record(predicted, band, RATE, 1.0);
            (cap.share(band), cap.share(1 - band))
        };
        assert_eq!(at(Some(1.0), 0), (None, None));
        assert_eq!(at(Some(0.5), 0), (Some(0.5), None));
        assert_eq!(at(Some(0.9), 0), (Some(0.515625), None));
        assert_eq!(at(Some(0.505), 0), (Some(0.505), None));
        assert_eq!(at(Some(0.375), 0), (Some(0.375), None));
        assert_eq!(at(Some(0.7), 1), (Some(0.7), Some(0.390625)), "another band holds its own, the first still rises");
        assert_eq!(at(None, 1), (None, None));
        let mut cap = HeldRotorCap::default();
        cap.record(Some(0.995), 0, RATE, 1.0);
        cap.record(Some(1.0), 0, RATE, 1.0);
        assert_eq!(cap.share(0), None);
        cap.record(Some(0.5), 0, RATE, 1.0);
        cap.clear();
        assert_eq!(cap.share(0), None);
        assert_eq!(cap.share(ROTOR_CAP_BANDS), None, "no band beyond the speed range");
        let held = |share: f64| {
            let mut cap = HeldRotorCap::default();
            cap.shares[3] = Some(share);
            cap
        };
        assert!(held(f64::NAN).validate(0.01).is_err());
        assert!(held(1.0).validate(0.01).is_err());
        assert!(held(0.5).validate(0.01).is_ok());
        assert!(held(0.5).validate(0.0).is_err());
        assert!(HeldRotorCap::default().validate(0.0).is_ok());
    }
}
