#!/usr/bin/env bash
# End-to-end checks of the scan2mesh command on simulated scans: validate messages, resume and
# staleness, SIGKILL safety (byte-identical outputs after a killed run) and bad scan files.
# Usage: cli_e2e_test.sh SCAN2MESH SCAN2MESH_SIM SCRATCH_DIR
set -uo pipefail
s2m=$1 sim=$2 root=$3
source "$(dirname "${BASH_SOURCE[0]}")/test_lib.sh"

# Registration stages included: their outputs must be byte-identical too. (global_relaxation is
# left out: whether these few small views connect is the registration tests' business.)
digest_outputs() { (cd "$1/work" && sha256sum preprocess/*.ply preprocess/summary.yaml initial_alignment/pairs.yaml pairwise_icp/pairs.yaml); }

"$sim" --shape blob --views 6 --rows 120 --cols 160 --noise 0.002 --seed 3 -o "$root/ref" >/dev/null ||
  { echo "FAIL: simulator"; exit 1; }
proj=$root/ref/project.yaml

check "validate accepts the simulated project" "$s2m" validate "$proj"
"$s2m" run -q --until pairwise_icp "$proj" >"$root/run1.log" 2>&1
check "first run succeeds" test $? -eq 0
check "first run ran preprocess" grep -q "preprocess .*done" "$root/run1.log"
"$s2m" run -q --until pairwise_icp "$proj" >"$root/run2.log" 2>&1
check "second run runs nothing and says so" grep -q "nothing to do" "$root/run2.log"
"$s2m" status "$proj" >"$root/status.log" 2>&1
check "status shows preprocess done" grep -Eq "preprocess .* done" "$root/status.log"
digest_outputs "$root/ref" >"$root/ref.sha"

# Deleting one output re-creates just that stage, byte-identical.
rm "$root/ref/work/preprocess/view_02.ply"
"$s2m" status "$proj" >"$root/status2.log" 2>&1
check "status names the missing output" grep -q "output missing: preprocess/view_02.ply" "$root/status2.log"
"$s2m" run -q --until pairwise_icp "$proj" >"$root/run3.log" 2>&1
check "deleted output is re-created" test -f "$root/ref/work/preprocess/view_02.ply"
check "re-created outputs are byte-identical" cmp -s <(digest_outputs "$root/ref") "$root/ref.sha"

# Changing a preprocess option re-runs preprocess.
cp -r "$root/ref" "$root/changed"
printf 'stages:\n  preprocess:\n    outlier_std_ratio: 2.5\n' >>"$root/changed/project.yaml"
"$s2m" run -q --until pairwise_icp "$root/changed/project.yaml" >"$root/run4.log" 2>&1
check "changed option re-runs preprocess" grep -q "preprocess .*running: config changed" "$root/run4.log"

# SIGKILL at several moments, then run again: same bytes as the uninterrupted run.
for delay in 0.05 0.2 0.5 1.0 2.0; do
  d=$root/kill-$delay
  fresh_copy "$d"
  "$s2m" run -q --until pairwise_icp -j 2 "$d/project.yaml" >/dev/null 2>&1 &
  pid=$!
  sleep "$delay"
  kill -9 "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  "$s2m" run -q --until pairwise_icp "$d/project.yaml" >"$d/resume.log" 2>&1
  check "run after SIGKILL at ${delay}s succeeds" test $? -eq 0
  check "outputs after SIGKILL at ${delay}s are byte-identical" cmp -s <(digest_outputs "$d") "$root/ref.sha"
  check "no temporaries after SIGKILL at ${delay}s" test -z "$(find "$d/work" -name '*.s2m-tmp*')"
done

# Same outputs for 1 and 2 threads.
d=$root/one-thread
fresh_copy "$d"
"$s2m" run -q --until pairwise_icp -j 1 "$d/project.yaml" >/dev/null 2>&1
check "1-thread outputs equal 2-thread outputs" cmp -s <(digest_outputs "$d") "$root/ref.sha"

# validate: a misspelled option and a negative voxel size, both as FILE:LINE:COL, exit 2.
bad=$root/bad && mkdir -p "$bad" && cp -r "$root/ref/scans" "$bad/"
cat >"$bad/project.yaml" <<'YAML'
name: bad
workspace: work
scans:
  directory: scans
stages:
  preprocess:
    voxel_sise: 0.01
    voxel_size: -0.5
YAML
"$s2m" validate "$bad/project.yaml" >"$bad/out.log" 2>&1
code=$?
check "validate exits 2 on a bad project" test "$code" -eq 2
check "misspelled option reported at 7:5 with a suggestion" \
  grep -q "^$bad/project.yaml:7:5: .*voxel_sise.*did you mean 'voxel_size'" "$bad/out.log"
check "negative voxel size reported at 8:17" grep -q "^$bad/project.yaml:8:17: .*voxel_size" "$bad/out.log"
"$s2m" run "$bad/project.yaml" >/dev/null 2>&1
check "run refuses an invalid project with exit 2" test $? -eq 2
check "run of an invalid project leaves no workspace" test ! -e "$bad/work"

missing=$root/missing && mkdir -p "$missing"
printf 'name: m\nscans:\n  - scans/nowhere.ply\n' >"$missing/project.yaml"
"$s2m" validate "$missing/project.yaml" >"$missing/out.log" 2>&1
check "validate exits 2 on a missing scan" test $? -eq 2
check "missing scan file is named" grep -q "nowhere.ply" "$missing/out.log"

# Bad scan files: one-line error naming the file, exit 1, no stage output left behind.
make_case() {  # NAME, then writes scans/broken.ply via the given command
  local name=$1
  local c=$root/case-$name
  mkdir -p "$c/scans"
  cp "$root/ref/scans/view_00.ply" "$c/scans/"
  printf 'name: %s\nworkspace: work\nscans:\n  directory: scans\n' "$name" >"$c/project.yaml"
  echo "$c"
}
ply=$root/ref/scans/view_01.ply
c=$(make_case truncated); head -c $(($(stat -c %s "$ply") / 2)) "$ply" >"$c/scans/broken.ply"
c=$(make_case wrong-count); sed '0,/^element vertex [0-9]*/s//element vertex 99999999/' "$ply" >"$c/scans/broken.ply"
c=$(make_case text); echo "this is not a scan" >"$c/scans/broken.ply"
c=$(make_case empty); printf 'ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n' >"$c/scans/broken.ply"
for name in truncated wrong-count text empty; do
  c=$root/case-$name
  "$s2m" run -q "$c/project.yaml" >"$c/out.log" 2>"$c/err.log"
  code=$?
  check "$name scan: exit 1" test "$code" -eq 1
  check "$name scan: one error line" test "$(wc -l <"$c/err.log")" -eq 1
  check "$name scan: the error names the file" grep -q "broken.ply" "$c/err.log"
  check "$name scan: no stage output left" test -z "$(find "$c/work" -name '*.ply' 2>/dev/null)"
done

# The whole pipeline to a mesh and its export. Poses given (registration is the registration
# tests' business), so the run is quick and always connected.
full=$root/full
"$sim" --shape blob --views 8 --top --bottom --rows 60 --cols 80 --noise 0.002 --seed 4 -o "$full" >/dev/null ||
  fail "simulator (full pipeline)"
printf 'initial_poses: ground_truth.conf\nstages:\n  initial_alignment:\n    method: given\n  export:\n    formats: [ply, obj, off, stl]\n' >>"$full/project.yaml"
"$s2m" run -q "$full/project.yaml" >"$full/run.log" 2>&1
check "full run succeeds" test $? -eq 0
for ext in ply obj off stl; do
  check "export stage wrote mesh.$ext" test -s "$full/work/export/mesh.$ext"
done
check "surface wrote the merged cloud" test -s "$full/work/surface/merged.ply"
"$s2m" run -q "$full/project.yaml" >"$full/run2.log" 2>&1
check "second full run runs nothing" grep -q "nothing to do" "$full/run2.log"
for ext in ply obj off stl; do
  "$s2m" export "$full/project.yaml" --mesh "$full/out.$ext" >/dev/null 2>&1
  check "export --mesh out.$ext" test -s "$full/out.$ext"
done
"$s2m" export "$full/project.yaml" --cloud "$full/cloud.ply" --color-by-scan >/dev/null 2>&1
check "export --cloud --color-by-scan writes colours" grep -aq "property uchar red" "$full/cloud.ply"
"$s2m" export "$full/project.yaml" --mesh "$full/mm.obj" --units mm >"$full/mm.log" 2>&1
check "export --units mm says what it wrote" grep -q "in mm (x 1000 from m)" "$full/mm.log"
# Every vertex of the millimetre OBJ is 1000 x the same vertex of out.obj (the project is in m).
check "export --units mm: every vertex x 1000" awk '
  NR == FNR { if ($1 == "v") { ++n; a[n] = $2; b[n] = $3; c[n] = $4 } next }
  $1 == "v" { ++m; d = ($2 - 1000 * a[m])^2 + ($3 - 1000 * b[m])^2 + ($4 - 1000 * c[m])^2
              if (d > 1e-8 * (1 + $2^2 + $3^2 + $4^2)) bad = 1 }
  END { exit (bad || m != n || n == 0) }' "$full/out.obj" "$full/mm.obj"
# --decimate: fewer faces, said in the summary; the lighter mesh spans the same box (its vertices
# moved by at most the bound, here well under 1 % of the object's size).
"$s2m" export "$full/project.yaml" --mesh "$full/light.obj" --decimate auto*0.5 >"$full/dec.log" 2>&1
check "export --decimate says what it decimated" grep -q "decimated from [0-9]* faces within" "$full/dec.log"
check "export --decimate: fewer faces than the full mesh" \
  test "$(grep -c '^f ' "$full/light.obj")" -lt "$(grep -c '^f ' "$full/out.obj")"
check "export --decimate: the same bounding box within 1 %" awk '
  function grow(k, v) { if (!(k in lo) || v < lo[k]) lo[k] = v; if (!(k in hi) || v > hi[k]) hi[k] = v }
  $1 == "v" { f = (FILENAME == ARGV[1]) ? "a" : "b"; grow(f 1, $2); grow(f 2, $3); grow(f 3, $4) }
  END { for (i = 1; i <= 3; ++i) {
          size = hi["a" i] - lo["a" i]
          if (size <= 0 || (lo["a" i] - lo["b" i])^2 > (0.01 * size)^2 || (hi["a" i] - hi["b" i])^2 > (0.01 * size)^2) exit 1 } }' \
  "$full/out.obj" "$full/light.obj"
"$s2m" export "$full/project.yaml" --cloud "$full/c.ply" --decimate auto >/dev/null 2>"$full/dec2.log"
check "export --decimate without --mesh: exit 2" test $? -eq 2
"$s2m" export "$full/project.yaml" --mesh "$full/x.obj" --units furlong >/dev/null 2>"$full/units.log"
check "export --units with an unknown unit: exit 2" test $? -eq 2
check "export --units with an unknown unit: the known ones are named" grep -q "known: um, mm" "$full/units.log"
"$s2m" export "$full/project.yaml" --poses "$full/p.conf" --scale 2 >/dev/null 2>"$full/scale.log"
check "export --scale without --mesh or --cloud: exit 2" test $? -eq 2
"$s2m" export "$full/project.yaml" --mesh "$full/out.foo" >/dev/null 2>"$full/bad.log"
check "export --mesh with an unknown extension: exit 2 (an argument error)" test $? -eq 2
check "export --mesh with an unknown extension: one error line naming the file" \
  test "$(grep -c out.foo "$full/bad.log")" -eq 1
"$s2m" evaluate "$full/project.yaml" >"$full/eval.log" 2>&1
check "evaluate succeeds with a mesh" test $? -eq 0
check "evaluate measures the mesh" grep -q "completeness" "$full/eval.log"
check "evaluate compares the overlap spread under both pose sets" grep -q "overlap spread .* under the ground truth" "$full/eval.log"
check "registration.yaml holds the overlap spread" grep -q "^overlap_spread: {pairs: [1-9]" "$full/work/evaluation/registration.yaml"
check "evaluate writes mesh.yaml" test -s "$full/work/evaluation/mesh.yaml"

finish "cli e2e"
