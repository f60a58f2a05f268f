//! Desired velocity v_des(s): the quasi-steady-state lap of a far more powerful car (paper 2.2).
//!
//! Indexed by distance, so a slower car still brakes where the fast one did.

use crate::params::{ProfileParams, VehicleParams};
use crate::track::Track;

#[derive(Debug, Clone)]
pub struct SpeedProfile {
    lap_length: f64,
    cell: f64,
    /// The hottest lookup of a run, prepared: it multiplies instead of dividing and converts
    /// no integers it can have ready (cells per lap, as f64 and inverted; the last cell).
    per_cell: f64,
    cells: f64,
    per_lap_cells: f64,
    last_cell: i64,
    /// Speed \[m/s\] at s = i * cell, i in 0..=n: point n repeats point 0 (the lap is closed),
    /// so a lookup needs no wrap-around.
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
                if k > 0.0 {
                    v_cap.min((profile.friction * vehicle.gravity / k).sqrt())
                } else {
                    v_cap
                }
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
        let mut speed = v[n..2 * n].to_vec();
        speed.push(speed[0]);
        Self { lap_length, cell, per_cell: 1.0 / cell, cells: n as f64, per_lap_cells: 1.0 / n as f64, last_cell: n as i64 - 1, speed }
    }

    /// Desired speed \[m/s\] at distance `s` (any lap), linear between grid points.
    pub fn speed_at(&self, s: f64) -> f64 {
        // In grid cells, folded into this lap by the whole number of laps (no libm fmod or
        // floor in the hottest lookup; truncation is floor for x >= 0).
        // (A finite bound, not infinity: LLVM turns `x < inf` into a float classification of
        // twenty instructions; beyond 1e15 cells the fold below would lose the fraction.)
        let mut x = s * self.per_cell;
        if !(0.0..1e15).contains(&x) {
            x = self.cells_in_lap(s);
        }
        let x = x - ((x * self.per_lap_cells) as i64) as f64 * self.cells;
        let i = (x as i64).clamp(0, self.last_cell);
        let pair = &self.speed[i as usize..i as usize + 2];
        pair[0] + (pair[1] - pair[0]) * (x - i as f64)
    }

    /// `s` in grid cells from the start of its lap, for distances before the start, huge or
    /// not numbers (out of line, so the common lookup keeps everything in registers).
    #[cold]
    fn cells_in_lap(&self, s: f64) -> f64 {
        s.rem_euclid(self.lap_length) * self.per_cell
    }

    pub fn lap_length(&self) -> f64 {
        self.lap_length
    }

    /// Lap time of the profile car \[s\], integrating ds / v with the trapezoidal mean speed.
    pub fn lap_time(&self) -> f64 {
        self.speed.windows(2).map(|pair| 2.0 * self.cell / (pair[0] + pair[1])).sum()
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
        let n = prof.speed.len() - 1;
        assert_eq!(prof.speed[n], prof.speed[0], "the lap is closed");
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

    #[test]
    fn lookup_interpolates_and_repeats_every_lap() {
        let prof = SpeedProfile::new(&Track::default_circuit(), &ProfileParams::default(), &VehicleParams::default());
        let n = prof.speed.len() - 1;
        for i in [0, 1, n / 3, n - 1] {
            let s = i as f64 * prof.cell;
            assert!((prof.speed_at(s) - prof.speed[i]).abs() < 1e-9, "grid point {i}");
            let mid = prof.speed_at(s + 0.5 * prof.cell);
            assert!((mid - 0.5 * (prof.speed[i] + prof.speed[i + 1])).abs() < 1e-9, "between {i} and {}", i + 1);
            for lap in [1.0, 4.0, 1000.0] {
                assert!(
                    (prof.speed_at(s + 0.3 * prof.cell + lap * prof.lap_length()) - prof.speed_at(s + 0.3 * prof.cell)).abs() < 1e-6,
                    "lap {lap}"
                );
            }
        }
        // before the start, and nonsense, still give a speed of the profile or NaN, never a panic
        assert!((prof.speed_at(-0.5 * prof.cell) - prof.speed_at(prof.lap_length() - 0.5 * prof.cell)).abs() < 1e-9);
        assert!(prof.speed_at(f64::NAN).is_nan());
        let _ = prof.speed_at(f64::INFINITY);
    }
}
