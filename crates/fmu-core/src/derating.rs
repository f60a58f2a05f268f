//! Derating strategies: the basic linear curve (paper 3.1) and Power-Loss-Prediction
//! (paper 3.3) with its endurable-loss table, floating windows, negative power factor,
//! closed-loop last resort and learning factor.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::motor::{CopperTemps, Motor, NodeLosses};
use crate::params::{BasicParams, LearningParams, Params, PlpParams};
use crate::thermal::{steady_state, NodeTemps, ThermalNetwork};
use crate::windows::{FloatingMax, LossWindows};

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

/// A critical component PLP derates for (paper 3.3.1: "end windings, rotor/magnets").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Critical {
    EndWinding,
    Rotor,
}

impl Critical {
    pub fn temperature(self, temps: &NodeTemps) -> f64 {
        match self {
            Critical::EndWinding => temps.end_winding_c,
            Critical::Rotor => temps.rotor_c,
        }
    }

    pub fn loss(self, losses: &NodeLosses) -> f64 {
        match self {
            Critical::EndWinding => losses.end_winding,
            Critical::Rotor => losses.rotor,
        }
    }

    /// Its critical temperature \[degC\].
    pub fn critical_c(self, plp: &PlpParams) -> f64 {
        match self {
            Critical::EndWinding => plp.critical_c,
            Critical::Rotor => plp.rotor.critical_c,
        }
    }

    /// Its measured temperature [degC].
    fn measured(self, m: &Measurements) -> f64 {
        match self {
            Critical::EndWinding => m.end_winding_c,
            Critical::Rotor => m.rotor_c,
        }
    }

    fn activation_c(self, plp: &PlpParams) -> f64 {
        match self {
            Critical::EndWinding => plp.activation_c,
            Critical::Rotor => plp.rotor.activation_c,
        }
    }
}

/// The endurable losses P_en(n, T_inlet) of one critical component (paper 3.3.1, Fig. 6),
/// generated from the thermal model: at each grid point the constant torque whose steady
/// temperature of the component is its critical one, and the component's loss it then causes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnduranceTable {
    pub component: Critical,
    pub speeds_rpm: Vec<f64>,
    pub inlets_c: Vec<f64>,
    /// `loss_w[speed][inlet]` \[W\].
    pub loss_w: Vec<Vec<f64>>,
    /// The constant torque that gives that loss at steady state \[N*m\] (may exceed T_max(n)).
    pub torque_nm: Vec<Vec<f64>>,
    pub critical_c: f64,
}

impl EnduranceTable {
    /// The end windings' table.
    pub fn generate(motor: &Motor, net: &ThermalNetwork, plp: &PlpParams) -> Self {
        Self::generate_for(Critical::EndWinding, motor, net, plp)
    }

    pub fn generate_for(component: Critical, motor: &Motor, net: &ThermalNetwork, plp: &PlpParams) -> Self {
        let grid = |first: f64, last: f64, step: f64| -> Vec<f64> {
            let n = ((last - first) / step + 1e-9).floor() as usize;
            let mut g: Vec<f64> = (0..=n).map(|i| first + i as f64 * step).collect();
            if last - g[n] > 1e-9 * step.max(1.0) {
                g.push(last);
            }
            g
        };
        let critical_c = component.critical_c(plp);
        let speeds_rpm = grid(0.0, motor.p.max_speed_rpm, plp.table_speed_step_rpm);
        let inlets_c = grid(plp.table_inlet_min_c, plp.table_inlet_max_c, plp.table_inlet_step_c);
        let mut loss_w = Vec::with_capacity(speeds_rpm.len());
        let mut torque_nm = Vec::with_capacity(speeds_rpm.len());
        for &n in &speeds_rpm {
            let (losses, torques): (Vec<f64>, Vec<f64>) = inlets_c
                .iter()
                .map(|&inlet| {
                    let torque = critical_torque(component, motor, net, n, inlet, critical_c);
                    let loss = match component {
                        Critical::EndWinding => motor.end_winding_loss(torque, n, critical_c),
                        Critical::Rotor => motor.rotor_loss(torque, n),
                    };
                    (loss, torque)
                })
                .unzip();
            loss_w.push(losses);
            torque_nm.push(torques);
        }
        Self { component, speeds_rpm, inlets_c, loss_w, torque_nm, critical_c }
    }

