# Sourced by the command-line test scripts after they set $root (their scratch folder): a fresh
# $root, counted checks, a copy of the simulated project in $root/ref, and the closing verdict.
rm -rf "$root" && mkdir -p "$root"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
check() { local what=$1; shift; if "$@"; then echo "ok: $what"; else fail "$what"; fi; }
fresh_copy() {  # DEST: the simulated project $root/ref without its workspace
  mkdir -p "$1" && (cd "$root/ref" && tar --exclude=./work -cf - .) | (cd "$1" && tar -xf -)
}
finish() {  # NAME: prints the count of failures; the script's exit status
  echo "$1: $failures failure(s)"
  [ "$failures" -eq 0 ]
}
# A workspace's files with their digests, the manifest without what differs between runs of the
# same work (start times, wall and CPU time, peak memory, seconds in figures and summaries): equal
# for `scan2mesh run` and a workflow of the same project.
normal_manifest() {
  grep -Ev '^ *(started|wall_seconds|cpu_seconds|peak_rss_mb|[a-z_]*seconds):' "$1" |
    sed -E 's/[0-9.]+(e[-+]?[0-9]+)? s\b/T s/g'
}
workspace_digest() {
  (cd "$1" && find . -type f ! -name manifest.yaml ! -name .lock | LC_ALL=C sort | xargs sha256sum)
  normal_manifest "$1/manifest.yaml" | sha256sum
}
