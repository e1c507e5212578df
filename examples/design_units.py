"""Physical units: the paper's two estimates (Lady's Mantle, HEMA posts of Mock et al.) recomputed
from their formulas, and where the printed numbers do not follow.

Run: python examples/design_units.py [--out DIR]
"""

import argparse
import math
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jaxhair import units  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--out", default=str(Path(__file__).resolve().parent))
out = Path(ap.parse_args().out)
out.mkdir(parents=True, exist_ok=True)

for est in (units.ladys_mantle_estimate(), units.hema_posts_estimate()):
    print(f"== {est.name}")
    print(
        "   inputs :",
        ", ".join(
            f"{k} = {v:g}" if not isinstance(v, str) else f"{k} = {v}"
            for k, v in est.inputs.items()
        ),
    )
    print("   printed:", ", ".join(f"{k} = {v:g}" for k, v in est.printed.items()))
    for k, v in est.values.items():
        print(f"   {k:42s} {v:.4g}")
    print("   verdict:", est.verdict)
    print()

# A small worked example in both directions (SI).
E, a, gamma, L, Dy = 2.0e6, 15e-6, 0.072, 0.8e-3, 120e-6
w = float(units.flexibility(E, a, gamma, L, Dy, "round"))
print(f"round hairs E = {E:g} Pa, a = {a:g} m, L = {L:g} m, Dy = {Dy:g} m, gamma = {gamma:g} N/m:")
print(
    f"   w = sqrt(gamma Dy / K) L = {w:.4f};  w0 = sqrt(L/Dx) at Dx = Dy: "
    f"{float(units.critical_flexibility(L, Dy)):.4f}"
)
print(
    f"   E for w = 2: {float(units.youngs_modulus_for_flexibility(2.0, a, gamma, L, Dy)):.4g} Pa;"
    f"  L for w = 2: {float(units.hair_length_for_flexibility(2.0, E, a, gamma, Dy)):.4g} m"
)

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
D = np.geomspace(0.1e-6, 2e-3, 200)
lm = units.ladys_mantle_estimate().values
ax1.loglog(
    D * 1e6,
    units.paper_modulus_estimate(0.07, D, 1e-3, 10e-6),
    label=r"$\gamma D^2 L/a^4$ (printed form)",
)
ax1.loglog(
    D * 1e6,
    4 / math.pi * units.paper_modulus_estimate(0.07, D, 1e-3, 10e-6),
    "--",
    label=r"$4\gamma D^2 L/(\pi a^4)$ ($w = w_0$, $K=\pi E a^4/4$)",
)
ax1.axhline(100e6, color="0.5", lw=0.8)
ax1.axvline(20, color="red", lw=0.8, ls=":", label="D = 2a (hairs touch)")
ax1.plot([0.5], [lm["E_printed_formula_at_printed_D"]], "kx", ms=8, label="printed D = 0.5 um")
ax1.plot([lm["D_for_E_printed_formula"] * 1e6], [100e6], "ko", label="D giving 100 MPa")
ax1.set_xlabel("spacing D = Dx = Dy (um)")
ax1.set_ylabel("E for w = w0 (Pa)")
ax1.set_title("Lady's Mantle: L = 1 mm, a = 10 um")
ax1.legend(fontsize=7)

hp = units.hema_posts_estimate().values
Ls = np.linspace(100e-6, 1000e-6, 100)
ax2.plot(
    Ls * 1e6,
    units.flexibility(0.5e6, 100e-6, 0.07, Ls, 500e-6, "square"),
    label=r"3D: $\sqrt{\gamma D_y/K}\,L$, $D_y = d$",
)
ax2.plot(
    Ls * 1e6,
    units.flexibility_sheet(0.5e6, 100e-6, 0.07, Ls),
    "--",
    label=r"wall of thickness a: $K' = E a^3/12$",
)
ax2.plot(
    Ls * 1e6, units.critical_flexibility(Ls, 500e-6), ":", color="k", label=r"$w_0=\sqrt{L/d}$"
)
ax2.plot([500], [0.5], "kx", ms=8, label="printed w ~ 0.5")
ax2.plot([500], [hp["w_3d"]], "o", color="C0")
ax2.set_xlabel("post height L (um)")
ax2.set_ylabel("w")
ax2.set_title("HEMA posts: square a = 100 um, d = 500 um, E = 0.5 MPa")
ax2.legend(fontsize=7)
fig.tight_layout()
fig.savefig(out / "design_units.png", dpi=120)
print(f"wrote {out / 'design_units.png'}")
