//! Floating windows over the recorded end-winding loss (paper 3.3.2, Fig. 7).
//!
//! Samples carry their duration, so variable steps are weighted correctly. A window keeps the
//! shortest run of newest samples that covers its length. Every statistic is amortised O(1)
//! per sample whatever the window lengths: running sums for the means, a monotonic deque for
//! the floating maximum. Memory is bounded whatever the step: a step shorter than a
//! window's length / `MAX_WINDOW_SAMPLES` is merged into the newest sample (a 1e5 s window
//! stepped at 0.1 ms would otherwise keep 1e9 samples).

use std::collections::VecDeque;

/// Relative slack so that a window of n equal steps holds exactly n samples despite rounding.
const COVER_SLACK: f64 = 1e-9;

/// The most samples a window keeps (plus the newest): its resolution is its length over
/// this. The default windows at the smallest `sim.dt` (0.1 ms) keep at most 600,000 samples
/// unmerged; with this bound 100,000, about 2.4 MB a window.
pub const MAX_WINDOW_SAMPLES: f64 = 100_000.0;

/// Whether the newest sample, of this duration, takes the next step in instead of a new one.
fn merges(newest_duration: f64, length: f64) -> bool {
    newest_duration < length / MAX_WINDOW_SAMPLES * (1.0 - COVER_SLACK)
}

/// What a floating mean averages: one signal, or a pair sampled at the same instants
/// (which then share one window of samples and one eviction).
pub trait Averaged: Copy + Default {
    /// self += value * weight.
    fn add_weighted(&mut self, value: Self, weight: f64);
    fn divided_by(self, divisor: f64) -> Self;
}

impl Averaged for f64 {
    fn add_weighted(&mut self, value: f64, weight: f64) {
        *self += value * weight;
    }
    fn divided_by(self, divisor: f64) -> f64 {
        self / divisor
    }
}

impl Averaged for [f64; 2] {
    fn add_weighted(&mut self, value: Self, weight: f64) {
        for (sum, v) in self.iter_mut().zip(value) {
            *sum += v * weight;
        }
    }
    fn divided_by(self, divisor: f64) -> Self {
        self.map(|sum| sum / divisor)
    }
}

/// Time-weighted floating mean.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FloatingMean<V = f64> {
    length: f64,
    samples: VecDeque<(V, f64)>,
    weighted_sum: V,
    duration: f64,
}

impl<V: Averaged> FloatingMean<V> {
    pub fn new(length: f64) -> Self {
        Self { length, samples: VecDeque::new(), weighted_sum: V::default(), duration: 0.0 }
    }

    pub fn push(&mut self, value: V, dt: f64) {
        match self.samples.back_mut() {
            Some((newest, d)) if merges(*d, self.length) => {
                let mut sum = V::default();
                sum.add_weighted(*newest, *d);
                sum.add_weighted(value, dt);
                *d += dt;
                *newest = sum.divided_by(*d);
            }
            _ => self.samples.push_back((value, dt)),
        }
        self.weighted_sum.add_weighted(value, dt);
        self.duration += dt;
        while let Some(&(v, d)) = self.samples.front() {
            if self.duration - d < self.length * (1.0 - COVER_SLACK) {
                break;
            }
            self.samples.pop_front();
            self.weighted_sum.add_weighted(v, -d);
            self.duration -= d;
        }
        // Drop accumulated rounding whenever the window restarts from one sample (a length
        // test: `make_contiguous` would rotate the whole ring each time it wraps).
        if let (1, Some(&(only, d))) = (self.samples.len(), self.samples.front()) {
            self.weighted_sum = V::default();
            self.weighted_sum.add_weighted(only, d);
            self.duration = d;
        }
    }

