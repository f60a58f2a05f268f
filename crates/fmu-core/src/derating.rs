//! Derating strategies: the basic linear curve (paper 3.1) and Power-Loss-Prediction
//! (paper 3.3) with its endurable-loss table, floating windows, negative power factor,
//! closed-loop last resort and learning factor.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::motor::Motor;
use crate::params::{BasicParams, LearningParams, Params, PlpParams};
use crate::thermal::{steady_state, NodeTemps, ThermalNetwork};
use crate::windows::LossWindows;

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

/// Normalised torque of a linear temperature curve: 1 below `start_c`, 0 from `end_c`.
pub fn linear_curve(curve: &BasicParams, end_winding_c: f64) -> f64 {
    ((curve.end_c - end_winding_c) / (curve.end_c - curve.start_c)).clamp(0.0, 1.0)
}

/// The endurable end-winding losses P_en(n, T_inlet) (paper 3.3.1, Fig. 6), generated from
/// the thermal model: at each grid point the constant torque whose steady end-winding
/// temperature is the critical one, and the end-winding loss it then causes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnduranceTable {
    pub speeds_rpm: Vec<f64>,
    pub inlets_c: Vec<f64>,
    /// loss_w[speed][inlet] [W].
    pub loss_w: Vec<Vec<f64>>,
    /// The constant torque that gives that loss at steady state [N*m] (may exceed T_max(n)).
    pub torque_nm: Vec<Vec<f64>>,
    pub critical_c: f64,
}

impl EnduranceTable {
    pub fn generate(motor: &Motor, net: &ThermalNetwork, plp: &PlpParams) -> Self {
        let grid = |first: f64, last: f64, step: f64| -> Vec<f64> {
            let n = ((last - first) / step + 1e-9).floor() as usize;
            let mut g: Vec<f64> = (0..=n).map(|i| first + i as f64 * step).collect();
            if last - g[n] > 1e-9 * step.max(1.0) {
                g.push(last);
            }
            g
        };
        let speeds_rpm = grid(0.0, motor.p.max_speed_rpm, plp.table_speed_step_rpm);
        let inlets_c = grid(plp.table_inlet_min_c, plp.table_inlet_max_c, plp.table_inlet_step_c);
        let mut loss_w = Vec::with_capacity(speeds_rpm.len());
        let mut torque_nm = Vec::with_capacity(speeds_rpm.len());
        for &n in &speeds_rpm {
            let (losses, torques): (Vec<f64>, Vec<f64>) = inlets_c
                .iter()
                .map(|&inlet| {
                    let torque = critical_torque(motor, net, n, inlet, plp.critical_c);
                    (motor.end_winding_loss(torque, n, plp.critical_c), torque)
                })
                .unzip();
            loss_w.push(losses);
            torque_nm.push(torques);
        }
        Self { speeds_rpm, inlets_c, loss_w, torque_nm, critical_c: plp.critical_c }
    }

    /// Bilinear interpolation, clamped to the grid's edges [W].
    pub fn endurable_loss(&self, speed_rpm: f64, inlet_c: f64) -> f64 {
        let (i0, i1, u) = locate(&self.speeds_rpm, speed_rpm.abs());
        let (j0, j1, w) = locate(&self.inlets_c, inlet_c);
        let at = |a: usize, b: usize| self.loss_w[a][b];
        let lo = at(i0, j0) + (at(i0, j1) - at(i0, j0)) * w;
        let hi = at(i1, j0) + (at(i1, j1) - at(i1, j0)) * w;
        lo + (hi - lo) * u
    }
}

/// The two grid points around `x` on an ascending grid and the fraction between them,
/// clamped to the ends; a one-point grid gives that point twice.
fn locate(grid: &[f64], x: f64) -> (usize, usize, f64) {
    if grid.len() < 2 {
        return (0, 0, 0.0);
    }
    let i = grid.partition_point(|&g| g <= x).saturating_sub(1).min(grid.len() - 2);
    let u = ((x - grid[i]) / (grid[i + 1] - grid[i])).clamp(0.0, 1.0);
    (i, i + 1, u)
}

