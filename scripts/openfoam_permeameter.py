#!/usr/bin/env python3
"""The `porelab flow --image` permeameter in OpenFOAM (simpleFoam), for the side-by-side benchmark.

The same binary image (raw 8-bit, 0 = pore, x fastest), the same layout as
porelab's image permeameter: the image between two fluid reservoirs of
`--reservoir-cells` along z, its four sides sealed (walls on the image's
lateral faces, reservoirs included). The mesh is the voxel grid (blockMesh)
with the solid voxels and the pores not connected to the reservoirs removed
(topoSet + subsetMesh: their faces become walls); the pressure is fixed on the
reservoirs' ends, the velocity zero-gradient there. simpleFoam (SIMPLEC,
laminar, Newtonian) runs on `--procs` MPI processes to its residual criterion;
the volumetric flow through the outlet and the wall time are logged every
iteration. k = mu Q L / (A dp) with dp the difference of the plane-mean
pressures on the sample's inlet and outlet faces (porelab's definition),
A the image's cross-section and L its length.

    apt-get install openfoam
    python3 scripts/rsa_image.py --cells 64 --diameter 8 --out rsa64.raw
    python3 scripts/openfoam_permeameter.py --image rsa64.raw --cells 64 --voxel-size-m 1e-5 --out of64
    porelab flow --image rsa64.raw --dims 64,64,64 --voxel-size-m 1e-5 --pressure-drop-pa 1 --out pl64

It prints k, the wall time of the solver, and the wall time after which k
stays within 1e-4 (and 1e-3) of its final value; `history.csv` holds
iteration, wall time and k.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--image", required=True)
p.add_argument("--cells", type=int, required=True, help="edge of the cubic image (voxels)")
p.add_argument("--voxel-size-m", type=float, required=True)
p.add_argument("--reservoir-cells", type=int, default=8)
p.add_argument("--pressure-drop-pa", type=float, default=1.0, help="between the reservoirs' ends")
p.add_argument("--viscosity-pa-s", type=float, default=1.002e-3)
p.add_argument("--density-kg-m3", type=float, default=998.2)
p.add_argument("--procs", type=int, default=2)
p.add_argument("--max-iterations", type=int, default=20000)
p.add_argument("--residual", type=float, default=1e-7, help="simpleFoam residualControl for p and U")
p.add_argument("--out", required=True, help="case folder (replaced)")
a = p.parse_args()

n, nr, h = a.cells, a.reservoir_cells, a.voxel_size_m
nz = n + 2 * nr
img = np.fromfile(a.image, dtype=np.uint8)
if img.size != n**3:
    sys.exit(f"{a.image}: {img.size} bytes, expected {n}³ = {n**3}")
solid = np.zeros((nz, n, n), dtype=bool)  # [z, y, x] of the mesh
solid[nr : nr + n] = img.reshape(n, n, n) != 0

# Pores connected to the inlet reservoir (flood fill by repeated dilation).
fluid = ~solid
reach = np.zeros_like(fluid)
reach[0] = fluid[0]
while True:
    g = reach.copy()
    g[1:] |= reach[:-1]
    g[:-1] |= reach[1:]
    g[:, 1:] |= reach[:, :-1]
    g[:, :-1] |= reach[:, 1:]
    g[:, :, 1:] |= reach[:, :, :-1]
    g[:, :, :-1] |= reach[:, :, 1:]
    g &= fluid
    if (g == reach).all():
        break
    reach = g
if not reach[-1].any():
    sys.exit("no pore path joins the reservoirs")
keep = np.flatnonzero(reach.ravel())  # blockMesh numbers cells x fastest, then y, then z

env = dict(os.environ, WM_PROJECT_DIR=os.environ.get("WM_PROJECT_DIR", "/usr/share/openfoam"))
case = a.out
shutil.rmtree(case, ignore_errors=True)
for d in ("system", "constant", "0"):
    os.makedirs(os.path.join(case, d))

HEADER = "FoamFile {{ version 2.0; format ascii; class {cls}; object {obj}; }}\n"


def write(path, cls, text):
    with open(os.path.join(case, path), "w") as f:
        f.write(HEADER.format(cls=cls, obj=os.path.basename(path)) + text)


L = n * h
write(
    "system/blockMeshDict",
    "dictionary",
    f"""scale 1;
