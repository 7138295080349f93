#!/usr/bin/env bash
# Runs ctest in a sanitized build tree (cmake -B build-asan -DSCAN2MESH_SANITIZE=ON) with the
# project's LeakSanitizer suppressions and stack traces on UndefinedBehaviorSanitizer reports;
# any other report fails the test. Usage: tools/run-sanitized-tests.sh BUILD_DIR [ctest arguments...]
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: tools/run-sanitized-tests.sh BUILD_DIR [ctest arguments...]" >&2; exit 2; }
build=$1
shift
supp=$(cd "$(dirname "${BASH_SOURCE[0]}")/../tests/sanitizers" && pwd)
grep -q '^SCAN2MESH_SANITIZE:BOOL=ON' "$build/CMakeCache.txt" 2>/dev/null \
  || { echo "run-sanitized-tests: $build is not a SCAN2MESH_SANITIZE=ON build tree" >&2; exit 2; }
export LSAN_OPTIONS="suppressions=$supp/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
cd "$build"
exec ctest "$@"
