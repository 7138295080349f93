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
