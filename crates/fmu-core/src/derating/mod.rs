//! Derating strategies: the basic linear curve (paper 3.1) and Power-Loss-Prediction
//! (paper 3.3), run on the signals an ECU has: motor speed and torque, the coolant inlet
//! temperature and a lagging, noisy end-winding sensor.
//!
//! The parts, each in its module: `inputs` (what the controller reads), `estimator` (the
//! controller's thermal model corrected by the sensor: temperatures of every node and the
//! one estimate of the plant-model mismatch, heat and capacity), `table` (the endurable
//! losses), `mismatch` (that mismatch as the table is corrected by: averaged and held),
//! `component` (a critical component: floating windows, latch and settling),
//! `headroom` (the table's transient headroom), `guard` (the predictive cap and the rotor's
//! held cap), `curves` (the basic strategy and the last resort), `safety` (the guard and the
//! rotor's curves as this controller applies them), `limits` (the caps and who set them).
//! This module combines them.

mod component;
mod curves;
mod estimator;
mod guard;
mod headroom;
mod inputs;
mod limits;
mod mismatch;
mod rotor_load;
mod safety;
mod table;

use std::sync::Arc;

use serde::{Deserialize, Serialize};

pub use component::Critical;
pub use curves::linear_curve;
pub use estimator::{Estimate, MeasuredLosses, Readings};
pub use inputs::{Measurements, StepInputs};
pub use limits::{Limiter, TorqueLimits};
pub use table::{EnduranceTable, PlpTables};

use crate::motor::{Motor, NodeLosses};
use crate::params::{BasicParams, Params, PlpParams, SettleParams};
use crate::thermal::ThermalNetwork;
use crate::windows::DriftRate;
use component::{ComponentState, ComponentStep};
use estimator::{Estimator, EstimatorState};
use guard::HeldRotorCap;
use headroom::HeadroomState;
use limits::cap;
use mismatch::TableMismatch;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// No derating: the full envelope T_max(n) always.
    None,
    Basic,
    Plp,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::None => "none",
            Strategy::Basic => "basic",
            Strategy::Plp => "plp",
        }
    }
}

/// The controller's state that evolves in time (what an FMU state must capture).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControllerState {
    end_winding: ComponentState,
    estimator: EstimatorState,
    /// The heat mismatch the table, a steady-state quantity, is corrected by (the guard
    /// takes the estimate of the instant).
    table_mismatch: TableMismatch,
    /// The end windings' transient headroom over the table (`plp.headroom_horizon_s`).
    headroom: HeadroomState,
    /// The rotor's cap, held near its limit (`plp.guard.rotor_rise_per_s`).
    rotor_cap: HeldRotorCap,
    /// The rotor's windows and latch, where its part runs (`plp.rotor.derates_by_load`).
    #[serde(default)]
    rotor: Option<ComponentState>,
    /// The stator estimate's drift: what its warming still brings the end windings' peaks
    /// (`plp.settle.drift_horizon_s`).
    #[serde(default = "stator_drift_of_default_window")]
    stator_drift: DriftRate,
    /// Time at which derating first became active \[s\], if it has.
    pub active_since_s: Option<f64>,
    time_s: f64,
}

/// A state written before the stator's drift was kept: the default settling window's.
fn stator_drift_of_default_window() -> DriftRate {
    DriftRate::new(SettleParams::default().window_s)
}

impl ControllerState {
    /// Whether a run of a controller with these settings could have reached this state: the
    /// check a deserialized state needs (its shape is all serde checks).
    pub fn validate(&self, plp: &PlpParams) -> Result<(), String> {
        self.end_winding.validate(plp)?;
        self.estimator.validate()?;
        self.table_mismatch.validate()?;
        self.headroom.validate()?;
        self.rotor_cap.validate(plp.guard.rotor_rise_per_s)?;
        if let Some(rotor) = &self.rotor {
            rotor.validate(plp)?;
        }
        if !self.stator_drift.is_reachable() {
            return Err("the stator's drift is not one a run could reach".into());
        }
        if !self.time_s.is_finite() {
            return Err("the state's time is not finite".into());
        }
        Ok(())
    }
}

/// Basic's rotor curve ends this far below the rotor's critical temperature: at speed the
/// rotor keeps warming from its no-load loss after the torque is gone (up to 1.45 K above
/// the curve's end when this was written, a 110 degC limit at 90 degC coolant), and basic
/// has no prediction to see it coming (PLP's guard has) \[K\].
const BASIC_ROTOR_MARGIN_K: f64 = 2.0;

