//! The predictive guard: the controller's thermal model, from the estimated temperatures
//! with the estimated heat mismatch, run over a horizon at constant torque; the largest
//! torque whose prediction stays below a limit.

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
