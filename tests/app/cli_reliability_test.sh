#!/usr/bin/env bash
# The command's promises under misuse and faults, on small simulated scans: one writer per
# workspace, exit codes and one-line messages, everything `validate` can check, stopping signals,
# a damaged manifest, exports of results that are not current, and a moved project.
# Usage: cli_reliability_test.sh SCAN2MESH SCAN2MESH_SIM SCRATCH_DIR
set -uo pipefail
s2m=$1 sim=$2 root=$3
source "$(dirname "${BASH_SOURCE[0]}")/test_lib.sh"
# expect CODE WHAT -- COMMAND...: the command exits with CODE; its stderr is in $root/last.err.
expect() {
  local code=$1 what=$2; shift 3
  "$@" >"$root/last.out" 2>"$root/last.err"
  local got=$?
  if [ "$got" -eq "$code" ]; then echo "ok: $what (exit $code)"; else fail "$what: exit $got, expected $code: $(head -c 300 "$root/last.err")"; fi
}
one_line() { test "$(wc -l <"$root/last.err")" -eq 1; }
err_has() { grep -q -- "$1" "$root/last.err"; }

"$sim" --shape blob --views 6 --rows 120 --cols 160 --noise 0.002 --seed 3 -o "$root/ref" >/dev/null ||
  { echo "FAIL: simulator"; exit 1; }
proj=$root/ref/project.yaml
first_scan=$(ls "$root/ref/scans" | head -1)

# --- Project errors: exit 2, every problem as FILE:LINE:COL, nothing run. ---
mk() { mkdir -p "$root/p" && printf "$2" >"$root/p/$1.yaml" && echo "$root/p/$1.yaml"; }
scans="scans:\n  directory: $root/ref/scans\n"
f=$(mk bracket "name: x\n${scans}stages: {preprocess: [1, 2\n")
expect 2 "unclosed bracket" -- "$s2m" validate "$f"
check "unclosed bracket located as FILE:LINE:COL" err_has "^$f:[0-9]*:[0-9]*: invalid YAML"
f=$(mk tab "name: x\nscans:\n\t- a.ply\n")
expect 2 "tab indentation" -- "$s2m" validate "$f"
check "tab located at 3:2 and explained" err_has "^$f:3:2: invalid YAML.*tab in the indentation"
printf 'name: x\x00\n' >"$root/p/nul.yaml"
expect 2 "NUL byte" -- "$s2m" validate "$root/p/nul.yaml"
check "NUL byte located at 1:8" err_has "^$root/p/nul.yaml:1:8: invalid YAML: a NUL byte"
python3 -c "import sys; open(sys.argv[1], 'w').write('name: x\nscans: ' + '[' * 100000)" "$root/p/deep.yaml"
expect 2 "100000 nested brackets" -- "$s2m" validate "$root/p/deep.yaml"
check "deep nesting located" err_has "^$root/p/deep.yaml:[0-9]*:[0-9]*: invalid YAML"
f=$(mk quote "name: \"x\n${scans}")
expect 2 "unterminated quote" -- "$s2m" validate "$f"
check "unterminated quote reported where it opens (1:7)" err_has "^$f:1:7: .*no closing quote"
f=$(mk env "name: x\nworkspace: \${UNCLOSED\n${scans}")
expect 2 "\${ without }" -- "$s2m" validate "$f"
check "\${ without } located at 2:12" err_has "^$f:2:12: workspace: .*without its closing"
f=$(mk names "name: x\n${scans}stages:\n  initial_alignment:\n    pairs: [[${first_scan%.ply}, nosuch]]\n    exclude_pairs: [[view_0, view_01]]\n  global_relaxation:\n    fixed_scan: view_9\n")
expect 2 "unknown scan names in pairs, exclude_pairs, fixed_scan" -- "$s2m" validate "$f"
check "pairs: unknown name at 6:23" err_has "^$f:6:23: stages.initial_alignment.pairs: no scan is named 'nosuch'"
check "exclude_pairs: unknown name with a suggestion" err_has "^$f:7:22: .*exclude_pairs: no scan is named 'view_0' (did you mean"
check "fixed_scan: unknown name" err_has "^$f:9:17: .*fixed_scan: no scan is named 'view_9'"
f=$(mk cross "name: x\n${scans}stages:\n  initial_alignment:\n    keypoint_voxel: 2\n    feature_radius: 1\n")
expect 2 "a cross-field rule (feature_radius <= keypoint_voxel)" -- "$s2m" validate "$f"
check "cross-field rule located at the option (7:21)" err_has "^$f:7:21: stages.initial_alignment.feature_radius: must exceed"
expect 2 "run checks the same before any stage" -- "$s2m" run "$f"
check "run of a project failing a stage check leaves no workspace" test ! -e "$root/p/work"

