"""Python against the command line in one run (BENCHMARKS.md): derating.simulate(laps=5,
strategy="both") against `derating simulate --in-process --no-plots`, and run_system of the
lap system over 4,300 s at 10 ms with 14 recorded variables against `derating run-system`
writing its CSV; the medians of five alternating runs, and the ratio. Then the peak memory
of that run_system call, in a fresh process, against the size of the arrays it returns.

Run from the repository, the package installed (scripts/test-all.sh does):
    .venv/bin/python benches/python_vs_cli.py [FMU_DIR]   (default target/fmus)"""

import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BINARY = str(ROOT / "target" / "release" / "derating")
SYSTEM = str(ROOT / "assets" / "lap-system.toml")
RECORD = [
    "vehicle.motor_speed", "vehicle.motor_torque", "vehicle.vehicle_speed", "vehicle.distance", "vehicle.desired_speed",
    "controller.allowed_torque_positive", "controller.allowed_torque_negative", "controller.normalised_torque_motor",
    "motor.end_winding_temperature", "motor.end_winding_sensor_temperature", "motor.stator_temperature",
    "motor.rotor_temperature", "motor.total_loss", "motor.end_winding_copper_loss",
]
STOP, STEP = 4300.0, 0.01


def median_time(run, repeats=5):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def rss_now_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


def peak_of_run_system(fmu_dir):
    """In this (fresh) process: the resident memory the call added at its peak, and the
    bytes of the arrays it returned."""
    import derating

    derating.run_system(SYSTEM, 1.0, STEP, record=RECORD, fmu_dir=fmu_dir)  # load code and libraries first
    before = rss_now_bytes()
    # ru_maxrss (KiB) is the process's peak so far; before the call it is about `before`.
    result = derating.run_system(SYSTEM, STOP, STEP, record=RECORD, fmu_dir=fmu_dir)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    arrays = sum(v.nbytes for k, v in result.items() if k != "stopped")
    print(f"{peak - before} {arrays} {len(result['time'])}")


def main():
    fmu_dir = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target" / "fmus")
    if len(sys.argv) > 2 and sys.argv[2] == "--peak":
        return peak_of_run_system(fmu_dir)
    import derating

    out, rows_dir = tempfile.mkdtemp(), tempfile.mkdtemp()
    python_simulate, cli_simulate = [], []
    python_system, cli_system = [], []
    for _ in range(5):
        python_simulate.append(median_time(lambda: derating.simulate(laps=5, strategy="both"), 1))
        cli_simulate.append(median_time(lambda: subprocess.run([BINARY, "simulate", "--in-process", "--no-plots", "--out", out], check=True, stdout=subprocess.DEVNULL), 1))
        python_system.append(median_time(lambda: derating.run_system(SYSTEM, STOP, STEP, record=RECORD, fmu_dir=fmu_dir), 1))
        csv = str(Path(rows_dir) / "system.csv")
        cli_system.append(median_time(lambda: subprocess.run([BINARY, "run-system", SYSTEM, "--fmus", fmu_dir, "--stop-time", str(STOP), "--step", str(STEP), "--record", ",".join(RECORD), "--out", csv], check=True), 1))
    ps, cs, py, cy = (statistics.median(x) for x in (python_simulate, cli_simulate, python_system, cli_system))
    print(f"simulate, 5 laps, both strategies: Python {ps:.3f} s, CLI {cs:.3f} s: {ps / cs:.2f}x")
    print(f"run_system, {STOP:.0f} s at {STEP * 1e3:.0f} ms, {len(RECORD)} recorded: Python {py:.3f} s, CLI (CSV) {cy:.3f} s: {py / cy:.2f}x")
    done = subprocess.run([sys.executable, __file__, fmu_dir, "--peak"], check=True, capture_output=True, text=True).stdout.split()
    added, arrays, rows = (int(x) for x in done)
    print(f"run_system peak memory: {added / 1e6:.1f} MB added for {arrays / 1e6:.1f} MB of arrays ({rows} rows x {len(RECORD) + 1} columns): {added / arrays:.2f}x")


if __name__ == "__main__":
    main()
