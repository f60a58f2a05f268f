//! The rotor's part of PLP (`plp.rotor.derates_by_load`): floating windows and a latch as the
//! end windings' (`component`; no settling), over the rotor's heating: the steady rise over the
//! coolant inlet that a step's losses would give the rotor at the step's speed, on the
//! controller's model. The rotor is heated by the copper loss through the stator and by its
//! own speed-driven iron and magnet loss; the heating measures both in the one unit the
//! rotor's limit is in, so what it endures at steady state is its critical temperature less
//! the inlet's, at every speed (no table to make), and the windows' load ratio turns that into
//! the amplitude a burst may have, as the end windings' table does (paper 3.3.2).

use super::component::{ComponentState, ComponentStep};
use super::estimator::Estimate;
use super::guard::largest_torque_within;
use super::inputs::Measurements;
use super::{Critical, DeratingController};
use crate::motor::{CopperTemps, NodeLosses};
use crate::params::PlpParams;

impl DeratingController {
    /// The rotor's steady rise over the inlet these losses give it at this speed \[K\].
    fn rotor_heating_k(&self, losses: &NodeLosses, speed_rpm: f64) -> f64 {
        self.net.steady_state_fixed(losses, speed_rpm, 0.0).rotor_c
    }

    /// PLP's limits for the rotor, once latched for it: the torque whose heating is the
    /// endurable rise (critical, less the room kept for the estimate being off, less inlet)
    /// over the load ratio, with the copper at the end windings' critical temperature (the
    /// worst case). The guard, its held cap and the last resort keep the limit hard; this
    /// part makes the cut at the latch the lasting one.
    pub(super) fn rotor_load_limits(&self, estimate: &Estimate, m: &Measurements, envelope: f64) -> Option<(f64, f64)> {
        let state = self.state.rotor.as_ref().filter(|state| state.latched && !self.rotor_free(m.speed_rpm))?;
        let critical_c = self.plp.rotor.critical_c - self.estimate_reserve_k(Critical::Rotor, estimate);
        let endurable_k = (critical_c - m.inlet_c).max(0.0);
        let amplitude_k = endurable_k / state.load_ratio();
        let copper = CopperTemps::uniform(self.plp.critical_c);
        let heating = |torque: f64| self.rotor_heating_k(&self.motor.losses(torque, m.speed_rpm, copper), m.speed_rpm);
        let torque_for = |limit_k: f64| largest_torque_within(heating, envelope, limit_k);
        Some((torque_for(amplitude_k), torque_for(self.plp.negative_power_factor * amplitude_k)))
    }

    /// The rotor's windows and latch take the step in, within `plp.guard.band_k` of its
    /// critical temperature or latched: farther away a latch is minutes off and the windows
    /// would cost a step each for nothing (a third of a five-lap run where the rotor never
    /// comes near). Leaving that band unlatched starts the next approach afresh.
    pub(super) fn record_rotor(&mut self, estimate: &Estimate, losses: &NodeLosses, m: &Measurements, dt: f64) {
        let Some(rotor) = &self.state.rotor else { return };
        if !(self.within_guard_band(Critical::Rotor, estimate) || rotor.latched) {
            if !rotor.is_fresh() {
                self.state.rotor = new_state(&self.plp, self.net.p.stator_time_constant_s());
            }
            return;
        }
        let step = ComponentStep {
            temperature_c: estimate.temps.rotor_c,
            // The windows hold the heating \[K\], the rotor's measure of load.
            loss_w: self.rotor_heating_k(losses, m.speed_rpm),
            activation_c: self.plp.rotor.activation_c,
            critical_c: self.plp.rotor.critical_c,
            uncertainty_k: 0.0,
            hold_start_share: 0.0,
            // The rotor's latch comes with minutes of warming still stored in the stator:
            // settling, which lowers the table while the temperature is above its target,
            // cut it to its floor on that momentum and raised it again only over laps (on
            // the full-load oval at a 140 degC limit, 1.8-3.1 s a lap slower than without).
            settles: false,
            pending_rise_k: 0.0,
        };
        if let Some(rotor) = &mut self.state.rotor {
            rotor.record(&step, &self.plp, dt);
        }
    }
}

/// The rotor's state, where its part runs.
pub(super) fn new_state(plp: &PlpParams, stator_time_constant_s: f64) -> Option<ComponentState> {
    plp.rotor.derates_by_load.then(|| ComponentState::new(plp, stator_time_constant_s))
}

