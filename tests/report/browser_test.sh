#!/usr/bin/env bash
# The report in a real browser: a small simulated project is run with --report, and
# browser/report_page_test.mjs opens the page in headless Chromium from a file:// URL, offline,
# and checks that the graph, the plots and the 3D view drew and that the console shows no error.
# Exit 77 (ctest: skipped) says what is missing when Chromium, node or the test's npm packages are.
# Usage: browser_test.sh SCAN2MESH SCAN2MESH_SIM NODE_MODULES_DIR WORK_DIR
set -euo pipefail
scan2mesh=$1 sim=$2 modules=$3 work=$4
here=$(cd "$(dirname "$0")" && pwd)
chromium=${CHROMIUM:-$(command -v chromium || true)}
if [ -z "$chromium" ]; then
  echo "skipped: Debian's chromium is not installed (tools/setup-debian.sh installs it)"; exit 77
fi
if ! command -v node > /dev/null; then
  echo "skipped: node is not installed (tools/setup-debian.sh installs nodejs and npm)"; exit 77
fi
if [ ! -d "$modules/playwright-core" ]; then
  echo "skipped: playwright-core is not in $modules (npm was not found when the build was configured)"; exit 77
fi
rm -rf "$work" && mkdir -p "$work"
"$sim" --shape blob --views 8 --top --rows 90 --cols 120 --noise 0.002 --seed 3 -o "$work/project" > /dev/null
"$scan2mesh" run -q --report "$work/project/project.yaml" > "$work/run.log"
page="$work/project/work/report.html"
[ -f "$page" ] || page=$(find "$work/project" -name report.html | head -1)
if ! grep -q 's2m-view-data' "$page"; then
  echo "skipped: this scan2mesh was built without the report's 3D viewer (SCAN2MESH_REPORT_VIEWER off)"; exit 77
fi
cp "$here/browser/report_page_test.mjs" "$work/"
ln -sfn "$modules" "$work/node_modules"
node "$work/report_page_test.mjs" "$page" "$work/shots" "$chromium"
