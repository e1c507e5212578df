# %% [markdown]
# # Laplace pressure and dynamics
#
# Two questions beyond a flat interface: what does the pressure of a drop (P = p L / gamma > 0)
# do to the fully suspended state F, and which state does a row of hairs reach when an
# interface is gently placed on its tips (the paper's Fig. 5)?

# %%
import math
import os

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxhair as jh  # noqa: E402
from jaxhair import dynamics, dynamics_plot, laplace  # noqa: E402

jh.runtime.configure()
FIG = os.environ.get("JAXHAIR_TUTORIAL_FIGURES", "figures")
os.makedirs(FIG, exist_ok=True)
DEG = math.pi / 180.0

# %% [markdown]
# ## F under pressure
#
# Each tip carries the vertical load P D of its two arcs. Vertical hairs stay straight until
# Euler's buckling flexibility w_B = (pi/2) / sqrt(P D), and the arcs' angle beta moves the F
# lines: F depins (F -> C) below theta = 90 deg + beta.

# %%
D = 2.0
for P in (0.05, 0.2, 0.5):
    print(
        f"P = {P:4.2f}: beta = {float(laplace.beta(P, D)) / DEG:5.2f} deg, "
        f"w_B = {float(laplace.buckling_w(P, D)):.3f}, "
        f"F -> C below {float(laplace.f_collapse_theta(P, D)) / DEG:.2f} deg"
    )
ws = jnp.linspace(0.5, 4.0, 36)
tips = laplace.psi_tip(w=ws, P=0.2, D=D, omega=0.0)
fig, ax = plt.subplots(figsize=(5, 3.2))
ax.plot(ws, np.degrees(np.asarray(tips)))
ax.axvline(float(laplace.buckling_w(0.2, D)), ls="--", c="k", lw=0.8)
ax.set_xlabel("w")
ax.set_ylabel("tip angle of F [deg]")
ax.set_title("F at P = 0.2, D/L = 2: buckled past w_B")
fig.tight_layout()
fig.savefig(f"{FIG}/pressure_tip.png", dpi=110)

# %% [markdown]
# ![The tip angle of F under pressure](figures/pressure_tip.png)
#
# ## Dynamics: Fig. 5 in small
#
# An interface placed in F at theta = 90 deg, w = 0.98, D/L = 2 (F is unstable there) on a
# periodic row of 8 hairs, relaxed by the overdamped flow of the chain energy (diffrax), with a
# little seeded noise. Vertical hairs end in a mixture of P1 and U, tilted ones in uniform P1.

# %%
runs = {}
for omega in (0.0, 5.0):
    p = jh.HairParams(theta=math.pi / 2, w=0.98, D=2.0, omega=omega * DEG)
    flow = dynamics.simulate(p, n_hairs=8, seeds=[0, 1])
    runs[omega] = (flow, p, dynamics.summary(flow, p, [0, 1]))
    for r in runs[omega][2]["runs"]:
        print(f"tilt {omega:3.1f} deg, seed {r['seed']}: {' '.join(r['gap_states'])}")
flow, p, out = runs[5.0]
fig = dynamics_plot.plot_final_chains(flow, p, out, title="tilt 5 deg")
fig.savefig(f"{FIG}/dynamics_tilted.png", dpi=110)

# %% [markdown]
# ![Final states of the tilted row](figures/dynamics_tilted.png)
