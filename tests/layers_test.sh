#!/usr/bin/env bash
# The layer table of docs/architecture.md, checked on the sources: every project include of a
# folder names a folder below it in the table (or itself), and algorithm headers (stages/*/*.h
# other than the *_stage.h adapters) include neither config/schema.h nor yaml-cpp.
# Usage: layers_test.sh SOURCE_DIR
set -uo pipefail
cd "$1" || exit 1
declare -A allowed=(
  [pipeline/core]=""
  [config]="pipeline/core"
  [pipeline/stage]="pipeline/core config"
  [stages/preprocess]="pipeline/core config pipeline/stage"
  [stages/initial_alignment]="pipeline/core config pipeline/stage stages/preprocess"
  [stages/pairwise_icp]="pipeline/core config pipeline/stage stages/preprocess stages/initial_alignment"
  [stages/global_relaxation]="pipeline/core config pipeline/stage stages/preprocess stages/initial_alignment stages/pairwise_icp"
  [stages/surface]="pipeline/core config pipeline/stage stages/preprocess stages/initial_alignment stages/pairwise_icp stages/global_relaxation"
  [stages/export]="pipeline/core config pipeline/stage stages/preprocess stages/initial_alignment stages/pairwise_icp stages/global_relaxation stages/surface"
  [pipeline/report]="pipeline/core config pipeline/stage pipeline/app stages/preprocess stages/initial_alignment stages/pairwise_icp stages/global_relaxation stages/surface"
  [tools/simulator]="pipeline/core"
)
bad=0
for folder in "${!allowed[@]}"; do
  [ -d "$folder" ] || { echo "FAIL: no folder $folder (update the table)"; bad=1; continue; }
  while IFS= read -r line; do
    file=${line%%:*}
    inc=$(sed -E 's/.*#include "([^"]+)".*/\1/' <<<"${line#*:}")
    case $inc in */*) ;; *) continue ;; esac  # a sibling or a generated header
    target=$(dirname "$inc")
    case $target in scan2mesh) continue ;; esac  # generated version header
    [ "$target" = "$folder" ] && continue
    ok=0
    for a in ${allowed[$folder]}; do [ "$target" = "$a" ] && ok=1; done
    [ $ok = 1 ] || { echo "FAIL: $file includes $inc ($folder may include: ${allowed[$folder]:-only itself})"; bad=1; }
  done < <(grep -rn --include=*.cpp --include=*.h '^#include "' "$folder" | sed -E 's/^([^:]+):[0-9]+:/\1:/')
done
for h in stages/*/*.h; do
  case $h in *_stage.h) continue ;; esac
  if grep -qE '#include ("config/schema.h"|<yaml-cpp/)' "$h"; then
    echo "FAIL: algorithm header $h includes config/schema.h or yaml-cpp"; bad=1
  fi
done
[ $bad = 0 ] && echo "layers: every include follows the table"
exit $bad
