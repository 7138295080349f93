#!/usr/bin/env bash
# Prints the datasets folder that holds lidar-pair/: $SCAN2MESH_DATA if set, else the workplace's
# ../shared/datasets, else a download of the two scans from the small_gicp project's data folder
# (MIT licence) into datasets/.cache (never committed). T_target_source.txt and pair.conf are the
# reference pose as the shared copy states it.
# Usage: export SCAN2MESH_DATA=$(datasets/fetch-lidar-pair.sh)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")

has_pair() { [ -f "$1/lidar-pair/source.ply" ] && [ -f "$1/lidar-pair/target.ply" ]; }

if [ -n "${SCAN2MESH_DATA:-}" ]; then
  if has_pair "$SCAN2MESH_DATA"; then echo "$SCAN2MESH_DATA"; exit 0; fi
  echo "fetch-lidar-pair: SCAN2MESH_DATA=$SCAN2MESH_DATA has no lidar-pair/ with source.ply and target.ply" >&2
  exit 1
fi
if has_pair "$repo/../shared/datasets"; then
  (cd "$repo/../shared/datasets" && pwd)
  exit 0
fi

cache="$repo/datasets/.cache"
if has_pair "$cache"; then echo "$cache"; exit 0; fi
base="https://raw.githubusercontent.com/koide3/small_gicp/master/data"
part="$cache/lidar-pair.part"
mkdir -p "$part"
for f in source.ply target.ply; do
  echo "fetch-lidar-pair: downloading $base/$f" >&2
  if ! curl -fsSL "$base/$f" -o "$part/$f"; then
    echo "fetch-lidar-pair: download failed; set SCAN2MESH_DATA to a folder holding lidar-pair/" >&2
    exit 1
  fi
done
cat > "$part/pair.conf" <<'CONF'
camera 0 0 0 0 0 0 1
bmesh target.ply 0 0 0 0 0 0 1
bmesh source.ply 0.488882000 0.121214000 -0.025334200 -0.001148642 0.000878085 0.006075258 0.999980500
CONF
printf '%s\n' "0.999925 0.0121483 -0.00177009 0.488882" "-0.0121523 0.999924 -0.00228657 0.121214" \
  "0.00174218 0.00230791 0.999996 -0.0253342" "0 0 0 1" > "$part/T_target_source.txt"
mv "$part" "$cache/lidar-pair"
echo "$cache"
