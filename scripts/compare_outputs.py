#!/usr/bin/env python3
"""Compares two porelab output folders file by file.

    python3 scripts/compare_outputs.py OLD_DIR NEW_DIR [--ignore-key KEY ...]

Every file of OLD_DIR must exist in NEW_DIR with the same bytes, except what
depends on the machine and the clock: in JSON files the keys that hold wall
times, memory, throughput and the command line are dropped before comparing;
in CSV files the columns named like them. Files only in NEW_DIR are listed
(new outputs), not counted as differences. Exits 1 on any difference.
--ignore-key drops more keys (e.g. `path`, where the two runs read their
inputs from different folders).
"""
import csv
import io
import json
import os
import sys

CLOCK_KEYS = {
    "wall_time_s", "stage_wall_time_s", "setup_time_s", "solve_time_s",
    "peak_memory_bytes", "platelet_steps_per_s", "relaxation_s", "flow_s",
    "command_line", "command_lines", "porelab_version", "threads",
}


def scrub(v):
    if isinstance(v, dict):
        return {k: scrub(x) for k, x in v.items() if k not in CLOCK_KEYS}
    if isinstance(v, list):
        return [scrub(x) for x in v]
    return v


def csv_rows(data):
    rows = list(csv.reader(io.StringIO(data.decode())))
    if not rows:
        return rows
    keep = [i for i, k in enumerate(rows[0]) if k not in CLOCK_KEYS]
    return [[r[i] for i in keep if i < len(r)] for r in rows]


def same(path_a, path_b):
    a, b = open(path_a, "rb").read(), open(path_b, "rb").read()
    if a == b:
        return True
    if path_a.endswith(".json"):
        return scrub(json.loads(a)) == scrub(json.loads(b))
    if path_a.endswith(".csv"):
        return csv_rows(a) == csv_rows(b)
    return False


def main(old, new):
    bad = 0
    for root, _, files in os.walk(old):
        for f in sorted(files):
            pa = os.path.join(root, f)
            rel = os.path.relpath(pa, old)
            pb = os.path.join(new, rel)
            if not os.path.exists(pb):
                print(f"missing in {new}: {rel}")
                bad += 1
            elif not same(pa, pb):
                print(f"differs: {rel}")
                bad += 1
    for root, _, files in os.walk(new):
        for f in sorted(files):
            rel = os.path.relpath(os.path.join(root, f), new)
            if not os.path.exists(os.path.join(old, rel)):
                print(f"new: {rel}")
    print("identical" if bad == 0 else f"{bad} differences")
    return 1 if bad else 0


if __name__ == "__main__":
    args = sys.argv[1:]
    while "--ignore-key" in args:
        i = args.index("--ignore-key")
        CLOCK_KEYS.add(args[i + 1])
        del args[i:i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    sys.exit(main(args[0], args[1]))