#[cfg(test)]
mod tests {
    use super::super::{DeratingController, Estimate, Measurements, Strategy};
    use super::new_state;
    use crate::motor::{CopperTemps, Motor};
    use crate::thermal::{NodeTemps, ThermalNetwork};
    use crate::Params;

    /// Latched, with the windows' load ratio of 1 (a fresh latch), the rotor's part allows the
    /// torque whose steady heating, copper at the end windings' critical temperature, is the
    /// rotor's critical temperature, less the estimate's reserve, less the inlet's: at steady
    /// state it would reach that and no further. Not before the latch, not at pulling-away
    /// speeds, not when off.
    /// It records within the guard's band of its limit or latched, and starts afresh once it
    /// leaves the band unlatched.
    #[test]
    fn latched_the_rotor_is_allowed_the_torque_whose_steady_state_is_its_limit_and_it_records_near_it() {
        let mut params = Params::default();
        params.plp.rotor.critical_c = 140.0;
        params.plp.rotor.activation_c = 136.0;
        let mut c = DeratingController::new(Strategy::Plp, &params);
        let at = |speed_rpm: f64| Measurements { speed_rpm, end_winding_c: 120.0, inlet_c: 90.0, rotor_c: None };
        let envelope = |c: &DeratingController, speed_rpm: f64| c.motor.max_torque(speed_rpm);
        let uncertain = |rotor_c: f64, rotor_sigma_k: f64| {
            Estimate::exact(NodeTemps { rotor_c, ..NodeTemps::uniform(100.0) }).with_sigmas(0.0, rotor_sigma_k)
        };
        let estimate = |rotor_c: f64| uncertain(rotor_c, 0.0);
        let limits = |c: &DeratingController, estimate: &Estimate, speed_rpm: f64| {
            c.rotor_load_limits(estimate, &at(speed_rpm), envelope(c, speed_rpm))
        };
        assert_eq!(limits(&c, &estimate(137.0), 9000.0), None, "not latched");
        c.state.rotor.as_mut().unwrap().latched = true;
        let (motor, net) = (Motor::new(params.motor.clone()), ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm));
        // Two standard deviations in reserve (the default): 0.5 K of sigma, a degree lower.
        for (sigma_k, reached_c) in [(0.0, 140.0), (0.5, 139.0)] {
            for speed_rpm in [3000.0, 9000.0, 13500.0] {
                let (positive, negative) = limits(&c, &uncertain(137.0, sigma_k), speed_rpm).unwrap();
                assert!(positive < envelope(&c, speed_rpm) && negative < positive, "n={speed_rpm}: {positive} {negative}");
                let losses = motor.losses(positive, speed_rpm, CopperTemps::uniform(180.0));
                let rotor_c = net.steady_state_fixed(&losses, speed_rpm, 90.0).rotor_c;
                assert!((rotor_c - reached_c).abs() < 1e-6, "n={speed_rpm}, sigma {sigma_k} K: {rotor_c}");
            }
        }
        assert_eq!(limits(&c, &estimate(137.0), 100.0), None, "the car pulls away");
        // Recording within the guard's band, or latched; out of the band unlatched, afresh.
        let losses = motor.losses(100.0, 9000.0, CopperTemps::uniform(100.0));
        c.state.rotor = new_state(&params.plp, 132.0);
        c.record_rotor(&estimate(120.0), &losses, &at(9000.0), 0.01);
        assert!(c.state.rotor.as_ref().unwrap().is_fresh(), "15 K or more below its limit: nothing recorded");
        c.record_rotor(&estimate(130.0), &losses, &at(9000.0), 0.01);
        assert!(!c.state.rotor.as_ref().unwrap().is_fresh());
        c.record_rotor(&estimate(120.0), &losses, &at(9000.0), 0.01);
        assert!(c.state.rotor.as_ref().unwrap().is_fresh(), "left the band unlatched: afresh");
        c.record_rotor(&estimate(137.0), &losses, &at(9000.0), 0.01);
        c.record_rotor(&estimate(120.0), &losses, &at(9000.0), 0.01);
        let rotor = c.state.rotor.as_ref().unwrap();
        assert!(rotor.latched && !rotor.is_fresh(), "latched, it records out of the band too");
        params.plp.rotor.derates_by_load = false;
        assert!(DeratingController::new(Strategy::Plp, &params).state.rotor.is_none());
    }
}
