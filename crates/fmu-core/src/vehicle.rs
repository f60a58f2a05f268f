//! Combined forward-backward longitudinal vehicle model (paper 2.2, Fig. 1).
//!
//! Every step starts backward: the torque that would follow the desired profile. If the
//! allowed band cannot deliver it, the step runs forward from the allowed torque instead.

use crate::params::{rad_s_to_rpm, Params, VehicleParams};
use crate::profile::SpeedProfile;
use crate::track::Track;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepMode {
    /// The car follows the profile with the torque it needs.
    Backward,
    /// The allowed positive torque is too small: the car accelerates with it.
    Forward,
    /// The allowed negative torque is too small: friction brakes do the rest.
    FrictionBraking,
}

/// What one step of length dt will do, computed from the state and the allowed torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepPlan {
    pub motor_torque: f64,
    pub end_speed: f64,
    pub desired_end_speed: f64,
    pub mode: StepMode,
    pub dt: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VehicleState {
    /// Distance driven since the start \[m\].
    pub distance: f64,
    /// Speed \[m/s\].
    pub speed: f64,
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    pub p: VehicleParams,
    gear_ratio: f64,
    profile: SpeedProfile,
    state: VehicleState,
    /// v_des at the current distance, kept with the state: each step needs it twice (the
    /// plan's first target and the recorded row).
    desired_speed: f64,
}

impl Vehicle {
    /// A flying start at v_des(0).
    pub fn new(params: &Params, track: &Track) -> Self {
        let profile = SpeedProfile::new(track, &params.profile, &params.vehicle);
        let speed = profile.speed_at(0.0);
        Self {
            p: params.vehicle.clone(),
            gear_ratio: params.gear_ratio(),
            profile,
            state: VehicleState { distance: 0.0, speed },
            desired_speed: speed,
        }
    }

    pub fn state(&self) -> VehicleState {
        self.state
    }

    pub fn set_state(&mut self, state: VehicleState) {
        self.state = state;
        self.desired_speed = self.profile.speed_at(state.distance);
    }

    pub fn profile(&self) -> &SpeedProfile {
        &self.profile
    }

    pub fn lap_length(&self) -> f64 {
        self.profile.lap_length()
    }

    pub fn gear_ratio(&self) -> f64 {
        self.gear_ratio
    }

    /// Motor speed \[rpm\] at the current vehicle speed.
    pub fn motor_speed_rpm(&self) -> f64 {
        rad_s_to_rpm(self.state.speed / self.p.wheel_radius * self.gear_ratio)
    }

    pub fn desired_speed(&self) -> f64 {
        self.desired_speed
    }

    /// Aerodynamic drag plus rolling resistance at speed v \[N\].
    pub fn driving_resistance(&self, v: f64) -> f64 {
        0.5 * self.p.air_density * self.p.cd_a * v * v + self.p.rolling_resistance * self.p.mass * self.p.gravity
    }

    /// Motor torque that produces a wheel force \[N*m\]: efficiency divides when motoring.
    fn motor_torque_for_force(&self, force: f64) -> f64 {
        let wheel_torque = force * self.p.wheel_radius;
        let eta = self.p.gearbox_efficiency;
        if wheel_torque >= 0.0 {
            wheel_torque / self.gear_ratio / eta
        } else {
            wheel_torque * eta / self.gear_ratio
        }
    }

    fn force_for_motor_torque(&self, torque: f64) -> f64 {
        let eta = self.p.gearbox_efficiency;
        let wheel_torque = if torque >= 0.0 { torque * self.gear_ratio * eta } else { torque * self.gear_ratio / eta };
        wheel_torque / self.p.wheel_radius
    }

    /// Plans a step of `dt` seconds within the allowed torque band \[negative, positive\].
    pub fn plan(&self, positive: f64, negative: f64, dt: f64) -> StepPlan {
        let VehicleState { distance: s, speed: v } = self.state;
        // Target: the desired speed where the step will end (two fixed-point iterations).
        let mut target = self.desired_speed;
        for _ in 0..2 {
            target = self.profile.speed_at(s + 0.5 * (v + target) * dt);
        }
        let m_eff = self.p.effective_mass();
        let resistance = self.driving_resistance(v);
        let required = self.motor_torque_for_force(m_eff * (target - v) / dt + resistance);
        let (motor_torque, end_speed, mode) = if required > positive {
            let accel = (self.force_for_motor_torque(positive) - resistance) / m_eff;
            (positive, (v + accel * dt).max(0.0), StepMode::Forward)
        } else if required < negative {
            (negative, target, StepMode::FrictionBraking)
        } else {
            (required, target, StepMode::Backward)
        };
        StepPlan { motor_torque, end_speed, desired_end_speed: target, mode, dt }
    }

    /// Carries a plan out: trapezoidal distance update.
    pub fn apply(&mut self, plan: &StepPlan) {
        let distance = self.distance_after(plan);
        self.set_state(VehicleState { distance, speed: plan.end_speed });
    }

    /// Where the car is once `plan` is applied \[m\].
    pub fn distance_after(&self, plan: &StepPlan) -> f64 {
        self.state.distance + 0.5 * (self.state.speed + plan.end_speed) * plan.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gear_maps_top_speed_to_max_motor_speed() {
        let params = Params::default();
        let mut v = Vehicle::new(&params, &Track::default_circuit());
        v.set_state(VehicleState { distance: 0.0, speed: 200.0 / 3.6 });
        assert!((v.motor_speed_rpm() - 15_000.0).abs() < 1e-9);
    }

    #[test]
    fn unlimited_band_follows_the_profile_and_tight_band_goes_forward() {
        let params = Params::default();
        let v = Vehicle::new(&params, &Track::default_circuit());
        let free = v.plan(1e9, -1e9, 0.01);
        assert_eq!(free.mode, StepMode::Backward);
        assert_eq!(free.end_speed, free.desired_end_speed);
        // coasting with no torque at all: slower than the profile on the main straight
        let coast = v.plan(0.0, 0.0, 0.01);
        assert!(coast.end_speed < v.state().speed);
    }
}
