//! PNG figures in the manner of the paper's Figs. 2, 9/10 and 11.

use std::path::Path;

use anyhow::{anyhow, Result};
use fmu_core::motor::Motor;
use fmu_core::sim::Sample;
use plotters::coord::ranged1d::AsRangedCoord;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The plotting backend draws text only with a registered font; ours ships in the binary.
pub fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

/// One curve: legend label, colour, line width, y values (x comes from the panel).
struct Curve<'a> {
    label: &'a str,
    color: RGBColor,
    width: u32,
    y: Vec<f64>,
}

impl<'a> Curve<'a> {
    fn new(label: &'a str, color: RGBColor, y: Vec<f64>) -> Self {
        Self { label, color, width: 2, y }
    }
}

/// Generator under motor: drawn wide and light beneath a narrow motor line, so that both
/// stay visible where they coincide.
fn motor_and_generator<'a>(series: &[Sample], motor: impl Fn(&Sample) -> f64, generator: impl Fn(&Sample) -> f64) -> [Curve<'a>; 2] {
    [
        Curve { label: "generator", color: RGBColor(120, 200, 120), width: 5, y: column(series, generator) },
        Curve { label: "motor", color: BLACK, width: 1, y: column(series, motor) },
    ]
}

fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e:?}")
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// A chart of our figures: drawn into a PNG.
type Chart<'a, CT> = ChartContext<'a, BitMapBackend<'a>, CT>;

/// A chart on `area` as every figure builds one: the caption, a margin, label areas of
/// `label_areas` (x, y) pixels.
fn chart_on<'a, X: AsRangedCoord, Y: AsRangedCoord>(
    area: &DrawingArea<BitMapBackend<'a>, Shift>,
    caption: &str,
    label_areas: (u32, u32),
    x: X,
    y: Y,
) -> Result<Chart<'a, Cartesian2d<X::CoordDescType, Y::CoordDescType>>> {
    ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(label_areas.0)
        .y_label_area_size(label_areas.1)
        .build_cartesian_2d(x, y)
        .map_err(draw_err)
}

/// The x-y charts' label areas (x, y) \[px\]; the study's case labels and log axis take more.
const XY_LABEL_AREAS: (u32, u32) = (35, 60);
const STUDY_LABEL_AREAS: (u32, u32) = (40, 70);

/// The grid and the axis descriptions of an x-y chart.
fn draw_mesh(chart: &mut Chart<'_, Cartesian2d<RangedCoordf64, RangedCoordf64>>, x_desc: &str, y_desc: &str) -> Result<()> {
    chart.configure_mesh().x_desc(x_desc).y_desc(y_desc).label_style(("sans-serif", 14)).draw().map_err(draw_err)
}

/// The legend as every figure draws it, at `position`.
fn draw_legend<'a, CT: CoordTranslate>(chart: &mut Chart<'a, CT>, position: SeriesLabelPosition) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(position)
        .draw()
        .map_err(draw_err)
}

/// What a time panel shows besides its curves: a fixed y range, lap boundaries as vertical
/// lines, a limit as a labelled horizontal line.
#[derive(Default)]
struct Marks<'a> {
    y_range: Option<(f64, f64)>,
    laps_s: &'a [f64],
    limit: Option<(f64, &'a str)>,
}

fn line_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: &[f64],
    curves: &[Curve],
    marks: &Marks,
) -> Result<()> {
    let (x0, x1) = bounds(x.iter().copied());
    let (y0, y1) =
        marks.y_range.unwrap_or_else(|| bounds(curves.iter().flat_map(|c| c.y.iter().copied()).chain(marks.limit.map(|(v, _)| v))));
    let mut chart = chart_on(area, title, XY_LABEL_AREAS, x0..x1, y0..y1)?;
    draw_mesh(&mut chart, x_label, y_label)?;
    let lap_colour = RGBColor(60, 60, 160);
    for (i, &t) in marks.laps_s.iter().enumerate() {
        let line = chart
            .draw_series(std::iter::once(PathElement::new(vec![(t, y0), (t, y1)], lap_colour.mix(0.7).stroke_width(2))))
            .map_err(draw_err)?;
        if i == 0 {
            line.label("lap ends").legend(move |(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 20, ly)], lap_colour.stroke_width(1)));
        }
    }
    if let Some((value, label)) = marks.limit {
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(x0, value), (x1, value)], MAGENTA.stroke_width(2))))
            .map_err(draw_err)?
            .label(label)
            .legend(|(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 20, ly)], MAGENTA.stroke_width(2)));
    }
    for curve in curves {
        let style = curve.color.stroke_width(curve.width);
        chart
            .draw_series(LineSeries::new(x.iter().copied().zip(curve.y.iter().copied()), style))
            .map_err(draw_err)?
            .label(curve.label)
            .legend(move |(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 20, ly)], style));
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
}

