#!/usr/bin/env bash
# Installs the dependencies (tools/setup-debian.sh) and builds scan2mesh in build/ (Release, -j2).
#   tools/build.sh [TARGET...]   (default: everything, tests included)
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$repo/tools/setup-debian.sh"
cmake -S "$repo" -B "$repo/build" -DCMAKE_BUILD_TYPE=Release
targets=()
for t in "$@"; do targets+=(--target "$t"); done
cmake --build "$repo/build" -j2 "${targets[@]}"
