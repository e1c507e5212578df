# %% [markdown]
# # Design walk-through: from a material to hairs that hold a drop
#
# A polymer of Young's modulus E = 2 MPa with a Young angle of 70 deg against water
# (hydrophilic: a flat sheet of it is wetted). Which hair length, spacing and tilt keep a drop
# suspended on a metastable singlet P1, as far as possible from every boundary of its window?
# Units first, then an optax design on the exact core, then its verification.

# %%
import math
import os

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import jaxhair as jh  # noqa: E402
from jaxhair import design, units  # noqa: E402

jh.runtime.configure()
FIG = os.environ.get("JAXHAIR_TUTORIAL_FIGURES", "figures")
os.makedirs(FIG, exist_ok=True)
DEG = math.pi / 180.0

# %% [markdown]
# ## Units to w and back
#
# Round hairs of radius a in a square array of spacing Dy: the flexibility is
# w = sqrt(gamma Dy / K) L with K = E pi a^4 / 4 (`jaxhair.units`).

# %%
E, a, gamma, Dy = 2.0e6, 15e-6, 0.072, 120e-6
L = 0.8e-3
w = float(units.flexibility(E, a, gamma, L, Dy, "round"))
print(f"L = {L * 1e3:.2f} mm gives w = {w:.3f}")
L_15 = float(units.hair_length_for_flexibility(1.5, E, a, gamma, Dy))
print(f"w = 1.5 needs L = {L_15 * 1e3:.3f} mm")

# %% [markdown]
# ## An optax design
#
# `design.robust_suspension` maximises the margin (in theta_Y) between the material's angle and
# the nearest boundary of the P1 window, over w, D and the tilt, with Adam on the exact core's
# implicit derivatives. A short run (the converged one is `examples/design_robust_suspension.py`):

# %%
rs = design.robust_suspension(70 * DEG, n_steps=12, learning_rate=0.05)
path = rs.path
print(f"w = {rs.w:.3f}, D/L = {rs.D:.3f}, tilt = {rs.omega / DEG:.1f} deg")
print(
    f"P1 window: {rs.window.theta_lo / DEG:.1f} .. {rs.window.theta_hi / DEG:.1f} deg, "
    f"margin {rs.window.margin / DEG:.1f} deg"
)
fig, ax = plt.subplots(figsize=(5, 3.2))
ax.plot(path["margin"] / DEG, "o-")
ax.set_xlabel("Adam step")
ax.set_ylabel("margin [deg]")
fig.tight_layout()
fig.savefig(f"{FIG}/design_margin.png", dpi=110)

# %% [markdown]
# ![The margin along the Adam path](figures/design_margin.png)
#
# ## Its verification
#
# Every design is checked by fresh forward solves at the optimum: the analytic equilibria at
# theta_Y, the sweep verdicts just inside and outside the window, the hairs' clearance, and a
# discrete minimisation at N = 128 with its Hessian.

# %%
v = rs.verification
print("verified:", rs.verified)
for key in ("equilibrium_matches_design", "verdict_agrees", "hairs_clear", "discrete_ok"):
    print(f"  {key:28s} {v[key]}")
print(f"  discrete s0 error          {v['discrete_s0_error']:.2e}")
lam = 1e-3  # an elastocapillary length of 1 mm gives the physical sizes
L_mm, spacing_mm = rs.w * lam * 1e3, rs.D * rs.w * lam * 1e3
print(f"with lambda = 1 mm: L = {L_mm:.2f} mm, spacing = {spacing_mm:.2f} mm")
