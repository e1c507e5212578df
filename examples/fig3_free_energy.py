"""Paper Fig. 3: reduced free energy F(s0) of the singlet for five w at theta = 90, 110, 70 deg.

Run: python examples/fig3_free_energy.py [--out DIR]
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import jaxhair as jh  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=".")
out = ap.parse_args().out

scene = jh.Scene("P1")
s0 = jnp.linspace(0.0, 1.0, 201)
ws = jnp.array([0.25, 1 / 2**0.5, 1.25, 1.75, 2.25])[:, None]
fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
for ax, theta_deg in zip(axes, (90.0, 110.0, 70.0), strict=True):
    p = jh.HairParams(theta=jnp.radians(theta_deg), w=ws, D=2.0)
    energy = jh.free_energy(scene, p, s0)  # (5, 201) in one call
    shape = jh.shape_fixed_s0(scene, p, s0)
    pinned = shape.alpha - shape.psi_tip < jnp.radians(theta_deg)  # eq. depin
    for i, w in enumerate(ws[:, 0]):
        line = ax.plot(s0, jnp.where(pinned[i], energy[i], jnp.nan), label=f"w = {w:.3g}")
        ax.plot(s0, jnp.where(pinned[i], jnp.nan, energy[i]), ":", color=line[0].get_color())
    ax.set_title(f"theta = {theta_deg:g} deg (dotted: depinned)")
    ax.set_xlabel("s0 / L")
axes[0].set_ylabel("F / (gamma L)")
axes[0].legend()
fig.savefig(f"{out}/fig3_free_energy.png", dpi=120, bbox_inches="tight")
print(f"wrote {out}/fig3_free_energy.png")