fn column(series: &[Sample], f: impl Fn(&Sample) -> f64) -> Vec<f64> {
    series.iter().map(f).collect()
}

/// Fig. 2: desired and actual velocity over time.
pub fn velocity(path: &Path, strategy: &str, series: &[Sample], laps_s: &[f64]) -> Result<()> {
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let t = column(series, |s| s.time_s);
    line_panel(
        &root,
        &format!("Desired and actual velocity ({strategy})"),
        "time / s",
        "velocity / km/h",
        &t,
        &[
            Curve::new("desired", RGBColor(150, 150, 150), column(series, |s| s.desired_speed_kmh)),
            Curve::new("actual", BLUE, column(series, |s| s.speed_kmh)),
        ],
        &Marks { laps_s, ..Marks::default() },
    )?;
    root.present().map_err(draw_err)
}

/// Figs. 9/10: temperatures, normalised torque and fluctuation number over time, with the
/// lap ends and the critical end-winding temperature marked; one 0-1 torque axis for every
/// strategy.
pub fn overview(path: &Path, strategy: &str, series: &[Sample], laps_s: &[f64], critical_c: f64) -> Result<()> {
    let root = BitMapBackend::new(path, (1200, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let panels = root.split_evenly((3, 1));
    let t = column(series, |s| s.time_s);
    let critical = format!("critical {critical_c:.0} °C");
    line_panel(
        &panels[0],
        &format!("Temperatures ({strategy})"),
        "time / s",
        "temperature / °C",
        &t,
        &[
            Curve::new("end windings", RED, column(series, |s| s.end_winding_c)),
            Curve::new("stator", RGBColor(230, 140, 0), column(series, |s| s.stator_c)),
            Curve::new("rotor", BLUE, column(series, |s| s.rotor_c)),
        ],
        &Marks { laps_s, limit: Some((critical_c, &critical)), ..Marks::default() },
    )?;
    line_panel(
        &panels[1],
        "Normalised torque",
        "time / s",
        "allowed torque / T_max(n)",
        &t,
        &motor_and_generator(series, |s| s.normalised_motor, |s| s.normalised_generator),
        &Marks { laps_s, y_range: Some((0.0, 1.05)), ..Marks::default() },
    )?;
    line_panel(
        &panels[2],
        "Fluctuation number",
        "time / s",
        "f_s / -",
        &t,
        &motor_and_generator(series, |s| s.fluctuation_motor, |s| s.fluctuation_generator),
        &Marks { laps_s, ..Marks::default() },
    )?;
    root.present().map_err(draw_err)
}

/// Fig. 11: operating points (torque over speed) with the maximum-torque curve.
pub fn operating_points(path: &Path, strategy: &str, series: &[Sample], motor: &Motor) -> Result<()> {
    let root = BitMapBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let n_max = motor.p.max_speed_rpm;
    let t_max = motor.p.max_torque * 1.05;
    let mut chart = chart_on(&root, &format!("Operating points ({strategy})"), XY_LABEL_AREAS, 0.0..n_max, -t_max..t_max)?;
    draw_mesh(&mut chart, "motor speed / rpm", "motor torque / N*m")?;
    // The envelope first and thin: the points at full torque stay visible on it.
    let envelope: Vec<(f64, f64)> = (0..=300).map(|i| i as f64 * n_max / 300.0).map(|n| (n, motor.max_torque(n))).collect();
    for sign in [1.0, -1.0] {
        let series = LineSeries::new(envelope.iter().map(|&(n, t)| (n, sign * t)), RED.stroke_width(1));
        let drawn = chart.draw_series(series).map_err(draw_err)?;
        if sign > 0.0 {
            drawn.label("T_max(n)").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(1)));
        }
    }
    let during = RGBColor(230, 110, 0);
    for (active, colour, label) in [(false, BLUE, "before derating"), (true, during, "during derating")] {
        chart
            .draw_series(
                series
                    .iter()
                    .filter(|s| s.derating_active == active)
                    .map(|s| Circle::new((s.motor_speed_rpm, s.motor_torque_nm), 1, colour.mix(0.3).filled())),
            )
            .map_err(draw_err)?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
    }
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    root.present().map_err(draw_err)
}

