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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fmpy"))
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosim_run import jacobi_system, run_libcosim, run_master  # noqa: E402

stop_s = float(sys.argv[1]) if len(sys.argv) > 1 else 300.0
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
derating = ROOT / "target" / "release" / "derating"
DISTANCE = [("vehicle", "distance")]


def timed(run):
    start = time.perf_counter()
    value = run()
    return time.perf_counter() - start, value


log_output_level(CosimLogLevel.ERROR)
with tempfile.TemporaryDirectory() as tmp:
    fmus = Path(tmp) / "fmus"
    subprocess.run([str(derating), "export", "--out", str(fmus)], check=True, stdout=subprocess.DEVNULL)
    jacobi = jacobi_system(tmp)
    theirs = [timed(lambda: run_libcosim(fmus / "LapSystem.ssp", stop_s, DISTANCE)[0]) for _ in range(repeats)]
    ours = [timed(lambda: run_master(derating, jacobi, fmus, stop_s, DISTANCE, Path(tmp) / "rs.csv")[0]) for _ in range(repeats)]
    assert abs(theirs[-1][1] - ours[-1][1]) <= 1e-9 * abs(ours[-1][1]), (theirs[-1][1], ours[-1][1])

libcosim_s = statistics.median(t for t, _ in theirs)
master_s = statistics.median(t for t, _ in ours)
print(f"LapSystem.ssp, {stop_s:g} s at 10 ms, PLP, Jacobi step, median of {repeats}; distance {theirs[-1][1]!r} m (libcosim), {ours[-1][1]!r} m (ours)")
print(f"libcosim (from_ssp_file + simulate_until) {libcosim_s:.3f} s   `derating run-system` process {master_s:.3f} s   ratio {libcosim_s / master_s:.1f}x")
