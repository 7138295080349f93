#!/usr/bin/env bash
# The project through Snakemake (`scan2mesh workflow`), against `scan2mesh run`: the same bytes
# in the workspace (manifest times aside), `status` and `export` working on it, and after a
# changed option exactly the jobs that `status` calls not done run again.
# Usage: workflow_test.sh SCAN2MESH SCAN2MESH_SIM SCRATCH_DIR
set -uo pipefail
s2m=$1 sim=$2 root=$3
source "$(dirname "${BASH_SOURCE[0]}")/test_lib.sh"

if ! command -v snakemake >/dev/null 2>&1; then
  echo "SKIP: snakemake is not installed (tools/setup-debian.sh installs Debian's snakemake 7.21)"
  exit 77
fi

"$sim" --shape blob --views 8 --rows 120 --cols 160 --noise 0.002 --seed 3 -o "$root/ref" >/dev/null ||
  { echo "FAIL: simulator"; exit 1; }
proj=$root/ref/project.yaml

# The stages `status` does not call done, one per line, in pipeline order.
not_done() { "$s2m" status "$proj" --workspace "$1" | grep -E '^  [a-z_]+ ' | cut -c3- |
  awk '{ name = $1; $1 = ""; if ($0 !~ /^ *([0-9.]+ s|[0-9]+m[0-9]+s)? *done$/) print name }'; }
# The rules a Snakemake invocation plans (its job stats), without the target rule `all`;
# prepare, shard and per-scan jobs count as their stage.
planned() { sed -n '/^job  *count/,/^total/p' "$1" | awk 'NR > 2 && $1 != "total" && $1 != "all" { print $1 }' |
  sed -E 's/_(shard|prepare|features|survey|at_spacing|at_resolution)(_gather)?$//' | sort -u; }

"$s2m" run -q -j 2 "$proj" --workspace "$root/run" >"$root/run.log" 2>&1
check "scan2mesh run succeeds" test $? -eq 0

"$s2m" workflow "$proj" -o "$root/flow" --workspace "$root/snake" --shards 3 >"$root/workflow.log" 2>&1
check "workflow writes the Snakefile" test -f "$root/flow/Snakefile"
check "workflow writes a Slurm profile" grep -q '^slurm: true' "$root/flow/profiles/slurm/config.yaml"
"$s2m" workflow "$proj" -o "$root/flow" >"$root/again.log" 2>&1
check "workflow refuses to overwrite without --force" test $? -ne 0
check "and says why" grep -q "exists; pass --force" "$root/again.log"

snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --cores 2 -q >"$root/snake1.log" 2>&1
check "snakemake --cores 2 runs the project" test $? -eq 0
check "preprocess ran as three jobs per scan" grep -Eq '^preprocess_at_resolution +8 ' "$root/snake1.log"
check "the pair shards ran as three jobs" grep -Eq '^pairwise_icp_shard +3 ' "$root/snake1.log"
check "the features ran as a job per scan" grep -Eq '^initial_alignment_features +8 ' "$root/snake1.log"
check "the alignment shards ran as three jobs" grep -Eq '^initial_alignment_shard +3 ' "$root/snake1.log"
check "the workspace is byte-identical to scan2mesh run's" cmp -s <(workspace_digest "$root/snake") \
  <(workspace_digest "$root/run")
check "no shard is left in the workspace" test -z "$(find "$root/snake" -path '*shards*')"
check "status calls every stage done" test -z "$(not_done "$root/snake")"
"$s2m" export "$proj" --workspace "$root/snake" --mesh "$root/exported.stl" >"$root/export.log" 2>&1
check "export works on the workflow's workspace" test -s "$root/exported.stl"
snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --cores 2 -n >"$root/snake2.log" 2>&1
check "a second snakemake has nothing to do" grep -q "Nothing to be done" "$root/snake2.log"

