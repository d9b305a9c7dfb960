#!/usr/bin/env python3
"""A periodic random packing of equal spheres as a raw 8-bit image (0 pore, 1 solid).

Random sequential addition (numpy RNG, seed given) of spheres of diameter D voxels
in a periodic cube of N³ voxels until the solid fraction reaches C (or the
placement stalls). The image of the `porelab flow --image --periodic` benchmark
in docs/performance.md:

    python3 scripts/rsa_image.py --cells 128 --diameter 16 --solid-fraction 0.35 --out rsa128.raw
    porelab flow --image rsa128.raw --dims 128,128,128 --voxel-size-m 1e-5 --periodic --out out
"""
import argparse

import numpy as np

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--cells", type=int, default=128)
p.add_argument("--diameter", type=float, default=16.0, help="sphere diameter (voxels)")
p.add_argument("--solid-fraction", type=float, default=0.35)
p.add_argument("--seed", type=int, default=11)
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
x = np.arange(n) + 0.5
solid = np.zeros((n, n, n), dtype=bool)  # [z, y, x]
for c in centres:
    dz = np.minimum(np.abs(x - c[2]), n - np.abs(x - c[2]))[:, None, None]
    dy = np.minimum(np.abs(x - c[1]), n - np.abs(x - c[1]))[None, :, None]
    dx = np.minimum(np.abs(x - c[0]), n - np.abs(x - c[0]))[None, None, :]
    solid |= dx * dx + dy * dy + dz * dz < r * r
solid.astype(np.uint8).tofile(a.out)
print(f"{len(centres)} spheres of {a.diameter} voxels in {n}³, solid fraction {solid.mean():.4f} → {a.out}")
