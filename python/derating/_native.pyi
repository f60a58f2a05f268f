from os import PathLike
from typing import Any

import numpy as np

def simulate(params_json: str | None = None, track: str | None = None, laps: int = 5, strategy: str = "both", dt: float = 0.01, record_every: int = 1, r12_factor: float = 1.0, c2_factor: float = 1.0) -> dict[str, dict[str, Any]]: ...
def study(cases_json: str, params_json: str | None = None, threads: int | None = None) -> list[dict[str, Any] | None]: ...
def promise_breaks(rows: list[dict[str, Any] | None], params_json: str | None = None) -> dict[str, Any]: ...
def run_system(
    path: str | PathLike[str],
    stop_time: float,
    step: float,
    record: list[str] | None = None,
    fmu_dir: str | None = None,
    interval: int = 1,
    out: str | None = None,
    max_bytes: int | None = None,
) -> dict[str, np.ndarray | str]: ...
def export(out: str | PathLike[str], binary: str | PathLike[str]) -> list[str]: ...
def default_params() -> str: ...