/// The torque whose steady end-winding temperature equals `critical_c` (Illinois regula falsi).
fn critical_torque(motor: &Motor, net: &ThermalNetwork, speed_rpm: f64, inlet_c: f64, critical_c: f64) -> f64 {
    let excess = |torque: f64| match steady_state(motor, net, torque, speed_rpm, inlet_c) {
        Ok(ss) => ss.temps.end_winding_c - critical_c,
        Err(_) => f64::INFINITY,
    };
    let (mut lo, mut f_lo) = (0.0, excess(0.0));
    if f_lo >= 0.0 {
        return 0.0;
    }
    let mut hi = motor.p.max_torque;
    let mut f_hi = excess(hi);
    while f_hi < 0.0 {
        lo = hi;
        f_lo = f_hi;
        hi *= 2.0;
        f_hi = excess(hi);
    }
    // A runaway upper bracket has no finite value to interpolate with: bisect until it has.
    while !f_hi.is_finite() {
        let mid = 0.5 * (lo + hi);
        let f_mid = excess(mid);
        if f_mid < 0.0 {
            lo = mid;
            f_lo = f_mid;
        } else {
            hi = mid;
            f_hi = f_mid;
        }
    }
    let mut side = 0i8;
    for _ in 0..200 {
        let x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        let f = excess(x);
        if f.abs() < 1e-9 || hi - lo < 1e-12 * hi {
            return x;
        }
        if f < 0.0 {
            lo = x;
            f_lo = f;
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        } else {
            hi = x;
            f_hi = f;
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (lo + hi)
}

/// What the controller allows at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimits {
    /// Allowed motoring torque [N*m], >= 0.
    pub positive: f64,
    /// Allowed regenerating torque [N*m], <= 0.
    pub negative: f64,
    /// T_max(n) the limits are normalised by [N*m].
    pub envelope: f64,
    pub derating_active: bool,
    /// Load ratio tau (1 for strategies without windows).
    pub load_ratio: f64,
}

impl TorqueLimits {
    pub fn normalised_motor(&self) -> f64 {
        self.positive / self.envelope
    }
    pub fn normalised_generator(&self) -> f64 {
        -self.negative / self.envelope
    }
}

/// The nominal thermal model run alongside the motor to predict its end-winding temperature.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Learning {
    p: LearningParams,
    predicted: NodeTemps,
    active_for_s: f64,
    factor: f64,
}

/// The controller's state that evolves in time (what an FMU state must capture).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControllerState {
    windows: LossWindows,
    latched: bool,
    learning: Learning,
    /// Time at which derating first became active [s], if it has.
    pub active_since_s: Option<f64>,
    time_s: f64,
}

#[derive(Debug, Clone)]
pub struct DeratingController {
    strategy: Strategy,
    motor: Motor,
    net: ThermalNetwork,
    basic: BasicParams,
    plp: PlpParams,
    table: Option<Arc<EnduranceTable>>,
    pub state: ControllerState,
}

impl DeratingController {
    /// Builds the controller; the PLP table is generated here from the thermal parameters.
    pub fn new(strategy: Strategy, params: &Params) -> Self {
        Self::with_table(strategy, params, None)
    }

    /// As `new`, reusing a table made for the same motor and thermal parameters (a PLP
    /// controller without one generates its own).
    pub fn with_table(strategy: Strategy, params: &Params, table: Option<Arc<EnduranceTable>>) -> Self {
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
        let state = ControllerState {
            windows: LossWindows::new(params.plp.window_long_s, params.plp.window_short_s),
            latched: false,
            learning: Learning {
                p: params.plp.learning.clone(),
                predicted: NodeTemps::uniform(params.sim.initial_temp_c),
                active_for_s: 0.0,
                factor: 1.0,
            },
            active_since_s: None,
            time_s: 0.0,
        };
        let table = match table {
            None if strategy == Strategy::Plp => Some(Arc::new(EnduranceTable::generate(&motor, &net, &params.plp))),
            given => given,
        };
        Self { strategy, motor, net, basic: params.basic.clone(), plp: params.plp.clone(), table, state }
    }

    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    pub fn table(&self) -> Option<&Arc<EnduranceTable>> {
        self.table.as_ref()
    }

