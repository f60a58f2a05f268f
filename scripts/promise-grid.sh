#!/usr/bin/env bash
# The controller's promise grid (docs/controller.md, "The promise, and where it holds"): four
# circuits (the embedded handling circuit, the test track and the two of assets/promise-tracks)
# x coolant 40/65/90 degC x plant R12 x1/x1.5/x2 x C2 x1/x0.7 x sensor noise 0/1 K x lag 0/4 s
# x step 1/10/100 ms, both strategies: 1728 runs, the study's table and, at its end, the
# counts of the pairs that break each promise. About 3 min for 10 laps, 9 min for 30 on two cores (BENCHMARKS.md).
#   scripts/promise-grid.sh [LAPS] [more `derating study` options, e.g. --json or --params FILE]
# TRACKS replaces the four circuits (files or folders, space-separated): the same grid on the
# example circuits is TRACKS="handling ../shared/tracks/tumftm" (about 6 min for 10 laps, 20 for 30).
set -euo pipefail
cd "$(dirname "$0")/.."
laps=${1:-10}
shift $(($# > 0 ? 1 : 0))
read -r -a tracks <<<"${TRACKS:-handling assets/test-track.json assets/promise-tracks}"
cargo run --release --quiet -- study --laps "$laps" \
    --tracks "${tracks[@]}" \
    --coolant 40,65,90 --r12-factor 1,1.5,2 --c2-factor 1,0.7 \
    --sensor-noise 0,1 --sensor-lag 0,4 --dt 0.001,0.01,0.1 \
    --out "results/promise-$laps-laps" "$@"