/// How many standard deviations of the end windings' estimate the guard keeps in reserve, and
/// settling below its target.
const END_WINDING_ESTIMATE_SIGMAS: f64 = 2.0;

/// How many standard deviations of sensor noise the end-winding last resort allows for when
/// it reads the sensor beside the estimate.
const LAST_RESORT_NOISE_SIGMAS: f64 = 3.0;

#[derive(Debug, Clone)]
pub struct DeratingController {
    strategy: Strategy,
    motor: Motor,
    net: ThermalNetwork,
    basic: BasicParams,
    plp: PlpParams,
    sensor_noise_k: f64,
    tables: Option<Arc<PlpTables>>,
    estimator: Estimator,
    pub state: ControllerState,
}

impl DeratingController {
    /// Builds the controller; the PLP tables are generated here from the thermal parameters.
    pub fn new(strategy: Strategy, params: &Params) -> Self {
        Self::with_tables(strategy, params, None)
    }

    /// As `new`, reusing tables made for the same motor and thermal parameters (a PLP
    /// controller without them generates its own).
    pub fn with_tables(strategy: Strategy, params: &Params, tables: Option<Arc<PlpTables>>) -> Self {
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
        let estimator = Estimator::new(&motor, &net, &params.estimator, &params.sensor, params.sim.initial_temp_c);
        let state = ControllerState {
            end_winding: ComponentState::new(&params.plp, params.thermal.stator_time_constant_s()),
            estimator: estimator.initial_state(),
            table_mismatch: TableMismatch::new(&params.plp),
            headroom: HeadroomState::new(),
            rotor_cap: HeldRotorCap::default(),
            rotor: rotor_load::new_state(&params.plp, params.thermal.stator_time_constant_s()),
            stator_drift: DriftRate::new(params.plp.settle.window_s),
            active_since_s: None,
            time_s: 0.0,
        };
        let tables = match tables {
            None if strategy == Strategy::Plp => Some(Arc::new(PlpTables::generate(params))),
            given => given,
        };
        Self {
            strategy,
            motor,
            net,
            basic: params.basic.clone(),
            plp: params.plp.clone(),
            sensor_noise_k: params.sensor.noise_k,
            tables,
            estimator,
            state,
        }
    }

    /// Takes a deserialized state in, if a run of this controller could have reached it.
    pub fn set_state(&mut self, state: ControllerState) -> Result<(), String> {
        state.validate(&self.plp)?;
        self.state = state;
        Ok(())
    }

    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    pub fn tables(&self) -> Option<&Arc<PlpTables>> {
        self.tables.as_ref()
    }

    /// Load ratio tau PLP derates by: its floating windows', held while it derates
    /// (`component::ComponentState`; 1 for strategies without windows).
    pub fn load_ratio(&self) -> f64 {
        if self.strategy == Strategy::Plp {
            self.state.end_winding.load_ratio()
        } else {
            1.0
        }
    }

    /// The settling loop's factor on the end windings' table (1 = as generated).
    pub fn settle_factor(&self) -> f64 {
        self.state.end_winding.settle_factor
    }

    /// The room kept for a component's estimate being off \[K\]: the end windings' alike for
    /// the guard and settling, so settling's target stays where it was below the guard's
    /// limit (nothing with a perfect sensor); the rotor's, never measured, for each of its
    /// limits (`plp.rotor.estimate_sigmas`).
    fn estimate_reserve_k(&self, component: Critical, estimate: &Estimate) -> f64 {
        match component {
            Critical::EndWinding => END_WINDING_ESTIMATE_SIGMAS * estimate.end_winding_sigma_k,
            Critical::Rotor => self.plp.rotor.estimate_sigmas * estimate.rotor_sigma_k,
        }
    }

    /// The estimate at this instant from these measurements.
    pub fn estimate(&self, m: &Measurements) -> Estimate {
        self.estimator.estimate(&self.state.estimator, &m.readings())
    }

    /// The limits at this instant, from the measurements now and the torque recorded up to
    /// the previous step (so the torque input is no direct feedthrough).
    pub fn limits(&self, m: &Measurements) -> TorqueLimits {
        self.limits_from(m, &self.estimate(m))
    }

