"""libcosim (DNV's Open Simulation Platform engine, through libcosimpy) loads LapSystem.ssp
as `derating export` writes it, runs it, and agrees with the Rust master; the strategy is
chosen through the Integer `strategy_code` (libcosim cannot set FMI 2.0 Enumerations).

libcosim's fixed-step master is a plain Jacobi step (every output read before any input is
set), so it is compared with `derating run-system` on the lap system with
`algorithm = "jacobi"`."""

import pytest

from test_coupled import derating_binary

pytest.importorskip("libcosimpy.CosimExecution")
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosim_run import jacobi_system, run_libcosim, run_master  # noqa: E402

STOP_S = 250.0  # derating starts after 183 s
PORTS = [("vehicle", "distance"), ("motor", "end_winding_temperature"), ("controller", "allowed_torque_positive")]
log_output_level(CosimLogLevel.ERROR)


@pytest.mark.parametrize("strategy_code", [None, 1])
def test_libcosim_runs_the_lap_system_ssp_as_the_master_does(fmu_dir, tmp_path, strategy_code):
    theirs = run_libcosim(fmu_dir / "LapSystem.ssp", STOP_S, PORTS, strategy_code)
    system = jacobi_system(tmp_path, 2 if strategy_code is None else strategy_code)
    ours = run_master(derating_binary(), system, fmu_dir, STOP_S, PORTS, tmp_path / "master.csv")
    for (component, variable), a, b in zip(PORTS, theirs, ours):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-9), f"{component}.{variable}"


def test_the_strategy_chosen_in_libcosim_takes_effect(fmu_dir):
    plp, basic = (run_libcosim(fmu_dir / "LapSystem.ssp", STOP_S, PORTS, code) for code in (None, 1))
    assert plp[0] != basic[0], "basic and PLP drive differently once derating starts"