    /// Bilinear interpolation, clamped to the grid's edges \[W\].
    pub fn endurable_loss(&self, speed_rpm: f64, inlet_c: f64) -> f64 {
        let (i0, i1, u) = locate(&self.speeds_rpm, speed_rpm.abs());
        let (j0, j1, w) = locate(&self.inlets_c, inlet_c);
        let at = |a: usize, b: usize| self.loss_w[a][b];
        let lo = at(i0, j0) + (at(i0, j1) - at(i0, j0)) * w;
        let hi = at(i1, j0) + (at(i1, j1) - at(i1, j0)) * w;
        lo + (hi - lo) * u
    }
}

/// Both components' tables, made once per motor and thermal parameters. The rotor's is
/// made when first needed: most stints never bring the rotor near its limit, and making it
/// costs as much as the end windings' table.
#[derive(Debug)]
pub struct PlpTables {
    pub end_winding: EnduranceTable,
    rotor: std::sync::OnceLock<EnduranceTable>,
    motor: Motor,
    net: ThermalNetwork,
    plp: PlpParams,
}

impl PlpTables {
    pub fn generate(params: &Params) -> Self {
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
        let end_winding = EnduranceTable::generate_for(Critical::EndWinding, &motor, &net, &params.plp);
        Self { end_winding, rotor: std::sync::OnceLock::new(), motor, net, plp: params.plp.clone() }
    }

    pub fn rotor(&self) -> &EnduranceTable {
        self.rotor.get_or_init(|| EnduranceTable::generate_for(Critical::Rotor, &self.motor, &self.net, &self.plp))
    }