    /// As `limits`, from the estimate of these measurements made beforehand (a caller that
    /// also shows the estimate corrects it once, not twice).
    pub fn limits_from(&self, m: &Measurements, estimate: &Estimate) -> TorqueLimits {
        let envelope = self.motor.max_torque(m.speed_rpm);
        let mut limits = TorqueLimits {
            positive: envelope,
            negative: -envelope,
            envelope,
            derating_active: false,
            load_ratio: 1.0,
            limiter: Limiter::Envelope,
            rotor_guard_share: None,
        };
        if self.strategy == Strategy::None {
            return limits;
        }
        let temps = estimate.temps;
        match self.strategy {
            Strategy::None => {}
            Strategy::Basic => {
                let (factor, torque) = self.basic_limits(estimate, m.speed_rpm);
                limits.derating_active = factor < 1.0;
                cap(&mut limits, torque, torque, Limiter::Strategy);
            }
            Strategy::Plp => {
                limits.load_ratio = self.load_ratio();
                if let Some((positive, negative)) = self.table_limits(estimate, m, envelope) {
                    limits.derating_active = true;
                    cap(&mut limits, positive, negative, Limiter::Strategy);
                }
                if let Some((positive, negative)) = self.rotor_load_limits(estimate, m, envelope) {
                    limits.derating_active = true;
                    cap(&mut limits, positive, negative, Limiter::Strategy);
                }
                if self.plp.guard.enabled {
                    let (guard, rotor_share) = self.guard_torque(estimate, m, envelope);
                    cap(&mut limits, guard, guard, Limiter::Guard);
                    limits.rotor_guard_share = rotor_share;
                }
                // The end windings' last resort reads the sensor beside the estimate, so a
                // model that is wrong cannot hide a hot winding (noise allowed for).
                let sensor_floor = m.end_winding_c - LAST_RESORT_NOISE_SIGMAS * self.sensor_noise_k;
                let last_resort = linear_curve(&self.plp.last_resort.curve(), temps.end_winding_c.max(sensor_floor)) * envelope;
                cap(&mut limits, last_resort, last_resort, Limiter::LastResort);
                let rotor =
                    self.rotor_curve_torque(&self.plp.last_resort.curve(), self.plp.rotor.critical_c, estimate, m.speed_rpm, envelope);
                cap(&mut limits, rotor, rotor, Limiter::LastResort);
                limits.derating_active |= temps.rotor_c >= self.plp.rotor.activation_c || limits.positive < envelope;
            }
        }
        limits
    }

    /// The basic strategy's limit on both components: (the lower normalised torque, that
    /// torque \[N*m\]).
    fn basic_limits(&self, estimate: &Estimate, speed_rpm: f64) -> (f64, f64) {
        let envelope = self.motor.max_torque(speed_rpm);
        let end_winding = linear_curve(&self.basic, estimate.temps.end_winding_c) * envelope;
        let rotor_end_c = self.plp.rotor.critical_c - BASIC_ROTOR_MARGIN_K;
        let torque = end_winding.min(self.rotor_curve_torque(&self.basic, rotor_end_c, estimate, speed_rpm, envelope));
        (torque / envelope, torque)
    }

    /// PLP's limits from the end windings' table, once it derates for them (paper Fig. 8):
    /// the endurable mean loss (less the heat the plant gets beyond the model) over the load
    /// ratio is the endurable amplitude, turned into a torque at the worst-case (critical)
    /// copper temperature. The rotor has no table: its own loss is a poor measure of what
    /// heats it (the copper loss, through the stator), and a table of it allowed next to no
    /// torque at speed; the guard's prediction of the whole network and its last resort hold
    /// the rotor instead (docs/controller.md).
    fn table_limits(&self, estimate: &Estimate, m: &Measurements, envelope: f64) -> Option<(f64, f64)> {
        let state = &self.state.end_winding;
        if !(state.latched || estimate.temps.end_winding_c >= self.plp.activation_c) {
            return None;
        }
        let table = &self.tables.as_ref().expect("PLP controllers carry their tables").end_winding;
        let steady = table.endurable_loss(m.speed_rpm, m.inlet_c);
        // An unreachable point (infinite) stays so: the headroom is a finite loss.
        let table_loss = (steady + self.state.headroom.output()) * state.settle_factor;
        let mismatch = self.state.table_mismatch.output(estimate.mismatch_w);
        // A cooler plant than the model may endure a little more, never much: the table's
        // steady state is the model's.
        let endurable = (table_loss - mismatch.max(-0.1 * (steady * state.settle_factor))).max(0.0);
        let amplitude = endurable / state.load_ratio();
        let torque_for = |loss: f64| self.motor.torque_for_end_winding_loss(loss, m.speed_rpm, self.plp.critical_c).min(envelope);
        Some((torque_for(amplitude), torque_for(self.plp.negative_power_factor * amplitude)))
    }

