//! Desired velocity v_des(s): the quasi-steady-state lap of a far more powerful car (paper 2.2).
//!
//! Indexed by distance, so a slower car still brakes where the fast one did.

use crate::params::{ProfileParams, VehicleParams};
use crate::track::Track;

#[derive(Debug, Clone)]
pub struct SpeedProfile {
    lap_length: f64,
    cell: f64,
    /// Speed [m/s] at s = i * cell, i in 0..n (periodic: point n is point 0).
    speed: Vec<f64>,
}

impl SpeedProfile {
    pub fn new(track: &Track, profile: &ProfileParams, vehicle: &VehicleParams) -> Self {
        let lap_length = track.length();
        let n = ((lap_length / profile.grid_m).round() as usize).max(4);
        let cell = lap_length / n as f64;
        let v_cap = profile.max_speed_kmh / 3.6;
        let m_eff = vehicle.effective_mass();
        let limit: Vec<f64> = (0..n)
            .map(|i| {
                let k = track.curvature(i as f64 * cell).abs();
                if k > 0.0 { v_cap.min((profile.friction * vehicle.gravity / k).sqrt()) } else { v_cap }
            })
            .collect();
        // Three laps back to back so the middle one starts and ends on converged speeds.
        let total = 3 * n;
        let mut v: Vec<f64> = (0..total).map(|j| limit[j % n]).collect();
        v[0] = 0.0;
        for j in 1..total {
            let prev = v[j - 1];
            let accel = if prev > 0.0 { profile.max_acceleration.min(profile.power / (m_eff * prev)) } else { profile.max_acceleration };
            v[j] = v[j].min((prev * prev + 2.0 * accel * cell).sqrt());
        }
        for j in (0..total - 1).rev() {
            let next = v[j + 1];
            v[j] = v[j].min((next * next + 2.0 * profile.max_deceleration * cell).sqrt());
        }
        Self { lap_length, cell, speed: v[n..2 * n].to_vec() }
    }

    /// Desired speed [m/s] at distance `s` (any lap), linear between grid points.
    pub fn speed_at(&self, s: f64) -> f64 {
        let x = self.position_in_lap(s) / self.cell;
        let last = self.speed.len() - 1;
        // Truncation is floor for x >= 0, without a libm call in the hottest lookup.
        let i = (x as i64).clamp(0, last as i64) as usize;
        let u = x - i as f64;
        let a = self.speed[i];
        let b = if i == last { self.speed[0] } else { self.speed[i + 1] };
        a + (b - a) * u
    }

    pub fn lap_length(&self) -> f64 {
        self.lap_length
    }

    /// `s` folded into [0, lap length): the lap count by truncation rather than `rem_euclid`
    /// (a software fmod, the costliest part of a vehicle step); within 1 ulp of s.
    fn position_in_lap(&self, s: f64) -> f64 {
        // false for NaN too, which rem_euclid passes on
        if !(0.0..f64::INFINITY).contains(&s) {
            return s.rem_euclid(self.lap_length);
        }
        let laps = (s / self.lap_length) as i64 as f64;
        (s - laps * self.lap_length).clamp(0.0, self.lap_length)
    }

    /// Lap time of the profile car [s], integrating ds / v with the trapezoidal mean speed.
    pub fn lap_time(&self) -> f64 {
        let n = self.speed.len();
        (0..n).map(|i| 2.0 * self.cell / (self.speed[i] + self.speed[(i + 1) % n])).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_respects_its_limits_and_is_periodic() {
        let track = Track::default_circuit();
        let p = ProfileParams::default();
        let veh = VehicleParams::default();
        let prof = SpeedProfile::new(&track, &p, &veh);
        let cap = p.max_speed_kmh / 3.6;
        let n = prof.speed.len();
        for i in 0..n {
            let v = prof.speed[i];
            let k = track.curvature(i as f64 * prof.cell).abs();
            assert!(v <= cap + 1e-9);
            if k > 0.0 {
                assert!(v <= (p.friction * veh.gravity / k).sqrt() + 1e-9);
            }
            let next = prof.speed[(i + 1) % n];
            // braking never harder than allowed, across the lap seam too
            assert!(v * v - next * next <= 2.0 * p.max_deceleration * prof.cell + 1e-6, "i={i}");
        }
        assert!(prof.speed.iter().cloned().fold(0.0, f64::max) > 50.0);
        assert!((prof.speed_at(0.0) - prof.speed_at(prof.lap_length())).abs() < 1e-12);
    }
}