vertices ( (0 0 0) ({L} 0 0) ({L} {L} 0) (0 {L} 0)
           (0 0 {nz * h}) ({L} 0 {nz * h}) ({L} {L} {nz * h}) (0 {L} {nz * h}) );
blocks ( hex (0 1 2 3 4 5 6 7) ({n} {n} {nz}) simpleGrading (1 1 1) );
boundary (
  inlet {{ type patch; faces ((0 3 2 1)); }}
  outlet {{ type patch; faces ((4 5 6 7)); }}
  walls {{ type wall; faces ((0 1 5 4) (1 2 6 5) (2 3 7 6) (3 0 4 7)); }}
);
""",
)
with open(os.path.join(case, "system/fluidCells"), "w") as f:
    f.write(f"{keep.size}\n(\n" + "\n".join(map(str, keep)) + "\n)\n")
write(
    "system/topoSetDict",
    "dictionary",
    """actions ( { name fluid; type cellSet; action new; source labelToCell;
  value #include "fluidCells"; } );
""",
)
nu = a.viscosity_pa_s / a.density_kg_m3
write("constant/transportProperties", "dictionary", f"transportModel Newtonian;\nnu {nu:.10e};\n")
write("constant/turbulenceProperties", "dictionary", "simulationType laminar;\n")
p_in = a.pressure_drop_pa / a.density_kg_m3
write(
    "0/p",
    "volScalarField",
    f"""dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField {{
  inlet {{ type fixedValue; value uniform {p_in:.10e}; }}
  outlet {{ type fixedValue; value uniform 0; }}
  walls {{ type zeroGradient; }}
}}
""",
)
write(
    "0/U",
    "volVectorField",
    """dimensions [0 1 -1 0 0 0 0];
internalField uniform (0 0 0);
boundaryField {
  inlet { type zeroGradient; }
  outlet { type zeroGradient; }
  walls { type noSlip; }
}
""",
)
write(
    "system/controlDict",
    "dictionary",
    f"""application simpleFoam;
startFrom startTime; startTime 0; stopAt endTime; endTime {a.max_iterations};
deltaT 1; writeControl timeStep; writeInterval {a.max_iterations};
purgeWrite 0; writeFormat ascii; writePrecision 12; writeCompression off;
timeFormat general; timePrecision 8; runTimeModifiable false;
functions {{
  flux {{ type surfaceFieldValue; libs ("libfieldFunctionObjects.so");
    regionType patch; name outlet; operation sum; fields (phi);
    writeFields false; log true; executeControl timeStep; writeControl timeStep; }}
}}
""",
)
write(
    "system/fvSchemes",
    "dictionary",
    """ddtSchemes { default steadyState; }
gradSchemes { default Gauss linear; }
divSchemes { default none; div(phi,U) bounded Gauss linear;
  div((nuEff*dev2(T(grad(U))))) Gauss linear; }
laplacianSchemes { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes { default corrected; }
""",
)
write(
    "system/fvSolution",
    "dictionary",
    f"""solvers {{
  p {{ solver GAMG; smoother GaussSeidel; tolerance 1e-10; relTol 0.05; }}
  U {{ solver smoothSolver; smoother symGaussSeidel; tolerance 1e-12; relTol 0.1; }}
}}
SIMPLE {{ nNonOrthogonalCorrectors 0; consistent yes;
  residualControl {{ p {a.residual}; U {a.residual}; }} }}
relaxationFactors {{ equations {{ U 0.9; }} fields {{ p 1; }} }}
""",
)
write(
    "system/decomposeParDict",
    "dictionary",
    # Slabs along the flow (Debian's OpenFOAM has no scotch).
    f"numberOfSubdomains {a.procs};\nmethod simple;\ncoeffs {{ n (1 1 {a.procs}); }}\n",
)


def run(*cmd, log):
    with open(os.path.join(case, log), "w") as f:
        r = subprocess.run(cmd, cwd=case, env=env, stdout=f, stderr=subprocess.STDOUT)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed, see {case}/{log}")


run("blockMesh", log="log.blockMesh")
run("topoSet", log="log.topoSet")
run("subsetMesh", "fluid", "-patch", "walls", "-overwrite", log="log.subsetMesh")
solver = ["simpleFoam"]
if a.procs > 1:
    run("decomposePar", "-force", log="log.decomposePar")
    solver = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(a.procs), "simpleFoam", "-parallel"]
t0 = time.time()
run(*solver, log="log.simpleFoam")
wall = time.time() - t0
if a.procs > 1:
    run("reconstructPar", "-latestTime", log="log.reconstructPar")
run("postProcess", "-func", "writeCellCentres", "-latestTime", log="log.centres")

# Per iteration: the solver's wall clock (whole seconds since its start) and the outlet flux.
log = open(os.path.join(case, "log.simpleFoam")).read()
blocks = re.split(r"\nTime = ", log)[1:]
rows = []
for b in blocks:
    it = int(b.split("\n", 1)[0])
    q = re.search(r"sum\(outlet\) of phi = ([-0-9.eE+]+)", b)
    t = re.search(r"ClockTime = ([0-9.eE+]+) s", b)
    if q and t:
        rows.append((it, float(t.group(1)), abs(float(q.group(1)))))
if not rows:
    sys.exit("no iterations logged")
converged = "converged in" in log
last = max(int(d) for d in os.listdir(case) if d.isdigit())


def field(name):
    txt = open(os.path.join(case, str(last), name)).read()
    m = re.search(r"internalField\s+nonuniform\s+List<\w+>\s*(\d+)\s*\(", txt)
    k = int(m.group(1))
    body = txt[m.end() :]
    if name == "C":
        vals = re.findall(r"\(([^()]*)\)", body[: body.index("\n)\n")])[:k]
        return np.array([[float(v) for v in s.split()] for s in vals])
    return np.array(body.split(None, k)[:k], dtype=float)


centres = field("C")
pk = field("p") * a.density_kg_m3  # Pa
ijk = np.floor(centres / h).astype(int)
pres = np.full((nz, n, n), np.nan)
pres[ijk[:, 2], ijk[:, 1], ijk[:, 0]] = pk


def face_mean(plane):
    """Mean pressure on the open faces between cell layers plane-1 and plane."""
    a_, b_ = pres[plane - 1], pres[plane]
    ok = np.isfinite(a_) & np.isfinite(b_)
    return 0.5 * (a_[ok] + b_[ok]).mean()


dp = face_mean(nr) - face_mean(nr + n)
area = (n * h) ** 2
k_of = lambda q: a.viscosity_pa_s * q * (n * h) / (area * dp)
hist = np.array([(it, t, k_of(q)) for it, t, q in rows])
np.savetxt(os.path.join(case, "history.csv"), hist, delimiter=",", header="iteration,solver_wall_s,k_m2", comments="")
k_final = hist[-1, 2]


def settle(tol):
    off = np.abs(hist[:, 2] / k_final - 1) > tol
    i = np.flatnonzero(off)
    j = 0 if i.size == 0 else i[-1] + 1
    return hist[min(j, len(hist) - 1), 1], int(hist[min(j, len(hist) - 1), 0])


t3, i3 = settle(1e-3)
t4, i4 = settle(1e-4)
print(f"OpenFOAM simpleFoam, {a.procs} processes: {keep.size} fluid cells, porosity of the image {1 - solid[nr:nr+n].mean():.4f}")
print(f"iterations={int(hist[-1, 0])} converged={converged} wall_s={wall:.1f} (the solver's clock {hist[-1, 1]:.0f} s)")
print(f"dp_sample_pa={dp:.6e} k_m2={k_final:.6e}")
print(f"within_1e-3_after_s={t3:.1f} (iteration {i3}) within_1e-4_after_s={t4:.1f} (iteration {i4})")
if not converged:
    sys.exit(
        f"simpleFoam stopped at --max-iterations {a.max_iterations} before its residuals reached "
        f"{a.residual}: k and the settling times above are not converged values"
    )
