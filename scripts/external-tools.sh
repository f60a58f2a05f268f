#!/usr/bin/env bash
# The by-hand checks with tools no package registry has (README, "The lap system as SSP" and
# the FMI 2.0 support table): the FMU Compliance Checker over the three FMI 2.0 FMUs, and
# OMSimulator over LapSystem.ssp with both strategies, its distance at 300 s against
# `derating run-system` on the same file. Each tool is built beside the project from its own
# sources (README says how); pass the executables you have, a tool left out is skipped.
#
# usage: FMUCHECK=path/to/fmuCheck.linux64 OMSIMULATOR=path/to/OMSimulator scripts/external-tools.sh
# Fails if a checker reports a warning or an error, OMSimulator prints one, or the distances
# differ by more than the 12 significant digits OMSimulator writes.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${FMUCHECK:-}" ] && [ -z "${OMSIMULATOR:-}" ]; then
    echo "set FMUCHECK and/or OMSIMULATOR to the tools' executables" >&2
    exit 2
fi

cargo build --release --locked --quiet
derating=$PWD/target/release/derating
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$derating" export --out "$work/fmus" >/dev/null

if [ -n "${FMUCHECK:-}" ]; then
    # MotorThermal driven from inputs too: 300 s of 250 N*m at 9000 rpm, then none.
    printf '"time","motor_torque","motor_speed","coolant_inlet_temperature"\n0,250,942.5,338.15\n300,250,942.5,338.15\n300.01,0,942.5,338.15\n600,0,942.5,338.15\n' >"$work/inputs.csv"
    runs=("MotorThermal" "DeratingController" "Vehicle" "MotorThermal -h 0.01 -i $work/inputs.csv")
    for run in "${runs[@]}"; do
        read -r -a args <<<"$run"
        model=${args[0]}
        log="$work/check.log"
        "$FMUCHECK" -l 3 "${args[@]:1}" -o "$work/out.csv" -e "$log" "$work/fmus/$model.fmu"
        # The summary: the FMU's own count ("N warning(s) and error(s)"), then the checker's.
        if ! grep -Eq '^[[:space:]]*0 warning\(s\) and error\(s\)$' "$log" || ! grep -Eq '^[[:space:]]*0 Warning\(s\)$' "$log" ||
            ! grep -Eq '^[[:space:]]*0 Error\(s\)$' "$log"; then
            cat "$log" >&2
            echo "FMU Compliance Checker: $run does not pass" >&2
            exit 1
        fi
        echo "FMU Compliance Checker, $run: 0 warnings, 0 errors ($(($(wc -l <"$work/out.csv") - 1)) output rows)"
    done
fi

if [ -n "${OMSIMULATOR:-}" ]; then
    ssp="$work/fmus/LapSystem.ssp"
    # The strategy travels as strategy_code in resources/controller.ssv: 2 PLP (the file's), 1 basic.
    python3 - "$ssp" "$work/LapSystemBasic.ssp" <<'EOF'
import re, sys, zipfile
src, dst = sys.argv[1:]
with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
    for item in zin.infolist():
        data = zin.read(item.filename)
        if item.filename == "resources/controller.ssv":
            text, n = re.subn(r'(<ssv:Parameter name="strategy_code">\s*<ssv:Integer value=")\d+(")', r"\g<1>1\2", data.decode())
            assert n == 1, "strategy_code not found in controller.ssv"
            data = text.encode()
        zout.writestr(item, data)
EOF
    for case in "plp:$ssp" "basic:$work/LapSystemBasic.ssp"; do
        strategy=${case%%:*}
        file=${case#*:}
        (cd "$work" && "$OMSIMULATOR" "$file" --stopTime=300 --resultFile=oms.csv >oms.log 2>&1)
        if grep -v "^info:" "$work/oms.log" | grep -q .; then
            cat "$work/oms.log" >&2
            echo "OMSimulator printed more than info lines ($strategy)" >&2
            exit 1
        fi
        "$derating" run-system "$file" --stop-time 300 --step 0.01 --record vehicle.distance --out "$work/rs.csv" >/dev/null
        python3 - "$work/oms.csv" "$work/rs.csv" "$strategy" <<'EOF'
import csv, sys
oms_rows = list(csv.reader(open(sys.argv[1])))
column = oms_rows[0].index("LapSystem.LapSystem.vehicle.distance")
oms = float(oms_rows[-1][column])
ours = float(list(csv.reader(open(sys.argv[2])))[-1][1])
print(f"OMSimulator, {sys.argv[3]}: distance at 300 s {oms!r} m, run-system {ours!r} m")
# OMSimulator writes 12 significant digits.
if abs(oms - ours) > 1e-11 * abs(ours) + 1e-9:
    sys.exit(f"OMSimulator and run-system disagree ({sys.argv[3]})")
EOF
    done
fi