    /// Load ratio tau of the floating windows (1 for strategies without windows).
    pub fn load_ratio(&self) -> f64 {
        if self.strategy == Strategy::Plp { self.state.windows.load_ratio() } else { 1.0 }
    }

    pub fn learning_factor(&self) -> f64 {
        self.state.learning.factor
    }

    /// The nominal model's end-winding temperature (learning's prediction) [degC].
    pub fn predicted_end_winding_c(&self) -> f64 {
        self.state.learning.predicted.end_winding_c
    }

    /// The limits at this instant, from the speed and end-winding temperature now and the
    /// losses recorded up to the previous step (so the loss input is no direct feedthrough).
    pub fn limits(&self, speed_rpm: f64, end_winding_c: f64, inlet_c: f64) -> TorqueLimits {
        let envelope = self.motor.max_torque(speed_rpm);
        let symmetric = |factor: f64, active: bool, load_ratio: f64| TorqueLimits {
            positive: factor * envelope,
            negative: -factor * envelope,
            envelope,
            derating_active: active,
            load_ratio,
        };
        match self.strategy {
            Strategy::None => symmetric(1.0, false, 1.0),
            Strategy::Basic => {
                let factor = linear_curve(&self.basic, end_winding_c);
                symmetric(factor, factor < 1.0, 1.0)
            }
            Strategy::Plp => {
                let load_ratio = self.load_ratio();
                let last_resort = linear_curve(&self.plp.last_resort, end_winding_c) * envelope;
                if !(self.state.latched || end_winding_c >= self.plp.activation_c) {
                    return TorqueLimits { positive: last_resort, negative: -last_resort, envelope, derating_active: false, load_ratio };
                }
                let table = self.table.as_ref().expect("PLP controllers carry their table");
                let endurable = table.endurable_loss(speed_rpm, inlet_c) * self.state.learning.factor;
                let amplitude = endurable / load_ratio;
                // Worst case: the loss the copper would have at the critical temperature.
                let torque_for = |loss: f64| self.motor.torque_for_end_winding_loss(loss, speed_rpm, self.plp.critical_c).min(envelope);
                let positive = torque_for(amplitude).min(last_resort);
                let negative = torque_for(self.plp.negative_power_factor * amplitude).min(last_resort);
                TorqueLimits { positive, negative: -negative, envelope, derating_active: true, load_ratio }
            }
        }
    }

    /// Takes one step's measurements in after the step was computed: the end-winding loss
    /// goes into the floating windows, activation latches, the learning factor adapts.
    pub fn record(&mut self, speed_rpm: f64, end_winding_c: f64, end_winding_loss: f64, inlet_c: f64, dt: f64) {
        let active_now = match self.strategy {
            Strategy::None => false,
            Strategy::Basic => linear_curve(&self.basic, end_winding_c) < 1.0,
            Strategy::Plp => self.state.latched || end_winding_c >= self.plp.activation_c,
        };
        if active_now && self.state.active_since_s.is_none() {
            self.state.active_since_s = Some(self.state.time_s);
        }
        if self.strategy == Strategy::Plp {
            self.state.latched = active_now;
            self.state.windows.push(end_winding_loss, dt);
            if self.state.learning.p.enabled {
                self.learn(speed_rpm, end_winding_c, end_winding_loss, inlet_c, dt);
            }
        }
        self.state.time_s += dt;
    }

