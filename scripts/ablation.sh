#!/usr/bin/env bash
# What each part of PLP contributes (docs/controller.md, "What each part contributes"): PLP with
# its parts switched on one after another (the last resorts and the estimator's state estimate
# always on), on the handling circuit over 20 laps and the four example circuits of
# ../shared/tracks/tumftm over 10 laps, coolant 65 degC, plant R12 x1 and x1.5, an ideal sensor
# and one of 1 K noise and 4 s lag. Prints the table's rows in Markdown. About 35 s on two cores.
#   scripts/ablation.sh [EXAMPLE-CIRCUITS-DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
examples=${1:-../shared/tracks/tumftm}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo build --release --quiet

# Each row's switches, on top of the row before it.
rows=(
    "windows alone|estimator.learn_mismatch=false estimator.learn_capacity=false plp.settle.enabled=false plp.guard.enabled=false plp.hold_band=0 plp.headroom_horizon_s=0 plp.hold_reads_at_load=false plp.slow_mean_share=0 plp.headroom_restarts_when_cooled=false plp.hold_start_lowered=false plp.settle.max_factor=1 plp.settle.raise_span_k=1000 plp.guard.rotor_rise_per_s=0 plp.settle.raise_slowdown=1 plp.settle.drift_horizon_s=0 plp.settle.load_held_share=0"
    "+ mismatch estimate|estimator.learn_mismatch=true"
    "+ settling|plp.settle.enabled=true"
    "+ guard|plp.guard.enabled=true"
    "+ hold|plp.hold_band=0.1"
    "+ headroom|plp.headroom_horizon_s=90"
    "+ capacity state|estimator.learn_capacity=true"
    "+ hold read at load|plp.hold_reads_at_load=true"
    "+ slow mean|plp.slow_mean_share=0.5"
    "+ first cool-down restart|plp.headroom_restarts_when_cooled=true"
    "+ hold started low|plp.hold_start_lowered=true"
    "+ settling above the table|plp.settle.max_factor=1.02"
    "+ raise span|plp.settle.raise_span_k=2"
    "+ held rotor cap|plp.guard.rotor_rise_per_s=0.0003"
    "+ raise slowed by its cycles|plp.settle.raise_slowdown=0.5"
    "+ raise waits for the slow nodes|plp.settle.drift_horizon_s=300"
    "+ raise while the load is held (default)|plp.settle.load_held_share=0.75"
)

declare -A setting
for row in "${rows[@]}"; do
    label=${row%%|*}
    for assignment in ${row#*|}; do
        setting[${assignment%%=*}]=${assignment#*=}
    done
    params="$work/params.json"
    # The switches as a nested JSON parameter file.
    for key in "${!setting[@]}"; do printf '%s=%s\n' "$key" "${setting[$key]}"; done | python3 -c '
import json, sys
tree = {}
for line in sys.stdin:
    path, value = line.strip().split("=", 1)
    *parents, leaf = path.split(".")
    node = tree
    for name in parents:
        node = node.setdefault(name, {})
    node[leaf] = json.loads(value)
json.dump(tree, sys.stdout)
' >"$params"
    common=(--r12-factor 1,1.5 --sensor-noise 0,1 --sensor-lag 0,4 --coolant 65 --params "$params" --json --out "$work/out")
    ./target/release/derating study --tracks handling --laps 20 "${common[@]}" >"$work/handling.json"
    ./target/release/derating study --tracks "$examples" --laps 10 "${common[@]}" >"$work/examples.json"
    python3 - "$label" "$work/handling.json" "$work/examples.json" >>"$work/table.md" <<'EOF'
import json, statistics, sys

label, *files = sys.argv[1:]
rows = [row for name in files for row in json.load(open(name))]
for r12 in (1.0, 1.5):
    for noise, lag in ((0.0, 0.0), (1.0, 4.0)):
        group = [r for r in rows if r["r12_factor"] == r12 and r["sensor_noise_k"] == noise and r["sensor_lag_s"] == lag]
        by = {(r["circuit"], r["strategy"]): r for r in group}
        circuits = sorted({r["circuit"] for r in group})
        plp = [by[(c, "plp")] for c in circuits]
        basic = [by[(c, "basic")] for c in circuits]
        ratios = [b["fluctuation_motor"] / p["fluctuation_motor"] for b, p in zip(basic, plp)]
        faster = all(p["mean_lap_s"] < b["mean_lap_s"] for b, p in zip(basic, plp))
        completed = all(r["completed"] for r in plp + basic)
        sensor = "0" if noise == 0 else f"{noise:g} K / {lag:g} s"
        print(
            f"| {label} | x{r12:g} | {sensor} | {min(ratios):.1f} | {statistics.median(ratios):.1f} "
            f"| {'yes' if faster else 'no'} | {'yes' if completed else 'no'} "
            f"| {max(p['max_end_winding_c'] for p in plp):.2f} | {max(p['max_rotor_c'] for p in plp):.2f} "
            f"| {sum(p['time_above_warning_s'] for p in plp):.0f} | {sum(p['time_safety_limiting_s'] for p in plp):.0f} |"
        )
EOF
done

echo "| PLP with | plant R12 | sensor noise / lag | worst ratio | median ratio | PLP faster everywhere | every stint completed | max T_ew / °C | max T_rt / °C | s above 179 °C | s guard or last resort |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
# Grouped as in the document: by plant and sensor, the parts in order within each group.
for group in "x1 | 0 |" "x1.5 | 0 |" "x1 | 1 K / 4 s |" "x1.5 | 1 K / 4 s |"; do
    grep -F "| $group" "$work/table.md"
done
