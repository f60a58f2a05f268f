//! Motor torque envelope and loss model: copper (temperature dependent), iron, magnet.

use crate::params::{rpm_to_rad_s, MotorParams};

/// Losses at one operating point, split by where they heat the motor \[W\].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NodeLosses {
    /// End-winding copper loss (into node 2).
    pub end_winding: f64,
    /// Slot copper + stator share of the iron loss (into node 3).
    pub stator: f64,
    /// Rotor share of the iron loss + magnet loss (into node 4).
    pub rotor: f64,
}

impl NodeLosses {
    pub fn total(&self) -> f64 {
        self.end_winding + self.stator + self.rotor
    }
}

/// Temperatures the copper losses are evaluated at \[degC\].
#[derive(Debug, Clone, Copy)]
pub struct CopperTemps {
    pub end_winding_c: f64,
    pub stator_c: f64,
}

impl CopperTemps {
    pub fn uniform(t_c: f64) -> Self {
        Self { end_winding_c: t_c, stator_c: t_c }
    }
}

#[derive(Debug, Clone)]
pub struct Motor {
    pub p: MotorParams,
    base_speed_rpm: f64,
}

impl Motor {
    pub fn new(p: MotorParams) -> Self {
        let base_speed_rpm = p.max_power / p.max_torque * 30.0 / std::f64::consts::PI;
        Self { p, base_speed_rpm }
    }

    /// Base speed \[rpm\]: where maximum torque meets maximum power.
    pub fn base_speed_rpm(&self) -> f64 {
        self.base_speed_rpm
    }

    /// T_max(n) = min(T_max, P_max / omega) \[N*m\].
    pub fn max_torque(&self, speed_rpm: f64) -> f64 {
        let omega = rpm_to_rad_s(speed_rpm.abs());
        if omega * self.p.max_torque <= self.p.max_power {
            self.p.max_torque
        } else {
            self.p.max_power / omega
        }
    }

    /// Field-weakening current above base speed \[A rms\].
    fn field_weakening_current(&self, speed_rpm: f64) -> f64 {
        let n = speed_rpm.abs();
        if n <= self.base_speed_rpm {
            return 0.0;
        }
        let nb = self.base_speed_rpm;
        self.p.field_weakening_current * (1.0 - nb / n) / (1.0 - nb / self.p.max_speed_rpm)
    }

    /// I_q^2 + I_d^2 \[A^2\].
    pub fn current_squared(&self, torque: f64, speed_rpm: f64) -> f64 {
        let t = torque.abs();
        let iq = t / self.p.torque_constant;
        let id = self.field_weakening_current(speed_rpm) * (0.3 + 0.7 * t / self.max_torque(speed_rpm));
        iq * iq + id * id
    }

    /// Three-phase copper loss per A^2 at a copper temperature \[W/A^2\].
    fn copper_coefficient(&self, copper_c: f64) -> f64 {
        3.0 * self.p.resistance_20c * (1.0 + self.p.copper_temp_coefficient * (copper_c - 20.0))
    }

    /// End-winding copper loss at a copper temperature \[W\].
    pub fn end_winding_loss(&self, torque: f64, speed_rpm: f64, copper_c: f64) -> f64 {
        self.p.end_winding_share * self.copper_coefficient(copper_c) * self.current_squared(torque, speed_rpm)
    }

    pub fn losses(&self, torque: f64, speed_rpm: f64, temps: CopperTemps) -> NodeLosses {
        let i2 = self.current_squared(torque, speed_rpm);
        let share = self.p.end_winding_share;
        let end_winding = share * self.copper_coefficient(temps.end_winding_c) * i2;
        let slot = (1.0 - share) * self.copper_coefficient(temps.stator_c) * i2;
        let x = speed_rpm.abs() / self.p.max_speed_rpm;
        let load = torque.abs() / self.p.max_torque;
        let iron = (self.p.iron_loss_linear * x + self.p.iron_loss_quadratic * x * x) * (0.7 + 0.3 * load);
        let magnet = self.magnet_loss(torque, speed_rpm);
        let f_fe = self.p.iron_stator_share;
        NodeLosses { end_winding, stator: slot + f_fe * iron, rotor: (1.0 - f_fe) * iron + magnet }
    }

    /// Heat into the rotor \[W\]: its share of the iron loss and the magnet loss.
    pub fn rotor_loss(&self, torque: f64, speed_rpm: f64) -> f64 {
        self.losses(torque, speed_rpm, CopperTemps::uniform(20.0)).rotor
    }

