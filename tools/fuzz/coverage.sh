#!/usr/bin/env bash
# Line coverage of each reader reached by its fuzz corpus: builds coverage-instrumented replay
# drivers (build-fuzz-cov/, clang, S2M_FUZZ_COVERAGE=ON), replays tests/fuzz/corpus/<target>/
# (plus any extra folders given) and prints llvm-cov's report for the target's reader files.
#   tools/fuzz/coverage.sh [TARGET...]
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build="$repo/build-fuzz-cov"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(ply pcd xyz kitti las ptx pts obj stl conf project pairs manifest)
fi

# The source files whose lines count for a target.
readers_of() {
  local c=pipeline/core
  case "$1" in
    ply) echo "$c/ply.cpp $c/scan_io.cpp" ;;
    pcd | xyz | kitti) echo "$c/scan_io.cpp" ;;
    las) echo "$c/las.cpp" ;;
    ptx | pts) echo "$c/ptx.cpp" ;;
    obj | stl) echo "$c/mesh_scan.cpp" ;;
    conf) echo "$c/conf.cpp" ;;
    project) echo "config/project.cpp config/schema.cpp config/yaml_util.cpp" ;;
    pairs) echo "$c/pairs.cpp" ;;
    manifest) echo "pipeline/app/manifest.cpp" ;;
  esac
}

cmake -S "$repo" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang \
  -DS2M_FUZZ=ON -DS2M_FUZZ_COVERAGE=ON >/dev/null
cmake --build "$build" -j1 --target fuzz_cov_all >/dev/null
for t in "${targets[@]}"; do
  bin="$build/tests/fuzz/fuzz_cov_$t"
  rm -f "$build/$t".prof*
  LLVM_PROFILE_FILE="$build/$t.profraw" "$bin" "$repo/tests/fuzz/corpus/$t" >/dev/null
  llvm-profdata-14 merge -sparse "$build/$t.profraw" -o "$build/$t.profdata"
  files=()
  for f in $(readers_of "$t"); do files+=("$repo/$f"); done
  echo "== $t"
  llvm-cov-14 report "$bin" -instr-profile="$build/$t.profdata" "${files[@]}" | sed -n '3,$p'
done