/// The PLP Pareto front (total time against motor-mode fluctuation) with the basic strategy
/// and the default PLP settings marked.
pub fn pareto(
    path: &Path,
    front: &[derating::optimize::FrontPoint],
    basic: (f64, f64),
    defaults: (f64, f64),
    given_label: &str,
) -> Result<()> {
    let root = BitMapBackend::new(path, (900, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let xs = front.iter().map(|p| p.mean_lap_s).chain([basic.0, defaults.0]);
    let ys = front.iter().map(|p| p.fluctuation_motor).chain([basic.1, defaults.1]);
    let (x0, x1) = bounds(xs);
    let (y0, y1) = bounds(ys);
    let mut chart = chart_on(&root, "PLP Pareto front: performance against drivability", XY_LABEL_AREAS, x0..x1, y0..y1)?;
    draw_mesh(&mut chart, "mean lap time / s", "fluctuation number, motor mode (worst circuit) / -")?;
    chart
        .draw_series(front.iter().map(|p| Circle::new((p.mean_lap_s, p.fluctuation_motor), 4, BLUE.filled())))
        .map_err(draw_err)?
        .label("Pareto front (NSGA-II)")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE.filled()));
    chart
        .draw_series([TriangleMarker::new(defaults, 8, RGBColor(0, 150, 0).filled())])
        .map_err(draw_err)?
        .label(given_label)
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, RGBColor(0, 150, 0).filled()));
    chart
        .draw_series([Cross::new(basic, 8, RED.stroke_width(3))])
        .map_err(draw_err)?
        .label("basic derating")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(3)));
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    root.present().map_err(draw_err)
}

/// The thermal fit's Pareto front (RMS deviations) with the chosen compromise marked.
pub fn fit_front(path: &Path, front: &[(Vec<f64>, [f64; 2])], chosen: usize) -> Result<()> {
    let root = BitMapBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let rms: Vec<(f64, f64)> = front.iter().map(|(_, f)| (f[0].sqrt(), f[1].sqrt())).collect();
    let (x0, x1) = bounds(rms.iter().map(|p| p.0));
    let (y0, y1) = bounds(rms.iter().map(|p| p.1));
    let mut chart = chart_on(&root, "Thermal fit: Pareto front (F_ew, F_rt as RMS)", XY_LABEL_AREAS, x0..x1, y0..y1)?;
    draw_mesh(&mut chart, "RMS deviation end windings / K", "RMS deviation rotor / K")?;
    chart.draw_series(rms.iter().map(|&p| Circle::new(p, 3, BLUE.filled()))).map_err(draw_err)?;
    chart.draw_series([Cross::new(rms[chosen], 8, RED.stroke_width(3))]).map_err(draw_err)?;
    root.present().map_err(draw_err)
}

