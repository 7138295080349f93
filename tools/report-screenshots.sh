#!/usr/bin/env bash
# The bunny report's screenshots in docs/images/report/: runs the bunny project where it is not
# up to date, writes its report, and opens it in headless Chromium with the browser test's
# driver (tests/report/browser), which checks it as the test does and saves what it saw.
# Needs a build with the tests (the driver's npm package) and Debian's chromium.
# Usage: tools/report-screenshots.sh [BUILD_DIR]
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$repo/build}
project=$repo/datasets/stanford-bunny/bunny.yaml
SCAN2MESH_DATA=$("$repo/datasets/fetch-bunny.sh")
export SCAN2MESH_DATA
"$build/pipeline/app/scan2mesh" run -q --report "$project"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$repo/tests/report/browser/report_page_test.mjs" "$work/"
ln -s "$build/tests/report/browser/node_modules" "$work/node_modules"
node "$work/report_page_test.mjs" "$repo/datasets/stanford-bunny/work/report.html" "$work/shots"
out=$repo/docs/images/report
mkdir -p "$out"
cp "$work/shots/data-_pair_graph-0.png" "$out/bunny-pair-graph.png"
cp "$work/shots/data-_s2m_view_canvas-0.png" "$out/bunny-heat-map.png"
cp "$work/shots/mesh-view.png" "$out/bunny-mesh.png"
[ -f "$work/shots/quality-view.png" ] && cp "$work/shots/quality-view.png" "$out/bunny-mesh-quality.png"
cp "$work/shots/data-svg_plot-1.png" "$out/bunny-icp-traces.png"
cp "$work/shots/page.png" "$out/bunny-page.png"
echo "wrote $out"
