//! The endurable-loss tables of PLP (paper 3.3.1, Fig. 6): per critical component, the loss
//! it endures at steady state for each speed and coolant inlet temperature, found by root
//! finding on the thermal model's steady states.

use serde::Serialize;

use super::Critical;
use crate::motor::Motor;
use crate::params::{Params, PlpParams};
use crate::thermal::{steady_state, ThermalNetwork};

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
                .map(|&inlet| match critical_torque(component, motor, net, n, inlet, critical_c) {
                    // A rotor whose own loss the torque does not change (standstill) is heated
                    // through the stator only: its loss says nothing of what it endures.
                    Some(torque) if component == Critical::Rotor && motor.torque_for_rotor_loss(1.0, n).is_infinite() => {
                        (f64::INFINITY, torque)
                    }
                    Some(torque) => {
                        let loss = match component {
                            Critical::EndWinding => motor.end_winding_loss(torque, n, critical_c),
                            Critical::Rotor => motor.rotor_loss(torque, n),
                        };
                        (loss, torque)
                    }
                    None => (f64::INFINITY, f64::INFINITY),
                })
                .unzip();
            loss_w.push(losses);
            torque_nm.push(torques);
        }
        fill_unreachable(&mut loss_w);
        Self { component, speeds_rpm, inlets_c, loss_w, torque_nm, critical_c }
    }

    /// Bilinear interpolation, clamped to the grid's edges \[W\].
    pub fn endurable_loss(&self, speed_rpm: f64, inlet_c: f64) -> f64 {
        let (i0, i1, u) = locate(&self.speeds_rpm, speed_rpm.abs());
        let (j0, j1, w) = locate(&self.inlets_c, inlet_c);
        let at = |a: usize, b: usize| self.loss_w[a][b];
        if [at(i0, j0), at(i0, j1), at(i1, j0), at(i1, j1)].iter().any(|v| v.is_infinite()) {
            return f64::INFINITY;
        }
        let lo = at(i0, j0) + (at(i0, j1) - at(i0, j0)) * w;
        let hi = at(i1, j0) + (at(i1, j1) - at(i1, j0)) * w;
        lo + (hi - lo) * u
    }
}

/// The tables PLP derates with, made once per motor and thermal parameters: the end
/// windings' (the rotor is held by the guard and its last resort; `EnduranceTable::
/// generate_for` still makes a rotor table, for inspection).
#[derive(Debug)]
pub struct PlpTables {
    pub end_winding: EnduranceTable,
}

impl PlpTables {
    pub fn generate(params: &Params) -> Self {
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
        Self { end_winding: EnduranceTable::generate_for(Critical::EndWinding, &motor, &net, &params.plp) }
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

/// Where no torque brings the component to its critical temperature, or its own loss does
/// not depend on the torque (the rotor at standstill), the endurable loss is the one at the nearest speed
/// that has a value: what the component can shed hardly changes with speed, and a limit of
/// 0 W there would allow no torque at all (a car that can never pull away).
fn fill_unreachable(loss_w: &mut [Vec<f64>]) {
    let columns = loss_w.first().map_or(0, Vec::len);
    for j in 0..columns {
        let finite: Vec<usize> = (0..loss_w.len()).filter(|&i| loss_w[i][j].is_finite()).collect();
        for i in 0..loss_w.len() {
            if loss_w[i][j].is_infinite() {
                if let Some(&nearest) = finite.iter().min_by_key(|&&k| k.abs_diff(i)) {
                    loss_w[i][j] = loss_w[nearest][j];
                }
            }
        }
    }
}

/// The torque whose steady temperature of `component` equals `critical_c` (Illinois regula
/// falsi), None where no torque reaches it; every loop is bounded, so nonsense parameters
/// end with a value, never a hang.
fn critical_torque(component: Critical, motor: &Motor, net: &ThermalNetwork, speed_rpm: f64, inlet_c: f64, critical_c: f64) -> Option<f64> {
    let excess = |torque: f64| match steady_state(motor, net, torque, speed_rpm, inlet_c) {
        Ok(ss) => component.temperature(&ss.temps) - critical_c,
        Err(_) => f64::INFINITY,
    };
    let (mut lo, mut f_lo) = (0.0, excess(0.0));
    if f_lo.is_nan() || f_lo >= 0.0 {
        return Some(0.0);
    }
    let mut hi = motor.p.max_torque;
    let mut f_hi = excess(hi);
    let mut doublings = 0;
    while f_hi < 0.0 {
        if doublings == MAX_BRACKET_DOUBLINGS {
            // The component never reaches its critical temperature: no torque limit.
            return None;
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
        return Some(lo);
    }
    let mut side = 0i8;
    for _ in 0..200 {
        let x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        let f = excess(x);
        if f.abs() < 1e-9 || hi - lo < 1e-12 * hi {
            return Some(x);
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
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn rotor_table_points_reach_the_rotor_critical_temperature() {
        let mut params = Params::default();
        params.plp.rotor.critical_c = 130.0;
        let motor = Motor::new(params.motor.clone());
        let net = ThermalNetwork::new(params.thermal.clone(), 15_000.0);
        let t = &EnduranceTable::generate_for(Critical::Rotor, &motor, &net, &params.plp);
        assert_eq!(t.component, Critical::Rotor);
        for i in [8, 30, 60] {
            let ss = steady_state(&motor, &net, t.torque_nm[i][0], t.speeds_rpm[i], t.inlets_c[0]).unwrap();
            assert!((ss.temps.rotor_c - 130.0).abs() < 1e-6, "n={}: {}", t.speeds_rpm[i], ss.temps.rotor_c);
            assert!((ss.losses.rotor - t.loss_w[i][0]).abs() < 1e-6);
        }
        // At standstill no torque heats the rotor: its endurable loss is its neighbour's,
        // not 0 W (which allowed no torque, for ever).
        assert_eq!(t.loss_w[0][0], t.loss_w[1][0]);
        assert!(t.loss_w[0][0] > 0.0);
        assert_eq!(motor.torque_for_rotor_loss(t.loss_w[0][0], 0.0), f64::INFINITY);
        // the rotor loss inverts to its torque
        let torque = motor.torque_for_rotor_loss(motor.rotor_loss(120.0, 9000.0), 9000.0);
        assert!((torque - 120.0).abs() < 1e-9, "{torque}");
    }

    #[test]
    fn nonsense_critical_temperatures_give_a_table_not_a_hang() {
        let mut params = Params::default();
        for critical in [f64::NAN, 6000.0, -300.0] {
            params.plp.critical_c = critical;
            params.plp.last_resort = crate::params::LastResortParams { start_c: critical - 1.0, end_c: critical };
            let motor = Motor::new(params.motor.clone());
            let net = ThermalNetwork::new(params.thermal.clone(), 15_000.0);
            let table = EnduranceTable::generate(&motor, &net, &params.plp);
            assert_eq!(table.speeds_rpm.len(), 61, "critical {critical}");
        }
    }
}
