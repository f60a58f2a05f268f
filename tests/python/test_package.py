"""The Python package `derating` (PyO3 extension over the Rust code): equal to the CLI,
refusing bad parameters with ValueError, and studies over a dask.distributed LocalCluster
equal to the local run, also when a worker is killed part way."""

import csv
import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import derating

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "target" / "release" / "derating"


def test_simulate_equals_the_cli_json(tmp_path):
    ours = derating.simulate(laps=2)
    cli = json.loads(subprocess.run([str(CLI), "simulate", "--in-process", "--laps", "2", "--json", "--no-plots", "--out", str(tmp_path)], check=True, capture_output=True, text=True).stdout)
    for theirs in cli:
        mine = ours["summaries"][theirs["strategy"]]
        for key in ["total_time_s", "fluctuation_motor", "fluctuation_generator", "energy_kwh_per_100km"]:
            assert abs(mine[key] - theirs[key]) <= 1e-12 * max(abs(theirs[key]), 1.0), key
        assert mine["lap_times_s"] == pytest.approx(theirs["lap_times_s"], rel=1e-12, abs=1e-12)
    series = ours["series"]["plp"]
    assert isinstance(series["end_winding_c"], np.ndarray) or hasattr(series, "columns")
    assert len(series["time_s"]) > 10_000


def test_an_aged_plant_simulated_equals_its_study_row():
    """simulate's r12_factor and c2_factor run one study case again, series included."""
    case = {"laps": 2, "coolant_c": 65.0, "r12_factor": 2.0, "c2_factor": 0.7, "strategy": "plp"}
    (row,) = derating.study([case])
    ours = derating.simulate(laps=2, strategy="plp", r12_factor=2.0, c2_factor=0.7)
    mine = ours["summaries"]["plp"]
    assert abs(sum(mine["lap_times_s"]) / 2 - row["mean_lap_s"]) <= 1e-12 * row["mean_lap_s"]
    assert abs(mine["fluctuation_motor"] - row["fluctuation_motor"]) <= 1e-12 * max(row["fluctuation_motor"], 1.0)
    nominal = derating.simulate(laps=2, strategy="plp")["summaries"]["plp"]
    assert mine["max_temp_c"]["end_winding"] != nominal["max_temp_c"]["end_winding"]
    with pytest.raises(ValueError, match="c2_factor"):
        derating.simulate(laps=1, c2_factor=0.0)


def test_bad_parameters_raise_value_error_naming_the_field():
    with pytest.raises(ValueError, match="r99"):
        derating.simulate(params={"thermal": {"r99": 1.0}}, laps=1)
    with pytest.raises(ValueError, match="thermal.r12"):
        derating.simulate(params={"thermal": {"r12": -1.0}}, laps=1)
    with pytest.raises(ValueError, match="sim.laps"):
        derating.simulate(laps=10**6)
    with pytest.raises(ValueError, match="strategy"):
        derating.simulate(strategy="fastest", laps=1)
    with pytest.raises(ValueError, match="r12_factor"):
        derating.study([{"laps": 1, "r12_factor": -2.0}])
    assert derating.default_params()["plp"]["critical_c"] == 180.0


