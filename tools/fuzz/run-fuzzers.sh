#!/usr/bin/env bash
# Builds the clang fuzz build (build-fuzz/, S2M_FUZZ=ON) and runs each reader's fuzz target in
# turn, one at a time, printing its executions and coverage. Opt-in: CI never runs this.
#   tools/fuzz/run-fuzzers.sh [SECONDS] [TARGET...]    (default 60 s each, every target)
# S2M_FUZZ_RUNS=N stops a target after N executions instead (whichever limit comes first).
# New inputs land in build-fuzz/fuzz-found/<target>/, crashes in build-fuzz/fuzz-artifacts/<target>/;
# a crash stops that target and is reported at the end. Add a fixed crash input to
# tests/fuzz/corpus/<target>/ (or merge found inputs: fuzz_<t> -merge=1 CORPUS FOUND).
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build="$repo/build-fuzz"
seconds=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(ply pcd xyz kitti las ptx pts obj stl conf project pairs manifest)
fi

cmake -S "$repo" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang \
  -DS2M_FUZZ=ON >/dev/null
cmake --build "$build" -j1 --target fuzz_all

runs=()
[ -n "${S2M_FUZZ_RUNS:-}" ] && runs=("-runs=$S2M_FUZZ_RUNS")
failed=()
printf '%-10s %12s %8s %8s %s\n' target executions cov ft result
for t in "${targets[@]}"; do
  found="$build/fuzz-found/$t"
  artifacts="$build/fuzz-artifacts/$t"
  log="$build/fuzz-logs/$t.log"
  mkdir -p "$found" "$artifacts" "$(dirname "$log")"
  result=ok
  "$build/tests/fuzz/fuzz_$t" -max_total_time="$seconds" "${runs[@]}" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "$found" "$repo/tests/fuzz/corpus/$t" \
    >"$log" 2>&1 || { result="FINDING (see $log)"; failed+=("$t"); }
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  printf '%-10s %12s %8s %8s %s\n' "$t" "${execs:-?}" "${cov:-?}" "${ft:-?}" "$result"
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "findings in: ${failed[*]}" >&2
  exit 1
fi
