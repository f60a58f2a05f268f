"""The Rust master against an fmpy-driven loop on the same three FMUs, in one run.

    .venv/bin/python benches/master_vs_fmpy.py [LAPS] [REPEATS]
        (after scripts/test-all.sh, or cargo build --release --bin derating --example master_loop)

Both sides load the same FMUs and make the same FMI calls per communication point (the
master's plan, checked by tests/fmpy/test_coupled.py: 5 fmi2GetReal, 5 fmi2SetReal, 3
fmi2DoStep), recording the same eight outputs in memory every step. Setup (unpack,
load, instantiate, initialise) and stepping are timed apart, each the median of REPEATS;
the whole `derating simulate` process is timed too, for what a user waits for."""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fmpy"))
from coupled_loop import Coupled  # noqa: E402

laps = int(sys.argv[1]) if len(sys.argv) > 1 else 5
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
derating = ROOT / "target" / "release" / "derating"
master_loop = ROOT / "target" / "release" / "examples" / "master_loop"
with tempfile.TemporaryDirectory() as tmp:
    fmus = Path(tmp) / "fmus"
    subprocess.run([str(derating), "export", "--out", str(fmus)], check=True, stdout=subprocess.DEVNULL)
    start = time.perf_counter()
    subprocess.run([str(derating), "simulate", "--fmus", str(fmus), "--strategy", "plp", "--laps", str(laps), "--no-plots", "--json", "--out", str(Path(tmp) / "out")], check=True, stdout=subprocess.DEVNULL)
    whole_rust = time.perf_counter() - start
    steps = sum(1 for _ in open(Path(tmp) / "out" / "plp.csv")) - 1
    rust = json.loads(subprocess.run([str(master_loop), str(fmus), str(steps), str(repeats)], check=True, capture_output=True, text=True).stdout)
    setups, loops = [], []
    for k in range(repeats):
        start = time.perf_counter()
        coupled = Coupled(fmus, Path(tmp) / f"fmpy{k}", strategy="plp")
        setups.append(time.perf_counter() - start)
        start = time.perf_counter()
        rows = coupled.run(steps)
        loops.append(time.perf_counter() - start)
        coupled.close()
    python_setup, python_loop = statistics.median(setups), statistics.median(loops)
    assert abs(rows[-1]["end_winding_c"] + 273.15 - rust["last_end_winding_k"]) < 1e-6, "both ran the same simulation"

us = lambda seconds: seconds / steps * 1e6  # noqa: E731
print(f"{laps} lap(s), {steps} communication steps of 10 ms through 3 FMUs (PLP), median of {repeats}")
print(f"stepping  Rust master {rust['stepping_s']:.4f} s ({us(rust['stepping_s']):.2f} us/step)   fmpy {python_loop:.3f} s ({us(python_loop):.2f} us/step)   ratio {python_loop / rust['stepping_s']:.0f}x")
print(f"setup     Rust master {rust['setup_s'] * 1e3:.1f} ms   fmpy {python_setup * 1e3:.1f} ms")
whole_python = python_setup + python_loop
print(f"whole     `derating simulate` process {whole_rust:.3f} s (also metrics, CSV of every step)   fmpy setup + stepping {whole_python:.3f} s   ratio {whole_python / whole_rust:.0f}x")
