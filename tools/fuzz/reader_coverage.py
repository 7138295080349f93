#!/usr/bin/env python3
"""Line coverage of the reader functions of one source file, from llvm-cov's exports.

usage: reader_coverage.py EXPORT.json EXPORT.lcov FILE INCLUDE_REGEX EXCLUDE_REGEX

Counted are the executable lines (lcov DA records) inside the functions of FILE whose mangled
names match INCLUDE and not EXCLUDE (their extents come from the JSON export). Instantiations of
one template cover the same lines, so each line counts once.
"""
import json
import re
import sys

export_json, export_lcov, path, include, exclude = sys.argv[1:6]
data = json.load(open(export_json))["data"][0]

ranges = []
for fn in data["functions"]:
    if not fn["filenames"] or fn["filenames"][0] != path:
        continue
    if not re.search(include, fn["name"]) or re.search(exclude, fn["name"]):
        continue
    own = [r for r in fn["regions"] if r[5] == 0]  # regions in the function's own file
    if own:
        ranges.append((min(r[0] for r in own), max(r[2] for r in own)))

counts = {}
in_file = False
for line in open(export_lcov):
    line = line.strip()
    if line.startswith("SF:"):
        in_file = line[3:] == path
    elif in_file and line.startswith("DA:"):
        ln, c = line[3:].split(",")[:2]
        counts[int(ln)] = max(counts.get(int(ln), 0), int(c))

total = covered = 0
for ln, c in counts.items():
    if any(a <= ln <= b for a, b in ranges):
        total += 1
        covered += c > 0
print("  %-26s %5d lines %5d missed %6.1f%% covered"
      % (sys.argv[6] if len(sys.argv) > 6 else path, total, total - covered, 100.0 * covered / total if total else 0.0))