    fn of(&self, component: Critical) -> &EnduranceTable {
        match component {
            Critical::EndWinding => &self.end_winding,
            Critical::Rotor => self.rotor(),
        }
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

/// Doublings of the upper bracket before a torque counts as unbounded (2^64 x T_max).
const MAX_BRACKET_DOUBLINGS: usize = 64;
/// Bisection steps before the runaway edge counts as found (the bracket has shrunk 2^-100).
const MAX_BISECTIONS: usize = 100;

/// The torque whose steady temperature of `component` equals `critical_c` (Illinois regula
/// falsi); every loop is bounded, so nonsense parameters end with a value, never a hang.
fn critical_torque(component: Critical, motor: &Motor, net: &ThermalNetwork, speed_rpm: f64, inlet_c: f64, critical_c: f64) -> f64 {
    let excess = |torque: f64| match steady_state(motor, net, torque, speed_rpm, inlet_c) {
        Ok(ss) => component.temperature(&ss.temps) - critical_c,
        Err(_) => f64::INFINITY,
    };
    let (mut lo, mut f_lo) = (0.0, excess(0.0));
    if f_lo.is_nan() || f_lo >= 0.0 {
        return 0.0;
    }
    let mut hi = motor.p.max_torque;
    let mut f_hi = excess(hi);
    let mut doublings = 0;
    while f_hi < 0.0 {
        if doublings == MAX_BRACKET_DOUBLINGS {
            // The component never reaches its critical temperature: no torque limit.
            return hi;
        }
        lo = hi;
        f_lo = f_hi;
        hi *= 2.0;
        f_hi = excess(hi);
        doublings += 1;
    }
    // A runaway upper bracket has no finite value to interpolate with: bisect until it has.
    for _ in 0..MAX_BISECTIONS {
        if f_hi.is_finite() {
            break;
        }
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
    if !f_hi.is_finite() {
        return lo;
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

/// What limits the torque at an instant, from the outermost to the innermost limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limiter {
    /// Nothing: the full envelope T_max(n).
    Envelope,
    /// The strategy's own curve (basic) or table and windows (PLP).
    Strategy,
    /// The predictive guard.
    Guard,
    /// The closed-loop last resort.
    LastResort,
}

/// What the controller allows at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimits {
    /// Allowed motoring torque \[N*m\], >= 0.
    pub positive: f64,
    /// Allowed regenerating torque \[N*m\], <= 0.
    pub negative: f64,
    /// T_max(n) the limits are normalised by \[N*m\].
    pub envelope: f64,
    pub derating_active: bool,
    /// Load ratio tau of the end windings' floating windows (1 for strategies without windows).
    pub load_ratio: f64,
    /// What limits the motoring torque.
    pub limiter: Limiter,
}

impl TorqueLimits {
    pub fn normalised_motor(&self) -> f64 {
        self.positive / self.envelope
    }
    pub fn normalised_generator(&self) -> f64 {
        -self.negative / self.envelope
    }
    /// The guard or the last resort overrules the strategy.
    pub fn safety_limiting(&self) -> bool {
        matches!(self.limiter, Limiter::Guard | Limiter::LastResort)
    }
}

/// What the controller measures at an instant: its inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements {
    pub speed_rpm: f64,
    pub end_winding_c: f64,
    pub rotor_c: f64,
    pub inlet_c: f64,
}

/// The losses of the step that starts at the measurement \[W\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredLosses {
    pub end_winding_w: f64,
    pub rotor_w: f64,
}

/// The nominal thermal model run alongside the motor to predict its end-winding temperature.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Learning {
    p: LearningParams,
    predicted: NodeTemps,
    active_for_s: f64,
    factor: f64,
}

/// One critical component's PLP state: its floating windows, its latch and its settling loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ComponentState {
    windows: LossWindows,
    latched: bool,
    /// Floating maximum of the measured temperature over the settling window.
    peak: FloatingMax,
    /// The settling loop's factor on the table (1 = as generated).
    settle_factor: f64,
}

impl ComponentState {
    fn new(plp: &PlpParams) -> Self {
        Self {
            windows: LossWindows::new(plp.window_long_s, plp.window_short_s),
            latched: false,
            peak: FloatingMax::new(plp.settle.window_s),
            settle_factor: 1.0,
        }
    }
}

/// The controller's estimate of the motor's nodes: its own model run on the measured losses,
/// reset to the measured temperatures each step, with the model's error on each measured
/// node learnt as a heat flow (a disturbance observer) so that predictions stay offset-free
/// on a motor that differs from the model.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Observer {
    /// The model's prediction for the coming measurement instant.
    predicted: NodeTemps,
    /// Heat the model lacks: into the end windings and the rotor \[W\].
    disturbance_w: [f64; 2],
    has_prediction: bool,
}

/// The controller's state that evolves in time (what an FMU state must capture).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControllerState {
    end_winding: ComponentState,
    rotor: ComponentState,
    learning: Learning,
    observer: Observer,
    /// Time at which derating first became active \[s\], if it has.
    pub active_since_s: Option<f64>,
    time_s: f64,
}

