"""Compares `porelab clay consolidate` runs: k and tortuosity against void ratio.

usage: python3 scripts/clay_compare.py OUT_PREFIX LABEL=RUN_DIR ...

Reads RUN_DIR/steps.csv of each run and writes OUT_PREFIX_k_e.png (flow-solver
permeability against void ratio, loading and unloading), OUT_PREFIX_tau_e.png
(hydraulic tortuosity against void ratio) and prints a table of the loading
branch."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

prefix = sys.argv[1]
runs = [a.split("=", 1) for a in sys.argv[2:]]
fig_k, ax_k = plt.subplots(figsize=(7, 5))
fig_t, ax_t = plt.subplots(figsize=(7, 5))
for label, path in runs:
    rows = list(csv.DictReader(open(f"{path}/steps.csv")))
    for branch, marker in (("loading", "o-"), ("unloading", "s--")):
        r = [x for x in rows if x["branch"] == branch]
        e = [float(x["void_ratio"]) for x in r]
        k = [float(x["permeability_m2"]) for x in r]
        tau = [float(x["hydraulic_tortuosity"]) for x in r]
        pts = [(a, b) for a, b in zip(e, k) if b > 0]
        if pts:
            ax_k.semilogx([b for _, b in pts], [a for a, _ in pts], marker, label=f"{label} {branch}")
        pts = [(a, b) for a, b in zip(e, tau) if b == b]
        if pts:
            ax_t.plot([a for a, _ in pts], [b for _, b in pts], marker, label=f"{label} {branch}")
    print(f"\n{label} ({path}), loading:")
    print("σ′ kPa | e | a = 2(F1−F2) | normals to load (°) | K0 | mech / ddl contacts | τ | k (m²) | Kozeny–Carman (m²)")
    for x in rows:
        if x["branch"] != "loading":
            continue
        print(f"{float(x['target_stress_kpa']):.0f} | {float(x['void_ratio']):.2f} | "
              f"{float(x['fourier_anisotropy']):.2f} | {float(x['mean_normal_angle_to_load_deg']):.1f} | "
              f"{float(x['k0']):.2f} | {x['mechanical_contacts']} / {x['double_layer_contacts']} | "
              f"{float(x['hydraulic_tortuosity']):.2f} | {float(x['permeability_m2']):.2e} | "
              f"{float(x['kozeny_carman_m2']):.2e}")
ax_k.set_xlabel("permeability k (m²), flow solver")
ax_k.set_ylabel("void ratio e")
ax_k.grid(True, which="both", alpha=0.3)
ax_k.legend(fontsize=8)
ax_k.set_title("2D platelet fabrics: permeability against void ratio")
fig_k.tight_layout()
fig_k.savefig(f"{prefix}_k_e.png", dpi=110)
ax_t.set_xlabel("void ratio e")
ax_t.set_ylabel("hydraulic tortuosity Σ|u| / Σ u_z")
ax_t.grid(True, alpha=0.3)
ax_t.legend(fontsize=8)
ax_t.set_title("2D platelet fabrics: tortuosity against void ratio")
fig_t.tight_layout()
fig_t.savefig(f"{prefix}_tau_e.png", dpi=110)