    /// Takes one step's measurements and torque in after the step was computed: the
    /// estimator corrects and predicts, the losses go into the floating windows, latches and
    /// settling adapt.
    pub fn record(&mut self, m: &Measurements, step: &StepInputs, dt: f64) {
        if self.strategy != Strategy::None {
            let (estimate, losses) =
                self.estimator.update(&mut self.state.estimator, &m.readings(), step.torque_nm, step.losses, m.speed_rpm, m.inlet_c, dt);
            self.state.table_mismatch.push(estimate.mismatch_w, dt);
            let active_now = match self.strategy {
                Strategy::Basic => self.basic_limits(&estimate, m.speed_rpm).0 < 1.0,
                _ => self.record_components(&estimate, &losses, m, step.limits.as_ref(), dt),
            };
            if active_now && self.state.active_since_s.is_none() {
                self.state.active_since_s = Some(self.state.time_s);
            }
        }
        self.state.time_s += dt;
    }

    /// Takes the stator's estimate in; returns what its warming will still lift the end
    /// windings' peaks by \[K\]: its rate of rise over `plp.settle.drift_horizon_s`, at the share of a
    /// stator rise the end windings follow in the model (their conductance to the stator over
    /// their whole: R12 / (R12 + R23)).
    fn record_stator_drift(&mut self, estimate: &Estimate, dt: f64) -> f64 {
        self.state.stator_drift.push(estimate.temps.stator_c, dt);
        let p = &self.net.p;
        let share_followed = p.r12 / (p.r12 + p.r23);
        share_followed * self.plp.settle.drift_horizon_s * self.state.stator_drift.rate()
    }

    /// PLP's end windings take the step in, and the rotor's held cap; whether PLP derates
    /// (for them or the rotor).
    fn record_components(
        &mut self,
        estimate: &Estimate,
        losses: &NodeLosses,
        m: &Measurements,
        kept: Option<&TorqueLimits>,
        dt: f64,
    ) -> bool {
        self.record_rotor_cap(estimate, m, kept, dt);
        self.record_rotor(estimate, losses, m, dt);
        let pending_rise_k = self.record_stator_drift(estimate, dt);
        let table = &self.tables.as_ref().expect("PLP controllers carry their tables").end_winding;
        let band_w = |settle_factor: f64| self.plp.hold_band * table.endurable_loss(m.speed_rpm, m.inlet_c) * settle_factor;
        let mut step = ComponentStep {
            temperature_c: estimate.temps.end_winding_c,
            loss_w: losses.end_winding,
            activation_c: self.plp.activation_c,
            critical_c: self.plp.critical_c,
            uncertainty_k: self.estimate_reserve_k(Critical::EndWinding, estimate),
            hold_start_share: 0.0,
            settles: true,
            pending_rise_k,
        };
        // The latch reads the windows' ratio at a lap's most loaded moment, near the top of
        // its swing; the hold starts lower where the plant is as the model, so that settling
        // has nothing to undo (docs/controller.md, "Where the held load ratio starts").
        if self.plp.hold_start_lowered && self.state.end_winding.latches(&step) {
            step.hold_start_share =
                self.state.table_mismatch.unused_band_share(estimate.mismatch_w, band_w(self.state.end_winding.settle_factor));
        }
        self.state.end_winding.record(&step, &self.plp, dt);
        let latched = self.state.end_winding.latched;
        let cooled = step.temperature_c < step.release_c(&self.plp);
        self.state.headroom.record(&self.plp, latched, cooled, dt, || {
            headroom::headroom_w(&self.motor, &estimate.believed_plant(&self.net), &self.plp, table, estimate, m)
        });
        // The band is a table lookup, needed only while the mismatch is held.
        let held_band_w = if latched { band_w(self.state.end_winding.settle_factor) } else { 0.0 };
        self.state.table_mismatch.hold(&self.plp, latched, held_band_w, self.state.end_winding.peak_c(), dt);
        self.state.end_winding.latched || estimate.temps.rotor_c >= self.plp.rotor.activation_c
    }
}

#[cfg(test)]
mod tests;