impl ControllerState {
    /// Whether a run could have reached this state: the check a deserialized state needs
    /// (its shape is all serde checks).
    pub fn validate(&self) -> Result<(), String> {
        let l = &self.learning;
        if !(l.p.min_factor > 0.0 && l.p.min_factor <= l.p.max_factor && l.p.time_constant_s > 0.0) {
            return Err("learning bounds are inconsistent (min_factor > max_factor or not positive)".into());
        }
        if !(l.factor.is_finite() && l.factor >= l.p.min_factor && l.factor <= l.p.max_factor) {
            return Err(format!("learning factor {} lies outside its bounds", l.factor));
        }
        for (name, c) in [("end winding", &self.end_winding), ("rotor", &self.rotor)] {
            if !(c.settle_factor.is_finite() && c.settle_factor > 0.0 && c.settle_factor <= 1.0) {
                return Err(format!("{name} settling factor {} is outside (0, 1]", c.settle_factor));
            }
        }
        let temps = [l.predicted, self.observer.predicted];
        let finite = temps.iter().all(|t| t.end_winding_c.is_finite() && t.stator_c.is_finite() && t.rotor_c.is_finite());
        if !(finite && self.observer.disturbance_w.iter().all(|d| d.is_finite()) && self.time_s.is_finite() && l.active_for_s.is_finite()) {
            return Err("a temperature, heat flow or time of the state is not finite".into());
        }
        Ok(())
    }

    fn component(&self, component: Critical) -> &ComponentState {
        match component {
            Critical::EndWinding => &self.end_winding,
            Critical::Rotor => &self.rotor,
        }
    }
}

