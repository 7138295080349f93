#!/usr/bin/env bash
# Simulated LiDAR sequences through the whole registration with every default, from the scans'
# own frames (no poses given), judged against the simulator's ground truth:
# - a street (repetitive facades and poles, where far pairs slide by whole spacings): every frame
#   within 0.3 deg / 5 cm;
# - a corridor with the robot's odometry as initial poses (2 cm / 1 deg per frame): every frame
#   within 0.3 deg / 3 cm (the graph solve alone left 0.43 deg / 34 mm here);
# - a corridor with identical doors facing each other (symmetric under a half turn): no frame may
#   come out wrong unannounced; either it lands within 1 deg / 10 cm or the run names it
#   (undetermined, or a refusal that names the ambiguous pairs).
# Usage: lidar_sequences_test.sh SCAN2MESH SCAN2MESH_SIM SCRATCH_DIR
set -uo pipefail
s2m=$1 sim=$2 root=$3
source "$(dirname "${BASH_SOURCE[0]}")/test_lib.sh"

# Scans (after the first) whose pose is off by more than DEG / METRES in evaluate's registration.yaml.
frames_off() {  # REGISTRATION_YAML DEG METRES
  awk -v deg="$2" -v m="$3" '
    /^scans:/ { in_scans = 1; next }
    /^[a-z]/ { in_scans = 0 }
    in_scans && /registered: true/ {
      line = $0; gsub(/[{},]/, " ", line); n = split(line, f, " ")
      for (i = 1; i < n; ++i) v[f[i]] = f[i + 1]
      if (v["rotation_deg:"] + 0 > deg + 0 || v["translation:"] + 0 > m + 0) print v["scan:"]
    }
  ' "$1"
}

# --- street ---
"$sim" lidar --scene street --frames 6 --beams 64 --azimuth 720 --noise 0.02 --seed 2 --no-reference \
  -o "$root/street" >/dev/null || { echo "FAIL: simulator (street)"; exit 1; }
"$s2m" run -q --until global_relaxation "$root/street/project.yaml" >"$root/street.log" 2>&1
check "street: the run succeeds" test $? -eq 0
"$s2m" evaluate "$root/street/project.yaml" >"$root/street-eval.log" 2>&1
check "street: evaluate succeeds" test $? -eq 0
reg=$root/street/work/evaluation/registration.yaml
check "street: every frame is evaluated" test "$(grep -c 'scan: frame_' "$reg")" -eq 6
off=$(frames_off "$reg" 0.3 0.05 | tr '\n' ' ')
check "street: every frame within 0.3 deg / 5 cm (off: ${off:-none})" test -z "$off"

# --- corridor with odometry priors (noise-limited scans: global relaxation runs multiview ICP) ---
"$sim" lidar --scene corridor --frames 8 --beams 32 --azimuth 720 --noise 0.02 --odometry 0.02,1 --seed 2 \
  --no-reference -o "$root/corridor-odometry" >/dev/null || { echo "FAIL: simulator (corridor, odometry)"; exit 1; }
"$s2m" run --until global_relaxation "$root/corridor-odometry/project.yaml" >"$root/corridor-odometry.log" 2>&1
check "corridor with odometry: the run succeeds" test $? -eq 0
check "corridor with odometry: auto runs multiview ICP on the noise-limited scans" \
  grep -q "multiview ICP: .*(auto: noise-limited scans" "$root/corridor-odometry.log"
"$s2m" evaluate "$root/corridor-odometry/project.yaml" >"$root/corridor-odometry-eval.log" 2>&1
reg=$root/corridor-odometry/work/evaluation/registration.yaml
off=$(frames_off "$reg" 0.3 0.03 | tr '\n' ' ')
check "corridor with odometry: every frame within 0.3 deg / 3 cm (off: ${off:-none})" test -z "$off"

# --- corridor, no priors ---
"$sim" lidar --scene corridor --frames 6 --beams 32 --azimuth 720 --noise 0.02 --seed 2 --no-reference \
  -o "$root/corridor" >/dev/null || { echo "FAIL: simulator (corridor)"; exit 1; }
"$s2m" run -q --until global_relaxation "$root/corridor/project.yaml" >"$root/corridor.log" 2>&1
status=$?
if [ $status -eq 0 ]; then
  "$s2m" evaluate "$root/corridor/project.yaml" >"$root/corridor-eval.log" 2>&1
  reg=$root/corridor/work/evaluation/registration.yaml
  off=$(frames_off "$reg" 1 0.1)
  unnamed=""
  for f in $off; do grep -q "$f: undetermined" "$root/corridor.log" || unnamed="$unnamed $f"; done
  check "corridor: every frame off by > 1 deg / 10 cm is named undetermined (unnamed:${unnamed:- none})" \
    test -z "$unnamed"
else
  # The run refused: it must say which scans and why, in one place.
  check "corridor: a refused run says the pair graph falls apart" grep -q "falls apart" "$root/corridor.log"
  check "corridor: a refused run names the ambiguous pairs" grep -q "ambiguous" "$root/corridor.log"
fi

finish "lidar sequences"
