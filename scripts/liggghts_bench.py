#!/usr/bin/env python3
"""The `porelab bench dem` bed in LIGGGHTS: the same spheres, material, walls and step.

Writes a LIGGGHTS data file and input script for a bed written by
`porelab bench dem --save-bed bed.csv` (x,y,z,radius[,layer] in metres, base at
z = 0, inside a cylinder of the given diameter), runs LIGGGHTS on one process
and prints its throughput in the same form as `porelab bench dem`:

    apt-get install liggghts
    porelab bench dem --save-bed bed.csv            # pour and settle once
    python3 scripts/liggghts_bench.py --bed bed.csv --steps 3000
    porelab bench dem --packing bed.csv --steps 3000 --threads 1

The model is the one `bench dem` runs: Hertz normal force, Mindlin tangential
spring with history (LIGGGHTS `model hertz tangential history`), E = 1e7 Pa,
nu = 0.25, rho = 2500 kg/m3, friction 0.5, restitution 0.5 between spheres and
with the walls, gravity 9.81 m/s2 along -z, dt = 5e-6 s, a flat base at z = 0
and a cylinder of the container's radius as wall primitives, a Verlet skin of
0.4 r_min rebuilt when a sphere has moved half of it (`neigh_modify delay 0`,
as porelab), 100 warm-up steps, then the timed run from rest.
"""
import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--bed", required=True, help="bed CSV from `porelab bench dem --save-bed`")
p.add_argument("--container-diameter-m", type=float, default=0.05)
p.add_argument("--steps", type=int, default=3000)
p.add_argument("--dt-s", type=float, default=5e-6)
p.add_argument("--liggghts", default="liggghts", help="LIGGGHTS executable")
p.add_argument("--keep", help="write the data file, input and log into this folder")
a = p.parse_args()

with open(a.bed) as f:
    rows = [r for r in csv.DictReader(f)]
spheres = [(float(r["x"]), float(r["y"]), float(r["z"]), float(r["radius"])) for r in rows]
n = len(spheres)
r_min = min(s[3] for s in spheres)
top = max(s[2] + s[3] for s in spheres)
rc = 0.5 * a.container_diameter_m
skin = 0.4 * r_min

out = a.keep or tempfile.mkdtemp(prefix="liggghts_bench_")
os.makedirs(out, exist_ok=True)
with open(os.path.join(out, "bed.data"), "w") as f:
    f.write("porelab bench dem bed\n\n")
    f.write(f"{n} atoms\n1 atom types\n\n")
    margin = 2 * r_min
    f.write(f"{-rc - margin:.9e} {rc + margin:.9e} xlo xhi\n")
    f.write(f"{-rc - margin:.9e} {rc + margin:.9e} ylo yhi\n")
    f.write(f"{-margin:.9e} {top + 4 * margin:.9e} zlo zhi\n\n")
    f.write("Atoms\n\n")
    # atom_style granular: id type diameter density x y z
    for k, (x, y, z, r) in enumerate(spheres):
        f.write(f"{k + 1} 1 {2 * r:.17e} 2500 {x:.17e} {y:.17e} {z:.17e}\n")

script = f"""\
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
processors 1 1 1
read_data {out}/bed.data
neighbor {skin:.9e} bin
neigh_modify delay 0 every 1 check yes
fix m1 all property/global youngsModulus peratomtype 1e7
fix m2 all property/global poissonsRatio peratomtype 0.25
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.5
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep {a.dt_s:e}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix base all wall/gran model hertz tangential history primitive type 1 zplane 0.0
fix mould all wall/gran model hertz tangential history primitive type 1 zcylinder {rc:.9e} 0.0 0.0
fix integr all nve/sphere
thermo_style custom step atoms ke
thermo 1000
run 100
run {a.steps}
"""
with open(os.path.join(out, "in.bench"), "w") as f:
    f.write(script)

res = subprocess.run(
    [a.liggghts, "-in", "in.bench", "-log", "log.liggghts", "-echo", "none"],
    cwd=out,
    capture_output=True,
    text=True,
)
if res.returncode != 0:
    sys.exit(f"LIGGGHTS failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", res.stdout)
if len(loops) < 2:
    sys.exit(f"no timed run in the LIGGGHTS output:\n{res.stdout[-3000:]}")
secs, procs, steps, atoms = loops[-1]
secs, steps, atoms = float(secs), int(steps), int(atoms)
neigh = re.findall(r"Neighbor list builds = (\d+)", res.stdout)
print(f"LIGGGHTS spheres={atoms} steps={steps} procs={procs} dt={a.dt_s:e} s")
print(f"wall_s={secs:.3f} list_rebuilds={neigh[-1] if neigh else '?'}")
print(f"particle_steps_per_s={atoms * steps / secs:.0f}")
if atoms != n:
    sys.exit(f"LIGGGHTS lost spheres: {n} read, {atoms} at the end")