#[derive(Debug, Clone)]
pub struct DeratingController {
    strategy: Strategy,
    motor: Motor,
    net: ThermalNetwork,
    basic: BasicParams,
    plp: PlpParams,
    tables: Option<Arc<PlpTables>>,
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
        let initial = NodeTemps::uniform(params.sim.initial_temp_c);
        let state = ControllerState {
            end_winding: ComponentState::new(&params.plp),
            rotor: ComponentState::new(&params.plp),
            learning: Learning { p: params.plp.learning.clone(), predicted: initial, active_for_s: 0.0, factor: 1.0 },
            observer: Observer { predicted: initial, disturbance_w: [0.0; 2], has_prediction: false },
            active_since_s: None,
            time_s: 0.0,
        };
        let tables = match tables {
            None if strategy == Strategy::Plp => Some(Arc::new(PlpTables::generate(params))),
            given => given,
        };
        Self { strategy, motor, net, basic: params.basic.clone(), plp: params.plp.clone(), tables, state }
    }

    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    pub fn tables(&self) -> Option<&Arc<PlpTables>> {
        self.tables.as_ref()
    }

    /// Load ratio tau of the end windings' floating windows (1 for strategies without windows).
    pub fn load_ratio(&self) -> f64 {
        if self.strategy == Strategy::Plp {
            self.state.end_winding.windows.load_ratio()
        } else {
            1.0
        }
    }

    /// The factor on the end windings' table: learning times settling.
    pub fn learning_factor(&self) -> f64 {
        self.state.learning.factor * self.state.end_winding.settle_factor
    }

    /// The settling loop's factor on a component's table.
    pub fn settle_factor(&self, component: Critical) -> f64 {
        self.state.component(component).settle_factor
    }

    /// The nominal model's end-winding temperature (learning's prediction) \[degC\].
    pub fn predicted_end_winding_c(&self) -> f64 {
        self.state.learning.predicted.end_winding_c
    }

    /// The limits at this instant, from the measurements now and the losses recorded up to
    /// the previous step (so the loss inputs are no direct feedthrough).
    pub fn limits(&self, m: &Measurements) -> TorqueLimits {
        let envelope = self.motor.max_torque(m.speed_rpm);
        let mut limits = TorqueLimits {
            positive: envelope,
            negative: -envelope,
            envelope,
            derating_active: false,
            load_ratio: 1.0,
            limiter: Limiter::Envelope,
        };
        match self.strategy {
            Strategy::None => {}
            Strategy::Basic => {
                let factor = linear_curve(&self.basic, m.end_winding_c);
                limits.derating_active = factor < 1.0;
                cap(&mut limits, factor * envelope, factor * envelope, Limiter::Strategy);
            }
            Strategy::Plp => {
                limits.load_ratio = self.load_ratio();
                for component in [Critical::EndWinding, Critical::Rotor] {
                    if let Some((positive, negative)) = self.table_limits(component, m, envelope) {
                        limits.derating_active = true;
                        cap(&mut limits, positive, negative, Limiter::Strategy);
                    }
                }
                if self.plp.guard.enabled {
                    let guard = self.guard_torque(m, envelope);
                    cap(&mut limits, guard, guard, Limiter::Guard);
                }
                let last_resort = linear_curve(&self.plp.last_resort, m.end_winding_c) * envelope;
                cap(&mut limits, last_resort, last_resort, Limiter::LastResort);
            }
        }
        limits
    }

    /// PLP's limits for one component, if it is derating for it (paper Fig. 8): the
    /// endurable mean loss over the load ratio is the endurable amplitude, turned into a
    /// torque at the worst-case (critical) copper temperature.
    fn table_limits(&self, component: Critical, m: &Measurements, envelope: f64) -> Option<(f64, f64)> {
        let state = self.state.component(component);
        let measured = component.measured(m);
        if !(state.latched || measured >= component.activation_c(&self.plp)) {
            return None;
        }
        let table = self.tables.as_ref().expect("PLP controllers carry their tables").of(component);
        let learning = if component == Critical::EndWinding { self.state.learning.factor } else { 1.0 };
        let endurable = table.endurable_loss(m.speed_rpm, m.inlet_c) * learning * state.settle_factor;
        let amplitude = endurable / state.windows.load_ratio();
        let torque_for = |loss: f64| {
            let torque = match component {
                Critical::EndWinding => self.motor.torque_for_end_winding_loss(loss, m.speed_rpm, self.plp.critical_c),
                Critical::Rotor => self.motor.torque_for_rotor_loss(loss, m.speed_rpm),
            };
            torque.min(envelope)
        };
        Some((torque_for(amplitude), torque_for(self.plp.negative_power_factor * amplitude)))
    }

    /// The largest torque, held constant over each component's horizon, whose predicted
    /// temperature stays `margin_k` below the critical one, from the measured temperatures.
    fn guard_torque(&self, m: &Measurements, envelope: f64) -> f64 {
        let start = NodeTemps { end_winding_c: m.end_winding_c, stator_c: self.state.observer.predicted.stator_c, rotor_c: m.rotor_c };
        let guard = &self.plp.guard;
        [(Critical::EndWinding, guard.horizon_s), (Critical::Rotor, guard.rotor_horizon_s)]
            .into_iter()
            // Predictions cost a step each (the rotor's a scaled and squared one): a
            // component's guard runs only within `band_k` of its critical temperature.
            .filter(|&(component, _)| component.measured(m) >= component.critical_c(&self.plp) - guard.band_k)
            .map(|(component, horizon)| {
                let limit = component.critical_c(&self.plp) - guard.margin_k;
                self.largest_torque_below(component, &start, m, envelope, horizon, limit)
            })
            .fold(envelope, f64::min)
    }

    /// Solves prediction(T) = limit on \[0, envelope\]. The copper is taken at the limit
    /// temperature over the horizon (worst case), so every loss is a quadratic in |T| and,
    /// the network being linear, so is the predicted temperature: three predictions give it.
    fn largest_torque_below(
        &self,
        component: Critical,
        start: &NodeTemps,
        m: &Measurements,
        envelope: f64,
        horizon: f64,
        limit: f64,
    ) -> f64 {
        let copper = CopperTemps { end_winding_c: self.plp.critical_c.max(m.end_winding_c), stator_c: start.stator_c.max(m.end_winding_c) };
        let [d_end_winding, d_rotor] = self.state.observer.disturbance_w;
        let predict = |torque: f64| {
            let mut losses = self.motor.losses(torque, m.speed_rpm, copper);
            losses.end_winding += d_end_winding;
            losses.rotor += d_rotor;
            let mut temps = *start;
            self.net.step(&mut temps, &losses, m.speed_rpm, m.inlet_c, horizon);
            component.temperature(&temps)
        };
        let full = predict(envelope);
        if full <= limit {
            return envelope;
        }
        let none = predict(0.0);
        // Already past the limit without torque (or a NaN prediction): no torque.
        if none >= limit || none.is_nan() {
            return 0.0;
        }
        // q(x) = a + b x + c x^2 for x = T / envelope, through q(0), q(1/2), q(1).
        let half = predict(0.5 * envelope);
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

    /// Takes one step's measurements in after the step was computed: the losses go into
    /// the floating windows, activation latches, learning, settling and the observer adapt.
    pub fn record(&mut self, m: &Measurements, losses: &MeasuredLosses, dt: f64) {
        let active_now = match self.strategy {
            Strategy::None => false,
            Strategy::Basic => linear_curve(&self.basic, m.end_winding_c) < 1.0,
            Strategy::Plp => {
                let settle = self.plp.settle.clone();
                let mut any = false;
                for (component, loss) in [(Critical::EndWinding, losses.end_winding_w), (Critical::Rotor, losses.rotor_w)] {
                    let temperature = component.measured(m);
                    let target = component.critical_c(&self.plp) - settle.margin_k;
                    let activation = component.activation_c(&self.plp);
                    let state = match component {
                        Critical::EndWinding => &mut self.state.end_winding,
                        Critical::Rotor => &mut self.state.rotor,
                    };
                    state.latched = state.latched || temperature >= activation;
                    state.windows.push(loss, dt);
                    state.peak.push(temperature, dt);
                    if settle.enabled && state.latched {
                        // Down while the temperature itself is above the target (no hold, so
                        // no wind-up); up only while the whole window's peak stays below it.
                        let change = if temperature > target {
                            settle.rate_down * (target - temperature)
                        } else {
                            settle.rate_up * (target - state.peak.max()).max(0.0)
                        } * dt;
                        state.settle_factor = (state.settle_factor + change).clamp(settle.min_factor, 1.0);
                    }
                    any |= state.latched;
                }
                any
            }
        };
        if active_now && self.state.active_since_s.is_none() {
            self.state.active_since_s = Some(self.state.time_s);
        }
        if self.strategy == Strategy::Plp {
            if self.state.learning.p.enabled {
                self.learn(m, losses.end_winding_w, dt);
            }
            if self.plp.guard.enabled {
                self.observe(m, losses, dt);
            }
        }
        self.state.time_s += dt;
    }

    /// The losses the controller's model attributes to a step: the measured ones where it
    /// has them, the rest from the torque the end-winding loss implies.
    fn model_losses(&self, m: &Measurements, end_winding_loss: f64, copper: CopperTemps) -> NodeLosses {
        let torque = self.motor.torque_for_end_winding_loss(end_winding_loss, m.speed_rpm, m.end_winding_c);
        self.motor.losses(torque, m.speed_rpm, copper)
    }

    /// The disturbance observer: the last prediction against this measurement moves the
    /// learnt heat flows (integral action, time constant `observer_time_constant_s`), then
    /// the model steps from the measured temperatures.
    fn observe(&mut self, m: &Measurements, losses: &MeasuredLosses, dt: f64) {
        let tau = self.plp.guard.observer_time_constant_s;
        let o = &mut self.state.observer;
        if o.has_prediction {
            o.disturbance_w[0] += self.net.p.c2 * (m.end_winding_c - o.predicted.end_winding_c) / tau;
            o.disturbance_w[1] += self.net.p.c4 * (m.rotor_c - o.predicted.rotor_c) / tau;
        }
        let mut temps = NodeTemps { end_winding_c: m.end_winding_c, stator_c: o.predicted.stator_c, rotor_c: m.rotor_c };
        let mut node_losses = self.model_losses(m, losses.end_winding_w, temps.copper());
        node_losses.end_winding = losses.end_winding_w + self.state.observer.disturbance_w[0];
        node_losses.rotor = losses.rotor_w + self.state.observer.disturbance_w[1];
        self.net.step(&mut temps, &node_losses, m.speed_rpm, m.inlet_c, dt);
        let o = &mut self.state.observer;
        o.predicted = temps;
        o.has_prediction = true;
    }

    /// Runs the nominal thermal model on the losses the measured loss implies and, after a
    /// long enough period of active derating, moves the factor toward the ratio of predicted
    /// to measured temperature rise over the coolant: a hotter motor than the table assumes
    /// endures proportionally less loss.
    fn learn(&mut self, m: &Measurements, end_winding_loss: f64, dt: f64) {
        let losses = self.model_losses(m, end_winding_loss, self.state.learning.predicted.copper());
        let l = &mut self.state.learning;
        self.net.step(&mut l.predicted, &losses, m.speed_rpm, m.inlet_c, dt);
        if !self.state.end_winding.latched {
            return;
        }
        l.active_for_s += dt;
        let measured_rise = m.end_winding_c - m.inlet_c;
        // A relative slack, so that n steps of delay_s / n count as the delay whatever the
        // rounding of their sum (an importer's steps may differ from h in the last bits).
        if l.active_for_s < l.p.delay_s * (1.0 - 1e-9) || measured_rise <= 1.0 {
            return;
        }
        let ratio = (l.predicted.end_winding_c - m.inlet_c) / measured_rise;
        let target = 1.0 - l.p.gain * (1.0 - ratio);
        let step = 1.0 - (-dt / l.p.time_constant_s).exp();
        l.factor = (l.factor + step * (target - l.factor)).clamp(l.p.min_factor, l.p.max_factor);
    }
}

