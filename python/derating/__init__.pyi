from os import PathLike
from typing import Any

import numpy as np

Params = dict[str, dict[str, Any]]

def default_params() -> Params: ...
def simulate(params: Params | None = None, track: str | PathLike[str] | None = None, laps: int = 5, strategy: str = "both", dt: float = 0.01, record_every: int = 1, r12_factor: float = 1.0, c2_factor: float = 1.0) -> dict[str, dict[str, Any]]: ...
def study(cases: list[dict[str, Any]], params: Params | None = None, threads: int | None = None) -> list[dict[str, Any] | None]: ...
def promise_breaks(rows: list[dict[str, Any] | None], params: Params | None = None) -> dict[str, Any]: ...
def run_system(
    path: str | PathLike[str],
    stop_time: float,
    step: float,
    record: list[str] | None = None,
    fmu_dir: str | PathLike[str] | None = None,
    interval: int = 1,
    out: str | PathLike[str] | None = None,
    max_memory_bytes: int | None = None,
) -> dict[str, np.ndarray | str]: ...
def export(out: str | PathLike[str], binary: str | PathLike[str] | None = None) -> list[str]: ...