/// Paper Fig. 4: measured and simulated temperatures of the validation load cycle.
pub fn validation(path: &Path, data: &derating::fit::Measurements, ew: &[f64], rt: &[f64]) -> Result<()> {
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    line_panel(
        &root,
        "Validation load cycle: measured (bench) and simulated (4-node fit)",
        "time / s",
        "temperature / °C",
        &data.time_s,
        &[
            Curve::new("end windings measured", RGBColor(255, 150, 150), data.end_winding_c.clone()),
            Curve::new("end windings simulated", RED, ew.to_vec()),
            Curve::new("rotor measured", RGBColor(150, 150, 255), data.rotor_c.clone()),
            Curve::new("rotor simulated", BLUE, rt.to_vec()),
        ],
        &Marks::default(),
    )?;
    root.present().map_err(draw_err)
}

/// The study's cases side by side: motor and generator fluctuation numbers (log scale) and
/// the maximum end-winding temperature against the critical one, a bar per strategy.
/// (Long: two panels of one figure drawn top to bottom; split, the pieces would pass the same
/// layout, scales and colours around.)
pub fn study(path: &Path, rows: &[derating::study::StudyRow], critical_c: f64) -> Result<()> {
    let (cases, case_of) = study_cases(rows);
    let strategies: Vec<&str> = {
        let mut seen: Vec<&str> = Vec::new();
        for r in rows {
            if !seen.contains(&r.strategy.as_str()) {
                seen.push(&r.strategy);
            }
        }
        seen
    };
    let colours = [RGBColor(200, 80, 40), RGBColor(40, 90, 200), RGBColor(90, 160, 60)];
    let width = (160 * cases.len()).clamp(800, 4000) as u32;
    let root = BitMapBackend::new(path, (width, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let panels = root.split_evenly((2, 1));
    let slot = |case: usize, strategy: usize| {
        let w = 0.8 / strategies.len() as f64;
        let x0 = case as f64 - 0.4 + strategy as f64 * w;
        (x0, x0 + w)
    };
    // Each strategy's rows, in the strategies' order: the panels draw them alike.
    let rows_of: Vec<Vec<usize>> = strategies.iter().map(|name| (0..rows.len()).filter(|&i| rows[i].strategy == *name).collect()).collect();
    // A label a slot of 160 px at most: more would print over each other.
    let x_labels = cases.len().min(width as usize / 160).max(2);
    let x_range = -0.6..(cases.len() as f64 - 0.4);
    let label_case = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            cases.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    // Fluctuation numbers span decades: a log axis.
    let fl_max = rows.iter().map(|r| r.fluctuation_motor.max(r.fluctuation_generator)).fold(10.0, f64::max) * 2.0;
    let mut chart = chart_on(
        &panels[0],
        "Fluctuation number per case (motor: solid, generator: light)",
        STUDY_LABEL_AREAS,
        x_range.clone(),
        (1.0..fl_max).log_scale(),
    )?;
    chart
        .configure_mesh()
        .x_labels(x_labels)
        .x_label_formatter(&label_case)
        .y_desc("fluctuation number")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    for (k, name) in strategies.iter().enumerate() {
        let colour = colours[k % colours.len()];
        chart
            .draw_series(rows_of[k].iter().map(|&i| {
                let (x0, x1) = slot(case_of[i], k);
                let mid = 0.5 * (x0 + x1);
                Rectangle::new([(x0, 1.0), (mid, rows[i].fluctuation_motor.max(1.0))], colour.filled())
            }))
            .map_err(draw_err)?
            .label(name.to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], colour.filled()));
        chart
            .draw_series(rows_of[k].iter().map(|&i| {
                let (x0, x1) = slot(case_of[i], k);
                let mid = 0.5 * (x0 + x1);
                Rectangle::new([(mid, 1.0), (x1, rows[i].fluctuation_generator.max(1.0))], colour.mix(0.4).filled())
            }))
            .map_err(draw_err)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;

    let t_min = rows.iter().map(|r| r.max_end_winding_c).fold(critical_c - 10.0, f64::min) - 1.0;
    let mut chart =
        chart_on(&panels[1], "Maximum end-winding temperature per case", STUDY_LABEL_AREAS, x_range.clone(), t_min..critical_c + 2.0)?;
    chart
        .configure_mesh()
        .x_labels(x_labels)
        .x_label_formatter(&label_case)
        .y_desc("max T_ew / °C")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    for (k, indices) in rows_of.iter().enumerate() {
        let colour = colours[k % colours.len()];
        chart
            .draw_series(indices.iter().map(|&i| {
                let (x0, x1) = slot(case_of[i], k);
                Rectangle::new([(x0, t_min), (x1, rows[i].max_end_winding_c)], colour.filled())
            }))
            .map_err(draw_err)?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(vec![(x_range.start, critical_c), (x_range.end, critical_c)], BLACK.stroke_width(2))))
        .map_err(draw_err)?
        .label(format!("critical {critical_c:.0} °C"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    root.present().map_err(draw_err)
}

/// The study plot's cases and each row's case: a case is what the study varies besides the
/// strategy (circuit, plant factors and coolant, and the sensor's noise and lag and the step
/// where the study takes more than one of them), so that every row has a slot of its own and
/// a slot's label names the case it shows.
fn study_cases(rows: &[derating::study::StudyRow]) -> (Vec<String>, Vec<usize>) {
    let varies = |value: fn(&derating::study::StudyRow) -> f64| rows.windows(2).any(|w| value(&w[0]) != value(&w[1]));
    let (noise, lag, step) = (varies(|r| r.sensor_noise_k), varies(|r| r.sensor_lag_s), varies(|r| r.dt_s));
    let mut labels: Vec<String> = Vec::new();
    let mut case_of_label: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let case_of = rows
        .iter()
        .map(|r| {
            let mut label: String = r.circuit.chars().take(12).collect();
            for (factor, name) in [(r.r12_factor, "R12"), (r.c2_factor, "C2")] {
                if factor != 1.0 {
                    label += &format!(" {name}x{factor}");
                }
            }
            label += &format!(" {:.0}°C", r.coolant_c);
            if noise {
                label += &format!(" σ{}K", r.sensor_noise_k);
            }
            if lag {
                label += &format!(" lag{}s", r.sensor_lag_s);
            }
            if step {
                label += &format!(" dt{}s", r.dt_s);
            }
            *case_of_label.entry(label.clone()).or_insert_with(|| {
                labels.push(label);
                labels.len() - 1
            })
        })
        .collect();
    (labels, case_of)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows that differ only in the sensor or the step are cases of their own (each strategy's
    /// row of a case in the same slot), and every slot carries its case's label.
    #[test]
    fn every_study_row_has_a_slot_of_its_own() {
        let row = |strategy: &str, noise: f64, dt: f64| derating::study::StudyRow {
            circuit: "handling-circuit".into(),
            length_m: 2942.0,
            laps: 10,
            coolant_c: 65.0,
            r12_factor: 1.0,
            c2_factor: 1.0,
            sensor_noise_k: noise,
            sensor_lag_s: 0.0,
            dt_s: dt,
            strategy: strategy.into(),
            completed: true,
            mean_lap_s: 87.0,
            fluctuation_motor: 100.0,
            fluctuation_generator: 100.0,
            fluctuation_motor_floor: 10.0,
            energy_kwh_per_100km: 80.0,
            max_end_winding_c: 179.0,
            max_rotor_c: 140.0,
            time_above_warning_s: 0.0,
            time_safety_limiting_s: 0.0,
        };
        let rows = [
            row("basic", 0.0, 0.1),
            row("plp", 0.0, 0.1),
            row("basic", 1.0, 0.1),
            row("plp", 1.0, 0.1),
            row("basic", 1.0, 0.01),
            row("plp", 1.0, 0.01),
        ];
        let (labels, case_of) = study_cases(&rows);
        assert_eq!(case_of, vec![0, 0, 1, 1, 2, 2]);
        assert_eq!(labels.len(), 3);
        assert!(labels[1].contains("σ1K") && labels[1].contains("dt0.1s") && labels[2].contains("dt0.01s"), "{labels:?}");
        // Nothing varies but the strategy: one case, labelled without sensor or step.
        let (labels, case_of) = study_cases(&rows[..2]);
        assert_eq!((labels.len(), case_of), (1, vec![0, 0]));
        assert!(!labels[0].contains('σ') && !labels[0].contains("dt"));
    }
}
