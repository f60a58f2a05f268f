#!/usr/bin/env bash
# valgrind's memcheck over the exported FMUs' library: instantiate/initialise/step/state/
# reset/free cycles in one loaded library, then load/unload cycles (dlopen, the three models'
# life cycles, dlclose). Passes on 0 errors and 0 bytes lost (definitely, indirectly or
# possibly); glibc's own thread-local bookkeeping may stay "still reachable".
#
# usage: scripts/valgrind.sh FMU_DIR   (the folder `derating export` wrote)
set -euo pipefail
cd "$(dirname "$0")/.."
fmu_dir=${1:?usage: scripts/valgrind.sh FMU_DIR}

if ! command -v valgrind >/dev/null; then
    echo "installing valgrind (Debian package)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cc -O1 -g -Wall -Werror -o "$work/cycles" tests/valgrind/cycles.c -ldl

models=()
for model in MotorThermal DeratingController Vehicle; do
    python3 -m zipfile -e "$fmu_dir/$model.fmu" "$work/$model"
    guid=$(grep -o 'guid="[^"]*"' "$work/$model/modelDescription.xml" | cut -d'"' -f2)
    models+=("$guid" "file://$work/$model/resources")
done
library="$work/MotorThermal/binaries/linux64/MotorThermal.so"

for mode_cycles in "same 5" "reload 5"; do
    set -- $mode_cycles
    valgrind --quiet --leak-check=full --show-leak-kinds=definite,indirect,possible \
        --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=99 \
        "$work/cycles" "$1" "$library" "$2" "${models[@]}"
done
