"""Paper Fig. 8: the 3D array (Dx = 2L, Dy = 4a, a = L/32), through the Cassie angle in the shape
and the anti-Cassie angle in the pinning test. Prints theta_Y at theta_C = 90 deg (about 57 deg).

Run: python examples/fig8_three_d.py [--out DIR]
"""

import argparse
import math

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import jaxhair as jh  # noqa: E402
from jaxhair.figures import phase_boundaries, plot_phase_boundaries  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=".")
out = ap.parse_args().out

a_over_dy = 0.25
print(
    "theta_Y at theta_C = 90 deg:",
    math.degrees(float(jh.young_from_cassie(math.pi / 2, a_over_dy))),
)
fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
for ax, state in zip(axes, ("P1", "P2"), strict=True):
    data = phase_boundaries(state, D=2.0, a_over_dy=a_over_dy, w_max=6.0)
    plot_phase_boundaries(ax, data)
    ax.set_title(f"3D {state}: Dx = 2L, Dy = 4a, a = L/32")
    ax.set_xlim(20, 150)
    ax.set_ylim(0, 6)
fig.savefig(f"{out}/fig8_three_d.png", dpi=120, bbox_inches="tight")
print(f"wrote {out}/fig8_three_d.png")