# --- Argument errors: exit 2, one line naming the flag. ---
expect 2 "run --only nosuch" -- "$s2m" run "$proj" --only nosuch
check "--only nosuch: one line naming the stages" one_line
check "--only nosuch: the message" err_has "^scan2mesh: --only: unknown stage 'nosuch' (stages: preprocess, "
expect 2 "run --from bogus" -- "$s2m" run "$proj" --from bogus
expect 2 "run --only with --from" -- "$s2m" run "$proj" --only surface --from preprocess
expect 2 "run --from after --until" -- "$s2m" run "$proj" --from surface --until preprocess
expect 2 "run -j -1" -- "$s2m" run "$proj" -j -1
check "-j -1: one short line" test "$(wc -c <"$root/last.err")" -lt 200
expect 2 "export --mesh x.dwg" -- "$s2m" export "$proj" --mesh "$root/x.dwg"
check "export --mesh x.dwg: one line" one_line
expect 2 "unknown subcommand" -- "$s2m" frobnicate
check "nothing was run by any of them" test ! -e "$root/ref/work"

# --- A scan too small to use is named, and does not change the others. ---
mkdir -p "$root/tiny/scans" && cp "$root/ref/scans/"*.ply "$root/tiny/scans/"
printf 'ply\nformat ascii 1.0\nelement vertex 10\nproperty float x\nproperty float y\nproperty float z\nend_header\n' >"$root/tiny/scans/zz_tiny.ply"
for i in 0 1 2 3 4 5 6 7 8 9; do echo "0.$i 0.$i 1.$i" >>"$root/tiny/scans/zz_tiny.ply"; done
printf 'name: tiny\nscans:\n  directory: scans\n' >"$root/tiny/project.yaml"
expect 1 "a 10-point scan beside normal ones" -- "$s2m" run -q --until preprocess "$root/tiny/project.yaml"
check "the tiny scan is named with its count and the minimum" err_has "zz_tiny.*only 10 valid points in range, fewer than min_points 100"

# --- One writer per workspace. ---
"$s2m" run -q --until pairwise_icp -j 1 "$proj" >"$root/writer.log" 2>&1 &
writer=$!
held=0
for _ in $(seq 1 200); do
  if "$s2m" status "$proj" 2>/dev/null | grep -q "being written by process $writer"; then held=1; break; fi
  sleep 0.05
done
check "status names the writing process while a run holds the workspace" test "$held" -eq 1
expect 1 "a second run on the same workspace is refused" -- "$s2m" run -q "$proj"
check "the refusal is one line naming the holder's PID and command" \
  grep -q "^scan2mesh: error: .*in use by process $writer (scan2mesh run -q --until pairwise_icp" "$root/last.err"
expect 1 "export while a run writes is refused" -- "$s2m" export "$proj" --pairs "$root/pairs.yaml"
expect 1 "evaluate while a run writes is refused" -- "$s2m" evaluate "$proj"
wait "$writer"
check "the first run is unharmed by the refused ones" test $? -eq 0
check "the first run reported no removed temporaries" bash -c "! grep -q 'temporary' '$root/writer.log'"
expect 0 "a run after the first ended is accepted" -- "$s2m" run -q --until pairwise_icp "$proj"
check "... and finds nothing to do" grep -q "nothing to do" "$root/last.out"

# Temporaries: a live writer's is kept, a dead one's removed.
sleep 300 & live=$!
bash -c 'exit 0' & dead=$!; wait "$dead"
touch "$root/ref/work/preprocess/x.ply.s2m-tmp.$live" "$root/ref/work/preprocess/y.ply.s2m-tmp.$dead"
expect 0 "run with foreign temporaries" -- "$s2m" run "$proj" --until preprocess
check "a live process's temporary is kept" test -e "$root/ref/work/preprocess/x.ply.s2m-tmp.$live"
check "a dead process's temporary is removed" test ! -e "$root/ref/work/preprocess/y.ply.s2m-tmp.$dead"
check "the removal is reported" grep -q "removed 1 temporary" "$root/last.out"
kill "$live" 2>/dev/null; wait "$live" 2>/dev/null
rm -f "$root/ref/work/preprocess/x.ply.s2m-tmp.$live"

