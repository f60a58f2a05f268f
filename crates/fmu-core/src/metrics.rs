//! Performance and drivability figures (paper 3.2): lap times, the fluctuation number of
//! eq. (4), energy, maximum temperatures, derating start. One recorder serves every way of
//! running the laps (in-process or through FMUs), so their figures are comparable.

use serde::Serialize;

use crate::thermal::NodeTemps;

/// Fluctuation number f_s (eq. 4): the normalised torque is referred to the motor speed (in
/// bins); whenever a bin is visited again, the change since its last visit is added.
#[derive(Debug, Clone, PartialEq)]
pub struct FluctuationNumber {
    bin_rpm: f64,
    bins: Vec<Bin>,
    value: f64,
}

/// What a bin has seen: its last normalised torque, and the lowest and highest.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bin {
    last: f64,
    lowest: f64,
    highest: f64,
}

impl Bin {
    const UNVISITED: Bin = Bin { last: f64::NAN, lowest: f64::INFINITY, highest: f64::NEG_INFINITY };
}

impl FluctuationNumber {
    pub fn new(bin_rpm: f64) -> Self {
        Self { bin_rpm, bins: Vec::new(), value: 0.0 }
    }

    pub fn record(&mut self, speed_rpm: f64, normalised_torque: f64) {
        if !speed_rpm.is_finite() {
            return;
        }
        // Truncation is floor for the non-negative quotient.
        let index = (speed_rpm.abs() / self.bin_rpm) as usize;
        if index >= self.bins.len() {
            self.bins.resize(index + 1, Bin::UNVISITED);
        }
        let bin = &mut self.bins[index];
        if !bin.last.is_nan() {
            self.value += (bin.last - normalised_torque).abs();
        }
        bin.last = normalised_torque;
        bin.lowest = bin.lowest.min(normalised_torque);
        bin.highest = bin.highest.max(normalised_torque);
    }

    pub fn value(&self) -> f64 {
        self.value
    }

    /// The least number a run could have that reaches the same lowest and highest normalised
    /// torque in every bin: the sum of each bin's range, which its visits must travel at least
    /// once. What the depth of a derating costs, whatever the controller does between visits;
    /// the number less its floor is what the curve's moving back and forth costs.
    pub fn floor(&self) -> f64 {
        self.bins.iter().filter(|b| b.highest > b.lowest).map(|b| b.highest - b.lowest).sum()
    }
}

/// Maximum node temperatures \[degC\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MaxTemps {
    pub end_winding: f64,
    pub stator: f64,
    pub rotor: f64,
}

/// The summary of a run, as `derating simulate --json` prints it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub strategy: String,
    pub lap_times_s: Vec<f64>,
    pub total_time_s: f64,
    pub fluctuation_motor: f64,
    pub fluctuation_generator: f64,
    /// The least motor fluctuation number a run with the same lowest and highest normalised
    /// torque at every speed could have (`FluctuationNumber::floor`).
    pub fluctuation_motor_floor: f64,
    pub energy_kwh_per_100km: f64,
    pub max_temp_c: MaxTemps,
    pub derating_active_since_s: Option<f64>,
    /// Time the end windings spent above the warning temperature (critical - 1 K) \[s\].
    pub time_above_warning_s: f64,
    /// Time the predictive guard or the last resort limited the torque \[s\].
    pub time_safety_limiting_s: f64,
    /// False if the run stopped at its time limit before finishing its laps.
    pub completed: bool,
    /// Why the run stopped before its laps, if the model left its range (see
    /// `thermal::MAX_TEMPERATURE_C`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
}

/// The most start lines one step may cross (a run of ordinary steps crosses one at most).
pub const MAX_LAPS_PER_STEP: usize = 10_000;

/// Start-line crossings of a closed lap, interpolated linearly in distance inside a step.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct LapCounter {
    lap_length: f64,
    crossings_s: Vec<f64>,
}

impl LapCounter {
    pub fn new(lap_length: f64) -> Self {
        Self { lap_length, crossings_s: Vec::new() }
    }

