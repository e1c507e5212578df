"""Paper Fig. 6: singlet boundaries for hairs inclined at Omega = 5 deg (D/L = 2): P1+ is the
signed tilt +5 deg, P1- is -5 deg. Prints the cusps, showing that P1- reaches further into the
hydrophilic region than P1+.

Run: python examples/fig6_inclined.py [--out DIR]
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import jaxhair as jh  # noqa: E402
from jaxhair.figures import phase_boundaries, plot_phase_boundaries  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=".")
out = ap.parse_args().out

fig, ax = plt.subplots(figsize=(6.4, 4.8))
for omega, colour in ((5.0, "black"), (-5.0, "tab:blue")):
    data = phase_boundaries("P1", D=2.0, omega_deg=omega)
    plot_phase_boundaries(ax, data, colour=colour, label_prefix=f"{omega:+g} deg ")
    print(f"Omega = {omega:+g} deg: cusp {data['cusp']}, critical point {data['critical_point']}")
scene = jh.Scene("P1", tilted=True)
theta = jnp.radians(jnp.array([91.0, 93.0]))
print(
    "rigid-hair P1+ contact point (eq. rigidInclined):",
    jh.rigid_inclined_s0(theta, 2.0, jnp.radians(5.0)),
)
ax.set_xlim(30, 150)
ax.set_ylim(0, 3)
fig.savefig(f"{out}/fig6_inclined.png", dpi=120, bbox_inches="tight")
print(f"wrote {out}/fig6_inclined.png")
