//! Where a run's rows go (`RowSink`), what a run gives back (`Run`), how a run is asked to
//! stop (`Interrupt`), and the bounds a run is checked against before it starts.

use std::sync::Arc;

use super::{MasterError, Result};

/// Where a run's rows go as they are computed: kept in memory, or written out as they come
/// (so a run that fails or is interrupted keeps every row it computed).
pub trait RowSink {
    /// The column names, once, before the first row.
    fn header(&mut self, _names: &[String]) -> Result<()> {
        Ok(())
    }
    fn row(&mut self, row: &[f64]) -> Result<()>;
}

impl RowSink for Vec<Vec<f64>> {
    fn row(&mut self, row: &[f64]) -> Result<()> {
        self.push(row.to_vec());
        Ok(())
    }
}

/// A flag the user's signal sets and long runs look at between steps, so that they stop
/// cleanly (their temporary folders removed, their rows kept) instead of being killed.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Arc<std::sync::atomic::AtomicBool>);

impl Interrupt {
    pub fn raise(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    pub fn is_raised(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Err(Interrupted) once the flag is raised.
    pub fn check(&self, time_s: f64) -> Result<()> {
        if self.is_raised() {
            return Err(MasterError::Interrupted(time_s));
        }
        Ok(())
    }
}

/// What a run gives: rows, and why it ended early, if it did.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub rows: Vec<Vec<f64>>,
    pub stopped: Option<String>,
}

/// The most communication steps one run may take, and the most rows it may record: a run
/// beyond them is refused up front (it would run for hours, or fill the memory).
pub const MAX_STEPS: u64 = 100_000_000;
pub const MAX_ROWS: u64 = 10_000_000;

/// Refuses a communication step no run can take (a system's or a single FMU's).
pub fn check_step(step: f64) -> Result<()> {
    if !(step.is_finite() && step > 0.0) {
        return Err(MasterError::Argument(format!("the step ({step} s) must be finite and positive")));
    }
    Ok(())
}

/// Refuses a run of `steps` steps recording every `interval`-th before it starts.
pub fn check_work(steps: u64, interval: u64) -> Result<()> {
    if steps > MAX_STEPS {
        return Err(MasterError::TooLarge(format!(
            "{steps} communication steps is more than {MAX_STEPS}: use a larger step or a shorter stop time"
        )));
    }
    if steps / interval.max(1) > MAX_ROWS {
        return Err(MasterError::TooLarge(format!(
            "{} rows is more than {MAX_ROWS}: record every n-th step (--interval)",
            steps / interval.max(1)
        )));
    }
    Ok(())
}

/// Full steps of `step` in `span`, and the shorter last step that lands on its end, if one
/// is needed (a remainder below 1e-9 steps is rounding, not a step). More than `MAX_STEPS`
/// steps is refused here, before any count is made an integer (1e20 steps saturated u64 and
/// wrapped to a run of one row).
pub fn step_plan(span: f64, step: f64) -> Result<(u64, Option<f64>)> {
    let ratio = span / step;
    if !(ratio.is_finite() && ratio >= 0.0 && step > 0.0) || ratio > MAX_STEPS as f64 {
        return Err(MasterError::TooLarge(format!(
            "{} communication steps of {} s in {} s is more than {MAX_STEPS}: use a larger step or a shorter stop time",
            shortest(ratio.ceil()),
            shortest(step),
            shortest(span)
        )));
    }
    let full = (ratio + 1e-9).floor() as u64;
    let rest = span - full as f64 * step;
    Ok((full, (rest > 1e-9 * step).then_some(rest)))
}

/// A number as a person reads it: as written between 1e-4 and 1e15 (and 0), else in
/// exponent form (no 300-digit decimals in a message).
pub fn shortest(x: f64) -> String {
    if x == 0.0 || (x.is_finite() && (1e-4..1e15).contains(&x.abs())) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}
