//! The 4-node lumped-parameter thermal network (paper 2.3, Fig. 3).
//!
//! Node 1 is the coolant at the inlet temperature (infinite capacity); nodes 2, 3, 4 are the
//! end windings, the stator (iron + slot copper) and the rotor (iron + magnets). With the
//! losses held over a step the network is a linear ODE C x' = -G x + g T1 + P, which is
//! stepped exactly: x(h) = x* + exp(-C^-1 G h) (x(0) - x*), with x* the steady state,
//! summed as a series to rounding (see `exact_step`): stable for any step, no ODE solver.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, DimName, Matrix3, OMatrix, OVector, Vector3};

use crate::motor::{CopperTemps, Motor, NodeLosses};
use crate::params::ThermalParams;
use crate::sensor::EndWindingSensor;
use crate::Error;

/// Temperatures of the three dynamic nodes \[degC\].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NodeTemps {
    pub end_winding_c: f64,
    pub stator_c: f64,
    pub rotor_c: f64,
}

impl NodeTemps {
    pub fn uniform(t_c: f64) -> Self {
        Self { end_winding_c: t_c, stator_c: t_c, rotor_c: t_c }
    }
    fn to_vector(self) -> Vector3<f64> {
        Vector3::new(self.end_winding_c, self.stator_c, self.rotor_c)
    }
    fn from_vector(v: Vector3<f64>) -> Self {
        Self { end_winding_c: v[0], stator_c: v[1], rotor_c: v[2] }
    }
    pub fn copper(&self) -> CopperTemps {
        CopperTemps { end_winding_c: self.end_winding_c, stator_c: self.stator_c }
    }
    pub fn max_with(&self, other: &NodeTemps) -> NodeTemps {
        NodeTemps {
            end_winding_c: self.end_winding_c.max(other.end_winding_c),
            stator_c: self.stator_c.max(other.stator_c),
            rotor_c: self.rotor_c.max(other.rotor_c),
        }
    }
}

#[derive(Debug, Clone)]
pub struct ThermalNetwork {
    pub p: ThermalParams,
    max_speed_rpm: f64,
}

impl ThermalNetwork {
    pub fn new(p: ThermalParams, max_speed_rpm: f64) -> Self {
        Self { p, max_speed_rpm }
    }

    /// Air-gap resistance, linear in speed from R34_l at 0 rpm to R34_h at n_max \[K/W\].
    pub fn r34(&self, speed_rpm: f64) -> f64 {
        let x = (speed_rpm.abs() / self.max_speed_rpm).min(1.0);
        self.p.r34_low + (self.p.r34_high - self.p.r34_low) * x
    }

    /// Conductance matrix G and the coolant coupling vector g (so that G x* = g T1 + P).
    fn conductances(&self, speed_rpm: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let g12 = 1.0 / self.p.r12;
        let g13 = 1.0 / self.p.r13;
        let g23 = 1.0 / self.p.r23;
        let g34 = 1.0 / self.r34(speed_rpm);
        #[rustfmt::skip]
        let g = Matrix3::new(
            g12 + g23, -g23,            0.0,
            -g23,      g13 + g23 + g34, -g34,
            0.0,       -g34,            g34,
        );
        (g, Vector3::new(g12, g13, 0.0))
    }

    fn capacities(&self) -> Vector3<f64> {
        Vector3::new(self.p.c2, self.p.c3, self.p.c4)
    }

    /// The same network with the end windings' heat capacity scaled by `factor` (the plant
    /// as the estimator believes it, where its capacity differs from the model's).
    pub fn with_end_winding_capacity(&self, factor: f64) -> Self {
        let mut scaled = self.clone();
        scaled.p.c2 *= factor;
        scaled
    }

