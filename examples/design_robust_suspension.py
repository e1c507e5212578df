"""Robust suspension on a hydrophilic material: choose hair length, spacing and tilt so that the
singlet P1 on a theta_Y = 70 deg material is as far (in theta_Y) as possible from every boundary
of P1 metastability, with optax.adam through the analytic core (implicit derivatives), and draw
the optimisation path on the P1 phase diagram.

Run: python examples/design_robust_suspension.py [--out DIR] [--theta 70] [--lam 1e-3] [--steps 120]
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
from jaxhair.figures import phase_boundaries, plot_phase_boundaries  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=str(Path(__file__).resolve().parent))
ap.add_argument("--theta", type=float, default=70.0, help="Young angle of the material (deg)")
ap.add_argument("--lam", type=float, default=1e-3, help="elastocapillary length lambda (m)")
ap.add_argument("--steps", type=int, default=120)
ap.add_argument("--barrier-weight", type=float, default=0.0, help="rad per gamma L")
args = ap.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
deg = math.degrees

t0 = time.perf_counter()
res = design.robust_suspension(
    math.radians(args.theta),
    args.lam,
    n_steps=args.steps,
    learning_rate=0.05,
    barrier_weight=args.barrier_weight,
)
t1 = time.perf_counter()
win, path = res.window, res.path
kinds_lo = {0: "collapse s0->0", 1: "depinning", 2: "lower fold"}
kinds_hi = {0: "fold P1->F", 1: "depinning", 2: "F (s0->1)"}
print(
    f"theta_Y = {args.theta:g} deg, lambda = {args.lam:g} m, {args.steps} Adam steps "
    f"({t1 - t0:.1f} s incl. compilation and verification)"
)
print(
    f"start : w = {path['w'][0]:.4f}, D/L = {path['D'][0]:.4f}, omega = "
    f"{deg(path['omega'][0]):.2f} deg, margin = {deg(path['margin'][0]):.2f} deg"
)
print(f"design: w = {res.w:.4f}, D/L = {res.D:.4f}, omega = {deg(res.omega):.2f} deg")
print(f"        hair length L = {res.L * 1e3:.4f} mm, spacing = {res.spacing * 1e3:.4f} mm")
print(
    f"        P1 at s0 = {float(win.s_star):.4f}; window theta_Y in "
    f"({deg(float(win.theta_lo)):.2f}, "
    f"{deg(float(win.theta_hi)):.2f}) deg: lower end {kinds_lo[int(win.lo_kind)]}, upper end "
    f"{kinds_hi[int(win.hi_kind)]}"
)
print(
    f"        margin = {deg(float(win.margin)):.2f} deg (soft-min), barrier P1 -> C = "
    f"{float(win.barrier):.4f} gamma L, clearance = {float(win.clearance):.4f} L"
)
v = res.verification
print("fresh analytic forward solve at the optimum:")
print(
    f"   equilibria (stable, pinned) s0 = {v['equilibria_s0_stable_pinned']} "
    f"(matches design: {v['equilibrium_matches_design']})"
)
print(
    f"   sweep verdict at theta = {np.round(v['verdict_thetas_deg'], 2).tolist()} deg: "
    f"{v['verdict_partial_metastable']} (expected {v['verdict_expected']})"
)
print(f"   barrier from analytic.free_energy: {v['barrier_forward']:.6f} gamma L")
print(
    f"   min hair-to-hair distance {v['min_hair_distance']:.4f} L, tip above contact: "
    f"{v['tip_above_contact']}"
)
print(
    f"fresh discrete solve (jaxhair.minimise, N = {v['discrete_N']}, + Hessian of "
    f"jaxhair.implicit): {v['discrete_state']}, converged {v['discrete_converged']}, "
    f"s0 = {v['discrete_s0']:.5f} (|error| {v['discrete_s0_error']:.1e}, equilibrium angle "
    f"shift {deg(v['discrete_theta_shift']):.1e} deg), pinned "
    f"{v['discrete_pinned']}, smallest Hessian eigenvalue {v['discrete_eig_min']:.3g}, "
    f"d theta_eq/d s0 = {v['discrete_dtheta_eq_ds0']:.4f}, fold flag {v['discrete_near_fold']}"
)
print(f"   verified: {res.verified}")

# ---- figure: the path on the phase diagram of the final design, and the histories
data = phase_boundaries("P1", D=res.D, omega_deg=deg(res.omega), w_max=4.0, n=50)
fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), gridspec_kw={"width_ratios": [1.6, 1, 1]})
ax = axes[0]
plot_phase_boundaries(ax, data, annotate=False)
steps = np.arange(len(path["w"]))
th = args.theta
ax.scatter(
    np.full_like(path["w"], th),
    path["w"],
    c=steps,
    cmap="viridis",
    s=10,
    zorder=5,
    label="design (theta_Y, w) along the path",
)
ax.plot(np.degrees(path["theta_lo"]), path["w"], color="tab:orange", lw=1, label="window ends")
ax.plot(np.degrees(path["theta_hi"]), path["w"], color="tab:orange", lw=1)
ax.plot([th], [path["w"][0]], "ks", ms=6, label="start")
ax.plot([th], [res.w], "r*", ms=14, label="optimum")
ax.annotate(
    "",
    xy=(deg(float(win.theta_lo)), res.w),
    xytext=(th, res.w),
    arrowprops=dict(arrowstyle="<->", color="red"),
)
ax.set_xlim(0, 160)
ax.set_ylim(0, 4.0)
ax.set_title(f"P1 boundaries at the optimum: D/L = {res.D:.3f}, omega = {deg(res.omega):.1f} deg")
ax.legend(fontsize=7, loc="lower right")
ax = axes[1]
ax.plot(np.degrees(path["margin"]), label="margin (deg)")
ax.plot(np.degrees(path["theta_lo"]), label="theta_lo (deg)")
ax.plot(np.degrees(path["theta_hi"]), label="theta_hi (deg)")
ax.set_xlabel("Adam step")
ax.legend(fontsize=8)
ax2 = ax.twinx()
ax2.plot(path["barrier"], "k:", label="barrier (gamma L)")
ax2.legend(fontsize=8, loc="lower right")
ax = axes[2]
ax.plot(path["w"], label="w = L/lambda")
ax.plot(path["D"], label="D/L")
ax.plot(np.degrees(path["omega"]) / 10, label="omega / 10 deg")
ax.plot(path["clearance"], label="clearance (L)")
ax.set_xlabel("Adam step")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out / "design_robust_suspension.png", dpi=120)
print(f"wrote {out / 'design_robust_suspension.png'} ({time.perf_counter() - t0:.1f} s in all)")