# --- Stopping signals: as Ctrl-C, exit 128 + signal, the stage recorded as interrupted. ---
for sig in TERM HUP; do
  d=$root/sig-$sig && fresh_copy "$d"
  "$s2m" run -q -j 1 "$d/project.yaml" >"$d/out.log" 2>&1 &
  pid=$!
  for _ in $(seq 1 200); do grep -q "status: running" "$d/work/manifest.yaml" 2>/dev/null && break; sleep 0.02; done
  kill -s "$sig" "$pid"
  wait "$pid"
  code=$?
  want=$((128 + $(kill -l "$sig")))
  check "SIG$sig: exit $want" test "$code" -eq "$want"
  check "SIG$sig: the stage is recorded as interrupted" grep -q "interrupted by the user" "$d/work/manifest.yaml"
done

# --- A damaged manifest is said to be damaged, and everything reruns. ---
d=$root/damaged && mkdir -p "$d" && cp -r "$root/ref/." "$d/"
head -c $(($(stat -c %s "$d/work/manifest.yaml") * 2 / 3)) "$d/work/manifest.yaml" >"$d/cut" && mv "$d/cut" "$d/work/manifest.yaml"
"$s2m" status "$d/project.yaml" >"$d/status.log" 2>&1
check "status warns of a cut manifest" grep -q "manifest is damaged" "$d/status.log"
"$s2m" run -q --until preprocess "$d/project.yaml" >"$d/run.log" 2>&1
check "run warns of a cut manifest" grep -q "manifest.yaml is damaged" "$d/run.log"
check "run reruns after a cut manifest" grep -q "preprocess .*done" "$d/run.log"

# --- The same content under two names is pointed out. ---
d=$root/twice && mkdir -p "$d/scans" && cp "$root/ref/scans/"*.ply "$d/scans/"
cp "$d/scans/$first_scan" "$d/scans/zz_copy.ply"
printf 'name: twice\nscans:\n  directory: scans\n' >"$d/project.yaml"
"$s2m" run --until preprocess "$d/project.yaml" >"$d/run.log" 2>&1
check "a scan listed twice under two names is pointed out" grep -q "warning: scans ${first_scan%.ply} and zz_copy hold the same points" "$d/run.log"

# --- Status agrees with run; a moved project is up to date. ---
cp -r "$root/ref" "$root/moved"
"$s2m" status "$root/moved/project.yaml" >"$root/moved.log" 2>&1
check "a moved project is up to date" bash -c "! grep -Eq 'stale|not run' <(sed -n '/preprocess/,/pairwise_icp/p' '$root/moved.log')"
printf 'stages:\n  pairwise_icp:\n    max_iterations: 31\n' >>"$root/moved/project.yaml"
"$s2m" status "$root/moved/project.yaml" >"$root/moved2.log" 2>&1
check "after an ICP edit, status calls pairwise_icp stale" grep -Eq "pairwise_icp .*stale \(config changed\)" "$root/moved2.log"
check "... and the later stages waiting, not stale" grep -Eq "global_relaxation .*(waiting|not run)" "$root/moved2.log"