def test_promise_breaks_equal_the_clis_counts(tmp_path):
    """The counts from Python are the ones `derating study` prints, over the same cases."""
    grid = {"laps": 8, "coolant_c": [65.0, 90.0], "r12_factor": [1.0, 2.0]}
    cases = [
        {"laps": grid["laps"], "coolant_c": c, "r12_factor": f, "strategy": s}
        for c in grid["coolant_c"]
        for f in grid["r12_factor"]
        for s in ("basic", "plp")
    ]
    rows = derating.study(cases)
    breaks = derating.promise_breaks(rows + [None])
    assert (breaks["cases"], breaks["pairs"]) == (8, 4)
    words = ["study", "--laps", "8", "--coolant", "65,90", "--r12-factor", "1,2", "--out", str(tmp_path)]
    printed = subprocess.run([str(CLI), *words], check=True, capture_output=True, text=True).stdout
    worst = "-" if breaks["worst_fluctuation_ratio"] is None else f"{breaks['worst_fluctuation_ratio']:.1f}"
    if breaks["fluctuation_ratio_below_5_under_floor"]:
        worst += f"; in {breaks['fluctuation_ratio_below_5_under_floor']} of them 5x asks for less than PLP's floor, the depth of its cut alone"
    expected = (
        f"PLP slower than basic: {breaks['plp_not_faster']}"
        + ("" if breaks["largest_plp_slowdown_s"] is None else f" (by at most {1e3 * breaks['largest_plp_slowdown_s']:.2f} ms a lap")
    )
    assert expected in printed
    assert 0 <= breaks["plp_slower_where_basic_derates"] <= breaks["plp_not_faster"]
    if breaks["largest_plp_slowdown_s"] is not None:
        assert f"; {breaks['plp_slower_where_basic_derates']} of them where basic derates)" in printed
    assert f"of the {breaks['pairs_where_basic_derates']} where basic derates" in printed
    assert f"below 5: {breaks['fluctuation_ratio_below_5']} (worst {worst}), below the aim of 10: {breaks['fluctuation_ratio_below_10']}" in printed
    assert f"stint not completed: {breaks['not_completed']}" in printed
    least = breaks["least_calm_pair"]
    assert least["strategy"] == "plp" and f"least calm pair where basic derates: {least['circuit']}" in printed
    with pytest.raises(ValueError, match="rows"):
        derating.promise_breaks([{"circuit": "x"}])


def test_threads_run_studies_side_by_side_with_the_same_rows():
    cases = [{"laps": 2, "coolant_c": c} for c in (50.0, 65.0, 80.0)]
    alone = derating.study(cases, threads=1)
    results = [None, None]

    def run(i):
        results[i] = derating.study(cases, threads=1)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results[0] == alone and results[1] == alone
    assert [r["coolant_c"] for r in alone] == [50.0, 65.0, 80.0]


def test_run_system_takes_the_ssp_and_the_toml_alike():
    fmus = Path(os.environ.get("DERATING_FMU_DIR", ROOT / "target" / "fmus"))
    toml = derating.run_system(ROOT / "assets" / "lap-system.toml", 5.0, 0.01, record=["vehicle.distance"], fmu_dir=fmus)
    ssp = derating.run_system(fmus / "LapSystem.ssp", 5.0, 0.01, record=["vehicle.distance"])
    assert toml["time"][-1] == 5.0
    np.testing.assert_allclose(toml["vehicle.distance"], ssp["vehicle.distance"], rtol=1e-12, atol=0)


def _csv_columns(path):
    with open(path) as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [row for row in reader]
    return {name: [row[i] for row in rows] for i, name in enumerate(header)}