    /// Steady state for fixed losses \[degC\].
    pub fn steady_state_fixed(&self, losses: &NodeLosses, speed_rpm: f64, inlet_c: f64) -> NodeTemps {
        let (g, coupling) = self.conductances(speed_rpm);
        let rhs = coupling * inlet_c + losses_vector(losses);
        // G is symmetric positive definite whenever every resistance is positive.
        let x = g.cholesky().expect("conductance matrix is positive definite").solve(&rhs);
        NodeTemps::from_vector(x)
    }

    /// Advances `temps` by `h` seconds with the losses, speed and inlet held constant.
    pub fn step(&self, temps: &mut NodeTemps, losses: &NodeLosses, speed_rpm: f64, inlet_c: f64, h: f64) {
        let (g, coupling) = self.conductances(speed_rpm);
        let mut x = temps.to_vector();
        exact_step(&g, &(coupling * inlet_c + losses_vector(losses)), &self.capacities(), &mut x, h);
        *temps = NodeTemps::from_vector(x);
    }

    /// Time derivative of the node temperatures \[K/s\] (for reference solvers and tests).
    pub fn derivative(&self, temps: &NodeTemps, losses: &NodeLosses, speed_rpm: f64, inlet_c: f64) -> [f64; 3] {
        let (g, coupling) = self.conductances(speed_rpm);
        let x = temps.to_vector();
        let flow = coupling * inlet_c + losses_vector(losses) - g * x;
        let c = self.capacities();
        [flow[0] / c[0], flow[1] / c[1], flow[2] / c[2]]
    }
}

/// One exact step of any lumped network C x' = rhs - G x with `rhs` (heat sources and the
/// coupling to fixed-temperature nodes) held over the step. With A = C^-1 G and b = C^-1 rhs
/// the step is the affine map x -> exp(-A h) x + (I - exp(-A h)) A^-1 b, summed here as its
/// Taylor series until a further term no longer changes the sum in f64, so the result is
/// the exact solution to rounding. A communication step is short against the network's
/// time constants (|A h| is about 0.01 at 10 ms): a handful of matrix-vector products. A
/// long step (|A h| > 1/2) sums the map over h / 2^s and squares it s times, so any step
/// is exact and stable. G needs no factorisation, the eigenvalues need not be found.
pub fn exact_step<D>(g: &OMatrix<f64, D, D>, rhs: &OVector<f64, D>, capacities: &OVector<f64, D>, x: &mut OVector<f64, D>, h: f64)
where
    D: DimName,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let inv_c = capacities.map(|c| 1.0 / c);
    let a = OMatrix::<f64, D, D>::from_fn(|i, j| g[(i, j)] * inv_c[i]);
    let b = rhs.component_mul(&inv_c);
    // The infinity norm bounds every term's shrinking factor |A h| / k.
    let norm = a.row_iter().map(|row| row.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max) * h.abs();
    if norm <= MAX_TAYLOR_NORM {
        *x = taylor_action(&a, &b, x, h);
        return;
    }
    // Up to 2^1000: any finite step (1e30 s, say) reaches the steady state without overflow.
    let squarings = (norm / MAX_TAYLOR_NORM).log2().ceil().clamp(1.0, 1000.0) as i32;
    let (mut e, mut d) = taylor_map(&a, &b, h / 2f64.powi(squarings));
    for _ in 0..squarings {
        d = &e * &d + &d;
        e = &e * &e;
    }
    *x = &e * &*x + d;
}

/// Largest |A h| the Taylor sums take directly: each term is at most half the one before.
const MAX_TAYLOR_NORM: f64 = 0.5;
/// A bound the sums never reach: at |A h| <= 1/2 the 30th term is below 1e-40 of the first.
const MAX_TAYLOR_TERMS: i32 = 40;

