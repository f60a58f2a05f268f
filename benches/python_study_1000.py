"""A study of 1,000 cases (5 circuits x 10 laps x 4 coolant temperatures x 5 end-winding
resistance factors x 5 heat-capacity factors x 2 strategies), locally (2 threads) and through
a dask.distributed LocalCluster of 2 worker processes: cases per second each (BENCHMARKS.md).

The circuits: the embedded handling circuit, the test track and three of the TUMFTM circuits
the repository's users have (../shared/tracks/tumftm, or the folder given).
Run with the package installed: .venv/bin/python benches/python_study_1000.py [TUMFTM_DIR]"""
import sys
import time
from pathlib import Path

import derating
import derating.dask
from dask.distributed import Client, LocalCluster

ROOT = Path(__file__).resolve().parents[1]


def main():
    tumftm = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared" / "tracks" / "tumftm"
    circuits = ["handling", "test-track"] + [str(tumftm / f"{name}.csv") for name in ("Monza", "Spa", "Zandvoort")]
    cases = [
        {"track": track, "laps": 10, "coolant_c": coolant, "r12_factor": r12, "c2_factor": c2, "strategy": strategy}
        for track in circuits
        for coolant in (45.0, 55.0, 65.0, 75.0)
        for r12 in (1.0, 1.1, 1.2, 1.3, 1.4)
        for c2 in (1.0, 0.95, 0.9, 0.85, 0.8)
        for strategy in ("basic", "plp")
    ]
    assert len(cases) == 1000
    start = time.perf_counter()
    local = derating.study(cases, threads=2)
    local_s = time.perf_counter() - start
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, Client(cluster) as client:
        derating.dask.study(cases[:2], client, progress=False)  # start the workers' imports
        start = time.perf_counter()
        distributed = derating.dask.study(cases, client, batch_size=10, progress=False)
        dask_s = time.perf_counter() - start
    assert distributed == local, "the cluster's rows are the local ones"
    breaches = sum(1 for r in local if r["max_end_winding_c"] > 180.0 + 1e-9) if "max_end_winding_c" in local[0] else None
    print(f"1000 cases of 10 laps: local, 2 threads: {local_s:.1f} s, {1000 / local_s:.1f} cases/s; "
          f"LocalCluster, 2 workers, batches of 10: {dask_s:.1f} s, {1000 / dask_s:.1f} cases/s; rows equal")
    if breaches is not None:
        print(f"cases above 180 degC at the end windings: {breaches}")


if __name__ == "__main__":
    main()