# A changed option: Snakemake plans exactly the stages status does not call done, runs them,
# and the workspace is again what scan2mesh run makes of the changed project.
printf 'stages:\n  global_relaxation:\n    robust_loss: huber\n' >>"$proj"
not_done "$root/snake" >"$root/stale.txt"
check "status calls global_relaxation and the later stages not done" \
  test "$(tr '\n' ' ' <"$root/stale.txt")" = "global_relaxation surface export "
snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --cores 1 -n -q >"$root/dry.log" 2>&1
check "snakemake plans the stages status calls not done" cmp -s <(planned "$root/dry.log") <(sort "$root/stale.txt")
snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --cores 1 -q >"$root/snake3.log" 2>&1
check "snakemake --cores 1 reruns" test $? -eq 0
check "and runs only those" cmp -s <(planned "$root/snake3.log") <(sort "$root/stale.txt")
"$s2m" run -q -j 2 "$proj" --workspace "$root/run" >"$root/run2.log" 2>&1
check "the rerun workspace is byte-identical to scan2mesh run's" cmp -s <(workspace_digest "$root/snake") \
  <(workspace_digest "$root/run")

# A changed alignment option reruns its prepare job, shards and join, and every later stage.
printf '  initial_alignment:\n    complete_min_overlap: 0.3\n  pairwise_icp:\n    max_iterations: 25\n' >>"$proj"
snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --cores 2 -q >"$root/snake4.log" 2>&1
check "a changed initial_alignment option reruns its prepare job" grep -Eq '^initial_alignment_prepare +1 ' \
  "$root/snake4.log"
check "and its shards" grep -Eq '^initial_alignment_shard +3 ' "$root/snake4.log"
check "and the pair shards" grep -Eq '^pairwise_icp_shard +3 ' "$root/snake4.log"
"$s2m" run -j 2 "$proj" --workspace "$root/run" >"$root/run3.log" 2>&1
check "and gives scan2mesh run's bytes" cmp -s <(workspace_digest "$root/snake") <(workspace_digest "$root/run")
# That option does not touch the features: scan2mesh run kept every scan's (Snakemake, which
# deletes a job's outputs first, computed them again; the bytes above agree).
check "scan2mesh run reused the features of the run before" \
  grep -q "initial_alignment: 8/8 features reused from the last run" "$root/run3.log"
# A pair stage forced to run again takes every refined pair whose inputs did not change from the
# run before, and writes the same bytes.
"$s2m" run -j 2 "$proj" --workspace "$root/run" --from pairwise_icp >"$root/forced.log" 2>&1
check "a forced pairwise_icp reuses the refined pairs" \
  grep -Eq "pairwise_icp: ([0-9]+)/\1 pairs reused from the last run" "$root/forced.log"
check "and gives the same bytes" cmp -s <(workspace_digest "$root/snake") <(workspace_digest "$root/run")
sed -i 's/^    complete_min_overlap: 0.3$/&\n    feature_radius: auto*9/' "$proj"
"$s2m" run -j 2 "$proj" --workspace "$root/run" --until initial_alignment >"$root/run4.log" 2>&1
check "a changed feature option computes the features again" \
  grep -Eq "initial_alignment: 0/0 features reused|^  initial_alignment +done" "$root/run4.log"
check "and says none was reused" test -z "$(grep -E 'features reused.*[1-9]/' "$root/run4.log")"

# With a fixed resolution, a scan added to the project runs that scan's preprocess jobs alone, the
# pair jobs take the pairs of the other scans from the run before, and the bytes are run's.
mkdir -p "$root/inc/now"
cp "$root"/ref/scans/view_0[0-6].ply "$root/inc/now/"
printf 'name: inc\nworkspace: work\nscans:\n  directory: now\n  glob: "*.ply"\nstages:\n  preprocess:\n    resolution: 0.02\n' \
  >"$root/inc/project.yaml"
