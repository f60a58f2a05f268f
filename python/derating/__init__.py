"""derating: lap studies of derating strategies for an electric sports car, the FMI 2.0/3.0
master, and studies over a Dask cluster, on the project's Rust code (`derating._native`).
Results come back as NumPy arrays made in Rust (no text in between) and dicts.

Parameters are nested dicts with the names `derating params` prints; fields left out keep
their defaults. A wrong name or value raises ValueError naming the field. The GIL is released
while Rust runs, so Python threads run in parallel.
"""

import json
import math
import os
from pathlib import Path


from . import _native

__all__ = ["simulate", "study", "promise_breaks", "run_system", "export", "default_params"]


def _params_json(params):
    if params is None:
        return None
    if not isinstance(params, dict):
        raise ValueError("params must be a dict of dicts, as `derating params` prints them")

    def check(node, path):
        for key, value in node.items():
            name = f"{path}.{key}" if path else str(key)
            if isinstance(value, dict):
                check(value, name)
            elif isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"parameter `{name}` must be a finite number, got {value}")

    check(params, "")
    return json.dumps(params)


def _count(name, value, low, high):
    """An integer argument in [low, high], or ValueError naming it (not OverflowError)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must lie in [{low}, {high}], got {value}")
    return value


def _number(name, value):
    """A finite float argument, or ValueError naming it (10**400 is no float)."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def _threads(threads):
    """Worker threads: at most a few per core (20,000 threads hung the machine)."""
    if threads is None:
        return None
    return _count("threads", threads, 1, 4 * (os.cpu_count() or 1))


def _frame(columns):
    """A pandas DataFrame over the same arrays if pandas is installed (copy=False: pandas
    keeps them as they are where it can), else the dict of NumPy arrays."""
    try:
        import pandas
    except ImportError:
        return columns
    return pandas.DataFrame(columns, copy=False)


def _available_memory_bytes():
    """What the machine has free now (MemAvailable), or None where /proc/meminfo is not."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def default_params():
    """The default parameter tree as nested dicts."""
    return json.loads(_native.default_params())


def simulate(params=None, track=None, laps=5, strategy="both", dt=0.01, record_every=1, r12_factor=1.0, c2_factor=1.0):
    """Drives `laps` laps with each strategy ("basic", "plp", "none" or "both") on `track`
    (None or "handling": the embedded circuit; "test-track"; or a TUMFTM CSV / JSON segment
    file). Returns {"summaries": {strategy: summary dict}, "series": {strategy: columns}},
    the summaries as `derating simulate --json` prints them, the series one NumPy array per
    column (a pandas DataFrame if pandas is installed). An aged motor (r12_factor,
    c2_factor) changes the plant only, as in `study`: one study case again, with its series."""
    laps = _count("laps (sim.laps)", laps, 1, 1000)
    record_every = _count("record_every", record_every, 0, 2**31 - 1)
    dt = _number("dt", dt)
    r12_factor, c2_factor = _number("r12_factor", r12_factor), _number("c2_factor", c2_factor)
    out = _native.simulate(_params_json(params), None if track is None else str(track), laps, strategy, dt, record_every, r12_factor, c2_factor)
    return {"summaries": out["summaries"], "series": {name: _frame(columns) for name, columns in out["series"].items()}}


def study(cases, params=None, threads=None):
    """One row per case (dicts with track, laps, coolant_c, r12_factor, c2_factor,
    sensor_noise_k, sensor_lag_s, dt_s, strategy; defaults: handling, 10, 65, 1, 1, 0, 0, the
    parameters' step, "plp"), the figures of `derating study`, in the cases' order. The
    end-winding sensor's noise (sigma, K) and lag (time constant, s) are known to the
    controller, as an ECU's calibration would be. `threads`: worker threads (all cores if None). An aged motor (r12_factor,
    c2_factor) changes the plant only: the controller keeps the parameters it was given."""
    cases = [{k: (str(v) if k == "track" and v is not None else v) for k, v in dict(c).items()} for c in cases]
    for i, case in enumerate(cases):
        if "laps" in case:
            _count(f"case {i}: laps", case["laps"], 1, 1000)
    return _native.study(json.dumps(cases), _params_json(params), _threads(threads))


def promise_breaks(rows, params=None):
    """The counts `derating study` ends with, over rows `study` returned (None rows, cases
    skipped by Ctrl-C, are left out): a dict with the cases, those above a limit by more than
    0.05 K or not completed, and of the basic/PLP pairs of the same case, PLP slower
    (plp_not_faster, where a tie does not count; largest_plp_slowdown_s / _percent: by how
    much at most; plp_slower_where_basic_derates: those of them where basic derates) and,
    where basic derates (its motor fluctuation number above 100), under 5x and 10x calmer
    (worst_fluctuation_ratio; fluctuation_ratio_below_5_under_floor: of the pairs under 5x,
    those where 5x asks PLP for less than its fluctuation_motor_floor, the depth of its cut
    alone); least_calm_pair and slowest_pair: PLP's rows of those two
    pairs (None where there is none), the cases to run again with `simulate`."""
    return _native.promise_breaks(list(rows), _params_json(params))


def run_system(path, stop_time, step, record=None, fmu_dir=None, interval=1, out=None, max_memory_bytes=None):
    """The Rust master on a system file (TOML), an .ssd or an .ssp, recording every
    `interval`-th point: {"time": array, "component.variable": array, ...} and, if the run
    ended early, "stopped": the reason.

    With `out` (a path) the rows are streamed to that CSV file as `derating run-system --out`
    writes it, and the result holds only "stopped" (if it stopped) and "out". Without it the
    arrays must fit `max_memory_bytes` (default: half the memory the machine has available):
    a run that would not is refused before it starts, with a ValueError saying how to stream."""
    stop_time, step = _number("stop_time", stop_time), _number("step", step)
    interval = _count("interval", interval, 1, 2**63 - 1)
    if max_memory_bytes is None:
        available = _available_memory_bytes()
        max_memory_bytes = None if available is None else available // 2
    else:
        max_memory_bytes = _count("max_memory_bytes", max_memory_bytes, 0, 2**64 - 1)
    return _native.run_system(
        str(path), stop_time, step, record, None if fmu_dir is None else str(fmu_dir), interval, None if out is None else str(out), max_memory_bytes
    )


def _built_binary():
    """The FMU library of the cargo build this package sits in (an editable install in the
    repository), if there is one: the binary an export must carry."""
    root = Path(__file__).resolve().parents[2]
    candidates = [p for p in (root / "target" / "release" / "libfmu_export.so", root / "target" / "release" / "deps" / "libfmu_export.so") if p.is_file()]
    # cargo test refreshes only deps/: the newest is the one built from the sources
    return str(max(candidates, key=lambda p: p.stat().st_mtime)) if candidates else None


def export(out, binary=None):
    """Writes MotorThermal.fmu, DeratingController.fmu, Vehicle.fmu and LapSystem.ssp into
    `out`. `binary` is the FMUs' shared library as cargo builds it
    (`target/release/libfmu_export.so`; default: $DERATING_FMU_BINARY, else the one of the
    repository this package was installed from). A library built from other sources than
    this package is refused."""
    binary = binary or os.environ.get("DERATING_FMU_BINARY") or _built_binary()
    if out is None or not str(out):
        raise ValueError("export needs the folder to write the FMUs into (out)")
    if not binary:
        raise ValueError("export needs the FMU library: pass binary= or set DERATING_FMU_BINARY (cargo build --release: target/release/libfmu_export.so)")
    Path(out).mkdir(parents=True, exist_ok=True)
    return _native.export(str(out), str(binary))
