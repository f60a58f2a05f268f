"""The Rust master against libcosim (libcosimpy) on the same LapSystem.ssp, in one run.

    .venv/bin/python benches/master_vs_libcosim.py [STOP_S] [REPEATS]
        (after scripts/test-all.sh, which builds `derating` and installs libcosimpy)

The same three exported FMUs, PLP, to STOP_S (default 300 s) at 10 ms steps with a plain
Jacobi step: libcosim runs the exported LapSystem.ssp as it is (its fixed-step master is a
Jacobi step), ours the same system from assets/lap-system.toml with `algorithm = "jacobi"`
(the SSP names jacobi-feedthrough, which libcosim does not have). Each keeps only the last
value of the vehicle's distance (libcosim: a last-value observer; ours: `--record
vehicle.distance --interval` of the whole run, one row written). Timed: the whole of each run from the file (libcosim: loading the SSP, which unpacks
and instantiates, and simulating in this process; ours: the `derating run-system` process),
the median of REPEATS; both distances are checked to agree to 1e-9."""

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

ROOT = Path(__file__).resolve().parents[1]
stop_s = float(sys.argv[1]) if len(sys.argv) > 1 else 300.0
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
derating = ROOT / "target" / "release" / "derating"


def run_libcosim(ssp):
    execution = CosimExecution.from_ssp_file(ssp_path=str(ssp))
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    ref = {v.name.decode(): v.reference for v in execution.slave_variables(index["vehicle"])}["distance"]
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    assert execution.simulate_until(target_time=int(round(stop_s * 1e9)))
    return observer.last_real_values(slave_index=index["vehicle"], variable_references=[ref])[0]


def run_master(system, fmus, out):
    steps = int(round(stop_s / 0.01))
    subprocess.run(
        [str(derating), "run-system", str(system), "--fmus", str(fmus), "--stop-time", str(stop_s), "--step", "0.01",
         "--record", "vehicle.distance", "--interval", str(steps), "--out", str(out)],
        check=True, capture_output=True,
    )
    return float(out.read_text().strip().split("\n")[-1].split(",")[1])


def timed(run):
    start = time.perf_counter()
    value = run()
    return time.perf_counter() - start, value


log_output_level(CosimLogLevel.ERROR)
with tempfile.TemporaryDirectory() as tmp:
    fmus = Path(tmp) / "fmus"
    subprocess.run([str(derating), "export", "--out", str(fmus)], check=True, stdout=subprocess.DEVNULL)
    system = (ROOT / "assets" / "lap-system.toml").read_text().replace('algorithm = "jacobi-feedthrough"', 'algorithm = "jacobi"')
    assert 'algorithm = "jacobi"' in system
    jacobi = Path(tmp) / "jacobi.toml"
    jacobi.write_text(system)
    theirs = [timed(lambda: run_libcosim(fmus / "LapSystem.ssp")) for _ in range(repeats)]
    ours = [timed(lambda: run_master(jacobi, fmus, Path(tmp) / "rs.csv")) for _ in range(repeats)]
    assert abs(theirs[-1][1] - ours[-1][1]) <= 1e-9 * abs(ours[-1][1]), (theirs[-1][1], ours[-1][1])

libcosim_s = statistics.median(t for t, _ in theirs)
master_s = statistics.median(t for t, _ in ours)
print(f"LapSystem.ssp, {stop_s:g} s at 10 ms, PLP, Jacobi step, median of {repeats}; distance {theirs[-1][1]!r} m (libcosim), {ours[-1][1]!r} m (ours)")
print(f"libcosim (from_ssp_file + simulate_until) {libcosim_s:.3f} s   `derating run-system` process {master_s:.3f} s   ratio {libcosim_s / master_s:.1f}x")
