"""The most hydrophilic suspendable material: minimise the cusp angle (the lowest theta_Y with a
metastable singlet P1) over the spacing D/L and the tilt, subject to neighbouring hairs not
touching, in 2D (vertical and tilted hairs) and 3D (Dy = 4a, a = L/32, as in the paper's Fig. 8).
optax.adam through the analytic core; each optimum is checked by a fresh analytic forward solve.

Run: python examples/design_most_hydrophilic.py [--out DIR] [--steps 80]
"""

import argparse
import math
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jaxhair import design  # noqa: E402
from jaxhair.design import _polyline  # noqa: E402  (hair polyline used by the verification)

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=str(Path(__file__).resolve().parent))
ap.add_argument("--steps", type=int, default=80)
args = ap.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
deg = math.degrees

runs = {
    "2D vertical (eq. cusp)": dict(three_d=False, tilt=False),
    "2D tilted": dict(three_d=False, tilt=True),
    "3D vertical, a/Dy = 1/4, a/L = 1/32": dict(three_d=True, tilt=False),
    "3D tilted, a/Dy = 1/4, a/L = 1/32": dict(three_d=True, tilt=True),
}
results = {}
t0 = time.perf_counter()
for name, kw in runs.items():
    t = time.perf_counter()
    r = design.most_hydrophilic(**kw, n_steps=args.steps)
    results[name] = r
    v = r.verification
    print(f"== {name} ({time.perf_counter() - t:.1f} s)")
    print(
        f"   start   : D/L = {r.path['D'][0]:.3f}, omega = {deg(r.path['omega'][0]):.1f} deg, "
        f"cusp theta_Y = {deg(r.path['theta_cusp'][0]):.2f} deg"
    )
    print(
        f"   optimum : D/L = {r.D:.4f}, omega = {deg(r.omega):.2f} deg -> cusp theta_Y = "
        f"{deg(r.theta_cusp):.2f} deg (shape angle {deg(r.theta_cusp_shape):.2f} deg) at "
        f"w = {r.w_cusp:.3f}; clearance D - x_tip - 2a/L = {r.clearance:.4f} L"
    )
    below = v["no_p1_below_cusp"]
    below = "n/a (cusp within 0.5 deg of theta_Y = 0)" if below is None else below
    closed = v["matches_closed_form_cusp"]
    print(
        f"   verified: {r.verified} (P1 just above the cusp: {v['p1_above_cusp']}; none just "
        f"below for w in [w/3.3, 3.3 w]: {below}; s0 = 0 point of boundaries.depinning_curve: "
        f"{deg(v['depinning_curve_theta_at_s0_0']):.4f} deg"
        + ("" if closed is None else f"; equals eq. cusp: {closed}")
        + f"; min hair distance {v['min_hair_distance']:.4f} L)"
    )
    if "discrete_s0" in v:
        print(
            f"   discrete solve at theta_Y = {deg(v['discrete_theta_y']):.2f} deg (0.5 deg above "
            f"the cusp in the shape angle; minimise N = {v['discrete_N']} + Hessian): "
            f"{v['discrete_state']}, s0 = {v['discrete_s0']:.5f} (analytic "
            f"{v['discrete_s0_analytic']:.5f}, equilibrium angle shift "
            f"{deg(v['discrete_theta_shift']):.3f} deg), pinned {v['discrete_pinned']}, "
            f"smallest Hessian eigenvalue {v['discrete_eig_min']:.3g}, ok {v['discrete_ok']}"
        )
    if r.three_d and deg(r.theta_cusp) < 1.0:
        print(
            "   -> in 3D with strong negative tilt the cusp reaches theta_Y ~ 0: the model holds "
            "a P1 on essentially any material (its Cassie angle stays >= 55.2 deg). "
            "boundaries.depinning_curve returns NaN there (its inverse Cassie map is NaN "
            "below the smallest reachable Cassie angle, hiding the root)."
        )
print(f"total {time.perf_counter() - t0:.1f} s")

fig, axes = plt.subplots(1, 3, figsize=(17, 5.2), gridspec_kw={"width_ratios": [1, 1, 1.4]})
for (name, r), c in zip(results.items(), ("C0", "C1", "C2", "C3"), strict=True):
    axes[0].plot(r.path["D"], np.degrees(r.path["theta_cusp"]), "-o", ms=2, color=c, label=name)
    axes[0].plot([r.D], [deg(r.theta_cusp)], "*", ms=12, color=c)
    axes[1].plot(np.degrees(r.path["theta_cusp"]), color=c, label=name)
    x, z = _polyline("P1", 0.0, r.w_cusp, r.D, r.omega)
    k = len(results) - list(results).index(name) - 1
    dz = 1.3 * k
    for j in range(3):
        axes[2].plot(x + j * r.D, z + dz, color=c, lw=1.5)
        axes[2].plot([x[-1] + j * r.D, (j + 1) * r.D], [z[-1] + dz, dz], color="royalblue", lw=1)
    axes[2].axhline(dz, color="0.7", lw=0.6)
    axes[2].text(0, dz + 0.9, f"{name}: theta_cusp = {deg(r.theta_cusp):.1f} deg", fontsize=7)
axes[0].set_xlabel("D/L")
axes[0].set_ylabel("cusp theta_Y (deg)")
axes[0].set_title("optimisation paths (stars: optima)")
axes[0].legend(fontsize=7)
axes[1].set_xlabel("Adam step")
axes[1].set_ylabel("cusp theta_Y (deg)")
axes[2].set_aspect("equal")
axes[2].set_title("cusp configurations (s0 = 0): hairs and interface", pad=14)
axes[2].set_ylim(-0.1, 1.3 * len(results))
axes[2].set_xticks([])
axes[2].set_yticks([])
fig.tight_layout()
fig.savefig(out / "design_most_hydrophilic.png", dpi=120)
print(f"wrote {out / 'design_most_hydrophilic.png'}")
