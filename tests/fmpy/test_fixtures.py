"""fmpy and the Rust importer (`derating run-fmu`) on the same hand-written rules FMU
(tests/fixtures/rules) agree: a stop time that is no multiple of the step, discrete inputs
held while the real input is interpolated, and an FMU that asks to terminate."""

import csv
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from conftest import ROOT

FIXTURE = ROOT / "tests" / "fixtures" / "rules"


@pytest.fixture(scope="module")
def rules_fmu(tmp_path_factory):
    work = tmp_path_factory.mktemp("rules")
    so = work / "rules.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-o", str(so), str(FIXTURE / "rules.c"), "-lm"], check=True)
    fmu = work / "rules.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(FIXTURE / "modelDescription.xml", "modelDescription.xml")
        z.write(so, "binaries/linux64/rules.so")
    return fmu


@pytest.fixture(scope="module")
def derating_binary():
    binary = ROOT / "target" / "release" / "derating"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    return binary


def run_fmu(binary, fmu, stop, step, input_csv, tmp_path):
    out = tmp_path / "out.csv"
    args = [str(binary), "run-fmu", str(fmu), "--stop-time", repr(stop), "--step", repr(step), "--out", str(out)]
    if input_csv:
        args += ["--input", str(input_csv)]
    done = subprocess.run(args, check=True, capture_output=True, text=True)
    with open(out) as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(v) for v in row] for row in reader])
    return {name: rows[:, i] for i, name in enumerate(header)}, done.stderr


def test_fmpy_finds_the_fixture_valid(rules_fmu):
    assert validate_fmu(str(rules_fmu)) == []


def test_both_importers_agree_on_held_discrete_and_interpolated_real_inputs(rules_fmu, derating_binary, tmp_path):
    # The discrete inputs change at 1.2 s, a point of both time grids (fmpy steps to input
    # changes, which would otherwise split a step).
    signals = np.array([(0.0, 1.0, 1, False), (1.2, 3.0, 5, True), (2.4, 3.0, 5, True)], dtype=[("time", np.float64), ("u", np.float64), ("n", np.int32), ("b", np.bool_)])
    path = tmp_path / "input.csv"
    path.write_text("time,u,n,b\n0,1,1,0\n1.2,3,5,1\n2.4,3,5,1\n")
    for step in (0.1, 0.4):
        ours, _ = run_fmu(derating_binary, rules_fmu, 1.5, step, path, tmp_path)
        theirs = simulate_fmu(str(rules_fmu), stop_time=1.5, step_size=step, output_interval=step, input=signals, output=["x", "n_out", "b_out"])
        np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12, err_msg=f"step {step}")
        assert ours["time"][-1] == 1.5, "the last step lands on the stop time"
        np.testing.assert_allclose(ours["x"], theirs["x"], rtol=0, atol=1e-12, err_msg=f"x, step {step}")
        # fmpy records a point before it sets that point's inputs, so its feedthrough outputs
        # at t_k show the inputs of t_k-1; ours show those of t_k.
        for name in ["n_out", "b_out"]:
            np.testing.assert_array_equal(ours[name][:-1], theirs[name][1:].astype(float), err_msg=f"{name}, step {step}")


def test_both_importers_end_where_the_fmu_asks_to_terminate(rules_fmu, derating_binary, tmp_path):
    ours, stderr = run_fmu(derating_binary, rules_fmu, 20.0, 1.0, None, tmp_path)
    assert "asked to terminate at t = 9 s" in stderr
    theirs = simulate_fmu(str(rules_fmu), stop_time=20.0, step_size=1.0, output_interval=1.0, output=["x"])
    assert ours["time"][-1] == theirs["time"][-1] == 9.0


FIXTURE3 = ROOT / "tests" / "fixtures" / "widths3"


@pytest.fixture(scope="module")
def widths3_fmu(tmp_path_factory):
    work = tmp_path_factory.mktemp("widths3")
    so = work / "widths3.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-o", str(so), str(FIXTURE3 / "widths3.c")], check=True)
    fmu = work / "widths3.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(FIXTURE3 / "modelDescription.xml", "modelDescription.xml")
        z.write(so, "binaries/x86_64-linux/widths3.so")
    return fmu


def test_both_importers_agree_on_an_fmi3_fmu_of_every_type(widths3_fmu, derating_binary, tmp_path):
    assert validate_fmu(str(widths3_fmu)) == []
    starts = {"f": 0.3, "i8": -100, "u16": 60000, "i64": 2**40, "mode": 3, "b": True, "s": "hello"}
    out = tmp_path / "out.csv"
    toml = {"f": "0.3", "i8": "-100", "u16": "60000", "i64": str(2**40), "mode": "3", "b": "true", "s": '"hello"'}
    args = [str(derating_binary), "run-fmu", str(widths3_fmu), "--stop-time", "20", "--step", "0.5", "--out", str(out)]
    for name, value in toml.items():
        args += ["--start", f"{name}={value}"]
    done = subprocess.run(args, check=True, capture_output=True, text=True)
    assert "asked to terminate at t = 9 s" in done.stderr
    with open(out) as f:
        reader = csv.reader(f)
        header = next(reader)
        ours = np.array([[float(v) for v in row] for row in reader])
    theirs = simulate_fmu(str(widths3_fmu), stop_time=20.0, output_interval=0.5, start_values=starts)
    assert "v" not in header, "the array output is left out"
    assert len(ours) == len(theirs) and theirs["time"][-1] == 9.0
    for i, name in enumerate(header):
        np.testing.assert_array_equal(ours[:, i], theirs[name].astype(float), err_msg=name)
