//! One critical component's PLP state: its floating windows (paper 3.3.2), its latch and its
//! settling loop.

use serde::{Deserialize, Serialize};

use crate::params::{PlpParams, SettleParams};
use crate::thermal::NodeTemps;
use crate::windows::{ExponentialMean, FloatingMax, LossWindows, Play};

/// A critical component the controller derates for (paper 3.3.1: "end windings,
/// rotor/magnets").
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

    /// Its critical temperature \[degC\].
    pub fn critical_c(self, plp: &PlpParams) -> f64 {
        match self {
            Critical::EndWinding => plp.critical_c,
            Critical::Rotor => plp.rotor.critical_c,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ComponentState {
    pub windows: LossWindows,
    /// PLP derates for the component: set at its activation temperature, released once its
    /// estimate has stayed `release_hysteresis_k` below it for the settling window (`peak`).
    pub latched: bool,
    /// Floating maximum of the estimated temperature over the settling window: settling's
    /// measure, and the latch's release.
    peak: FloatingMax,
    /// The settling loop's factor on the table (1 = as generated).
    pub settle_factor: f64,
    /// How long the latch has been set \[s\] (0 while it is not).
    latched_s: f64,
    /// The load ratio PLP derates by: while latched, the windows' (`load_ratio_of_windows`)
    /// held from the latch on and dragged down once they fall `plp.hold_band` (relatively)
    /// below it (with `plp.hold_reads_at_load`, only at moments of load), never raised
    /// (`windows::Play`); the windows' own otherwise, and with `hold_band = 0`.
    held_load_ratio: Play,
    /// The loss's mean over the stator's time constant: what the stator, and through it the
    /// end windings' slow part, has seen (`plp.slow_mean_share`).
    slow_mean: ExponentialMean,
    /// While not latched, the windows' load ratio, negated, over the settling window: its
    /// lowest is where a latch may start the hold (`plp.hold_start_lowered`).
    unlatched_ratio_low: FloatingMax,
    /// The share of `plp.settle.rate_up` settling raises at: `raise_slowdown` times smaller
    /// for every raise that led into another cut, back to 1 at a cool moment
    /// (`follow_raises`).
    #[serde(default = "full_rate")]
    raise_share: f64,
    /// Whether settling has raised the factor since its last cut began.
    #[serde(default)]
    raised_since_cut: bool,
    /// Whether settling's last step cut (the estimate above the target).
    #[serde(default)]
    cutting: bool,
    /// How long, latched, the estimate has stayed within `raise_restore_cool_k` of settling's
    /// target: since the latch began or since its last cool moment \[s\].
    #[serde(default)]
    warm_s: f64,
    /// The loss's slow mean when the latch was set \[W\] (None while not latched): what
    /// `plp.settle.load_held_share` compares the load with.
    #[serde(default)]
    latch_slow_mean_w: Option<f64>,
    /// Whether settling has cut since the latch was set: a table found too optimistic in
    /// this phase is raised back at the plain rate (`load_held`).
    #[serde(default)]
    cut_since_latch: bool,
}

fn full_rate() -> f64 {
    1.0
}

/// What one step tells a component.
pub struct ComponentStep {
    pub temperature_c: f64,
    pub loss_w: f64,
    pub activation_c: f64,
    pub critical_c: f64,
    /// How far the temperature estimate may be off \[K\] (the reserve the guard keeps too):
    /// settling aims the estimated peak that much lower, so that the true peak, not only the
    /// estimate, settles below the target (0 with a perfect sensor).
    pub uncertainty_k: f64,
    /// Where the held load ratio starts if this step latches: this share of `plp.hold_band`
    /// below the windows' ratio (0: at it).
    pub hold_start_share: f64,
    /// Whether the settling loop corrects the component's table.
    pub settles: bool,
    /// What the slow nodes' warming will still lift the component's peaks by \[K\]: settling
    /// raises only on the margin left after it.
    pub pending_rise_k: f64,
}

impl ComponentStep {
    /// Whether the temperature has reached the activation temperature: what sets a latch.
    pub fn reaches_activation(&self) -> bool {
        self.temperature_c >= self.activation_c
    }

    /// Below this temperature the component has cooled as far as a latch's release needs
    /// (`plp.release_hysteresis_k` below its activation temperature) \[degC\].
    pub fn release_c(&self, plp: &PlpParams) -> f64 {
        self.activation_c - plp.release_hysteresis_k
    }
}

impl ComponentState {
    /// `stator_time_constant_s`: the controller's model's (`ThermalParams::stator_time_constant_s`).
    pub fn new(plp: &PlpParams, stator_time_constant_s: f64) -> Self {
        Self {
            windows: LossWindows::new(plp.window_long_s, plp.window_short_s),
            latched: false,
            peak: FloatingMax::new(plp.settle.window_s),
            settle_factor: 1.0,
            latched_s: 0.0,
            held_load_ratio: Play::new(1.0),
            slow_mean: ExponentialMean::new(stator_time_constant_s),
            unlatched_ratio_low: FloatingMax::new(plp.settle.window_s),
            raise_share: full_rate(),
            raised_since_cut: false,
            cutting: false,
            warm_s: 0.0,
            latch_slow_mean_w: None,
            cut_since_latch: false,
        }
    }

    /// Whether no step has been recorded yet.
    pub fn is_fresh(&self) -> bool {
        self.peak.is_empty()
    }

    /// Whether this step sets a latch that was not set.
    pub fn latches(&self, step: &ComponentStep) -> bool {
        !self.latched && step.reaches_activation()
    }

    /// The highest estimated temperature over the settling window \[degC\].
    pub fn peak_c(&self) -> f64 {
        self.peak.max()
    }

    /// The load ratio PLP derates by, in (0, 1].
    pub fn load_ratio(&self) -> f64 {
        self.held_load_ratio.output().min(1.0)
    }

    /// The load ratio of the windows: the paper's eq. (5), the long window's mean over its mean
    /// of the maxima, with that mean blended with the loss's mean over the stator's time
    /// constant by `plp.slow_mean_share` (docs/controller.md, "Why the load ratio remembers
    /// the cool phase").
    pub fn load_ratio_of_windows(&self, plp: &PlpParams) -> f64 {
        let share = plp.slow_mean_share;
        // A share of 0 gives the paper's ratio bit for bit (1 x mean + 0 x a finite mean).
        self.windows.load_ratio_of_mean((1.0 - share) * self.windows.mean() + share * self.slow_mean.mean())
    }

    /// Where a latch starts the held load ratio: the lowest the windows' ratio has read over
    /// the settling window before it, but at most `relative_depth` (relatively) below the
    /// ratio of the instant. The latch comes at a lap's hottest moment, after its most loaded
    /// minute, where the ratio is near the top of its swing; on a load that does not swing
    /// the lowest is the ratio itself.
    fn hold_start(&self, windows_ratio: f64, relative_depth: f64) -> f64 {
        // An empty window (a latch at the first step) has seen no lower ratio.
        let lowest = if self.unlatched_ratio_low.is_empty() { windows_ratio } else { (-self.unlatched_ratio_low.max()).min(windows_ratio) };
        (windows_ratio * (-relative_depth).exp()).max(lowest)
    }

    /// Whether the state is one a run could reach (for a deserialized state).
    pub fn validate(&self, plp: &PlpParams) -> Result<(), String> {
        let (settle, upper) = (self.settle_factor, plp.settle.upper_factor());
        if !(settle.is_finite() && settle > 0.0 && settle <= upper) {
            return Err(format!("the settling factor {settle} is outside (0, {upper}]"));
        }
        if !(self.latched_s.is_finite() && self.latched_s >= 0.0) {
            return Err("the time since the latch is not a finite duration".into());
        }
        let held = self.held_load_ratio.output();
        if !(held.is_finite() && held > 0.0) {
            return Err("the held load ratio is not a positive number".into());
        }
        if !(self.raise_share.is_finite() && self.raise_share >= 0.0 && self.raise_share <= 1.0) {
            return Err(format!("the share of settling's raise rate {} is outside [0, 1]", self.raise_share));
        }
        if !(self.warm_s.is_finite() && self.warm_s >= 0.0) {
            return Err("the time since the last cool moment is not a finite duration".into());
        }
        if !self.latch_slow_mean_w.is_none_or(|w| w.is_finite() && w >= 0.0) {
            return Err("the slow mean loss at the latch is not a finite loss".into());
        }
        if !self.slow_mean.is_reachable() {
            return Err("the slow mean loss is not one a run could reach".into());
        }
        Ok(())
    }

    /// Takes a step in: the loss into the windows, the latch, the held load ratio, the
    /// settling loop.
    pub fn record(&mut self, step: &ComponentStep, plp: &PlpParams, dt: f64) {
        self.peak.push(step.temperature_c, dt);
        let was_latched = self.latched;
        if step.reaches_activation() {
            self.latched = true;
        } else if self.peak.max() < step.release_c(plp) {
            self.latched = false;
        }
        self.latched_s = if self.latched { self.latched_s + dt } else { 0.0 };
        if !self.latched {
            self.warm_s = 0.0;
        }
        self.windows.push(step.loss_w, dt);
        self.slow_mean.push(step.loss_w, dt);
        if !self.latched {
            self.latch_slow_mean_w = None;
            self.cut_since_latch = false;
        } else if !was_latched {
            self.latch_slow_mean_w = Some(self.slow_mean.mean());
        }
        let load_ratio = self.load_ratio_of_windows(plp);
        if self.latched && plp.hold_band > 0.0 {
            // Relative: the allowed amplitude goes with 1/tau. Downward only: once PLP
            // derates, its own caps flatten the loss pattern (a capped burst peaks lower), so
            // the windows' ratio rises because PLP derates, which would cut the curve further
            // in a loop; a circuit that really loads the motor more is settling's to correct.
            // With `plp.hold_reads_at_load`, lowered only at a moment of load, a loss at least
            // the mean the held ratio stands for (held ratio x mean of the maxima): through a
            // low phase the short window's maximum is a stale burst's, and the windows' ratio
            // an artefact of it.
            if !was_latched {
                // From the ratio held up to now, the last unlatched step's (so a share of 0
                // starts where the hold always has).
                let start = self.hold_start(self.held_load_ratio.output(), plp.hold_band * step.hold_start_share);
                self.held_load_ratio = Play::new(start);
                self.unlatched_ratio_low = FloatingMax::new(plp.settle.window_s);
            }
            if !plp.hold_reads_at_load || step.loss_w >= self.load_ratio() * self.windows.mean_of_max() {
                self.held_load_ratio.follow_relative_downward(load_ratio, plp.hold_band);
            }
        } else {
            self.held_load_ratio = Play::new(load_ratio);
        }
        if !self.latched {
            self.unlatched_ratio_low.push(-load_ratio, dt);
        }
        let settle = &plp.settle;
        if settle.enabled && step.settles && self.latched {
            let target = step.critical_c - settle.margin_k - step.uncertainty_k;
            // Down while the temperature itself is above the target (no hold, so no
            // wind-up); up only while the whole window's peak, lifted by what the slow nodes
            // still bring, stays below it, no faster than `raise_span_k` below it would raise,
            // at the share of `rate_up` its cycles leave.
            let cuts = step.temperature_c > target;
            let cool_moment = step.temperature_c < target - settle.raise_restore_cool_k;
            self.warm_s = if cool_moment { 0.0 } else { self.warm_s + dt };
            let raise_share = self.follow_raises(settle, cuts, cool_moment);
            // Within a window of a cool moment the raise is the table's recovery after a cool
            // phase, which must not wait for the slow nodes (the stress circuit's sweeper); a
            // stator that cools does not hasten a raise.
            let pending_rise_k = if self.warm_s < settle.window_s { 0.0 } else { step.pending_rise_k.max(0.0) };
            self.cut_since_latch |= cuts;
            let load_held = self.load_held(settle);
            let span_k = if load_held { settle.load_held_raise_span_k } else { settle.raise_span_k };
            let change = if cuts {
                settle.rate_down * (target - step.temperature_c)
            } else {
                settle.rate_up * raise_share * (target - self.peak.max() - pending_rise_k).max(0.0).min(span_k)
            } * dt;
            // Above the table as generated only once the settling window holds the latch's
            // own peaks: before that its peak is partly the motor's before PLP derated, which
            // says nothing of what the table lets it reach (a factor an earlier phase raised
            // stays where it is, it is not cut; nor is one raised while the load was held, once
            // the load has fallen).
            let upper = match (self.latched_s >= settle.window_s, load_held) {
                (true, true) => settle.load_held_max_factor.max(settle.max_factor),
                (true, false) => settle.max_factor.max(self.settle_factor),
                (false, _) => self.settle_factor.max(1.0),
            };
            let before = self.settle_factor;
            self.settle_factor = (self.settle_factor + change).clamp(settle.min_factor, upper);
            self.raised_since_cut |= self.settle_factor > before;
        }
    }

    /// Whether the load is held (`plp.settle.load_held_share`): latched, settling has not cut
    /// since the latch (a table it found too optimistic in this phase is no pessimist), and
    /// the loss's slow mean is at least that share of its value at the latch.
    fn load_held(&self, settle: &SettleParams) -> bool {
        settle.load_held_share > 0.0
            && !self.cut_since_latch
            && self.latch_slow_mean_w.is_some_and(|at_latch| self.slow_mean.mean() >= settle.load_held_share * at_latch)
    }

    /// The share of `rate_up` this settling step raises at, after taking in whether it
    /// `cuts` and whether it is a `cool_moment`: a cut that begins after a raise slows the
    /// raises by `raise_slowdown`; the estimate `raise_restore_cool_k` below the target
    /// restores the full rate.
    fn follow_raises(&mut self, settle: &SettleParams, cuts: bool, cool_moment: bool) -> f64 {
        if cuts && !self.cutting && self.raised_since_cut {
            self.raise_share *= settle.raise_slowdown;
        }
        if cuts {
            self.raised_since_cut = false;
        }
        if cool_moment {
            self.raise_share = full_rate();
        }
        self.cutting = cuts;
        self.raise_share
    }
}

#[cfg(test)]
#[path = "component_tests.rs"]
mod tests;
