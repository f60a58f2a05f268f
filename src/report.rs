//! Tables for the terminal and CSV files for the results folder.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use fmu_core::metrics::Summary;
use fmu_core::sim::Sample;

/// The paper's Table 2 for our car, plus per-lap times, maxima and the derating start.
pub fn summary_table(summaries: &[Summary]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<10} {:>13} {:>12} {:>13} {:>13} {:>19} {:>12} {:>11} {:>11} {:>15}",
        "strategy", "total time/s", "mean lap/s", "fluct. motor", "fluct. gen.", "energy/kWh/100km", "max T_ew/°C", "max T_st/°C", "max T_rt/°C", "derating from/s"
    );
    for s in summaries {
        let laps = s.lap_times_s.len().max(1) as f64;
        let since = s.derating_active_since_s.map_or("-".to_string(), |t| format!("{t:.1}"));
        let _ = writeln!(
            out,
            "{:<10} {:>13.2} {:>12.2} {:>13.1} {:>13.1} {:>19.1} {:>12.2} {:>11.2} {:>11.2} {:>15}{}",
            s.strategy,
            s.total_time_s,
            s.total_time_s / laps,
            s.fluctuation_motor,
            s.fluctuation_generator,
            s.energy_kwh_per_100km,
            s.max_temp_c.end_winding,
            s.max_temp_c.stator,
            s.max_temp_c.rotor,
            since,
            if s.completed { "" } else { "  (laps not completed)" }
        );
    }
    let _ = writeln!(out, "\nlap times / s");
    for s in summaries {
        let laps: Vec<String> = s.lap_times_s.iter().map(|t| format!("{t:.2}")).collect();
        let _ = writeln!(out, "{:<10} {}", s.strategy, laps.join("  "));
    }
    out
}

/// One row per step, one column per field of `Sample`.
pub fn write_series_csv(path: &Path, series: &[Sample]) -> Result<()> {
    let mut writer = csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    for row in series {
        writer.serialize(row).with_context(|| format!("cannot write {}", path.display()))?;
    }
    writer.flush().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
