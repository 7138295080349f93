#!/usr/bin/env bash
# A one-node Slurm on this machine (munged, slurmctld and slurmd on localhost, a slurm.conf for
# its cores and memory), then a simulated project through `snakemake --slurm` (Snakemake 7.21's
# own executor) and through `scan2mesh run`, compared byte for byte. Not part of ctest: it starts
# daemons as root. Build target: `cmake --build build --target slurm_test` (docs/scale-out.md).
# Usage: tools/slurm-local.sh [BUILD_DIR] [SCRATCH_DIR]     exit 77 when it cannot run here
set -uo pipefail
build=$(realpath "${1:-build}")
root=$(realpath -m "${2:-${TMPDIR:-/tmp}/s2m-slurm}")
s2m=$build/pipeline/app/scan2mesh
sim=$build/tools/simulator/scan2mesh-sim
here=$(dirname "$(realpath "${BASH_SOURCE[0]}")")

skip() { echo "SKIP: $*"; exit 77; }
[ "$(id -u)" -eq 0 ] || skip "needs root to start munged, slurmctld and slurmd"
for cmd in munged slurmctld slurmd sbatch scontrol sinfo snakemake; do
  command -v "$cmd" >/dev/null 2>&1 || skip "$cmd is missing (apt-get install slurm-wlm munge snakemake)"
done
[ -x "$s2m" ] && [ -x "$sim" ] || skip "no scan2mesh build in $build"

source "$here/../tests/app/test_lib.sh"
export USER=${USER:-$(id -un)}  # Snakemake's Slurm executor reads it
conf=$root/slurm/slurm.conf
export SLURM_CONF=$conf
mkdir -p "$root/slurm/state" "$root/slurm/spool" "$root/munge"

# munged: its own socket and key, so a munged of the machine (if any) is left alone.
key=$root/munge/munge.key
dd if=/dev/urandom of="$key" bs=1024 count=1 2>/dev/null && chmod 600 "$key"
socket=$root/munge/munge.socket
munged --force --key-file="$key" --socket="$socket" --pid-file="$root/munge/munged.pid" \
  --log-file="$root/munge/munged.log" --seed-file="$root/munge/munged.seed" ||
  skip "munged does not start here (see $root/munge/munged.log)"

host=$(hostname -s)
cpus=$(nproc)
memory=$(($(awk '/MemTotal/ { print int($2 / 1024) }' /proc/meminfo) - 1024))
# MinJobAge: Snakemake asks sacct for job states and, when accounting is off as here, falls back
# to `scontrol show job`, which forgets a finished job after MinJobAge seconds.
cat >"$conf" <<EOF
ClusterName=s2mlocal
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$root/slurm/state
SlurmdSpoolDir=$root/slurm/spool
SlurmctldPidFile=$root/slurm/slurmctld.pid
SlurmdPidFile=$root/slurm/slurmd.pid
SlurmctldLogFile=$root/slurm/slurmctld.log
SlurmdLogFile=$root/slurm/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

stop() {
  for pid_file in "$root/slurm/slurmd.pid" "$root/slurm/slurmctld.pid" "$root/munge/munged.pid"; do
    [ -f "$pid_file" ] && kill "$(cat "$pid_file")" 2>/dev/null
  done
}
trap stop EXIT
slurmctld -i || skip "slurmctld does not start here (see $root/slurm/slurmctld.log)"
slurmd || skip "slurmd does not start here (see $root/slurm/slurmd.log)"
for _ in $(seq 60); do
  sinfo -h -o '%t' 2>/dev/null | grep -Eq '^(idle|mix|alloc)' && break
  sleep 1
done
sinfo -h -o '%t' | grep -Eq '^(idle|mix|alloc)' || skip "the node did not come up (sinfo: $(sinfo -h 2>&1))"
echo "slurm: node $host up, $cpus CPUs, $memory MB"

"$sim" --shape blob --views 8 --rows 120 --cols 160 --noise 0.002 --seed 3 -o "$root/ref" >/dev/null ||
  { echo "FAIL: simulator"; exit 1; }
proj=$root/ref/project.yaml

"$s2m" run -q -j 2 "$proj" --workspace "$root/run" >"$root/run.log" 2>&1
check "scan2mesh run succeeds" test $? -eq 0
"$s2m" workflow "$proj" -o "$root/flow" --workspace "$root/snake" --shards 3 >/dev/null
# A job may not ask for more CPUs than the node has (Slurm would hold it: PartitionConfig).
sed -i "s/^cluster_threads: .*/cluster_threads: $cpus/" "$root/flow/config.yaml"
start=$(date +%s)
snakemake -s "$root/flow/Snakefile" --directory "$root/flow" --profile "$root/flow/profiles/slurm" \
  >"$root/snakemake.log" 2>&1
status=$?
check "snakemake --slurm runs the project" test $status -eq 0
echo "snakemake --slurm: $(($(date +%s) - start)) s"
check "the jobs went through sbatch" grep -q "submitted with SLURM jobid" "$root/snakemake.log"
check "the workspace is byte-identical to scan2mesh run's" cmp -s <(workspace_digest "$root/snake") \
  <(workspace_digest "$root/run")
check "status calls every stage done" \
  test -z "$("$s2m" status "$proj" --workspace "$root/snake" | grep -E '^  [a-z_]+ ' | grep -Ev ' done$')"
[ $status -eq 0 ] || tail -20 "$root/snakemake.log"
finish slurm-local
