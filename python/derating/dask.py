"""Studies over an existing dask.distributed cluster.

Point a Client at the cluster's scheduler (`Client("tcp://HOST:8786")`) and pass it here.
Every worker needs this package importable (`pip install` the same wheel on the workers, or
`client.upload_file` it); cases travel as small dicts, rows come back as dicts.
"""

import derating


def _run_batch(batch, params):
    # one thread per task: the cluster's workers are the parallelism
    return derating.study(batch, params=params, threads=1)


def study(cases, client, params=None, batch_size=8, retries=3, progress=True):
    """The rows of `derating.study(cases)`, computed on the cluster behind `client` in
    batches of `batch_size` cases, gathered in case order. A batch whose worker dies is run
    again elsewhere (the scheduler reschedules it; `retries` more on an exception)."""
    cases = list(cases)
    batches = [cases[i : i + batch_size] for i in range(0, len(cases), batch_size)]
    futures = [client.submit(_run_batch, batch, params, retries=retries, pure=False) for batch in batches]
    if progress:
        from dask.distributed import progress as show

        show(futures)
    rows = []
    for batch_rows in client.gather(futures):
        rows.extend(batch_rows)
    return rows