    /// A step from `time_s` to `time_s + dt` that drove from `start_m` to `end_m`: every
    /// line it crossed counts (a long step may cross several), each at its time by linear
    /// interpolation within the step, up to `MAX_LAPS_PER_STEP` (a step of 1e300 s must not
    /// try to store 1e299 crossings; `lines_in` lets a caller refuse such a step first).
    pub fn record(&mut self, time_s: f64, dt: f64, start_m: f64, end_m: f64) {
        for _ in 0..MAX_LAPS_PER_STEP {
            let next_line = (self.crossings_s.len() + 1) as f64 * self.lap_length;
            if !(start_m < next_line && end_m >= next_line) {
                break;
            }
            let fraction = (next_line - start_m) / (end_m - start_m);
            self.crossings_s.push(time_s + fraction * dt);
        }
    }

    /// How many start lines a drive from `start_m` to `end_m` crosses.
    pub fn lines_in(&self, start_m: f64, end_m: f64) -> f64 {
        ((end_m / self.lap_length).floor() - (start_m / self.lap_length).floor()).max(0.0)
    }

    pub fn completed(&self) -> usize {
        self.crossings_s.len()
    }

    /// Times of the crossings \[s\].
    pub fn crossings(&self) -> &[f64] {
        &self.crossings_s
    }

    /// Time of the last completed lap \[s\] (0 before the first), the first measured from `start_s`.
    pub fn last_lap_time(&self, start_s: f64) -> f64 {
        match self.crossings_s.as_slice() {
            [] => 0.0,
            [only] => only - start_s,
            [.., before, last] => last - before,
        }
    }

    /// Lap times \[s\], the first measured from `start_s`.
    pub fn lap_times(&self, start_s: f64) -> Vec<f64> {
        let mut previous = start_s;
        self.crossings_s
            .iter()
            .map(|&t| {
                let lap = t - previous;
                previous = t;
                lap
            })
            .collect()
    }
}

/// What the recorder needs from one communication point (the start of a step).
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    pub time_s: f64,
    pub dt: f64,
    pub motor_speed_rpm: f64,
    pub normalised_motor: f64,
    pub normalised_generator: f64,
    pub derating_active: bool,
    pub safety_limiting: bool,
    pub electrical_power_w: f64,
    pub temps: NodeTemps,
    pub distance_start_m: f64,
    pub distance_end_m: f64,
}

#[derive(Debug, Clone)]
pub struct MetricsRecorder {
    fluct_motor: FluctuationNumber,
    fluct_generator: FluctuationNumber,
    energy_j: f64,
    laps: LapCounter,
    max_temps: NodeTemps,
    active_since_s: Option<f64>,
    distance_m: f64,
    warning_c: f64,
    above_warning_s: f64,
    safety_limiting_s: f64,
}

impl MetricsRecorder {
    /// `warning_c`: the end-winding temperature whose exceedance is timed \[degC\].
    pub fn new(lap_length: f64, fluctuation_bin_rpm: f64, initial: NodeTemps, warning_c: f64) -> Self {
        Self {
            fluct_motor: FluctuationNumber::new(fluctuation_bin_rpm),
            fluct_generator: FluctuationNumber::new(fluctuation_bin_rpm),
            energy_j: 0.0,
            laps: LapCounter::new(lap_length),
            max_temps: initial,
            active_since_s: None,
            distance_m: 0.0,
            warning_c,
            above_warning_s: 0.0,
            safety_limiting_s: 0.0,
        }
    }

    pub fn record(&mut self, r: &StepRecord) {
        self.fluct_motor.record(r.motor_speed_rpm, r.normalised_motor);
        self.fluct_generator.record(r.motor_speed_rpm, r.normalised_generator);
        self.energy_j += r.electrical_power_w * r.dt;
        self.max_temps = self.max_temps.max_with(&r.temps);
        if r.temps.end_winding_c > self.warning_c {
            self.above_warning_s += r.dt;
        }
        if r.safety_limiting {
            self.safety_limiting_s += r.dt;
        }
        if r.derating_active && self.active_since_s.is_none() {
            self.active_since_s = Some(r.time_s);
        }
        self.laps.record(r.time_s, r.dt, r.distance_start_m, r.distance_end_m);
        self.distance_m = r.distance_end_m;
    }

    /// Temperatures at the end of the run count for the maxima too.
    pub fn record_final_temps(&mut self, temps: &NodeTemps) {
        self.max_temps = self.max_temps.max_with(temps);
    }

    pub fn completed_laps(&self) -> usize {
        self.laps.completed()
    }

    pub fn fluctuation_motor(&self) -> f64 {
        self.fluct_motor.value()
    }

    pub fn fluctuation_generator(&self) -> f64 {
        self.fluct_generator.value()
    }

