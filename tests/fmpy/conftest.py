"""Fixtures of the fmpy harness: the exported FMUs and the fmu-core reference program.

scripts/test-all.sh builds both and passes their places in DERATING_FMU_DIR and
DERATING_CORE_REFERENCE; run alone, the harness builds them with cargo itself."""

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MODELS = ["MotorThermal", "DeratingController", "Vehicle"]


def _cargo(*args):
    subprocess.run(["cargo", *args], cwd=ROOT, check=True)


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    given = os.environ.get("DERATING_FMU_DIR")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("fmus")
    _cargo("run", "--release", "--quiet", "--", "export", "--out", str(out))
    return out


@pytest.fixture(scope="session")
def fmus(fmu_dir):
    return {name: str(fmu_dir / f"{name}.fmu") for name in MODELS}


@pytest.fixture(scope="session")
def core_reference():
    given = os.environ.get("DERATING_CORE_REFERENCE")
    if given:
        return given
    _cargo("build", "--release", "--quiet", "--example", "core_reference")
    return str(ROOT / "target" / "release" / "examples" / "core_reference")


def run_core(core_reference, model, inputs, names, step, tmp_path):
    """fmu-core driven directly with inputs[k] applied over [t_k, t_k + step]."""
    path_in, path_out = tmp_path / f"{model}_in.csv", tmp_path / f"{model}_out.csv"
    with open(path_in, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["time", *names])
        for row in inputs:
            writer.writerow([repr(float(v)) for v in row])
    subprocess.run([core_reference, model, str(path_in), repr(step), str(path_out)], check=True)
    with open(path_out) as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(v) for v in row] for row in reader])
    return {name: rows[:, i] for i, name in enumerate(header)}