inc=$root/inc/project.yaml
"$s2m" workflow "$inc" -o "$root/incflow" --workspace "$root/incsnake" --shards 2 >/dev/null 2>&1
snakemake -s "$root/incflow/Snakefile" --directory "$root/incflow" --cores 2 -q >"$root/inc1.log" 2>&1
check "snakemake runs the 7-scan project" test $? -eq 0
"$s2m" run -q -j 2 "$inc" --workspace "$root/incrun" >/dev/null 2>&1
cp "$root/ref/scans/view_07.ply" "$root/inc/now/"
snakemake -s "$root/incflow/Snakefile" --directory "$root/incflow" --cores 2 -q >"$root/inc2.log" 2>&1
check "snakemake runs it again with an eighth scan" test $? -eq 0
for step in survey at_spacing at_resolution; do
  check "the added scan's $step job alone runs" grep -Eq "^preprocess_$step +1 " "$root/inc2.log"
done
check "and the added scan's features job alone" grep -Eq "^initial_alignment_features +1 " "$root/inc2.log"
check "the alignment shards take pairs from the run before" \
  grep -Eq "initial_alignment: [1-9][0-9]*/[0-9]+ pairs reused from the last run" \
  "$root"/incflow/logs/initial_alignment/*-of-2.log
check "and so do the pair shards" grep -Eq "pairwise_icp: [1-9][0-9]*/[0-9]+ pairs reused from the last run" \
  "$root"/incflow/logs/pairwise_icp/*-of-2.log
"$s2m" run -j 2 "$inc" --workspace "$root/incrun" >"$root/incrun.log" 2>&1
check "scan2mesh run keeps the other scans' preprocessing" \
  grep -q "preprocess: 7/7 scans reused from the last run" "$root/incrun.log"
check "and their pairs" grep -Eq "initial_alignment: [1-9][0-9]*/[0-9]+ pairs reused from the last run" \
  "$root/incrun.log"
check "and writes the workflow's bytes" cmp -s <(workspace_digest "$root/incsnake") \
  <(workspace_digest "$root/incrun")

# A join refuses shards made from other inputs.
"$s2m" job shard pairwise_icp "$proj" --workspace "$root/run" --shard 0/1 -q >/dev/null 2>&1
check "a shard job writes its shard" test -f "$root/run/pairwise_icp/shards/0-of-1.yaml"
printf '    max_correspondence_distance: auto*4\n' >>"$proj"
"$s2m" run -q -j 2 "$proj" --workspace "$root/run" --until initial_alignment >/dev/null 2>&1
"$s2m" job join pairwise_icp "$proj" --workspace "$root/run" --shards 1 -q >"$root/join.log" 2>&1
check "a join of a stale shard fails" test $? -ne 0
check "and says the shard was made from another config" grep -q "made from another config" "$root/join.log"
"$s2m" job shard pairwise_icp "$proj" --workspace "$root/run" --shard 3/2 >"$root/badshard.log" 2>&1
check "a shard out of range is refused" test $? -eq 2
check "and the message says what is expected" grep -q "expected 0 <= K < N" "$root/badshard.log"
"$s2m" job shard surface "$proj" --workspace "$root/run" --shard 0/2 >"$root/nosplit.log" 2>&1
check "a stage that does not split is refused" grep -q "does not split into shards" "$root/nosplit.log"

# A job whose earlier stage is not done refuses to start, naming it; a plan of an invalid project
# stops Snakemake with scan2mesh's message.
"$s2m" job shard pairwise_icp "$proj" --workspace "$root/empty" --shard 0/2 >"$root/early.log" 2>&1
check "a shard before its inputs are done fails" test $? -ne 0
check "and names the stage it waits for" grep -q "input stage preprocess is not run" "$root/early.log"
printf '    no_such_option: 1\n' >>"$proj"
snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --cores 2 -n >"$root/invalid.log" 2>&1
check "snakemake stops on an invalid project" test $? -ne 0
check "with scan2mesh's message" grep -q "unknown option 'no_such_option'" "$root/invalid.log"

finish workflow_test