/// x(h) = x + sum over k >= 1 of h^k / k! (-A)^(k-1) (b - A x): the exact solution's series.
fn taylor_action<D>(a: &OMatrix<f64, D, D>, b: &OVector<f64, D>, x: &OVector<f64, D>, h: f64) -> OVector<f64, D>
where
    D: DimName,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let mut term = (b - a * x) * h;
    let mut sum = x.clone();
    for k in 2..=MAX_TAYLOR_TERMS {
        let next = &sum + &term;
        if next == sum {
            break;
        }
        sum = next;
        term = (a * &term) * (-h / k as f64);
    }
    sum
}

/// The step's affine map x -> E x + d over h (|A h| <= 1/2), each part by its Taylor series.
fn taylor_map<D>(a: &OMatrix<f64, D, D>, b: &OVector<f64, D>, h: f64) -> (OMatrix<f64, D, D>, OVector<f64, D>)
where
    D: DimName,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let minus_ah = a * -h;
    let mut e = OMatrix::<f64, D, D>::identity();
    let mut d = OVector::<f64, D>::zeros();
    let (mut e_term, mut d_term) = (e.clone(), b * h);
    for k in 1..=MAX_TAYLOR_TERMS {
        e_term = &e_term * &minus_ah / k as f64;
        let (next_e, next_d) = (&e + &e_term, &d + &d_term);
        if next_e == e && next_d == d {
            break;
        }
        (e, d) = (next_e, next_d);
        d_term = &minus_ah * &d_term / (k + 1) as f64;
    }
    (e, d)
}

fn losses_vector(l: &NodeLosses) -> Vector3<f64> {
    Vector3::new(l.end_winding, l.stator, l.rotor)
}

/// Temperatures a lumped network of a motor can mean (copper melts at 1085 degC): a run
/// whose nodes leave them has left the model, in-process or through the FMU alike \[degC\].
pub const MAX_TEMPERATURE_C: f64 = 1e4;

impl NodeTemps {
    /// Why these temperatures are outside the model's range, if they are.
    pub fn out_of_range(&self) -> Option<String> {
        let all = [self.end_winding_c, self.stator_c, self.rotor_c];
        (!all.iter().all(|t| t.is_finite() && t.abs() < MAX_TEMPERATURE_C)).then(|| {
            format!(
                "the node temperatures left the model's range (|T| < {MAX_TEMPERATURE_C:e} degC): end windings {:e}, stator {:e}, rotor {:e} degC",
                self.end_winding_c, self.stator_c, self.rotor_c
            )
        })
    }
}

/// The motor as a thermal component: loss model + network + node temperatures, and the
/// end-winding sensor a car reads them through.
#[derive(Debug, Clone)]
pub struct MotorThermal {
    pub motor: Motor,
    pub network: ThermalNetwork,
    pub temps: NodeTemps,
    pub sensor: EndWindingSensor,
}

impl MotorThermal {
    pub fn new(params: &crate::Params) -> Self {
        Self {
            motor: Motor::new(params.motor.clone()),
            network: ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm),
            temps: NodeTemps::uniform(params.sim.initial_temp_c),
            sensor: EndWindingSensor::new(&params.sensor, params.sim.initial_temp_c),
        }
    }

    /// Advances the nodes by `h` with these losses held, and the sensor with them.
    pub fn advance(&mut self, losses: &NodeLosses, speed_rpm: f64, inlet_c: f64, h: f64) {
        let start_c = self.temps.end_winding_c;
        self.network.step(&mut self.temps, losses, speed_rpm, inlet_c, h);
        self.sensor.step(start_c, self.temps.end_winding_c, h);
    }

    /// Losses at the node temperatures now (the start of the step) \[W\].
    pub fn losses(&self, torque: f64, speed_rpm: f64) -> NodeLosses {
        self.motor.losses(torque, speed_rpm, self.temps.copper())
    }

    /// Advances the node temperatures by `h` with the operating point held.
    pub fn step(&mut self, torque: f64, speed_rpm: f64, inlet_c: f64, h: f64) {
        let losses = self.losses(torque, speed_rpm);
        self.advance(&losses, speed_rpm, inlet_c, h);
    }
}