    pub fn summary(&self, strategy: &str, completed: bool) -> Summary {
        let lap_times_s = self.laps.lap_times(0.0);
        let km = self.distance_m / 1000.0;
        Summary {
            strategy: strategy.to_string(),
            lap_times_s,
            total_time_s: self.laps.crossings().last().copied().unwrap_or(f64::NAN),
            fluctuation_motor: self.fluct_motor.value(),
            fluctuation_generator: self.fluct_generator.value(),
            fluctuation_motor_floor: self.fluct_motor.floor(),
            energy_kwh_per_100km: if km > 0.0 { self.energy_j / 3.6e6 / km * 100.0 } else { 0.0 },
            max_temp_c: MaxTemps {
                end_winding: self.max_temps.end_winding_c,
                stator: self.max_temps.stator_c,
                rotor: self.max_temps.rotor_c,
            },
            derating_active_since_s: self.active_since_s,
            time_above_warning_s: self.above_warning_s,
            time_safety_limiting_s: self.safety_limiting_s,
            completed,
            stopped: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_across_several_lines_counts_each() {
        let mut laps = LapCounter::new(100.0);
        laps.record(0.0, 100.0, 0.0, 750.0);
        assert_eq!(laps.completed(), 7);
        assert!((laps.crossings()[6] - 700.0 / 7.5).abs() < 1e-12);
        // an absurd step is bounded, not an allocation of 1e299 crossings
        let mut absurd = LapCounter::new(100.0);
        absurd.record(0.0, 1e300, 0.0, 1e302);
        assert_eq!(absurd.completed(), MAX_LAPS_PER_STEP);
        assert_eq!(absurd.lines_in(0.0, 1e302), 1e300);
    }

    #[test]
    fn fluctuation_number_on_a_hand_made_sequence() {
        let mut f = FluctuationNumber::new(50.0);
        // (speed, torque): first visits add nothing; revisits add |last - now| of that bin
        let seq = [(1000.0, 1.0), (1020.0, 0.8), (2000.0, 0.5), (1049.9, 0.9), (2010.0, 0.5), (1000.0, 0.4), (3000.0, 0.1)];
        for (n, m) in seq {
            f.record(n, m);
        }
        // bin 20: 1.0 -> 0.8 (0.2) -> 0.9 (0.1) -> 0.4 (0.5); bin 40: 0.5 -> 0.5 (0)
        assert!((f.value() - 0.8).abs() < 1e-12, "{}", f.value());
        // Its floor: bin 20's range 1.0 - 0.4; bin 40 and the once-visited bin 60 none. The
        // rise 0.8 -> 0.9 and its way down again are what the number has above it.
        assert!((f.floor() - 0.6).abs() < 1e-12, "{}", f.floor());
    }

    /// A curve that only falls in every bin costs its floor and no more, however it is sampled.
    #[test]
    fn a_curve_that_only_falls_costs_its_floor() {
        let mut f = FluctuationNumber::new(50.0);
        for lap in 0..20 {
            for speed_rpm in [1000.0, 3000.0, 6000.0] {
                f.record(speed_rpm, 1.0 - 0.01 * f64::from(lap) * speed_rpm / 6000.0);
            }
        }
        assert!((f.value() - f.floor()).abs() < 1e-12 && f.floor() > 0.0, "{} against {}", f.value(), f.floor());
    }

    #[test]
    fn lap_crossings_are_interpolated() {
        let mut m = MetricsRecorder::new(100.0, 50.0, NodeTemps::uniform(65.0), 179.0);
        let rec = |t: f64, s0: f64, s1: f64| StepRecord {
            time_s: t,
            dt: 1.0,
            motor_speed_rpm: 1000.0,
            normalised_motor: 1.0,
            normalised_generator: 1.0,
            derating_active: false,
            safety_limiting: false,
            electrical_power_w: 3.6e6,
            temps: NodeTemps::uniform(65.0),
            distance_start_m: s0,
            distance_end_m: s1,
        };
        m.record(&rec(0.0, 0.0, 60.0));
        m.record(&rec(1.0, 60.0, 120.0));
        m.record(&rec(2.0, 120.0, 200.0));
        let s = m.summary("x", true);
        assert!((s.lap_times_s[0] - (1.0 + 40.0 / 60.0)).abs() < 1e-12);
        assert!((s.total_time_s - 3.0).abs() < 1e-12);
        // 3 kWh over 0.2 km
        assert!((s.energy_kwh_per_100km - 1500.0).abs() < 1e-9);
    }
}