/// Lowers the limits to a cap (positive, and negative as a magnitude), noting who set it.
fn cap(limits: &mut TorqueLimits, positive: f64, negative_magnitude: f64, by: Limiter) {
    if positive < limits.positive {
        limits.positive = positive;
        limits.limiter = by;
    }
    if negative_magnitude < -limits.negative {
        limits.negative = -negative_magnitude;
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

    fn measured(speed_rpm: f64, end_winding_c: f64) -> Measurements {
        Measurements { speed_rpm, end_winding_c, rotor_c: 100.0, inlet_c: 65.0 }
    }

    #[test]
    fn plp_is_inactive_until_its_threshold_then_latched() {
        let params = Params::default();
        let mut c = DeratingController::new(Strategy::Plp, &params);
        let cold = c.limits(&measured(5000.0, 150.0));
        assert!(!cold.derating_active);
        assert_eq!(cold.positive, 250.0);
        assert_eq!(cold.limiter, Limiter::Envelope);
        c.record(&measured(5000.0, 176.5), &MeasuredLosses { end_winding_w: 3000.0, rotor_w: 300.0 }, 0.01);
        let hot = c.limits(&measured(5000.0, 170.0));
        assert!(hot.derating_active, "latched after reaching 176 degC");
        assert!(hot.positive < 250.0 && hot.negative > -hot.positive);
        // the last resort overrules: zero torque at the critical temperature
        let limit = c.limits(&measured(5000.0, 180.0));
        assert_eq!(limit.positive, 0.0);
        assert_eq!(limit.negative, 0.0);
        assert!(limit.safety_limiting());
    }

    #[test]
    fn the_guards_torque_puts_the_prediction_on_the_limit() {
        let params = Params::default();
        let c = DeratingController::new(Strategy::Plp, &params);
        let m = measured(4000.0, 178.0);
        let envelope = c.motor.max_torque(m.speed_rpm);
        let start = NodeTemps { end_winding_c: 178.0, stator_c: 130.0, rotor_c: 100.0 };
        let limit = 179.5;
        let torque = c.largest_torque_below(Critical::EndWinding, &start, &m, envelope, 2.0, limit);
        assert!(torque > 0.0 && torque < envelope, "{torque}");
        // the same prediction by hand at that torque lands on the limit
        let copper = CopperTemps { end_winding_c: 180.0, stator_c: 178.0 };
        let mut temps = start;
        c.net.step(&mut temps, &c.motor.losses(torque, m.speed_rpm, copper), m.speed_rpm, m.inlet_c, 2.0);
        assert!((temps.end_winding_c - limit).abs() < 1e-9, "{}", temps.end_winding_c);
        // cold: the whole envelope; past the limit already even without torque: none
        assert_eq!(c.largest_torque_below(Critical::EndWinding, &NodeTemps::uniform(100.0), &m, envelope, 2.0, limit), envelope);
        let hot = NodeTemps { end_winding_c: 183.0, stator_c: 183.0, rotor_c: 150.0 };
        assert_eq!(c.largest_torque_below(Critical::EndWinding, &hot, &m, envelope, 2.0, limit), 0.0);
    }

    #[test]
    fn rotor_table_points_reach_the_rotor_critical_temperature() {
        let mut params = Params::default();
        params.plp.rotor.critical_c = 130.0;
        let tables = PlpTables::generate(&params);
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), 15_000.0);
        let t = tables.rotor();
        assert_eq!(t.component, Critical::Rotor);
        for i in [8, 30, 60] {
            let ss = steady_state(&motor, &net, t.torque_nm[i][0], t.speeds_rpm[i], t.inlets_c[0]).unwrap();
            assert!((ss.temps.rotor_c - 130.0).abs() < 1e-6, "n={}: {}", t.speeds_rpm[i], ss.temps.rotor_c);
            assert!((ss.losses.rotor - t.loss_w[i][0]).abs() < 1e-6);
        }
        // the rotor loss inverts to its torque
        let torque = motor.torque_for_rotor_loss(motor.rotor_loss(120.0, 9000.0), 9000.0);
        assert!((torque - 120.0).abs() < 1e-9, "{torque}");
    }

    #[test]
    fn settling_lowers_the_factor_only_above_its_target_and_recovers_slowly() {
        let params = Params::default();
        let mut c = DeratingController::new(Strategy::Plp, &params);
        let losses = MeasuredLosses { end_winding_w: 2000.0, rotor_w: 300.0 };
        for _ in 0..1000 {
            c.record(&measured(5000.0, 177.0), &losses, 0.01);
        }
        assert_eq!(c.settle_factor(Critical::EndWinding), 1.0, "below the target (178 degC) nothing moves");
        for _ in 0..1000 {
            c.record(&measured(5000.0, 179.0), &losses, 0.01);
        }
        let lowered = c.settle_factor(Critical::EndWinding);
        let expected = 1.0 - params.plp.settle.rate_down * 1.0 * 10.0;
        assert!((lowered - expected).abs() < 1e-9, "{lowered} vs {expected}");
        // back below the target, the window still holds the peak: no recovery yet
        for _ in 0..100 {
            c.record(&measured(5000.0, 170.0), &losses, 0.01);
        }
        assert_eq!(c.settle_factor(Critical::EndWinding), lowered);
        assert_eq!(c.settle_factor(Critical::Rotor), 1.0, "the rotor never came near its limit");
    }

    #[test]
    fn nonsense_critical_temperatures_give_a_table_not_a_hang() {
        let mut params = Params::default();
        for critical in [f64::NAN, 6000.0, -300.0] {
            params.plp.critical_c = critical;
            params.plp.last_resort = BasicParams { start_c: critical - 1.0, end_c: critical };
            let motor = Motor::new(params.motor.clone());
            let net = ThermalNetwork::new(params.thermal.clone(), 15_000.0);
            let table = EnduranceTable::generate(&motor, &net, &params.plp);
            assert_eq!(table.speeds_rpm.len(), 61, "critical {critical}");
        }
    }
}
