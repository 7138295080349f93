#!/usr/bin/env bash
# `cmake --install` of this build into a fresh prefix, then an outside project (consumer/) that
# finds it with find_package(scan2mesh), links a stage library and runs.
# Usage: install_test.sh CMAKE BUILD_DIR SCRATCH_DIR
set -euo pipefail
cmake=$1 build=$2 root=$3
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
rm -rf "$root" && mkdir -p "$root"
"$cmake" --install "$build" --prefix "$root/prefix" >"$root/install.log"
test -x "$root/prefix/bin/scan2mesh" || { echo "FAIL: scan2mesh not installed"; exit 1; }
test -f "$root/prefix/include/scan2mesh/stages/preprocess/preprocess.h" || { echo "FAIL: headers not installed"; exit 1; }
"$cmake" -S "$here/consumer" -B "$root/consumer" -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$root/prefix" \
  >"$root/configure.log" 2>&1 || { cat "$root/configure.log"; echo "FAIL: configure"; exit 1; }
"$cmake" --build "$root/consumer" >"$root/build.log" 2>&1 || { tail -30 "$root/build.log"; echo "FAIL: build"; exit 1; }
"$root/consumer/consumer"
