//! The thermal commands: `steady-state`, `lut` (the PLP table), `bench-data` and `fit`
//! (the nine thermal parameters fitted to bench data with NSGA-II).

use std::path::Path;

use anyhow::{Context, Result};
use fmu_core::derating::EnduranceTable;
use fmu_core::motor::Motor;
use fmu_core::thermal::{steady_state, ThermalNetwork};
use fmu_core::track::Track;
use fmu_core::Params;
use serde::Serialize;

use super::args::Circuit;
use super::session::{emit, say, tell, Session};
use super::{files, plots};

#[derive(Serialize)]
struct SteadyReport {
    speed_rpm: f64,
    torque_nm: f64,
    coolant_c: f64,
    temperature_c: NodeValues,
    loss_w: NodeValues,
    iterations: usize,
}

#[derive(Serialize)]
struct NodeValues {
    end_winding: f64,
    stator: f64,
    rotor: f64,
}

pub fn steady_state_command(speed: f64, torque: f64, coolant: f64, params: Option<&Path>, json: bool) -> Result<()> {
    let params = files::load_params(params)?;
    let motor = Motor::new(params.motor.clone());
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let ss = steady_state(&motor, &net, torque, speed, coolant)?;
    let report = SteadyReport {
        speed_rpm: speed,
        torque_nm: torque,
        coolant_c: coolant,
        temperature_c: NodeValues { end_winding: ss.temps.end_winding_c, stator: ss.temps.stator_c, rotor: ss.temps.rotor_c },
        loss_w: NodeValues { end_winding: ss.losses.end_winding, stator: ss.losses.stator, rotor: ss.losses.rotor },
        iterations: ss.iterations,
    };
    if json {
        say!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        say!("steady state at {speed} rpm, {torque} N*m, coolant {coolant} degC")?;
        say!("{:<12} {:>16} {:>10}", "node", "temperature/degC", "loss/W")?;
        for (name, t, p) in [
            ("end winding", ss.temps.end_winding_c, ss.losses.end_winding),
            ("stator", ss.temps.stator_c, ss.losses.stator),
            ("rotor", ss.temps.rotor_c, ss.losses.rotor),
        ] {
            say!("{name:<12} {t:>16.3} {p:>10.1}")?;
        }
        say!("{:<12} {:>16} {:>10.1}", "total", "", ss.losses.total())?;
    }
    Ok(())
}

pub fn lut_command(params: Option<&Path>, json: bool) -> Result<()> {
    let params = files::load_params(params)?;
    let net = ThermalNetwork::new(params.thermal.clone(), params.motor.max_speed_rpm);
    let table = EnduranceTable::generate(&Motor::new(params.motor.clone()), &net, &params.plp);
    if json {
        return emit(&serde_json::to_string_pretty(&table)?);
    }
    let mut text = format!("endurable end-winding loss / W (torque / N*m) at T_crit = {} degC\n", table.critical_c);
    text += &format!("{:>9}", "rpm \\ °C");
    for inlet in &table.inlets_c {
        text += &format!(" {:>14}", format!("{inlet:.0}"));
    }
    text.push('\n');
    for (i, n) in table.speeds_rpm.iter().enumerate() {
        text += &format!("{n:>9.0}");
        for j in 0..table.inlets_c.len() {
            text += &format!(" {:>14}", format!("{:.0} ({:.0})", table.loss_w[i][j], table.torque_nm[i][j]));
        }
        text.push('\n');
    }
    emit(&text)
}

