"""The Rust master against an fmpy-driven loop on the same three FMUs, in one run.

    .venv/bin/python benches/master_vs_fmpy.py [LAPS]     (after scripts/test-all.sh or
                                                           cargo build --release)
Both drive the same FMUs with the same coupling order for the same number of steps; the
Rust side also writes its per-step CSV, the fmpy side records every step in memory."""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fmpy"))
from coupled_loop import Coupled  # noqa: E402

laps = int(sys.argv[1]) if len(sys.argv) > 1 else 1
derating = ROOT / "target" / "release" / "derating"
with tempfile.TemporaryDirectory() as tmp:
    fmus = Path(tmp) / "fmus"
    subprocess.run([str(derating), "export", "--out", str(fmus)], check=True, stdout=subprocess.DEVNULL)
    start = time.perf_counter()
    subprocess.run([str(derating), "simulate", "--fmus", str(fmus), "--strategy", "plp", "--laps", str(laps), "--no-plots", "--json", "--out", str(Path(tmp) / "out")], check=True, stdout=subprocess.DEVNULL)
    rust = time.perf_counter() - start
    steps = sum(1 for _ in open(Path(tmp) / "out" / "plp.csv")) - 1
    start = time.perf_counter()
    coupled = Coupled(fmus, Path(tmp) / "fmpy", strategy="plp")
    coupled.run(steps)
    coupled.close()
    python = time.perf_counter() - start
print(f"{laps} lap(s), {steps} steps of 10 ms through 3 FMUs (PLP)")
print(f"Rust master (whole process: load, couple, CSV): {rust:.3f} s  ({rust / steps * 1e6:.2f} us/step)")
print(f"fmpy FMU2Slave loop (same order):              {python:.3f} s  ({python / steps * 1e6:.2f} us/step)")
print(f"ratio fmpy / Rust: {python / rust:.0f}x")
