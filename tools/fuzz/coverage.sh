#!/usr/bin/env bash
# Line coverage of each reader reached by its fuzz corpus: builds coverage-instrumented replay
# drivers (build-fuzz-cov/, clang, S2M_FUZZ_COVERAGE=ON), replays tests/fuzz/corpus/<target>/
# and prints the line coverage of the functions that read the format (see readers_of).
#   tools/fuzz/coverage.sh [TARGET...]
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build="$repo/build-fuzz-cov"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(ply pcd xyz kitti las ptx pts obj stl conf project pairs manifest)
fi

# The reader code of a target: "FILE REGEX" pairs, REGEX matching the (mangled) names of the
# functions in FILE that read the format. Writers sharing a file are left out: no reader runs them.
readers_of() {
  local c=pipeline/core
  case "$1" in
    ply) echo "$c/ply.cpp ." "$c/scan_io.cpp cloud_from_ply|grid_from_ply|obj_info_values|6scalar|color_channel|ply_face_normals" ;;
    pcd) echo "$c/scan_io.cpp parse_pcd_header|read_pcd|pcd_binary_value|packed_rgb_binary" ;;
    xyz) echo "$c/scan_io.cpp read_xyz" ;;
    kitti) echo "$c/scan_io.cpp read_kitti_bin" ;;
    las) echo "$c/las.cpp ." ;;
    ptx) echo "$c/ptx.cpp read_ptx|ColourCollector|next_words|parse_numbers" ;;
    pts) echo "$c/ptx.cpp read_pts|ColourCollector|next_words|parse_numbers" ;;
    obj) echo "$c/mesh_scan.cpp read_obj_polygons|area_weighted|cloud_from_polygons" ;;
    stl) echo "$c/mesh_scan.cpp stl|Weld|area_weighted|cloud_from_polygons" ;;
    conf) echo "$c/conf.cpp ." ;;
    project) echo "config/project.cpp ." ;;
    pairs) echo "$c/pairs.cpp ." ;;
    manifest) echo "pipeline/app/manifest.cpp ." ;;
  esac
}
kWriters='write_|encode|check_writable|append|store|cloud_to_ply|cloud_problem|scalar_property|vec_text|emit_|exact|to_yaml|pose_to_conf|ply_type_name|is_point'

cmake -S "$repo" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang \
  -DS2M_FUZZ=ON -DS2M_FUZZ_COVERAGE=ON >/dev/null
cmake --build "$build" -j1 --target fuzz_cov_all >/dev/null
for t in "${targets[@]}"; do
  bin="$build/tests/fuzz/fuzz_cov_$t"
  rm -f "$build/$t".prof* "$build/$t".json "$build/$t".lcov
  LLVM_PROFILE_FILE="$build/$t.profraw" "$bin" "$repo/tests/fuzz/corpus/$t" >/dev/null
  llvm-profdata-14 merge -sparse "$build/$t.profraw" -o "$build/$t.profdata"
  llvm-cov-14 export "$bin" -instr-profile="$build/$t.profdata" >"$build/$t.json"
  llvm-cov-14 export "$bin" -instr-profile="$build/$t.profdata" -format=lcov >"$build/$t.lcov"
  echo "== $t"
  readers_of "$t" | xargs -n2 | while read -r file regex; do
    python3 "$repo/tools/fuzz/reader_coverage.py" "$build/$t.json" "$build/$t.lcov" "$repo/$file" "$regex" "$kWriters" "$file"
  done
done
