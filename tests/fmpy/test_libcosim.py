"""libcosim (DNV's Open Simulation Platform engine, through libcosimpy) loads LapSystem.ssp
as `derating export` writes it, runs it, and agrees with the Rust master; the strategy is
chosen through the Integer `strategy_code` (libcosim cannot set FMI 2.0 Enumerations).

libcosim's fixed-step master is a plain Jacobi step (every output read before any input is
set), so it is compared with `derating run-system` on the lap system with
`algorithm = "jacobi"`."""

import subprocess

import pytest

from conftest import ROOT
from test_coupled import derating_binary

cosim = pytest.importorskip("libcosimpy.CosimExecution")
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

STOP_S = 250.0  # derating starts after 183 s
PORTS = [("vehicle", "distance"), ("motor", "end_winding_temperature"), ("controller", "allowed_torque_positive")]


def run_libcosim(ssp, strategy_code=None):
    log_output_level(CosimLogLevel.ERROR)
    execution = cosim.CosimExecution.from_ssp_file(ssp_path=str(ssp))
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for name, i in index.items()}
    if strategy_code is not None:
        execution.integer_initial_value(index["controller"], refs["controller"]["strategy_code"], strategy_code)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    assert execution.simulate_until(target_time=int(STOP_S * 1e9))
    return [observer.last_real_values(slave_index=index[c], variable_references=[refs[c][v]])[0] for c, v in PORTS]


def run_master(fmu_dir, tmp_path, strategy_code):
    system = (ROOT / "assets" / "lap-system.toml").read_text()
    system = system.replace('algorithm = "jacobi-feedthrough"', 'algorithm = "jacobi"')
    system = system.replace("start = { strategy_code = 2 }", f"start = {{ strategy_code = {strategy_code} }}")
    path = tmp_path / "jacobi.toml"
    path.write_text(system)
    out = tmp_path / "master.csv"
    record = ",".join(f"{c}.{v}" for c, v in PORTS)
    subprocess.run(
        [derating_binary(), "run-system", str(path), "--fmus", str(fmu_dir), "--stop-time", str(STOP_S), "--step", "0.01", "--record", record, "--out", str(out)],
        check=True, capture_output=True,
    )
    return [float(x) for x in out.read_text().strip().split("\n")[-1].split(",")[1:]]


@pytest.mark.parametrize("strategy_code", [None, 1])
def test_libcosim_runs_the_lap_system_ssp_as_the_master_does(fmu_dir, tmp_path, strategy_code):
    theirs = run_libcosim(fmu_dir / "LapSystem.ssp", strategy_code)
    ours = run_master(fmu_dir, tmp_path, 2 if strategy_code is None else strategy_code)
    for (component, variable), a, b in zip(PORTS, theirs, ours):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-9), f"{component}.{variable}"


def test_the_strategy_chosen_in_libcosim_takes_effect(fmu_dir):
    plp, basic = run_libcosim(fmu_dir / "LapSystem.ssp"), run_libcosim(fmu_dir / "LapSystem.ssp", 1)
    assert plp[0] != basic[0], "basic and PLP drive differently once derating starts"