/// Steady operating point with the copper losses at their own steady temperatures.
#[derive(Debug, Clone, Copy)]
pub struct SteadyState {
    pub temps: NodeTemps,
    pub losses: NodeLosses,
    pub iterations: usize,
}

/// Steady state at a constant operating point, iterating the copper resistance's temperature
/// dependence to convergence (1e-10 K). Fails on thermal runaway (no finite fixed point).
pub fn steady_state(motor: &Motor, net: &ThermalNetwork, torque: f64, speed_rpm: f64, inlet_c: f64) -> Result<SteadyState, Error> {
    let mut temps = NodeTemps::uniform(inlet_c);
    for iterations in 1..=500 {
        let losses = motor.losses(torque, speed_rpm, temps.copper());
        let next = net.steady_state_fixed(&losses, speed_rpm, inlet_c);
        let change = (next.to_vector() - temps.to_vector()).abs().max();
        temps = next;
        if !change.is_finite() || temps.end_winding_c > 1e5 {
            break;
        }
        if change < 1e-10 {
            let losses = motor.losses(torque, speed_rpm, temps.copper());
            return Ok(SteadyState { temps, losses, iterations });
        }
    }
    Err(Error::ThermalRunaway { torque, speed_rpm })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::MotorParams;

    fn network() -> ThermalNetwork {
        ThermalNetwork::new(ThermalParams::default(), 15_000.0)
    }

    fn rk4(net: &ThermalNetwork, temps: NodeTemps, losses: &NodeLosses, n: f64, inlet: f64, h: f64, steps: usize) -> NodeTemps {
        let mut x = [temps.end_winding_c, temps.stator_c, temps.rotor_c];
        let dt = h / steps as f64;
        let f = |x: [f64; 3]| net.derivative(&NodeTemps { end_winding_c: x[0], stator_c: x[1], rotor_c: x[2] }, losses, n, inlet);
        let add = |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
        for _ in 0..steps {
            let k1 = f(x);
            let k2 = f(add(x, k1, dt / 2.0));
            let k3 = f(add(x, k2, dt / 2.0));
            let k4 = f(add(x, k3, dt));
            for i in 0..3 {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        NodeTemps { end_winding_c: x[0], stator_c: x[1], rotor_c: x[2] }
    }

    #[test]
    fn exact_step_matches_fine_rk4() {
        let net = network();
        let losses = NodeLosses { end_winding: 3000.0, stator: 4000.0, rotor: 600.0 };
        let start = NodeTemps { end_winding_c: 80.0, stator_c: 70.0, rotor_c: 90.0 };
        for &h in &[0.01, 1.0, 30.0, 300.0] {
            let mut exact = start;
            net.step(&mut exact, &losses, 9000.0, 65.0, h);
            // RK4 with 2 ms substeps: local error far below 1e-6 K over these horizons
            let reference = rk4(&net, start, &losses, 9000.0, 65.0, h, ((h / 2e-3).ceil() as usize).max(10));
            for (a, b) in
                [(exact.end_winding_c, reference.end_winding_c), (exact.stator_c, reference.stator_c), (exact.rotor_c, reference.rotor_c)]
            {
                assert!((a - b).abs() < 1e-6, "h={h}: {a} vs {b}");
            }
        }
    }

    /// A long step (summed over h / 2^s, then squared) and many short ones (the series
    /// applied to the state directly) are the same exact solution.
    #[test]
    fn long_and_short_steps_agree() {
        let net = network();
        let losses = NodeLosses { end_winding: 2500.0, stator: 3500.0, rotor: 500.0 };
        let start = NodeTemps { end_winding_c: 90.0, stator_c: 75.0, rotor_c: 80.0 };
        let mut long = start;
        net.step(&mut long, &losses, 7000.0, 65.0, 20.0);
        let mut short = start;
        for _ in 0..2000 {
            net.step(&mut short, &losses, 7000.0, 65.0, 0.01);
        }
        for (a, b) in [(long.end_winding_c, short.end_winding_c), (long.stator_c, short.stator_c), (long.rotor_c, short.rotor_c)] {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn one_node_analytic_case() {
        // Huge stator and rotor capacities freeze them at the inlet temperature, leaving the
        // end winding as a first-order lag with R = R12 || R23 and C = C2.
        let p = ThermalParams { c3: 1e30, c4: 1e30, ..ThermalParams::default() };
        let net = ThermalNetwork::new(p.clone(), 15_000.0);
        let losses = NodeLosses { end_winding: 2000.0, stator: 0.0, rotor: 0.0 };
        let r = p.r12 * p.r23 / (p.r12 + p.r23);
        let tau = r * p.c2;
        let mut temps = NodeTemps::uniform(65.0);
        net.step(&mut temps, &losses, 0.0, 65.0, 50.0);
        let expected = 65.0 + 2000.0 * r * (1.0 - (-50.0f64 / tau).exp());
        assert!((temps.end_winding_c - expected).abs() < 1e-9, "{} vs {expected}", temps.end_winding_c);
        assert!((temps.stator_c - 65.0).abs() < 1e-9);
    }

    #[test]
    fn large_step_lands_on_steady_state() {
        let net = network();
        let losses = NodeLosses { end_winding: 1500.0, stator: 2500.0, rotor: 300.0 };
        let mut temps = NodeTemps::uniform(65.0);
        net.step(&mut temps, &losses, 5000.0, 65.0, 1e6);
        let steady = net.steady_state_fixed(&losses, 5000.0, 65.0);
        assert!((temps.end_winding_c - steady.end_winding_c).abs() < 1e-9);
    }

    #[test]
    fn steady_state_matches_direct_linear_solve() {
        let motor = Motor::new(MotorParams::default());
        let net = network();
        let (torque, speed, inlet) = (180.0, 6000.0, 65.0);
        let ss = steady_state(&motor, &net, torque, speed, inlet).unwrap();
        // Copper losses are affine in temperature: P = a (1 + alpha (T - 20)); move the
        // temperature-dependent part to the left-hand side and solve once.
        let mp = &motor.p;
        let i2 = motor.current_squared(torque, speed);
        let a_ew = mp.end_winding_share * 3.0 * mp.resistance_20c * i2;
        let a_slot = (1.0 - mp.end_winding_share) * 3.0 * mp.resistance_20c * i2;
        let alpha = mp.copper_temp_coefficient;
        let iron_and_magnets = motor.losses(torque, speed, CopperTemps::uniform(20.0));
        let fixed_stator = iron_and_magnets.stator - a_slot;
        let (mut g, coupling) = net.conductances(speed);
        g[(0, 0)] -= a_ew * alpha;
        g[(1, 1)] -= a_slot * alpha;
        let rhs = coupling * inlet
            + Vector3::new(a_ew * (1.0 - 20.0 * alpha), fixed_stator + a_slot * (1.0 - 20.0 * alpha), iron_and_magnets.rotor);
        let x = g.lu().solve(&rhs).unwrap();
        assert!((ss.temps.end_winding_c - x[0]).abs() < 1e-8, "{} vs {}", ss.temps.end_winding_c, x[0]);
        assert!((ss.temps.stator_c - x[1]).abs() < 1e-8);
        assert!((ss.temps.rotor_c - x[2]).abs() < 1e-8);
    }

    #[test]
    fn runaway_is_an_error_not_a_hang() {
        let motor = Motor::new(MotorParams::default());
        let p = ThermalParams { r12: 50.0, r23: 50.0, ..ThermalParams::default() };
        let net = ThermalNetwork::new(p, 15_000.0);
        assert!(steady_state(&motor, &net, 250.0, 1000.0, 65.0).is_err());
    }
}
