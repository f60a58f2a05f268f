#!/usr/bin/env bash
# Every test of the project: the Rust workspace (unit, integration, CLI).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release --locked