    /// Runs the nominal thermal model on the losses the measured loss implies and, after a
    /// long enough period of active derating, moves the factor toward the ratio of predicted
    /// to measured temperature rise over the coolant: a hotter motor than the table assumes
    /// endures proportionally less loss.
    fn learn(&mut self, speed_rpm: f64, end_winding_c: f64, end_winding_loss: f64, inlet_c: f64, dt: f64) {
        let torque = self.motor.torque_for_end_winding_loss(end_winding_loss, speed_rpm, end_winding_c);
        let l = &mut self.state.learning;
        let losses = self.motor.losses(torque, speed_rpm, l.predicted.copper());
        self.net.step(&mut l.predicted, &losses, speed_rpm, inlet_c, dt);
        if !self.state.latched {
            return;
        }
        l.active_for_s += dt;
        let measured_rise = end_winding_c - inlet_c;
        if l.active_for_s < l.p.delay_s || measured_rise <= 1.0 {
            return;
        }
        let ratio = (l.predicted.end_winding_c - inlet_c) / measured_rise;
        let target = 1.0 - l.p.gain * (1.0 - ratio);
        let step = 1.0 - (-dt / l.p.time_constant_s).exp();
        l.factor = (l.factor + step * (target - l.factor)).clamp(l.p.min_factor, l.p.max_factor);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basic_curve_is_linear_between_its_temperatures() {
        let c = BasicParams::default();
        assert_eq!(linear_curve(&c, 150.0), 1.0);
        assert_eq!(linear_curve(&c, 176.0), 1.0);
        assert!((linear_curve(&c, 178.0) - 0.5).abs() < 1e-12);
        assert_eq!(linear_curve(&c, 181.0), 0.0);
    }

    #[test]
    fn table_points_reach_exactly_the_critical_temperature() {
        let params = Params::default();
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), 15_000.0);
        let table = EnduranceTable::generate(&motor, &net, &params.plp);
        assert_eq!(table.speeds_rpm.len(), 61);
        for (i, &n) in table.speeds_rpm.iter().enumerate().step_by(10) {
            for (j, &inlet) in table.inlets_c.iter().enumerate() {
                let ss = steady_state(&motor, &net, table.torque_nm[i][j], n, inlet).unwrap();
                assert!((ss.temps.end_winding_c - 180.0).abs() < 1e-6, "n={n} inlet={inlet}");
                assert!((ss.losses.end_winding - table.loss_w[i][j]).abs() < 1e-6);
            }
        }
        // Fig. 6: the endurable loss falls with speed and with inlet temperature.
        assert!(table.loss_w[0][0] > table.loss_w[60][0]);
        assert!(table.loss_w[20][0] > table.loss_w[20][table.inlets_c.len() - 1]);
    }

    #[test]
    fn a_table_with_one_inlet_temperature_still_interpolates() {
        let mut params = Params::default();
        params.plp.table_inlet_min_c = 65.0;
        params.plp.table_inlet_max_c = 65.0;
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), 15_000.0);
        let table = EnduranceTable::generate(&motor, &net, &params.plp);
        assert_eq!(table.inlets_c, vec![65.0]);
        let at_grid = table.loss_w[4][0];
        assert_eq!(table.endurable_loss(1000.0, 40.0), at_grid);
        assert!(table.endurable_loss(1125.0, 90.0) < at_grid);
    }

    #[test]
    fn plp_is_inactive_until_its_threshold_then_latched() {
        let params = Params::default();
        let mut c = DeratingController::new(Strategy::Plp, &params);
        let cold = c.limits(5000.0, 150.0, 65.0);
        assert!(!cold.derating_active);
        assert_eq!(cold.positive, 250.0);
        c.record(5000.0, 176.5, 3000.0, 65.0, 0.01);
        let hot = c.limits(5000.0, 170.0, 65.0);
        assert!(hot.derating_active, "latched after reaching 176 degC");
        assert!(hot.positive < 250.0 && hot.negative > -hot.positive);
        // the last resort overrules: zero torque at 183 degC
        let limit = c.limits(5000.0, 183.0, 65.0);
        assert_eq!(limit.positive, 0.0);
        assert_eq!(limit.negative, 0.0);
    }
}
