"""Paper Fig. 4: phase diagrams of the singlet (a) and doublet (b) for D/L = 2, with the
boundaries solved from their equations and the metastability map from an analytic sweep.

Run: python examples/fig4_phase_diagrams.py [--out DIR]
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import jaxhair as jh  # noqa: E402
from jaxhair.figures import phase_boundaries, plot_phase_boundaries  # noqa: E402
from jaxhair.sweep import sweep_analytic  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=".")
out = ap.parse_args().out

theta_deg = np.linspace(30, 150, 121)
w = np.linspace(0.03, 3.0, 100)
fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
for ax, state in zip(axes, ("P1", "P2"), strict=True):
    verdict = sweep_analytic(jh.Scene(state), np.radians(theta_deg), w, D=2.0, progress=False)
    ax.contourf(theta_deg, w, verdict["partial_metastable"], levels=[0.5, 1.5], colors=["#c6dbef"])
    plot_phase_boundaries(ax, phase_boundaries(state, D=2.0))
    ax.set_title(f"{state}, D/L = 2 (shaded: {state} metastable)")
    ax.set_xlim(30, 150)
    ax.set_ylim(0, 3)
print("critical point w0 =", float(jh.critical_w(2.0)), "cusp (theta, w) =", jh.cusp(2.0))
fig.savefig(f"{out}/fig4_phase_diagrams.png", dpi=120, bbox_inches="tight")
print(f"wrote {out}/fig4_phase_diagrams.png")