    /// The torque magnitude \[N*m\] whose rotor loss equals `loss` (not limited to T_max(n)):
    /// the rotor loss is affine in |T|; 0 below its zero-torque value, infinite where the
    /// torque does not change it (standstill).
    pub fn torque_for_rotor_loss(&self, loss: f64, speed_rpm: f64) -> f64 {
        let at_zero = self.rotor_loss(0.0, speed_rpm);
        let slope = (self.rotor_loss(self.p.max_torque, speed_rpm) - at_zero) / self.p.max_torque;
        // Checked first: at standstill the torque does not heat the rotor, whatever the loss.
        if slope <= 0.0 {
            return f64::INFINITY;
        }
        if loss <= at_zero {
            return 0.0;
        }
        (loss - at_zero) / slope
    }

    /// Magnet loss \[W\] (it heats the rotor).
    pub fn magnet_loss(&self, torque: f64, speed_rpm: f64) -> f64 {
        let x = speed_rpm.abs() / self.p.max_speed_rpm;
        self.p.magnet_loss * x * x * (0.5 + 0.5 * torque.abs() / self.p.max_torque)
    }

    /// Electrical power drawn \[W\]: mechanical power plus all losses (negative when regenerating).
    pub fn electrical_power(&self, torque: f64, speed_rpm: f64, losses: &NodeLosses) -> f64 {
        torque * rpm_to_rad_s(speed_rpm) + losses.total()
    }

    /// The torque magnitude \[N*m\] whose end-winding copper loss at `copper_c` equals `loss`
    /// (not limited to T_max(n)): the positive root of a quadratic in |T|.
    pub fn torque_for_end_winding_loss(&self, loss: f64, speed_rpm: f64, copper_c: f64) -> f64 {
        let k = self.p.end_winding_share * self.copper_coefficient(copper_c);
        let target = loss.max(0.0) / k;
        let i_fw = self.field_weakening_current(speed_rpm);
        let w = 0.7 * i_fw / self.max_torque(speed_rpm);
        let a = 1.0 / (self.p.torque_constant * self.p.torque_constant) + w * w;
        let b = 2.0 * 0.3 * i_fw * w;
        let c = (0.3 * i_fw) * (0.3 * i_fw) - target;
        if c >= 0.0 {
            return 0.0;
        }
        (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_meets_power_at_base_speed() {
        let m = Motor::new(MotorParams::default());
        assert!((m.base_speed_rpm() - 7868.7).abs() < 0.5, "{}", m.base_speed_rpm());
        assert_eq!(m.max_torque(1000.0), 250.0);
        let t = m.max_torque(15000.0);
        assert!((t * rpm_to_rad_s(15000.0) - 206e3).abs() < 1e-6);
    }

    #[test]
    fn loss_map_inverse_gives_back_the_loss() {
        let m = Motor::new(MotorParams::default());
        for &n in &[0.0, 3000.0, 7868.0, 9000.0, 15000.0] {
            for &t in &[5.0, 80.0, 250.0, 400.0] {
                for &temp in &[65.0, 180.0] {
                    let loss = m.end_winding_loss(t, n, temp);
                    let back = m.torque_for_end_winding_loss(loss, n, temp);
                    assert!((back - t).abs() < 1e-9 * t.max(1.0), "n={n} t={t}: {back}");
                    assert!((m.end_winding_loss(back, n, temp) - loss).abs() < 1e-9 * loss);
                }
            }
        }
        // below the zero-torque field-weakening loss there is no torque to give
        let floor = m.end_winding_loss(0.0, 15000.0, 180.0);
        assert!(floor > 0.0);
        assert_eq!(m.torque_for_end_winding_loss(0.5 * floor, 15000.0, 180.0), 0.0);
    }

    #[test]
    fn copper_loss_rises_with_temperature() {
        let m = Motor::new(MotorParams::default());
        let cold = m.losses(200.0, 5000.0, CopperTemps::uniform(20.0));
        let hot = m.losses(200.0, 5000.0, CopperTemps::uniform(180.0));
        let ratio = hot.end_winding / cold.end_winding;
        assert!((ratio - (1.0 + 0.00393 * 160.0)).abs() < 1e-12);
        assert!((cold.end_winding - 0.4 * 3.0 * 16.5e-3 * (200.0f64 / 0.625).powi(2)).abs() < 1e-9);
    }
}