def test_the_arrays_equal_the_cli_csv_columns(tmp_path):
    """simulate's series and run_system's columns are the numbers the CLI writes, to 1e-12,
    as NumPy arrays made in Rust (booleans as bool arrays)."""
    ours = derating.simulate(laps=2)
    subprocess.run([str(CLI), "simulate", "--in-process", "--laps", "2", "--no-plots", "--out", str(tmp_path / "sim")], check=True, capture_output=True)
    for strategy in ("basic", "plp"):
        cli = _csv_columns(tmp_path / "sim" / f"{strategy}.csv")
        series = ours["series"][strategy]
        assert list(series.keys()) == list(cli.keys())
        for name, values in cli.items():
            column = np.asarray(series[name])
            if column.dtype == bool:
                assert [str(v).lower() for v in column] == values, name
            else:
                assert column.dtype == np.float64, name
                np.testing.assert_allclose(column, np.array(values, dtype=float), rtol=1e-12, atol=1e-12, err_msg=f"{strategy}.{name}")
    fmus = Path(os.environ.get("DERATING_FMU_DIR", ROOT / "target" / "fmus"))
    record = ["vehicle.distance", "controller.allowed_torque_positive", "motor.end_winding_temperature"]
    system = derating.run_system(ROOT / "assets" / "lap-system.toml", 60.0, 0.01, record=record, fmu_dir=fmus, interval=7)
    out = tmp_path / "system.csv"
    subprocess.run([str(CLI), "run-system", str(ROOT / "assets" / "lap-system.toml"), "--fmus", str(fmus), "--stop-time", "60", "--step", "0.01",
                    "--record", ",".join(record), "--interval", "7", "--out", str(out)], check=True)
    cli = _csv_columns(out)
    assert list(system.keys()) == list(cli.keys()) == ["time", *record]
    for name, values in cli.items():
        np.testing.assert_allclose(system[name], np.array(values, dtype=float), rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_pandas_frame_is_over_the_same_arrays():
    pandas = pytest.importorskip("pandas")
    columns = {"a": np.arange(5.0), "flag": np.array([True, False, True, False, True])}
    frame = derating._frame(columns)
    assert isinstance(frame, pandas.DataFrame)
    assert all(np.shares_memory(frame[name].to_numpy(), array) for name, array in columns.items()), "no copy"
    series = derating.simulate(laps=1, strategy="plp")["series"]["plp"]
    assert isinstance(series, pandas.DataFrame) and series["derating_active"].dtype == bool


def test_a_long_run_streams_every_row_to_a_file(tmp_path):
    fmus = Path(os.environ.get("DERATING_FMU_DIR", ROOT / "target" / "fmus"))
    out = tmp_path / "rows.csv"
    result = derating.run_system(ROOT / "assets" / "lap-system.toml", 10_000.0, 0.01, record=["vehicle.distance"], fmu_dir=fmus, out=out)
    assert result == {"out": str(out)}
    with open(out) as f:
        lines = f.read().splitlines()
    assert lines[0] == '"time","vehicle.distance"'
    assert len(lines) == 1 + 1_000_001, "every row, t = 0 to 10,000 s"
    assert lines[-1].startswith("10000.0,")
    distance = np.array([float(line.split(",")[1]) for line in lines[1:]])
    assert np.all(np.diff(distance) >= 0) and distance[-1] > 100_000.0


def test_an_oversized_run_is_refused_up_front_and_writes_nothing(tmp_path):
    fmus = Path(os.environ.get("DERATING_FMU_DIR", ROOT / "target" / "fmus"))
    system = ROOT / "assets" / "lap-system.toml"
    # 10,001 rows of 2 columns are 160 kB: more than it may use, so out= is the way
    with pytest.raises(ValueError, match='out="rows.csv"'):
        derating.run_system(system, 100.0, 0.01, record=["vehicle.distance"], fmu_dir=fmus, max_memory_bytes=100_000)
    assert list(tmp_path.iterdir()) == []
    # a run beyond what the master takes at all is refused before the file is created
    out = tmp_path / "rows.csv"
    with pytest.raises(ValueError, match="communication steps"):
        derating.run_system(system, 2e6, 0.01, record=["vehicle.distance"], fmu_dir=fmus, out=out)
    assert not out.exists()
    small = derating.run_system(system, 1.0, 0.01, record=["vehicle.distance"], fmu_dir=fmus, max_memory_bytes=100_000)
    assert len(small["time"]) == 101


INTERRUPTED = """
import sys, time, derating
try:
    if sys.argv[1] == "run_system":
        derating.run_system(sys.argv[2], 1e5, 0.01, record=["vehicle.distance"])
    else:
        derating.study([{"track": "handling", "laps": 1000, "coolant_c": 40.0 + i} for i in range(8)], threads=2)
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
    sys.exit(130)
print("finished", flush=True)
"""


@pytest.mark.parametrize("call", ["run_system", "study"])
def test_ctrl_c_stops_a_long_run_with_keyboard_interrupt_and_no_temporary_folders(tmp_path, call):
    fmus = Path(os.environ.get("DERATING_FMU_DIR", ROOT / "target" / "fmus"))
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    child = subprocess.Popen(
        [os.sys.executable, "-c", INTERRUPTED, call, str(fmus / "LapSystem.ssp")],
        env={**os.environ, "TMPDIR": str(scratch)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A shell without job control starts its background jobs with SIGINT ignored, and a
        # Python started so installs no KeyboardInterrupt handler: the child gets SIGINT's
        # default disposition, as a terminal's Ctrl-C finds it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # Long enough for the run to be under way (FMUs unpacked, tables made).
    time.sleep(2.0)
    assert child.poll() is None, child.communicate()
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=30)
    assert child.returncode == 130 and "KeyboardInterrupt" in out, (out, err)
    assert list(scratch.iterdir()) == []


def cases_48():
    return [
        {"track": track, "laps": 6, "coolant_c": coolant, "r12_factor": r12, "strategy": strategy}
        for track in ("handling", "test-track")
        for coolant in (55.0, 75.0, 90.0)
        for r12 in (1.0, 1.5)
        for strategy in ("basic", "plp")
        for _ in range(2)
    ]


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            yield client


def test_a_study_over_a_local_cluster_equals_the_local_run(cluster):
    import derating.dask

    cases = cases_48()
    assert len(cases) >= 40
    assert derating.dask.study(cases, cluster, batch_size=4, progress=False) == derating.study(cases)


def test_a_worker_killed_during_the_study_loses_no_case(cluster):
    import derating.dask
    from dask.distributed import wait

    cases = cases_48()
    local = derating.study(cases)
    pids = list(cluster.run(os.getpid).values())
    batches = [cases[i : i + 2] for i in range(0, len(cases), 2)]
    futures = [cluster.submit(derating.dask._run_batch, b, None, retries=3, pure=False) for b in batches]
    wait(futures[:1])
    os.kill(pids[0], signal.SIGKILL)
    rows = [row for batch in cluster.gather(futures) for row in batch]
    assert rows == local
    assert pids[0] not in cluster.run(os.getpid).values(), "the killed worker was replaced"


def test_export_writes_the_fmus_and_the_ssp_that_fmpy_validates(tmp_path):
    from fmpy.validation import validate_fmu

    written = derating.export(tmp_path)
    names = sorted(Path(p).name for p in written)
    assert names == ["DeratingController.fmu", "LapSystem.ssp", "MotorThermal.fmu", "Vehicle.fmu"]
    for fmu in ("MotorThermal", "DeratingController", "Vehicle"):
        assert validate_fmu(str(tmp_path / f"{fmu}.fmu")) == []


@pytest.mark.parametrize(
    "call, names",
    [
        (lambda: derating.simulate(laps=-1), "laps"),
        (lambda: derating.simulate(laps=2**70), "laps"),
        (lambda: derating.simulate(record_every=-1), "record_every"),
        (lambda: derating.simulate(dt=10**400), "dt"),
        (lambda: derating.study([{"laps": 1}], threads=-1), "threads"),
        (lambda: derating.study([{"laps": 1}], threads=20000), "threads"),
        (lambda: derating.study([{"laps": -3}]), "laps"),
        (lambda: derating.run_system("x.toml", 10**400, 0.01), "stop_time"),
        (lambda: derating.simulate(params={"plp": {"critical_c": float("nan")}}), "plp.critical_c"),
        (lambda: derating.export(None), "folder"),
        (lambda: derating.simulate(laps=1000, dt=1e-4), "rows"),
    ],
)
def test_bad_arguments_raise_value_errors_that_name_them(call, names):
    """Issue 20: OverflowError, a hang on 20,000 threads and a message naming no field were
    what these gave."""
    with pytest.raises(ValueError, match=names):
        call()