    /// Mean over the window (over what has been seen, before it is full); 0 when empty.
    pub fn mean(&self) -> V {
        if self.duration > 0.0 {
            self.weighted_sum.divided_by(self.duration)
        } else {
            V::default()
        }
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

/// Floating maximum over a time window.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FloatingMax {
    length: f64,
    /// Durations of the samples in the window, oldest first, with their sequence numbers.
    window: VecDeque<(u64, f64)>,
    duration: f64,
    /// Candidates for the maximum: decreasing values, with their sequence numbers.
    candidates: VecDeque<(u64, f64)>,
    next_seq: u64,
}

impl FloatingMax {
    pub fn new(length: f64) -> Self {
        Self { length, window: VecDeque::new(), duration: 0.0, candidates: VecDeque::new(), next_seq: 0 }
    }

    pub fn push(&mut self, mut value: f64, dt: f64) {
        let seq = match self.window.back_mut() {
            Some((newest, d)) if merges(*d, self.length) => {
                *d += dt;
                // The merged sample's value is the larger one: its candidate (the newest is
                // always the last) is replaced below.
                if let Some(&(s, v)) = self.candidates.back() {
                    if s == *newest {
                        value = value.max(v);
                    }
                }
                *newest
            }
            _ => {
                let seq = self.next_seq;
                self.next_seq += 1;
                self.window.push_back((seq, dt));
                seq
            }
        };
        self.duration += dt;
        while let Some(&(_, d)) = self.window.front() {
            if self.duration - d < self.length * (1.0 - COVER_SLACK) {
                break;
            }
            self.window.pop_front();
            self.duration -= d;
        }
        if let (1, Some(&(_, d))) = (self.window.len(), self.window.front()) {
            self.duration = d;
        }
        while self.candidates.back().is_some_and(|&(s, v)| v <= value || s == seq) {
            self.candidates.pop_back();
        }
        self.candidates.push_back((seq, value));
        let oldest = self.window.front().map_or(seq, |&(s, _)| s);
        while self.candidates.front().is_some_and(|&(s, _)| s < oldest) {
            self.candidates.pop_front();
        }
    }

    /// Maximum over the window; 0 when empty.
    pub fn max(&self) -> f64 {
        self.candidates.front().map_or(0.0, |&(_, v)| v)
    }

    pub fn is_empty(&self) -> bool {
        self.candidates.is_empty()
    }
}

/// Exponentially weighted mean with a time constant, normalised by the weight seen so far
/// (so before a time constant has passed it is the mean of what has been seen).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExponentialMean {
    time_constant: f64,
    weighted: f64,
    weight: f64,
}

impl ExponentialMean {
    pub fn new(time_constant: f64) -> Self {
        Self { time_constant, weighted: 0.0, weight: 0.0 }
    }

    pub fn push(&mut self, value: f64, dt: f64) {
        let keep = (-dt / self.time_constant).exp();
        self.weighted = self.weighted * keep + value * (1.0 - keep);
        self.weight = self.weight * keep + (1.0 - keep);
    }

    /// Whether a run could have reached this state (for a deserialized one): a positive time
    /// constant, a weight in [0, 1], a finite sum.
    pub fn is_reachable(&self) -> bool {
        self.time_constant > 0.0 && self.time_constant.is_finite() && (0.0..=1.0).contains(&self.weight) && self.weighted.is_finite()
    }

    /// The mean; 0 before any sample.
    pub fn mean(&self) -> f64 {
        if self.weight > 0.0 {
            self.weighted / self.weight
        } else {
            0.0
        }
    }
}

/// How fast a signal drifts \[1/s of its unit\], from two exponential means of it: on a ramp
/// a mean over tau lags the signal by the ramp's rate times tau, so the gap between a short
/// and a long mean is the rate times the difference of their time constants, and a swing much
/// faster than the short one cancels in both.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DriftRate {
    short: ExponentialMean,
    long: ExponentialMean,
}

impl DriftRate {
    /// The long mean over `long_s`, the short one over a quarter of it.
    pub fn new(long_s: f64) -> Self {
        Self { short: ExponentialMean::new(long_s / 4.0), long: ExponentialMean::new(long_s) }
    }

