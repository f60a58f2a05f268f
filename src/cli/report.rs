//! Tables for the terminal and CSV files for the results folder.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use derating::study::StudyRow;
use fmu_core::metrics::Summary;
use fmu_core::sim::Sample;

/// The paper's Table 2 for our car, plus per-lap times, maxima and the derating start.
pub fn summary_table(summaries: &[Summary]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<10} {:>13} {:>12} {:>13} {:>13} {:>19} {:>12} {:>11} {:>11} {:>15}",
        "strategy",
        "total time/s",
        "mean lap/s",
        "fluct. motor",
        "fluct. gen.",
        "energy/kWh/100km",
        "max T_ew/°C",
        "max T_st/°C",
        "max T_rt/°C",
        "derating from/s"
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
    write_rows_csv(path, series)
}

/// Any rows as CSV, one column per field.
pub fn write_rows_csv<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let mut writer = csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    for row in rows {
        writer.serialize(row).with_context(|| format!("cannot write {}", path.display()))?;
    }
    writer.flush().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// One line per study case.
pub fn study_table(rows: &[StudyRow], warning_c: f64) -> String {
    let mut out = String::new();
    let above = format!("s > {warning_c:.0} °C");
    let _ = writeln!(
        out,
        "{:<18} {:>8} {:>4} {:>7} {:>5} {:>5} {:>5} {:>5} {:>5} {:<6} {:>10} {:>8} {:>8} {:>9} {:>10} {:>10} {:>10} {:>10}",
        "circuit",
        "length/m",
        "laps",
        "cool/°C",
        "R12x",
        "C2x",
        "σ/K",
        "lag/s",
        "dt/s",
        "strat.",
        "mean lap/s",
        "fl.motor",
        "fl.gen",
        "kWh/100km",
        "max T_ew/°C",
        "max T_rt/°C",
        above,
        "s guarded"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<18} {:>8.0} {:>4} {:>7.0} {:>5.2} {:>5.2} {:>5.2} {:>5.1} {:>5.3} {:<6} {:>10.2} {:>8.1} {:>8.1} {:>9.1} {:>11.2} {:>11.2} {:>10.1} {:>10.1}{}",
            r.circuit,
            r.length_m,
            r.laps,
            r.coolant_c,
            r.r12_factor,
            r.c2_factor,
            r.sensor_noise_k,
            r.sensor_lag_s,
            r.dt_s,
            r.strategy,
            r.mean_lap_s,
            r.fluctuation_motor,
            r.fluctuation_generator,
            r.energy_kwh_per_100km,
            r.max_end_winding_c,
            r.max_rotor_c,
            r.time_above_warning_s,
            r.time_safety_limiting_s,
            if r.completed { "" } else { "  (not completed)" }
        );
    }
    out
}

/// `derating simulate`'s arguments that run this study row's case again; `track`: its
/// `--track` file (None: the embedded handling circuit, simulate's default).
pub fn simulate_again(row: &derating::study::StudyRow, track: Option<&std::path::Path>) -> String {
    // Quoted as a shell reads it, so that a path with spaces or quotes is one argument.
    let track = track.map_or(String::new(), |path| {
        let path = path.to_string_lossy();
        format!(" --track {}", shlex::try_quote(&path).unwrap_or_else(|_| format!("'{path}'").into()))
    });
    format!(
        "derating simulate{track} --laps {} --dt {} --coolant {} --sensor-noise {} --sensor-lag {} --r12-factor {} --c2-factor {}",
        row.laps, row.dt_s, row.coolant_c, row.sensor_noise_k, row.sensor_lag_s, row.r12_factor, row.c2_factor
    )
}

/// The counts of cases that break each promise (`derating::study::promise_breaks`), and the
/// pairs to look at with the command that runs each again; `track_of` names a circuit's file.
pub fn promise_breaks(b: &derating::study::PromiseBreaks, track_of: &dyn Fn(&str) -> Option<std::path::PathBuf>) -> String {
    use derating::study::{CALM_AIM_RATIO, CALM_PROMISE_RATIO, PROMISE_TOLERANCE_K};
    let worst = b.worst_fluctuation_ratio.map_or("-".to_string(), |r| format!("{r:.1}"));
    let under_floor = match b.fluctuation_ratio_below_5_under_floor {
        0 => String::new(),
        n => format!("; in {n} of them {CALM_PROMISE_RATIO}x asks for less than PLP's floor, the depth of its cut alone"),
    };
    let slowdown = match (b.largest_plp_slowdown_s, b.largest_plp_slowdown_percent) {
        (Some(s), Some(percent)) => format!(
            " (by at most {:.2} ms a lap, {percent:.4} %; {} of them where basic derates)",
            1e3 * s,
            b.plp_slower_where_basic_derates
        ),
        _ => String::new(),
    };
    format!(
        "\npromises broken, of {} cases: end windings above critical + {PROMISE_TOLERANCE_K} K: {}; rotor above its limit + \
         {PROMISE_TOLERANCE_K} K: {}; stint not completed: {}\nof {} basic/PLP pairs: PLP slower than basic: {}{slowdown}; of the {} \
         where basic derates, fluctuation ratio below {CALM_PROMISE_RATIO}: {} (worst {worst}{under_floor}), below the aim of {CALM_AIM_RATIO}: {}\n",
        b.cases,
        b.end_winding_above_limit,
        b.rotor_above_limit,
        b.not_completed,
        b.pairs,
        b.plp_slower,
        b.pairs_where_basic_derates,
        b.fluctuation_ratio_below_5,
        b.fluctuation_ratio_below_10
    ) + &[("slowest pair against basic", &b.slowest_pair), ("least calm pair where basic derates", &b.least_calm_pair)]
        .iter()
        .filter_map(|(what, row)| row.as_ref().map(|row| format!("{what}: {}, again with its series: {}\n", row.circuit, simulate_again(row, track_of(&row.circuit).as_deref()))))
        .collect::<String>()
}
