#!/usr/bin/env python3
"""Picks a small corpus that keeps the line coverage of many fuzz-found inputs.

usage: select_corpus.py COV_BINARY SOURCE_PREFIX KEEP_DIR CANDIDATE_DIR [MAX_FILES]

Runs each file through COV_BINARY (a coverage-instrumented replay driver, tools/fuzz/coverage.sh
builds them), records which lines under SOURCE_PREFIX it executes, and copies into KEEP_DIR,
greedily, the candidates that add the most lines not yet covered by KEEP_DIR's files, until none
adds any or KEEP_DIR holds MAX_FILES (default 50). Names of copied files: found-<sha1 prefix>.
"""
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile

binary, prefix, keep_dir, cand_dir = sys.argv[1:5]
max_files = int(sys.argv[5]) if len(sys.argv) > 5 else 50
tmp = tempfile.mkdtemp(prefix="s2m-select-")


def lines_of(path):
    raw, prof = os.path.join(tmp, "x.profraw"), os.path.join(tmp, "x.profdata")
    env = dict(os.environ, LLVM_PROFILE_FILE=raw)
    subprocess.run([binary, path], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)
    subprocess.run(["llvm-profdata-14", "merge", "-sparse", raw, "-o", prof], check=True)
    out = subprocess.run(["llvm-cov-14", "export", binary, "-instr-profile=" + prof, "-format=lcov"],
                         check=True, capture_output=True, text=True).stdout
    covered, source = set(), None
    for line in out.splitlines():
        if line.startswith("SF:"):
            source = line[3:] if line[3:].startswith(prefix) else None
        elif source and line.startswith("DA:"):
            ln, count = line[3:].split(",")[:2]
            if int(count) > 0:
                covered.add((source, int(ln)))
    return covered


have = set()
kept = sorted(os.listdir(keep_dir))
for name in kept:
    have |= lines_of(os.path.join(keep_dir, name))
cands = {}
for name in sorted(os.listdir(cand_dir)):
    cands[name] = lines_of(os.path.join(cand_dir, name)) - have
added = 0
while cands and len(kept) + added < max_files:
    best = max(cands, key=lambda n: (len(cands[n] - have), -os.path.getsize(os.path.join(cand_dir, n))))
    gain = cands.pop(best) - have
    if not gain:
        break
    have |= gain
    data = open(os.path.join(cand_dir, best), "rb").read()
    shutil.copyfile(os.path.join(cand_dir, best),
                    os.path.join(keep_dir, "found-" + hashlib.sha1(data).hexdigest()[:12]))
    added += 1
    print("+%4d lines  %s" % (len(gain), best))
shutil.rmtree(tmp)
print("kept %d files (%d added), %d lines covered under %s" % (len(kept) + added, added, len(have), prefix))
