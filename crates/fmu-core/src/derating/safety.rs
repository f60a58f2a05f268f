//! The controller's safety layer over its strategy: the predictive guard run on the plant the
//! estimate believes in (both components), the rotor's cap held near its limit, and the rotor's
//! linear curves (basic's and the last resort's) as loss budgets.

use super::component::Critical;
use super::curves::{self, linear_curve};
use super::estimator::Estimate;
use super::guard::{Prediction, ROTOR_CAP_BANDS};
use super::inputs::Measurements;
use super::limits::TorqueLimits;
use super::DeratingController;
use crate::motor::CopperTemps;
use crate::params::BasicParams;
use crate::thermal::ThermalNetwork;

/// Below this share of the maximum speed the rotor's limits leave the torque free: a car
/// passes it within a second, in which no torque moves the rotor (minutes of time
/// constant) by a measurable amount, and a cap there would keep a hot car from pulling away.
const ROTOR_FREE_SPEED_SHARE: f64 = 0.05;

impl DeratingController {
    /// The band of the speed range whose held rotor cap applies at this speed.
    pub(super) fn rotor_cap_band(&self, speed_rpm: f64) -> usize {
        let share = speed_rpm.abs() / self.motor.p.max_speed_rpm;
        // The cast saturates: a NaN speed gives band 0, never an index out of range.
        ((share * ROTOR_CAP_BANDS as f64) as usize).min(ROTOR_CAP_BANDS - 1)
    }

    /// Whether the rotor's limits leave the torque free at this speed.
    pub(super) fn rotor_free(&self, speed_rpm: f64) -> bool {
        speed_rpm.abs() < ROTOR_FREE_SPEED_SHARE * self.motor.p.max_speed_rpm
    }

    /// The torque a linear curve (basic's or the last resort's, moved to end at `end_c`
    /// less the room kept for the rotor's estimate being off) allows for the rotor, as a
    /// loss budget (`curves::rotor_torque`).
    pub(super) fn rotor_curve_torque(&self, curve: &BasicParams, end_c: f64, estimate: &Estimate, speed_rpm: f64, envelope: f64) -> f64 {
        if self.rotor_free(speed_rpm) {
            return envelope;
        }
        let end_c = end_c - self.estimate_reserve_k(Critical::Rotor, estimate);
        let factor = linear_curve(&curves::shifted(curve, end_c), estimate.temps.rotor_c);
        curves::rotor_torque(&self.motor, &self.net, factor, &estimate.temps, speed_rpm, envelope)
    }

    /// The largest torque, held constant over each component's horizon, whose predicted
    /// temperature stays `margin_k` below the critical one, from the estimate; the rotor's
    /// held cap too, where one is held. Also the rotor's prediction as a share of the
    /// envelope, where its guard ran.
    pub(super) fn guard_torque(&self, estimate: &Estimate, m: &Measurements, envelope: f64) -> (f64, Option<f64>) {
        // The believed plant is made once, and only if a guard runs.
        let mut plant = None;
        let mut predict = |component| {
            self.guard_runs(component, estimate, m.speed_rpm).then(|| {
                let plant = plant.get_or_insert_with(|| estimate.believed_plant(&self.net));
                self.component_guard_torque(component, estimate, plant, m, envelope)
            })
        };
        let end_winding = predict(Critical::EndWinding);
        let rotor = predict(Critical::Rotor);
        let predicted = end_winding.into_iter().chain(rotor).fold(envelope, f64::min);
        let torque = match self.state.rotor_cap.share(self.rotor_cap_band(m.speed_rpm)) {
            Some(share) if !self.rotor_free(m.speed_rpm) => predicted.min(share * envelope),
            _ => predicted,
        };
        (torque, rotor.map(|torque| torque / envelope))
    }

    /// Whether a component's guard runs: predictions cost a step each (the rotor's a scaled
    /// and squared one), so only within `band_k` of the critical temperature, and the
    /// rotor's not at speeds where its limits leave the torque free.
    fn guard_runs(&self, component: Critical, estimate: &Estimate, speed_rpm: f64) -> bool {
        self.within_guard_band(component, estimate) && !(component == Critical::Rotor && self.rotor_free(speed_rpm))
    }