    pub fn push(&mut self, value: f64, dt: f64) {
        self.short.push(value, dt);
        self.long.push(value, dt);
    }

    /// The rate of the drift (0 before any sample).
    pub fn rate(&self) -> f64 {
        (self.short.mean() - self.long.mean()) / (self.long.time_constant - self.short.time_constant)
    }

    /// Whether a run could have reached this state (for a deserialized one).
    pub fn is_reachable(&self) -> bool {
        self.short.is_reachable() && self.long.is_reachable() && self.short.time_constant < self.long.time_constant
    }
}

/// A play (backlash) operator: its output stays where it is while the input moves within
/// `half_width` of it, and is dragged along at that distance once the input goes further.
/// A signal that only wobbles (a window's statistic as bursts enter and leave it) comes out
/// constant; one that drifts comes out drifting, `half_width` behind.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Play {
    output: f64,
}

impl Play {
    pub fn new(value: f64) -> Self {
        Self { output: value }
    }

    /// Follows `input` with play `half_width` (>= 0). `max`/`min` rather than `clamp`: a NaN
    /// input leaves the output as it was instead of panicking.
    pub fn follow(&mut self, input: f64, half_width: f64) -> f64 {
        self.output = self.output.max(input - half_width).min(input + half_width);
        self.output
    }

    /// Follows a positive `input` with a play relative to it: the output stays within
    /// [input / e^band, input * e^band] (a band of 0 follows it exactly).
    pub fn follow_relative(&mut self, input: f64, band: f64) -> f64 {
        self.output = self.output.max(input * (-band).exp()).min(input * band.exp());
        self.output
    }

    /// As `follow_relative`, downward only: the output is dragged down once `input` falls
    /// below output / e^band, and never raised.
    pub fn follow_relative_downward(&mut self, input: f64, band: f64) -> f64 {
        self.output = self.output.min(input * band.exp());
        self.output
    }

    pub fn output(&self) -> f64 {
        self.output
    }
}

/// The three statistics of paper 3.3.2 and the load ratio tau of eq. (5).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossWindows {
    short_max: FloatingMax,
    /// Over the long window: the loss and its short-window maximum, sampled together.
    means: FloatingMean<[f64; 2]>,
}

impl LossWindows {
    pub fn new(long_s: f64, short_s: f64) -> Self {
        Self { short_max: FloatingMax::new(short_s), means: FloatingMean::new(long_s) }
    }

    pub fn push(&mut self, loss: f64, dt: f64) {
        self.short_max.push(loss, dt);
        self.means.push([loss, self.short_max.max()], dt);
    }

    /// P_V,fl: floating mean over the long window \[W\].
    pub fn mean(&self) -> f64 {
        self.means.mean()[0]
    }

    /// Floating maximum over the short window \[W\].
    pub fn short_max(&self) -> f64 {
        self.short_max.max()
    }

    /// P^_V,fl: floating mean of the short-window maximum over the long window \[W\].
    pub fn mean_of_max(&self) -> f64 {
        self.means.mean()[1]
    }

    /// tau = P_V,fl / P^_V,fl in (0, 1]; 1 before any loss was seen.
    pub fn load_ratio(&self) -> f64 {
        self.load_ratio_of_mean(self.mean())
    }

