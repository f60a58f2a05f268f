"""Cases per second of derating.study locally (1 and 2 threads) and through a
dask.distributed LocalCluster of two worker processes, and the per-case overhead of Dask
(BENCHMARKS.md). Run with the package installed: .venv/bin/python benches/python_study.py"""
import time, statistics
import derating, derating.dask
from dask.distributed import LocalCluster, Client
cases = [{"track": t, "laps": 5, "coolant_c": c, "strategy": s} for t in ("handling", "test-track") for c in (55.0, 65.0, 75.0, 90.0) for s in ("basic", "plp") for _ in range(3)]
def main():
    n = len(cases)
    def rate(f, reps=3, n=n):
        ts=[]
        for _ in range(reps):
            a=time.perf_counter(); f(); ts.append(time.perf_counter()-a)
        return n/statistics.median(ts), statistics.median(ts)
    r1,t1 = rate(lambda: derating.study(cases, threads=1))
    r2,t2 = rate(lambda: derating.study(cases, threads=2))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, Client(cl) as c:
        derating.dask.study(cases[:4], c, progress=False)  # warm the workers
        rd,td = rate(lambda: derating.dask.study(cases, c, batch_size=4, progress=False))
        rd1,td1 = rate(lambda: derating.dask.study(cases, c, batch_size=1, progress=False))
    print(f"{n} cases of 5 laps: local 1 thread {r1:.1f} cases/s ({t1:.2f} s), 2 threads {r2:.1f} ({t2:.2f} s), LocalCluster 2 workers batch 4: {rd:.1f} ({td:.2f} s), batch 1: {rd1:.1f} ({td1:.2f} s)")
    print(f"per-case overhead of Dask (batch 1, 2 workers against 2 threads): {(td1 - t2)/n*1e3:.1f} ms; batch 4: {(td - t2)/n*1e3:.1f} ms")
    

if __name__ == "__main__":
    main()
