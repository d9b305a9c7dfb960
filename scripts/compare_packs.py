#!/usr/bin/env python3
"""Two pack runs side by side, from their summary.json: the void ratios (whole
and interior), the densest state passed while vibrating, heights, overlaps,
coordination and wall times, with the difference of the second from the first.
With --envelope-s W, also the lower envelope of each table run: the 5th
percentile of the sample height in windows of W seconds of table time (from
vibration.csv beside each summary), as a void ratio, window by window and
averaged from --plateau-from-s on; the dense state with the scatter of the
final landing averaged out.

The full-scale stiffness test of docs/findings.md:

    python3 scripts/compare_packs.py runs/simsols/pack/summary.json \\
        runs/simsols_e1e10/summary.json --labels 1e9 1e10

Standard library only.
"""
import argparse
import csv
import json
import math
import os

ROWS = [
    ("spheres", "n_particles", "{:.0f}"),
    ("e_max", "void_ratio_loose", "{:.4f}"),
    ("e_max interior", "void_ratio_loose_interior", "{:.4f}"),
    ("e_min", "void_ratio_dense", "{:.4f}"),
    ("e_min interior", "void_ratio_dense_interior", "{:.4f}"),
    ("lowest e while vibrating", "void_ratio_lowest_during_vibration", "{:.4f}"),
    ("height loose (mm)", "height_loose_m", "{:.3f}", 1e3),
    ("height dense (mm)", "height_dense_m", "{:.3f}", 1e3),
    ("coordination loose", "coordination_number_loose", "{:.2f}"),
    ("coordination dense", "coordination_number_dense", "{:.2f}"),
    ("overlap dense, spheres (% of r)", "overlaps_dense.sphere_max", "{:.2f}", 1e2),
    ("overlap dense, walls (% of r)", "overlaps_dense.wall_max", "{:.2f}", 1e2),
    ("time step (s)", "time_step_s", "{:.3e}"),
    ("deposition wall time (h)", "stage_wall_time_s.deposition", "{:.2f}", 1 / 3600),
    ("vibration wall time (h)", "stage_wall_time_s.vibration", "{:.2f}", 1 / 3600),
]


def value(summary, key):
    """The value at a dotted key, or None."""
    v = summary
    for part in key.split("."):
        if not isinstance(v, dict) or part not in v:
            return None
        v = v[part]
    return v if isinstance(v, (int, float)) else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("first")
    ap.add_argument("second")
    ap.add_argument("--labels", nargs=2, default=["first", "second"])
    ap.add_argument("--envelope-s", type=float, help="window of the lower envelope (s of table time)")
    ap.add_argument("--plateau-from-s", type=float, default=1.0,
                    help="table time from which the envelope is averaged (s)")
    a = ap.parse_args()
    runs = [json.load(open(p)) for p in (a.first, a.second)]
    print(f"| | {a.labels[0]} | {a.labels[1]} | difference |")
    print("|---|---|---|---|")
    for name, key, fmt, *scale in ROWS:
        s = scale[0] if scale else 1.0
        x, y = (value(r, key) for r in runs)
        cell = lambda v: "—" if v is None or not math.isfinite(v) else fmt.format(v * s)
        diff = "" if x is None or y is None else "+" * (y >= x) + fmt.format((y - x) * s)
        print(f"| {name} | {cell(x)} | {cell(y)} | {diff} |")
    if a.envelope_s:
        envelopes = [envelope(p, r, a.envelope_s) for p, r in zip((a.first, a.second), runs)]
        print()
        print(f"| table time (s) | e, {a.labels[0]} | e, {a.labels[1]} | difference |")
        print("|---|---|---|---|")
        for (t, x), (_, y) in zip(*envelopes):
            print(f"| {t:.2f}–{t + a.envelope_s:.2f} | {x:.4f} | {y:.4f} | {y - x:+.4f} |")
        means = []
        for env in envelopes:
            plateau = [e for t, e in env if t >= a.plateau_from_s - 1e-9]
            means.append((sum(plateau) / len(plateau), len(plateau)))
        (x, n), (y, _) = means
        print(f"| mean from {a.plateau_from_s:g} s ({n} windows) | {x:.4f} | {y:.4f} | {y - x:+.4f} |")


def envelope(summary_path, summary, window_s):
    """[(window start in table time (s), void ratio at the 5th-percentile
    height of that window)] of the table run in vibration.csv beside
    `summary_path`. The solids' volume is the dense state's: V_s = π R² h_dense
    / (1 + e_dense), so e(h) = (1 + e_dense) h / h_dense − 1."""
    v = summary["vibration"]
    start = v["preload"]["time_s"]
    duration = summary["config"]["vibration"]["duration_s"]
    scale = (1.0 + summary["void_ratio_dense"]) / summary["height_dense_m"]
    rows = csv.DictReader(open(os.path.join(os.path.dirname(summary_path), "vibration.csv")))
    heights = {}
    for r in rows:
        t = float(r["time_s"]) - start
        if 0.0 <= t < duration:
            heights.setdefault(int(t / window_s), []).append(float(r["sample_height_m"]))
    out = []
    for k in sorted(heights):
        h = sorted(heights[k])
        out.append((k * window_s, scale * h[int(0.05 * (len(h) - 1))] - 1.0))
    return out


if __name__ == "__main__":
    main()