# --- Write failures (a file-size limit: writes past it fail with EFBIG), then a clean resume. ---
ref_sha=$(cd "$root/moved/work" && sha256sum preprocess/*.ply preprocess/summary.yaml initial_alignment/pairs.yaml)
for kb in 1 50 100; do
  d=$root/fsize-$kb && fresh_copy "$d"
  (trap '' XFSZ; ulimit -f "$kb"; exec "$s2m" run -q --until initial_alignment "$d/project.yaml") >"$d/out.log" 2>"$d/err.log"
  code=$?
  check "a ${kb} KB file-size limit: exit 1" test "$code" -eq 1
  check "a ${kb} KB file-size limit: one line naming the OS reason" grep -q "File too large" "$d/err.log"
  check "a ${kb} KB file-size limit: no temporaries left" test -z "$(find "$d/work" -name '*.s2m-tmp*' 2>/dev/null)"
  "$s2m" run -q --until initial_alignment "$d/project.yaml" >/dev/null 2>&1
  check "after the ${kb} KB limit, a resumed run succeeds" test $? -eq 0
  check "after the ${kb} KB limit, outputs are byte-identical" \
    test "$(cd "$d/work" && sha256sum preprocess/*.ply preprocess/summary.yaml initial_alignment/pairs.yaml)" = "$ref_sha"
done

# --- Export refuses results that are not current, unless --allow-stale. ---
expect 1 "export --poses before global_relaxation ran" -- "$s2m" export "$proj" --poses "$root/p.conf"
"$s2m" run -q --until pairwise_icp "$root/moved/project.yaml" >/dev/null 2>&1
printf 'stages:\n  initial_alignment:\n    min_overlap: 0.2\n' >>"$root/ref/project.yaml"
expect 1 "export --pairs of a stale stage is refused" -- "$s2m" export "$proj" --pairs "$root/pairs.yaml"
check "the refusal says why and how" err_has "pairwise_icp is waiting.*--allow-stale"
check "nothing was exported" test ! -e "$root/pairs.yaml"
expect 0 "export --pairs --allow-stale" -- "$s2m" export "$proj" --pairs "$root/pairs.yaml" --allow-stale
check "--allow-stale says what it exports" err_has "warning: pairwise_icp is waiting"
check "--allow-stale exported the file" test -s "$root/pairs.yaml"

# --- SIGKILL at seeded random moments of a whole run (every stage, export included), resumed:
# every declared output up to the poses byte-identical to an uninterrupted run. The surface is
# left out of the byte comparison: one run in about 25 wrote a mesh differing in the last digits
# from the same inputs, cause not yet found (docs/reliability.md). ---
full=$root/full
"$sim" --shape blob --views 8 --top --bottom --rows 60 --cols 80 --noise 0.002 --seed 4 -o "$full" >/dev/null ||
  fail "simulator (full pipeline)"
printf 'initial_poses: ground_truth.conf\nstages:\n  initial_alignment:\n    method: given\n  export:\n    formats: [ply, stl]\n' >>"$full/project.yaml"
all_outputs() {
  (cd "$1/work" && find . \( -path ./evaluation -o -path ./surface -o -path ./export \) -prune -o -type f \
    ! -name manifest.yaml ! -name .lock -print | sort | xargs sha256sum)
}
start=$(date +%s%N)
"$s2m" run -q "$full/project.yaml" >/dev/null 2>&1
check "uninterrupted whole run succeeds" test $? -eq 0
span_ms=$((($(date +%s%N) - start) / 1000000))
all_outputs "$full" >"$root/full.sha"
RANDOM=7
for k in 1 2 3 4 5 6 7 8; do
  delay_ms=$((RANDOM % (span_ms + 1)))
  d=$root/killfull-$k && mkdir -p "$d" && (cd "$full" && tar --exclude=./work -cf - .) | (cd "$d" && tar -xf -)
  "$s2m" run -q "$d/project.yaml" >/dev/null 2>&1 &
  pid=$!
  sleep "$(printf '0.%03d' $((delay_ms % 1000)))"; sleep $((delay_ms / 1000))
  kill -9 "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  "$s2m" run -q "$d/project.yaml" >/dev/null 2>&1
  check "SIGKILL at ${delay_ms} ms of ${span_ms}: the resumed run succeeds" test $? -eq 0
  check "SIGKILL at ${delay_ms} ms: every output up to the poses byte-identical" cmp -s <(all_outputs "$d") "$root/full.sha"
  check "SIGKILL at ${delay_ms} ms: the mesh is exported" test -s "$d/work/export/mesh.stl"
done

# --- small_scans: skip leaves the tiny scan out, with a warning, and the others as without it. ---
d=$root/skip && mkdir -p "$d" && (cd "$full" && tar --exclude=./work -cf - .) | (cd "$d" && tar -xf -)
cp "$root/tiny/scans/zz_tiny.ply" "$d/scans/"
printf '  preprocess:\n    small_scans: skip\n' >>"$d/project.yaml"
"$s2m" run -q "$d/project.yaml" >"$d/run.log" 2>&1
check "small_scans: skip: the whole run succeeds beside a 10-point scan" test $? -eq 0
check "small_scans: skip: the skipped scan is named" grep -q "warning: skipped scan zz_tiny (only 10 valid points" "$d/run.log"
check "small_scans: skip: the resolution is the one without the scan" \
  test "$(head -1 "$d/work/preprocess/summary.yaml")" = "$(head -1 "$full/work/preprocess/summary.yaml")"
check "small_scans: skip: the skipped scan gets no pose" bash -c "! grep -q zz_tiny '$d/work/global_relaxation/poses.conf'"
check "small_scans: skip: the other poses are those without the scan" \
  cmp -s "$d/work/global_relaxation/poses.conf" "$full/work/global_relaxation/poses.conf"

finish "cli reliability"
