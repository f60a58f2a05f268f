#!/usr/bin/env bash
# Every test of the project: formatting and lints, the Rust workspace (unit, integration,
# CLI, C ABI), the fmpy harness against freshly exported FMUs, then the Python package and
# its Dask studies, in a local virtual environment.
set -euo pipefail
cd "$(dirname "$0")/.."

# What a reviewer checks first: formatting (rustfmt.toml), clippy and rustdoc with warnings
# as errors.
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release --locked -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release --locked

cargo test --workspace --release --locked

cargo build --release --locked --workspace --examples
fmu_dir=target/fmus
./target/release/derating export --out "$fmu_dir"

# Memory: valgrind over life cycles and load/unload cycles of the exported library.
bash scripts/valgrind.sh "$fmu_dir"

venv=.venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/fmpy/requirements.txt
DERATING_FMU_DIR="$PWD/$fmu_dir" DERATING_CORE_REFERENCE="$PWD/target/release/examples/core_reference" \
    "$venv/bin/python" -m pytest -q tests/fmpy

# The Python package (PyO3, built by maturin into the same environment) and its studies over
# a dask.distributed LocalCluster.
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
(cd python && VIRTUAL_ENV="$PWD/../$venv" "../$venv/bin/maturin" develop --release --quiet)
DERATING_FMU_DIR="$PWD/$fmu_dir" "$venv/bin/python" -m pytest -q tests/python
