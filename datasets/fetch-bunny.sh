#!/usr/bin/env bash
# Prints the datasets folder that holds stanford-bunny/: $SCAN2MESH_DATA if set, else the
# workplace's ../shared/datasets, else a download of the Stanford 3D Scanning Repository's bunny
# into datasets/.cache (never committed). Usage: export SCAN2MESH_DATA=$(datasets/fetch-bunny.sh)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")

has_bunny() { [ -f "$1/stanford-bunny/bun.conf" ] && [ -f "$1/stanford-bunny/bun000.ply" ]; }

if [ -n "${SCAN2MESH_DATA:-}" ]; then
  if has_bunny "$SCAN2MESH_DATA"; then echo "$SCAN2MESH_DATA"; exit 0; fi
  echo "fetch-bunny: SCAN2MESH_DATA=$SCAN2MESH_DATA has no stanford-bunny/ with bun.conf and bun000.ply" >&2
  exit 1
fi
if has_bunny "$repo/../shared/datasets"; then
  (cd "$repo/../shared/datasets" && pwd)
  exit 0
fi

cache="$repo/datasets/.cache"
if has_bunny "$cache"; then echo "$cache"; exit 0; fi
url="http://graphics.stanford.edu/pub/3Dscanrep/bunny.tar.gz"
echo "fetch-bunny: downloading $url" >&2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! curl -fsSL "$url" -o "$tmp/bunny.tar.gz"; then
  echo "fetch-bunny: download failed; set SCAN2MESH_DATA to a folder holding stanford-bunny/" >&2
  exit 1
fi
tar -xzf "$tmp/bunny.tar.gz" -C "$tmp"
mkdir -p "$cache/stanford-bunny.part/reconstruction"
cp "$tmp"/bunny/data/*.ply "$tmp"/bunny/data/bun.conf "$cache/stanford-bunny.part/"
cp "$tmp"/bunny/reconstruction/*.ply "$cache/stanford-bunny.part/reconstruction/"
mv "$cache/stanford-bunny.part" "$cache/stanford-bunny"
echo "$cache"
