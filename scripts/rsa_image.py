#!/usr/bin/env python3
"""A periodic random packing of equal spheres as a raw 8-bit image (0 pore, 1 solid).

Random sequential addition (numpy RNG, seed given) of spheres of diameter D voxels
in a periodic cube of N³ voxels until the solid fraction reaches C (or the
placement stalls). The image of the `porelab flow --image --periodic` benchmark
in docs/performance.md:

    python3 scripts/rsa_image.py --cells 128 --diameter 16 --solid-fraction 0.35 --out rsa128.raw
    porelab flow --image rsa128.raw --dims 128,128,128 --voxel-size-m 1e-5 --periodic --out out

The sphere centres are drawn as multiples of the cube edge and the test is
scale-free, so the same seed gives the same spheres at every --cells (with
--diameter in proportion). With --supersample s > 1 the image holds grey
levels, round(255 × the solid fraction of s³ sub-samples), for
`--image-walls partial-volume`. With --refine f > 1 each voxel of the image is
split into f³ (an image of f N voxels per edge, the same voxel geometry on a
finer grid: the staircase study of docs/findings.md).
"""
import argparse

import numpy as np

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--cells", type=int, default=128)
p.add_argument("--diameter", type=float, default=16.0, help="sphere diameter (voxels)")
p.add_argument("--solid-fraction", type=float, default=0.35)
p.add_argument("--seed", type=int, default=11)
p.add_argument("--supersample", type=int, default=1, help="s: grey levels from s³ samples per voxel (1: binary, voxel centres)")
p.add_argument("--refine", type=int, default=1, help="f: split each voxel of the image into f³ (the same staircase, f N voxels per edge)")
p.add_argument("--out", required=True)
a = p.parse_args()

n, r = a.cells, 0.5 * a.diameter
rng = np.random.default_rng(a.seed)
target = int(a.solid_fraction * n**3 / (4 / 3 * np.pi * r**3))
centres = np.empty((0, 3))
misses = 0
while len(centres) < target and misses < 200_000:
    c = rng.uniform(0, n, 3)
    if len(centres):
        d = np.abs(centres - c)
        d = np.minimum(d, n - d)
        if (d * d).sum(axis=1).min() < (2 * r) ** 2:
            misses += 1
            continue
    centres = np.vstack([centres, c])
s = a.supersample
# Solid sub-samples per voxel: s³ points at the centres of a regular
# sub-grid (s = 1: the voxel centre, a binary image); each sphere only visits
# the voxels of its bounding box, wrapped periodically.
count = np.zeros((n, n, n), dtype=np.uint16)  # [z, y, x]
sub = (np.arange(s) + 0.5) / s
for c in centres:
    lo = np.floor(c - r).astype(int)
    span = int(np.ceil(2 * r)) + 2
    idx = [np.arange(lo[a_], lo[a_] + span) for a_ in range(3)]
    # sub-sample coordinates relative to the centre, per axis: (voxel, sub)
    rel = [(i[:, None] + sub[None, :]) - c[a_] for a_, i in enumerate(idx)]
    inside = (
        rel[2][:, None, None, :, None, None] ** 2
        + rel[1][None, :, None, None, :, None] ** 2
        + rel[0][None, None, :, None, None, :] ** 2
        < r * r
    ).sum(axis=(3, 4, 5), dtype=np.uint16)
    count[np.ix_(idx[2] % n, idx[1] % n, idx[0] % n)] += inside
frac = count / s**3
if s == 1:
    out = (count > 0).astype(np.uint8)
else:
    out = np.round(255 * frac).astype(np.uint8)
f = a.refine
out.repeat(f, 0).repeat(f, 1).repeat(f, 2).tofile(a.out)
kind = "binary" if s == 1 else f"8-bit partial volume ({s}³ samples per voxel)"
if f > 1:
    kind += f", each voxel split into {f}³ ({f * n}³ voxels)"
print(f"{len(centres)} spheres of {a.diameter} voxels in {n}³, {kind}, solid fraction {frac.mean():.4f} → {a.out}")