pub fn fit_command(
    session: &Session,
    measurements: &Path,
    validation: Option<&Path>,
    settings: &nsga2::Settings,
    out: &Path,
    json: bool,
) -> Result<()> {
    let (population, generations) = (settings.population, settings.generations);
    use derating::fit::{apply, compromise, validate, FitProblem, Measurements, BOUNDS};
    let input_error = |message: String| files::InputError { path: measurements.to_path_buf(), message };
    let fit_data = Measurements::read(measurements).map_err(input_error)?;
    let check_data =
        validation.map(|p| Measurements::read(p).map_err(|message| files::InputError { path: p.to_path_buf(), message })).transpose()?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let defaults = Params::default();
    let problem = FitProblem { measurements: &fit_data, motor: defaults.motor.clone() };
    let bar = session.bar(json, "generation");
    bar.set_length(generations as u64);
    let started = std::time::Instant::now();
    let outcome = nsga2::optimize(&problem, settings, &mut |g| bar.set_position(g as u64));
    super::session::unless_cancelled(outcome.cancelled)?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let front: Vec<(Vec<f64>, [f64; 2])> =
        outcome.archive.iter().map(|i| (i.x.clone(), [i.evaluation.objectives[0], i.evaluation.objectives[1]])).collect();
    let chosen = compromise(&front).context("the fit found no solution")?;
    let (thermal, motor) = apply(&front[chosen].0, &defaults.motor);
    write_fit_front(&out.join("fit_front.csv"), &front, chosen)?;
    let fitted = Params { thermal: thermal.clone(), motor: motor.clone(), ..Params::default() };
    std::fs::write(
        out.join("fitted.toml"),
        format!("# thermal fit of {} (use with --params)\n{}", measurements.display(), toml::to_string_pretty(&fitted)?),
    )?;
    plots::register_font();
    plots::fit_front(&out.join("fit_front.png"), &front, chosen)?;
    let table = match &check_data {
        Some(data) => {
            let (v, ew, rt) = validate(data, &thermal, &motor);
            plots::validation(&out.join("validation.png"), data, &ew, &rt)?;
            Some(v)
        }
        None => None,
    };
    if json {
        #[derive(Serialize)]
        struct Report<'a> {
            thermal: &'a fmu_core::params::ThermalParams,
            iron_stator_share: f64,
            rms_end_winding_k: f64,
            rms_rotor_k: f64,
            validation: Option<derating::fit::Validation>,
            front_size: usize,
            seconds: f64,
        }
        let f = front[chosen].1;
        let report = Report {
            thermal: &thermal,
            iron_stator_share: motor.iron_stator_share,
            rms_end_winding_k: f[0].sqrt(),
            rms_rotor_k: f[1].sqrt(),
            validation: table,
            front_size: front.len(),
            seconds,
        };
        say!("{}", serde_json::to_string_pretty(&report)?)?;
        return Ok(());
    }
    say!("NSGA-II: population {population} x {generations} generations in {seconds:.1} s; {} points on the front", front.len())?;
    say!(
        "compromise (smallest RMS sum): RMS end windings {:.2} K, rotor {:.2} K on the fit data",
        front[chosen].1[0].sqrt(),
        front[chosen].1[1].sqrt()
    )?;
    for (name, value) in BOUNDS.iter().map(|b| b.0).zip(&front[chosen].0) {
        say!("  {name:<18} {value:.5}")?;
    }
    if let Some(v) = table {
        say!("\nvalidation on {} (the paper's Table 1):", validation.unwrap().display())?;
        print_table_1(&v)?;
    }
    say!("results in {}/ (fitted.toml works as --params)", out.display())?;
    Ok(())
}

pub fn bench_data_command(circuit: Circuit, seed: u64, out: &Path) -> Result<()> {
    let track = match circuit {
        Circuit::Handling => Track::default_circuit(),
        Circuit::TestTrack => Track::test_track(),
    };
    let rows = derating::fit::bench_log(&Params::default(), &track, seed);
    let mut writer = csv::Writer::from_path(out).with_context(|| format!("cannot write {}", out.display()))?;
    for row in &rows {
        writer.serialize(row)?;
    }
    writer.flush()?;
    tell!(
        "{} rows ({:.0} s) of synthetic bench data on {} written to {}",
        rows.len(),
        rows.last().map_or(0.0, |r| r.time_s),
        track.name,
        out.display()
    );
    Ok(())
}

/// Every point of the fit's front: the parameters, both RMS deviations, which one was chosen.
fn write_fit_front(path: &Path, front: &[(Vec<f64>, [f64; 2])], chosen: usize) -> Result<()> {
    use derating::fit::BOUNDS;
    let mut writer = csv::Writer::from_path(path)?;
    let mut header: Vec<String> = BOUNDS.iter().map(|b| b.0.to_string()).collect();
    header.extend(["rms_end_winding_k".into(), "rms_rotor_k".into(), "chosen".into()]);
    writer.write_record(&header)?;
    for (i, (p, f)) in front.iter().enumerate() {
        let mut record: Vec<String> = p.iter().map(|v| v.to_string()).collect();
        record.extend([f[0].sqrt().to_string(), f[1].sqrt().to_string(), (i == chosen).to_string()]);
        writer.write_record(&record)?;
    }
    writer.flush()?;
    Ok(())
}

/// The paper's Table 1 for a validation run, with the paper's figures beside.
fn print_table_1(v: &derating::fit::Validation) -> Result<()> {
    say!(
        "{:>34} {:>27} {:>28} {:>20}",
        "deviation max. temp. end windings",
        "deviation max. temp. rotor",
        "mean deviation end windings",
        "mean deviation rotor"
    )?;
    say!(
        "{:>32.2} K {:>25.2} K {:>26.2} K {:>18.2} K",
        v.max_temp_deviation_end_winding_k,
        v.max_temp_deviation_rotor_k,
        v.mean_deviation_end_winding_k,
        v.mean_deviation_rotor_k
    )?;
    say!("(paper: 1.6 K, 3.8 K, 2.6 K, 2.0 K; tolerance 5 K)")
}
