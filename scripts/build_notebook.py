"""Writes examples/notebooks/permeability.ipynb from the cells below (the
notebook's source of truth, reviewable as a diff); then execute it with

    python scripts/build_notebook.py && python scripts/run_notebook.py examples/notebooks/permeability.ipynb --write
"""

from pathlib import Path

import nbformat as nbf
nb = nbf.v4.new_notebook()
md = nbf.v4.new_markdown_cell
code = nbf.v4.new_code_cell
nb.cells = [
md("""# Permeability of a PoreSpy image: porelab beside PoreSpy + OpenPNM

A synthetic porous medium from `porespy.generators`, its permeability

* **porelab**: Stokes flow in every pore (staggered grid, MINRES), the image in a
  permeameter between two reservoirs, on the image itself and on the same image
  refined 2× (every voxel split in 8: the same staircase walls on a finer grid,
  which shows porelab's discretisation error);
* **PoreSpy + OpenPNM**: a pore network extracted with SNOW2 and its Stokes flow
  (the usual notebook workflow).

Conventions: PoreSpy's `True` is *pore*; porelab's `True` is *solid*, so porelab
gets `~im`. Both index the array `[axis 0, axis 1, axis 2]`; porelab calls these
`[z, y, x]`, so PoreSpy's `xmin`/`xmax` faces (axis 0) are porelab's `axis="z"`.
Every number below is computed when the notebook runs (CI executes it)."""),
code("""import time
import numpy as np
import pandas as pd
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import porespy as ps
import openpnm as op
import porelab

print("porelab", porelab.__version__, "· porespy", ps.__version__, "· openpnm", op.__version__)
ps.settings.tqdm["disable"] = True
import logging
logging.getLogger("openpnm").setLevel(logging.ERROR)"""),
md("## The image"),
code("""voxel = 5e-6                                   # m
im = ps.generators.blobs(shape=[64, 64, 64], porosity=0.45, blobiness=1.5, seed=1)  # True = pore
print(im.shape, "porosity", im.mean())"""),
md("## porelab: the permeameter on the image, and on the image refined 2×"),
code("""t = time.perf_counter()
r = porelab.permeability(~im, voxel_size=voxel, axis="z", progress=porelab.tqdm_progress(mininterval=1.0))
t_porelab = time.perf_counter() - t
print(r, f"{t_porelab:.1f} s")

fine = np.repeat(np.repeat(np.repeat(~im, 2, 0), 2, 1), 2, 2)   # the same walls, 128³ cells
t = time.perf_counter()
r2 = porelab.permeability(fine, voxel_size=voxel / 2, axis="z")
t_fine = time.perf_counter() - t
print(r2, f"{t_fine:.1f} s")"""),
md("## PoreSpy + OpenPNM: SNOW2 network, Stokes flow between the axis-0 faces"),
code("""t = time.perf_counter()
snow = ps.networks.snow2(im, voxel_size=voxel)
pn = op.io.network_from_porespy(snow.network)
pn["pore.diameter"] = pn["pore.equivalent_diameter"]
pn["throat.diameter"] = pn["throat.inscribed_diameter"]
pn["throat.spacing"] = pn["throat.total_length"]
pn.add_model(propname="throat.hydraulic_size_factors",
             model=op.models.geometry.hydraulic_size_factors.pyramids_and_cuboids)
pn.regenerate_models()
health = op.utils.check_network_health(pn)
op.topotools.trim(network=pn, pores=health["disconnected_pores"])
water = op.phase.Phase(network=pn)
mu = porelab.WATER_20C["viscosity_pa_s"]
water["pore.viscosity"] = mu
water.add_model_collection(op.models.collections.physics.basic)
water.regenerate_models()
sf = op.algorithms.StokesFlow(network=pn, phase=water)
sf.set_value_BC(pores=pn.pores("xmin"), values=1.0)
sf.set_value_BC(pores=pn.pores("xmax"), values=0.0)
sf.run()
Q = sf.rate(pores=pn.pores("xmin"), mode="group")[0]
L, A = im.shape[0] * voxel, im.shape[1] * im.shape[2] * voxel**2
k_pnm = Q * mu * L / (A * 1.0)
t_pnm = time.perf_counter() - t
print(f"k = {k_pnm:.4e} m², {pn.Np} pores, {pn.Nt} throats, {t_pnm:.1f} s")"""),
md("""## Side by side

Both porelab rows solve the same walls; only the cells differ. The staggered
(MAC) scheme overestimates the flow in a channel N cells wide by 2/N² (its exact
discrete value in a slit, checked in the tests), so in this image, whose throats
are one to three voxels wide at 64³, the refinement lowers k markedly. The
reference is the Richardson extrapolation of the two (second order):
k∞ = k₁₂₈ − (k₆₄ − k₁₂₈)/3. The network model's difference from it is its
modelling error; porelab's is what the grid leaves, divided by four at each
doubling of the cells."""),
code("""k_ref = r2.permeability_m2 - (r.permeability_m2 - r2.permeability_m2) / 3
table = pd.DataFrame({
    "method": ["porelab 64³", "porelab 128³ (same walls)", "PoreSpy SNOW2 + OpenPNM (64³)"],
    "k (m²)": [r.permeability_m2, r2.permeability_m2, k_pnm],
    "vs extrapolated": [x / k_ref - 1 for x in (r.permeability_m2, r2.permeability_m2, k_pnm)],
    "wall time (s)": [t_porelab, t_fine, t_pnm],
})
print(f"extrapolated k∞ = {k_ref:.4e} m²")
print(table.to_string(index=False, formatters={
    "k (m²)": "{:.4e}".format, "vs extrapolated": "{:+.1%}".format, "wall time (s)": "{:.1f}".format}))"""),
code("""fig, ax = plt.subplots(1, 2, figsize=(10, 4))
ax[0].bar(table["method"], table["k (m²)"], color=["tab:blue", "tab:blue", "tab:orange"])
ax[0].axhline(k_ref, color="k", ls="--", lw=1, label="porelab extrapolated")
ax[0].set_ylabel("permeability k (m²)")
ax[0].legend()
ax[0].tick_params(axis="x", labelrotation=15)
speed = np.linalg.norm(r.velocity, axis=-1)
ax[1].imshow(speed[:, :, 32], origin="lower", cmap="viridis")
ax[1].set_title("|u| on the slice x = 32 (flow upwards, along z)")
ax[1].set_xlabel("y (voxels)"); ax[1].set_ylabel("z (voxels)")
fig.tight_layout()
fig.savefig("permeability.png", dpi=80)"""),
md("## Streamlines and their tortuosity (porelab)"),
code("""s = porelab.streamlines(r, n=2000)
d = s.to_dict()["trace"]
reached = np.array(s.fates) == "outlet"
print(f"{len(s)} streamlines, {reached.sum()} reached the outlet; mean tortuosity "
      f"{d['tortuosity']['mean']:.3f}, flux-weighted {d['tortuosity']['flux_weighted_mean']:.3f}; "
      f"hydraulic tortuosity {r.hydraulic_tortuosity:.3f}")
fig, ax = plt.subplots(figsize=(5, 3))
ax.hist(s.tortuosities[reached], bins=30)
ax.set_xlabel("tortuosity (path length / sample length)"); ax.set_ylabel("streamlines")
fig.tight_layout()"""),
]
nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
nbf.write(nb, Path(__file__).resolve().parents[1] / "examples" / "notebooks" / "permeability.ipynb")
