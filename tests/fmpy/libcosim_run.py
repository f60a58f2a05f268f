"""The lap system run by libcosim (libcosimpy) and by `derating run-system` with libcosim's
algorithm, a plain Jacobi step: what tests/fmpy/test_libcosim.py compares and
benches/master_vs_libcosim.py times."""

import subprocess
from pathlib import Path

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver

ROOT = Path(__file__).resolve().parents[2]
STEP_S = 0.01


def run_libcosim(ssp, stop_s, ports, strategy_code=None):
    """The last values of `ports` ((component, variable) pairs) after `stop_s` of the SSP as it
    is; `strategy_code` set as the controller's initial value if given."""
    execution = CosimExecution.from_ssp_file(ssp_path=str(ssp))
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for name, i in index.items()}
    if strategy_code is not None:
        execution.integer_initial_value(index["controller"], refs["controller"]["strategy_code"], strategy_code)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    assert execution.simulate_until(target_time=int(round(stop_s * 1e9)))
    return [observer.last_real_values(slave_index=index[c], variable_references=[refs[c][v]])[0] for c, v in ports]


def jacobi_system(directory, strategy_code=2):
    """assets/lap-system.toml with libcosim's algorithm and this strategy, written to `directory`."""
    system = (ROOT / "assets" / "lap-system.toml").read_text()
    system = system.replace('algorithm = "jacobi-feedthrough"', 'algorithm = "jacobi"')
    system = system.replace("start = { strategy_code = 2 }", f"start = {{ strategy_code = {strategy_code} }}")
    assert 'algorithm = "jacobi"' in system and f"strategy_code = {strategy_code}" in system
    path = Path(directory) / f"jacobi-{strategy_code}.toml"
    path.write_text(system)
    return path


def run_master(derating, system, fmu_dir, stop_s, ports, out):
    """The last values of `ports` after `stop_s` of `system` through `derating run-system`, one
    row recorded at the start and one at the end."""
    points = int(round(stop_s / STEP_S))
    record = ",".join(f"{c}.{v}" for c, v in ports)
    subprocess.run(
        [str(derating), "run-system", str(system), "--fmus", str(fmu_dir), "--stop-time", str(stop_s), "--step", str(STEP_S),
         "--record", record, "--interval", str(points), "--out", str(out)],
        check=True, capture_output=True,
    )
    return [float(x) for x in Path(out).read_text().strip().split("\n")[-1].split(",")[1:]]
