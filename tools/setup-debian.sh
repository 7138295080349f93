#!/usr/bin/env bash
# Installs the Debian 12 packages scan2mesh builds with. Idempotent: packages already installed
# are left alone, and `apt-get update` runs only when something is missing.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libceres-dev libsuitesparse-dev libgoogle-glog-dev libgflags-dev
  libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libopenmesh-dev libflann-dev liblz4-dev libyaml-cpp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libomp-dev libssl-dev
  python3-open3d  # the readback test: what Open3D reads from our meshes
  snakemake  # the workflow test: the project as Snakemake jobs (docs/scale-out.md)
  chromium fonts-liberation  # the report's browser test: headless Chromium, WebGL through SwiftShader
)
# npm fetches three.js for the report's 3D viewer at build time (pinned in
# pipeline/report/viewer/package-lock.json) and the browser test's driver. A Node.js from another
# source (NodeSource's nodejs carries its own npm) is kept: Debian's npm would conflict with it.
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-debian: all ${#packages[@]} packages already installed"
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
  as_root=(sudo)
else
  echo "setup-debian: need root (or passwordless sudo) to install: ${missing[*]}" >&2
  exit 1
fi

echo "setup-debian: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -q
"${as_root[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