    /// As `load_ratio`, with another mean loss over the windows' mean of the maxima.
    pub fn load_ratio_of_mean(&self, mean: f64) -> f64 {
        let amplitude = self.mean_of_max();
        if amplitude > 0.0 {
            (mean / amplitude).clamp(f64::MIN_POSITIVE, 1.0)
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn windows_match_brute_force_on_random_data() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let dt = 0.01;
        let (long_n, short_n) = (600usize, 100usize);
        let mut w = LossWindows::new(long_n as f64 * dt, short_n as f64 * dt);
        let mut values = Vec::new();
        let mut maxes = Vec::new();
        for i in 0..5000usize {
            let v: f64 = if rng.random_bool(0.1) { 0.0 } else { rng.random_range(0.0..5000.0) };
            values.push(v);
            w.push(v, dt);
            let lo = |n: usize| (i + 1).saturating_sub(n);
            let max = values[lo(short_n)..].iter().cloned().fold(f64::MIN, f64::max);
            maxes.push(max);
            let mean = values[lo(long_n)..].iter().sum::<f64>() / (i + 1 - lo(long_n)) as f64;
            let mean_max = maxes[lo(long_n)..].iter().sum::<f64>() / (i + 1 - lo(long_n)) as f64;
            assert_eq!(w.short_max(), max, "sample {i}");
            assert!((w.mean() - mean).abs() < 1e-8 * mean.max(1.0), "sample {i}");
            assert!((w.mean_of_max() - mean_max).abs() < 1e-8 * mean_max.max(1.0), "sample {i}");
            assert!(w.load_ratio() <= 1.0 && w.load_ratio() > 0.0);
        }
        assert_eq!(w.means.len(), long_n);
    }

    #[test]
    fn variable_steps_are_time_weighted() {
        let mut m = FloatingMean::<f64>::new(1.0);
        m.push(10.0, 0.5);
        m.push(0.0, 0.25);
        m.push(0.0, 0.25);
        assert!((m.mean() - 5.0).abs() < 1e-12);
        m.push(4.0, 0.5);
        // window now holds the last 1.0 s: 0.25 s of 0, 0.25 s of 0, 0.5 s of 4
        assert!((m.mean() - 2.0).abs() < 1e-12, "{}", m.mean());
    }

    /// Steps far shorter than a window's resolution are merged: the sample count stays
    /// bounded, the mean stays exact, the maximum lies between the brute-force maxima over
    /// the window and over the window plus its resolution.
    #[test]
    fn tiny_steps_keep_a_long_window_bounded() {
        let (length, dt) = (1000.0, 1e-3);
        let resolution = length / MAX_WINDOW_SAMPLES;
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut mean = FloatingMean::<f64>::new(length);
        let mut max = FloatingMax::new(length);
        let mut values = Vec::new();
        for _ in 0..200_000 {
            let v: f64 = rng.random_range(0.0..100.0);
            values.push(v);
            mean.push(v, dt);
            max.push(v, dt);
        }
        // 200 s seen, at 10 ms a sample.
        assert!(mean.len() <= (200.0 / resolution) as usize + 2, "{} samples", mean.len());
        assert!(max.window.len() <= (200.0 / resolution) as usize + 2 && max.candidates.len() <= max.window.len());
        let exact = values.iter().sum::<f64>() / values.len() as f64;
        assert!((mean.mean() - exact).abs() < 1e-9 * exact);
        assert_eq!(max.max(), values.iter().copied().fold(0.0, f64::max));
        // Past the window's length: the maximum of the last 1000 s, to within one sample.
        let (mut mean, mut max) = (FloatingMean::<f64>::new(1.0), FloatingMax::new(1.0));
        let fine = 1.0 / MAX_WINDOW_SAMPLES / 8.0;
        let mut values = Vec::new();
        for _ in 0..8 * 150_000 {
            let v: f64 = rng.random_range(0.0..100.0);
            values.push(v);
            mean.push(v, fine);
            max.push(v, fine);
        }
        let n = values.len();
        let over = |samples: usize| values[n - samples..].iter().copied().fold(0.0, f64::max);
        let in_window = (1.0 / fine).round() as usize;
        assert!(max.max() >= over(in_window) && max.max() <= over(in_window + 8), "{}", max.max());
        let tail_mean = |samples: usize| values[n - samples..].iter().sum::<f64>() / samples as f64;
        assert!((mean.mean() - tail_mean(in_window)).abs() < 0.1, "{} vs {}", mean.mean(), tail_mean(in_window));
        assert!(mean.len() <= MAX_WINDOW_SAMPLES as usize + 2);
    }

    #[test]
    fn play_holds_a_wobble_and_follows_a_drift() {
        let mut play = Play::new(1.0);
        for i in 0..100 {
            let wobble = 1.0 + 0.05 * (i as f64).sin();
            assert_eq!(play.follow(wobble, 0.1), 1.0);
        }
        // A drift drags the output along, half a width behind.
        for i in 0..=100 {
            play.follow(1.0 + 0.01 * i as f64, 0.1);
        }
        assert!((play.output() - 1.9).abs() < 1e-12);
        assert_eq!(play.follow(f64::NAN, 0.1), play.output());
        // Relative: a tenth either way holds a ratio wobbling by 5 %; a band of 0 is the input.
        let mut ratio = Play::new(0.6);
        assert_eq!(ratio.follow_relative(0.63, 0.1), 0.6);
        assert_eq!(ratio.follow_relative(0.57, 0.1), 0.6);
        assert_eq!(ratio.follow_relative(0.6123456789, 0.0), 0.6123456789);
        // Downward only: a rise of any size leaves it, a fall past the band drags it down.
        let mut held = Play::new(0.6);
        assert_eq!(held.follow_relative_downward(2.0, 0.1), 0.6);
        assert_eq!(held.follow_relative_downward(0.57, 0.1), 0.6);
        assert!((held.follow_relative_downward(0.5, 0.1) - 0.5 * 0.1f64.exp()).abs() < 1e-15);
        assert_eq!(held.follow_relative_downward(f64::NAN, 0.1), held.output());
    }

    #[test]
    fn constant_load_has_unit_load_ratio() {
        let mut w = LossWindows::new(60.0, 10.0);
        for _ in 0..10_000 {
            w.push(1234.0, 0.01);
        }
        assert!((w.load_ratio() - 1.0).abs() < 1e-12);
    }

    /// Before a time constant has passed it is the mean of what it has seen; after a step it
    /// closes 1 - 1/e of the gap in one time constant; the step size does not matter.
    #[test]
    fn exponential_mean_is_normalised_and_independent_of_the_step() {
        let mut fine = ExponentialMean::new(100.0);
        let mut coarse = ExponentialMean::new(100.0);
        assert_eq!(fine.mean(), 0.0);
        for _ in 0..1000 {
            fine.push(500.0, 0.01);
        }
        coarse.push(500.0, 10.0);
        assert!((fine.mean() - 500.0).abs() < 1e-9 && (coarse.mean() - 500.0).abs() < 1e-9);
        for _ in 0..1_000_000 {
            fine.push(500.0, 0.01);
        }
        for _ in 0..10_000 {
            fine.push(1500.0, 0.01);
        }
        for _ in 0..10 {
            coarse.push(500.0, 1000.0);
        }
        for _ in 0..10 {
            coarse.push(1500.0, 10.0);
        }
        let expected = 500.0 + 1000.0 * (1.0 - (-1.0f64).exp());
        assert!((fine.mean() - expected).abs() < 1e-6, "{} against {expected}", fine.mean());
        assert!((coarse.mean() - expected).abs() < 1e-6, "{} against {expected}", coarse.mean());
    }

    /// On a ramp the rate is the ramp's; a swing much faster than the short mean hardly moves
    /// it, and an unsampled drift reads 0.
    #[test]
    fn a_drift_rate_reads_a_ramp_and_not_a_fast_swing() {
        let mut ramp = DriftRate::new(200.0);
        assert_eq!(ramp.rate(), 0.0);
        let mut swing = DriftRate::new(200.0);
        for i in 0..100_000 {
            let t = i as f64 * 0.1;
            ramp.push(100.0 + 0.02 * t, 0.1);
            swing.push(150.0 + 10.0 * (2.0 * std::f64::consts::PI * t / 20.0).sin(), 0.1);
        }
        assert!((ramp.rate() - 0.02).abs() < 1e-6, "{}", ramp.rate());
        assert!(swing.rate().abs() < 0.01, "{}", swing.rate());
        assert!(ramp.is_reachable());
    }
}
