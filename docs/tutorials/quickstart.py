# %% [markdown]
# # Quick start: one point, one phase map, one derivative
#
# A drop on a row of elastic hairs of flexibility w = 1.5 at spacing D/L = 2, on a material of
# Young angle theta_Y = 70 deg. We find the singlet P1 exactly and with the discrete minimiser,
# draw where P1 is metastable in the (theta_Y, w) plane, and differentiate the equilibrium.

# %%
import os

import jax

jax.config.update("jax_enable_x64", True)  # jaxhair never enables float64 itself

import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxhair as jh  # noqa: E402

jh.runtime.configure()  # compile cache, synchronous CPU dispatch
FIG = os.environ.get("JAXHAIR_TUTORIAL_FIGURES", "figures")
os.makedirs(FIG, exist_ok=True)

# %% [markdown]
# ## One point, exactly
#
# `jh.equilibria` returns every interior equilibrium s0 of the free energy F(s0), with its
# stability (d theta_eq / d s0 > 0) and whether the interface stays pinned at the tip.

# %%
scene = jh.Scene("P1")
p = jh.make_params(theta=jnp.radians(70.0), w=1.5, D=2.0)
eq = jh.equilibria(scene, p)
ok = np.asarray(eq.valid)
print("s0      ", np.asarray(eq.s0)[ok])
print("stable  ", np.asarray(eq.stable)[ok])
print("pinned  ", np.asarray(eq.pinned)[ok])
i = int(np.argmax(np.asarray(eq.valid & eq.stable & eq.pinned)))
s_star = float(eq.s0[i])
print(f"P1 at s0 = {s_star:.5f}, energy {float(eq.energy[i]):+.6f} gamma L per hair")

# %%
s0 = jnp.linspace(0.0, 1.0, 201)
F = jh.free_energy(scene, p, s0)
fig, ax = plt.subplots(figsize=(5, 3.2))
ax.plot(s0, F)
ax.plot([s_star], [float(eq.energy[i])], "o", label="metastable P1")
ax.set_xlabel("s0 (contact point on the neighbour, units of L)")
ax.set_ylabel("F(s0) [gamma L per hair]")
ax.legend()
fig.tight_layout()
fig.savefig(f"{FIG}/quickstart_energy.png", dpi=110)

# %% [markdown]
# ![F(s0) at theta_Y = 70 deg, w = 1.5, D = 2](figures/quickstart_energy.png)
#
# ## The same point with the discrete rod
#
# `jh.minimise.minimise` minimises the discrete energy (N segments, L-BFGS) at a batch of
# points; the result says whether it converged, in which state, and why not where it did not.
# The error against the exact s0 is O(1/N^2).

# %%
mesh = jh.mesh(32)
res = jh.minimise.minimise(scene, p, mesh, s0=s_star)
print("converged", bool(res.converged), " state", jh.state_name(res.state))
print(f"discrete s0 {float(res.s0):.5f}   exact {s_star:.5f}")

# %% [markdown]
# ## A phase map
#
# `jh.analytic_verdict_grid` decides on a whole (w, theta) grid at once whether a stable,
# pinned P1 exists (vmapped over the grid: one compiled program).

# %%
thetas = jnp.radians(jnp.linspace(20.0, 160.0, 71))
ws = jnp.linspace(0.2, 3.0, 57)
v = jh.analytic_verdict_grid(scene, jh.HairParams(theta=thetas, w=ws, D=2.0))
fig, ax = plt.subplots(figsize=(5, 3.6))
ax.pcolormesh(
    np.degrees(thetas), ws, np.asarray(v.partial_metastable), shading="nearest", cmap="Blues"
)
ax.plot([70.0], [1.5], "r*", ms=10)
ax.set_xlabel("theta_Y [deg]")
ax.set_ylabel("w")
ax.set_title("metastable P1 (blue), D/L = 2")
fig.tight_layout()
fig.savefig(f"{FIG}/quickstart_phase.png", dpi=110)

# %% [markdown]
# ![Where P1 is metastable](figures/quickstart_phase.png)
#
# ## One derivative
#
# The exact core is differentiable in every input. The energy at fixed s0 by plain autodiff;
# the equilibrium's own derivative by the implicit function theorem: s0(theta) solves
# theta_eq(s0) = theta, so d s0 / d theta = 1 / (d theta_eq / d s0), positive on a stable
# branch (eq. stabilityYoung). `jaxhair.design.equilibrium_sensitivity` does this for every
# equilibrium and every input at once, with fold flags.

# %%
dF_dw = jax.grad(lambda w: jh.free_energy(scene, jh.HairParams(p.theta, w, 2.0), s_star))(1.5)
print(f"dF/dw at fixed s0: {float(dF_dw):+.6f}")
slope = jax.grad(lambda s: jh.theta_eq(scene, p, s))(s_star)
print(f"d theta_eq / d s0 = {float(slope):+.4f} rad: d s0 / d theta_Y = {1 / float(slope):+.5f}")
