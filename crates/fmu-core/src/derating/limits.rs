//! What the controller allows at an instant, and who set it.

use serde::{Deserialize, Serialize};

/// What limits the torque at an instant, from the outermost to the innermost limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limiter {
    /// Nothing: the full envelope T_max(n).
    Envelope,
    /// The strategy's own curve (basic) or table and windows (PLP).
    Strategy,
    /// The predictive guard.
    Guard,
    /// The closed-loop last resort.
    LastResort,
}

/// What the controller allows at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimits {
    /// Allowed motoring torque \[N*m\], >= 0.
    pub positive: f64,
    /// Allowed regenerating torque \[N*m\], <= 0.
    pub negative: f64,
    /// T_max(n) the limits are normalised by \[N*m\].
    pub envelope: f64,
    pub derating_active: bool,
    /// Load ratio tau of the end windings' floating windows (1 for strategies without windows).
    pub load_ratio: f64,
    /// What limits the motoring torque.
    pub limiter: Limiter,
    /// The rotor guard's prediction as a share of the envelope, where it ran: the held rotor
    /// cap follows it when the step is recorded.
    pub rotor_guard_share: Option<f64>,
}

impl TorqueLimits {
    pub fn normalised_motor(&self) -> f64 {
        self.positive / self.envelope
    }
    pub fn normalised_generator(&self) -> f64 {
        -self.negative / self.envelope
    }
    /// The guard or the last resort overrules the strategy.
    pub fn safety_limiting(&self) -> bool {
        matches!(self.limiter, Limiter::Guard | Limiter::LastResort)
    }
}

/// Lowers the limits to a cap (positive, and negative as a magnitude), noting who set it.
pub(super) fn cap(limits: &mut TorqueLimits, positive: f64, negative_magnitude: f64, by: Limiter) {
    if positive < limits.positive {
        limits.positive = positive;
        limits.limiter = by;
    }
    if negative_magnitude < -limits.negative {
        limits.negative = -negative_magnitude;
    }
}
