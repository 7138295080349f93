#!/usr/bin/env bash
# The acceptance check on the real bunny, end to end from the scans' own frames: scan2mesh runs
# the registration stages, then bunny_relaxation relaxes the pairs with the stage's defaults and
# checks every scan against bun.conf (max 0.5 deg / 1 mm, median 0.2 deg / 0.3 mm; the original goal
# was 0.15 deg, see tools/acceptance/bunny_relaxation.cpp), -j 1 / -j 2 identity, and that false
# loop closures (30 deg, 100 x resolution) are pruned without moving the poses. Skipped (77) when the shared bunny data are not there.
# Usage: bunny_relaxation_test.sh SCAN2MESH BUNNY_RELAXATION SOURCE_DIR SCRATCH_DIR
set -uo pipefail
s2m=$1 tool=$2 src=$3 root=$4
data=${SCAN2MESH_DATA:-$src/../shared/datasets}
[ -f "$data/stanford-bunny/bun.conf" ] || { echo "no bunny data under $data: skipped"; exit 77; }
export SCAN2MESH_DATA=$data
rm -rf "$root" && mkdir -p "$root"
"$s2m" run -q --until pairwise_icp --workspace "$root/work" "$src/datasets/stanford-bunny/bunny.yaml" ||
  { echo "FAIL: registration stages"; exit 1; }
"$tool" "$root/work" "$data"
