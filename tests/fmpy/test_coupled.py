"""fmpy drives the three FMUs in the master's coupling order and agrees with the Rust
master's CSV (1e-9); a stored one-lap reference guards against drift."""

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from coupled_loop import PLAN, Coupled

COLUMNS = ["time_s", "distance_m", "speed_kmh", "motor_speed_rpm", "motor_torque_nm", "allowed_positive_nm", "normalised_motor", "end_winding_c", "end_winding_loss_w"]
REFERENCE = Path(__file__).parent / "reference" / "one_lap_plp.csv"


def derating_binary():
    return os.environ.get("DERATING_BIN", str(ROOT / "target" / "release" / "derating"))


def master_csv(fmu_dir, out, laps, strategy="plp"):
    subprocess.run([derating_binary(), "simulate", "--fmus", str(fmu_dir), "--strategy", strategy, "--laps", str(laps), "--no-plots", "--json", "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
    with open(Path(out) / f"{strategy}.csv") as f:
        return list(csv.DictReader(f))


def test_the_fmpy_loop_makes_the_rust_masters_calls(fmu_dir):
    recorded = [f"{c}.{n}" for action, c, names in PLAN if action == "get" for n in names]
    printed = subprocess.run(
        [derating_binary(), "run-system", str(ROOT / "assets" / "lap-system.toml"), "--fmus", str(fmu_dir), "--print-plan", "--record", ",".join(recorded)],
        check=True, capture_output=True, text=True,
    ).stdout.split("\n")
    ours = [f"{action} {c} " + " ".join(n if action == "get" else f"{n[0]}<-{n[1]}" for n in names) for action, c, names in PLAN]
    assert [line for line in printed if line] == ours


@pytest.mark.parametrize("strategy", ["plp", "basic"])
def test_fmpy_loop_agrees_with_the_rust_master(fmu_dir, tmp_path, strategy):
    # three laps: derating becomes active early in the third
    rows = master_csv(fmu_dir, tmp_path / "master", 3, strategy)
    coupled = Coupled(fmu_dir, tmp_path / "fmpy", strategy=strategy)
    got = coupled.run(len(rows))
    coupled.close()
    assert any(r["derating_active"] == "true" for r in rows), "the comparison covers active derating"
    for column in COLUMNS:
        expected = np.array([float(r[column]) for r in rows])
        actual = np.array([r[column] for r in got])
        np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9, err_msg=column)


def test_one_lap_matches_the_stored_reference(fmu_dir, tmp_path):
    rows = master_csv(fmu_dir, tmp_path, 1)[::100]
    with open(REFERENCE) as f:
        reference = list(csv.DictReader(f))
    assert len(rows) == len(reference)
    for column in COLUMNS:
        expected = np.array([float(r[column]) for r in reference])
        actual = np.array([float(r[column]) for r in rows])
        # tolerance for other compilers and libm's; a model change moves far more
        np.testing.assert_allclose(actual, expected, rtol=1e-6, atol=1e-6, err_msg=column)


def test_fmpy_validates_and_simulates_the_lap_system_ssp(fmu_dir):
    """LapSystem.ssp follows the SSP 1.0 schema (fmpy validates it against the SSP XSDs it
    ships) and fmpy's SSP simulator runs it."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssd, read_ssv

    path = str(fmu_dir / "LapSystem.ssp")
    ssd = read_ssd(path, validate=True)
    assert [c.name for c in ssd.system.elements] == ["vehicle", "controller", "motor"]
    assert len(ssd.system.connections) == 7
    parameters = read_ssv(path, resource="resources/controller.ssv").parameters
    assert [(p.name, p.type, p.value) for p in parameters] == [("strategy_code", "Integer", "2")]
    result = simulate_ssp(path, stop_time=20.0, step_size=0.01)
    # fmpy's own master (a Jacobi step, all connectors 0 before the first): the car drives off
    assert result["vehicle.distance"][-1] > 100.0
    assert 330.0 < result["motor.end_winding_temperature"][-1] < 420.0
