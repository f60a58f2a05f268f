//! The heat mismatch PLP's table is corrected by: the estimator's mismatch of the instant,
//! averaged over the long window (the table is a steady state) and, while PLP derates, held
//! (docs/controller.md, "Why the curve is held").

use serde::{Deserialize, Serialize};

use crate::params::PlpParams;
use crate::windows::{FloatingMean, Play};

/// The held mismatch relaxes toward its mean where it is the larger one and the peak
/// temperature of the settling window stays this far below the settling target \[K\].
const RELAX_BELOW_TARGET_K: f64 = 1.0;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TableMismatch {
    /// The estimated heat mismatch over the long window \[W\].
    mean: FloatingMean,
    /// That mean as the table is corrected by: held within `plp.hold_band` of the table's
    /// endurable loss while PLP derates (`windows::Play`), the mean itself otherwise \[W\].
    held: Play,
}

impl TableMismatch {
    pub fn new(plp: &PlpParams) -> Self {
        Self { mean: FloatingMean::new(plp.window_long_s), held: Play::new(0.0) }
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.mean.mean().is_finite() && self.held.output().is_finite()) {
            return Err("the mean heat mismatch is not finite".into());
        }
        Ok(())
    }

    /// The mismatch the table is corrected by \[W\]: the held mean, or the estimate of the
    /// instant (`instant_w`) before the window holds anything.
    pub fn output(&self, instant_w: f64) -> f64 {
        if self.mean.is_empty() {
            instant_w
        } else {
            self.held.output()
        }
    }

    /// The share of a band of `band_w` the mismatch the table is corrected by leaves unused,
    /// in \[0, 1\]: 1 for a plant as the model (or a cooler one), 0 once the mismatch fills
    /// the band (and for an empty band). Where the held load ratio starts at a latch.
    pub fn unused_band_share(&self, instant_w: f64, band_w: f64) -> f64 {
        let share = 1.0 - self.output(instant_w) / band_w;
        if share.is_finite() {
            share.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Takes the step's estimate in (`instant_w`).
    pub fn push(&mut self, instant_w: f64, dt: f64) {
        self.mean.push(instant_w, dt);
    }

    /// Holds the mean while PLP derates (`latched`), within `band_w` (the hold band of the
    /// table's endurable loss); follows it otherwise. `peak_c` is the settling window's peak.
    pub fn hold(&mut self, plp: &PlpParams, latched: bool, band_w: f64, peak_c: f64, dt: f64) {
        let mean = self.mean.mean();
        if !latched {
            self.held = Play::new(mean);
            return;
        }
        self.held.follow(mean, band_w);
        // A held mismatch above the mean keeps the motor cooler than the table means to (one
        // held from the warm-up, where a capacity error reads as heat, kept an aged plant 8-12 K
        // below its target for a whole stint): where the peak stays well below the settling
        // target, it relaxes toward the mean over the long window.
        let held = self.held.output();
        if peak_c < plp.settling_target_c() - RELAX_BELOW_TARGET_K && mean < held {
            self.held = Play::new(held + (mean - held) * (dt / plp.window_long_s).min(1.0));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unused_share_of_the_band_falls_with_the_mismatch() {
        let mismatch = TableMismatch::new(&PlpParams::default());
        // Before the window holds anything, the instant's estimate counts.
        assert_eq!(mismatch.unused_band_share(0.0, 300.0), 1.0);
        assert_eq!(mismatch.unused_band_share(-200.0, 300.0), 1.0);
        assert!((mismatch.unused_band_share(75.0, 300.0) - 0.75).abs() < 1e-15);
        assert_eq!(mismatch.unused_band_share(565.0, 300.0), 0.0);
        assert_eq!(mismatch.unused_band_share(0.0, 0.0), 0.0);
        assert_eq!(mismatch.unused_band_share(f64::NAN, 300.0), 0.0);
    }
}