    /// Whether a component's estimate is within `plp.guard.band_k` of its critical
    /// temperature: where its guard runs, and the rotor's part records.
    pub(super) fn within_guard_band(&self, component: Critical, estimate: &Estimate) -> bool {
        component.temperature(&estimate.temps) >= component.critical_c(&self.plp) - self.plp.guard.band_k
    }

    /// The temperature a component's guard keeps its prediction below: the critical one less
    /// the margin and room for the estimate being off (its standard deviations). The end
    /// windings' room comes on top of the margin; the rotor's is the larger of the two, the
    /// margin having been the rotor's only room for its estimate before it had one (on top,
    /// the guard cut below the rotor's part: the full-load oval's stint at a 150 degC limit
    /// went from 4.3x to 2.0x calmer than basic; docs/controller.md).
    pub(super) fn guard_limit_c(&self, component: Critical, estimate: &Estimate) -> f64 {
        let (margin, reserve) = (self.plp.guard.margin_k, self.estimate_reserve_k(component, estimate));
        let room = match component {
            Critical::EndWinding => margin + reserve,
            Critical::Rotor => margin.max(reserve),
        };
        component.critical_c(&self.plp) - room
    }

    /// One component's guard: the largest constant torque over its horizon whose prediction
    /// on the believed `plant` stays `margin_k` below its critical temperature.
    fn component_guard_torque(
        &self,
        component: Critical,
        estimate: &Estimate,
        plant: &ThermalNetwork,
        m: &Measurements,
        envelope: f64,
    ) -> f64 {
        let temps = estimate.temps;
        let guard = &self.plp.guard;
        let prediction = Prediction {
            motor: &self.motor,
            net: plant,
            start: temps,
            speed_rpm: m.speed_rpm,
            inlet_c: m.inlet_c,
            // The copper at the limit temperature over the horizon: the worst case.
            copper: CopperTemps {
                end_winding_c: self.plp.critical_c.max(temps.end_winding_c),
                stator_c: temps.stator_c.max(temps.end_winding_c),
            },
            mismatch_w: estimate.mismatch_w,
        };
        let horizon = match component {
            Critical::EndWinding => guard.horizon_s,
            Critical::Rotor => guard.rotor_horizon_s,
        };
        let limit = self.guard_limit_c(component, estimate);
        prediction.largest_torque_below(component, envelope, horizon, limit)
    }

    /// The rotor's held cap takes the step in (`plp.guard.rotor_rise_per_s`; nothing at a
    /// rate of 0): cleared once the rotor has cooled `plp.guard.rotor_hold_band_k` below its
    /// critical temperature less the guard's margin, kept as it is where the rotor's limits
    /// leave the torque free, else following the guard's rotor prediction. (Cleared below the
    /// guard's limit with the estimate's reserve instead, it was held longer and the
    /// full-load oval's stint at a 150 degC limit was 4.1x calmer than basic, not 4.7x.)
    pub(super) fn record_rotor_cap(&mut self, estimate: &Estimate, m: &Measurements, kept: Option<&TorqueLimits>, dt: f64) {
        let guard = &self.plp.guard;
        let rise_per_s = guard.rotor_rise_per_s;
        if !(guard.enabled && rise_per_s > 0.0) || self.rotor_free(m.speed_rpm) {
            return;
        }
        if estimate.temps.rotor_c < self.plp.rotor.critical_c - guard.margin_k - guard.rotor_hold_band_k {
            self.state.rotor_cap.clear();
            return;
        }
        let predicted = match kept {
            Some(limits) => limits.rotor_guard_share,
            // The limits of these measurements again, as a caller without them would get.
            None => self.limits_from(m, estimate).rotor_guard_share,
        };
        self.state.rotor_cap.record(predicted, self.rotor_cap_band(m.speed_rpm), rise_per_s, dt);
    }
}
