"""``jaxhair reproduce``: the paper's figures 3, 4, 6 and 8 on the default scene (D/L = 2), and
Fig. 5 from the chain dynamics of :mod:`jaxhair.dynamics`, and ``laplace.png`` (Sec. "The
effect of Laplace Pressure")."""

from __future__ import annotations

import math
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import dynamics_plot, figures, laplace, sweep  # noqa: E402
from jaxhair.params import Scene  # noqa: E402

__all__ = [
    "A_OVER_DY",
    "D",
    "DEG",
    "reproduce",
]

DEG = math.pi / 180.0
D = 2.0
A_OVER_DY = 0.25  # Fig. 8: Dy = 4a (a = L/32)

# Representative points for the profile insets: (state, theta_deg, w, omega_deg, inset bounds).
_INSETS_4A = [
    ("P1", 110.0, 2.5, 0.0, (0.70, 0.05, 0.28, 0.22)),
    ("P1", 75.0, 2.0, 0.0, (0.03, 0.70, 0.28, 0.22)),
]
_INSETS_4B = [("P2", 120.0, 2.5, 0.0, (0.70, 0.05, 0.28, 0.22))]
_INSETS_6 = [
    ("P1", 100.0, 2.0, 5.0, (0.70, 0.05, 0.28, 0.22)),
    ("P1", 80.0, 2.5, -5.0, (0.03, 0.70, 0.28, 0.22)),
]


def _log(progress, msg):
    if progress:
        print(msg, file=sys.stderr, flush=True)


def _phase_figure(name, title, datasets, insets, out_dir, params, w_max):
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for data, colour, prefix in datasets:
        figures.plot_phase_boundaries(ax, data, colour=colour, label_prefix=prefix)
    for state, theta, w, omega, bounds in insets:
        prof = figures.hair_profile_points(state, theta * DEG, w, D, omega * DEG)
        if prof is not None:
            figures.draw_profile_inset(ax, prof, bounds)
            ax.plot(theta, w, "x", color="green")
    ax.set_xlim(30, 150)
    ax.set_ylim(0, w_max)
    ax.set_title(title)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    blob = {prefix or "main": d for d, _, prefix in datasets}
    figures.write_figure(fig, out_dir, name, blob, params)
    plt.close(fig)


# Laplace figure: pressures overlaid, and the three panels of the paper's schematic at P = 0.2
# (w_B = 2.48): (state, theta_deg, w, label)
LAPLACE_P = (0.0, 0.05, 0.1, 0.2)
_LAPLACE_PANELS = [
    ("F", 120.0, 2.0, "(a) w < w_B: straight F"),
    ("F", 160.0, 2.6, "(b) w > w_B: buckled, pinned F"),
    ("P1", 120.0, 2.6, "(c) tip depinned: P"),
]


# The P1 maps under pressure: discrete sweeps (jaxhair.sweep, N = 16 segments) on this grid
# (theta [deg] x w); one compiled program serves every pressure (P is traced). ~1 s per map warm.
LAPLACE_MAP_THETA = (30.0, 177.0, 50)
LAPLACE_MAP_W = 16
LAPLACE_MAP_N = 16


def _laplace_map(P, w_max):
    """The discrete P1 metastability map at pressure ``P`` (:func:`jaxhair.sweep.sweep`)."""
    theta = np.linspace(*LAPLACE_MAP_THETA)
    w = np.linspace(w_max / LAPLACE_MAP_W, w_max, LAPLACE_MAP_W)
    v = sweep.sweep(
        Scene("P1"), theta * DEG, w, D, discrete=True, n_segments=LAPLACE_MAP_N, pressure=P,
        progress=False,
    )  # fmt: skip
    keys = ("partial_metastable", "suspended_metastable", "s0", "outcome")
    return {"theta_deg": theta, "w": w, **{k: np.asarray(v["discrete_" + k]) for k in keys}}


def _laplace_figure(out_dir, w_max=3.0):
    """Fig. 4a's P1 diagram at each pressure overlaid: at P = 0 the analytic boundaries, at
    P > 0 the edges of the discrete P1-metastable region (dashed) and the F lines of
    jaxhair.laplace (F -> P by tip depinning, 90 + beta below w_B, the buckling flexibility
    w_B); insets: discrete states under P = 0.2 for the schematic's three panels."""
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    base = figures.phase_boundaries(D=D, state="P1")
    figures.plot_phase_boundaries(ax, base, colour="black", label_prefix="P = 0: ")
    ws = np.linspace(w_max / 150, w_max, 150)
    blob = {"P0": base}
    colours = ("black", "tab:blue", "tab:orange", "tab:red")
    for P, col in zip(LAPLACE_P, colours, strict=True):
        th = np.asarray(laplace.depinning_theta(w=ws, P=P, D=D, omega=0.0)) / DEG
        ax.plot(th, ws, color=col, lw=1.2, label=f"P = {P:g}: F->P (tip depinning)")
        wb = float(laplace.buckling_w(P, D))
        if wb < w_max:
            ax.axhline(wb, color=col, ls=":", lw=1.0, label=f"P = {P:g}: w_B = {wb:.3f}")
        blob[f"P={P:g}"] = {"F->P (tip depinning)": np.stack([th, ws], 1), "buckling_w": wb}
        if P > 0:
            m = _laplace_map(P, w_max)
            region = m["partial_metastable"].astype(float)
            ax.contour(m["theta_deg"], m["w"], region, levels=[0.5], colors=[col],
                       linestyles="--", linewidths=1.0)  # fmt: skip
            ax.plot([], [], color=col, ls="--", lw=1.0, label=f"P = {P:g}: P1 metastable edge")
            blob[f"P={P:g}"]["discrete_map"] = m
    panels = {}
    for i, (state, theta, w, label) in enumerate(_LAPLACE_PANELS):
        prof = figures.pressure_profile_points(state, theta * DEG, w, D, 0.0, 0.2)
        bounds = (0.02 + 0.33 * i, 1.04, 0.30, 0.2)
        inset = figures.draw_profile_inset(ax, prof, bounds)
        inset.set_title(
            f"{label}\n{prof['state']}, metastable {prof['metastable']}", fontsize=6, pad=1
        )
        ax.plot(theta, w, "x", color="green")
        panels[label] = {"s0": prof["s0"], "psi_tip_deg": prof["psi_tip"] / DEG}
        panels[label].update(state=prof["state"], metastable=prof["metastable"])
    ax.set_xlim(30, 180)
    ax.set_ylim(0, w_max)
    ax.set_title(
        "Laplace pressure, D/L = 2: P1 diagram at P = 0 (analytic) and P > 0 (discrete, "
        f"N = {LAPLACE_MAP_N}, dashed); F lines at each P",
        fontsize=7,
        pad=95,
    )
    ax.legend(fontsize=5, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    params = {
        "D": D,
        "pressures": list(LAPLACE_P),
        "panels_pressure": 0.2,
        "panels": panels,
        "map_grid": {
            "theta_deg": list(LAPLACE_MAP_THETA),
            "n_w": LAPLACE_MAP_W,
            "n_segments": LAPLACE_MAP_N,
        },
        "source": "analytic P1 boundaries at P = 0, discrete P1 maps (jaxhair.sweep, pressure "
        "model) at P > 0, jaxhair.laplace F lines, discrete states (jaxhair.suspended / "
        "minimiser) for the panels",
    }
    figures.write_figure(fig, out_dir, "laplace", blob, params)
    plt.close(fig)


def reproduce(out_dir, progress=True):
    """Write fig3a-c, fig4a-b, fig5a-b, fig6, fig8a-b (PNG + .npz + .json) into ``out_dir``."""
    written = []
    t0 = time.perf_counter()
    for tag, theta in (("a", 90.0), ("b", 110.0), ("c", 70.0)):
        data = figures.free_energy_curves(theta, D=D)
        fig, ax = plt.subplots(figsize=(5, 3.8))
        figures.plot_free_energy_curves(ax, data, theta)
        figures.write_figure(
            fig, out_dir, f"fig3{tag}", data, {"theta_deg": theta, "D": D, "source": "analytic"}
        )
        plt.close(fig)
        written.append(f"fig3{tag}")
        _log(progress, f"[{time.perf_counter() - t0:5.0f} s] fig3{tag}")

    specs = [
        ("fig4a", "Singlet P$_1$, D/L = 2", [(dict(state="P1"), None, "")], _INSETS_4A, 3.0),
        ("fig4b", "Doublet P$_2$, D/L = 2", [(dict(state="P2"), None, "")], _INSETS_4B, 3.0),
        (
            "fig6",
            r"Inclined hairs $\Omega$ = 5$^\circ$, D/L = 2: P$_{1+}$ (black), P$_{1-}$ (blue)",
            [
                (dict(state="P1", omega_deg=5.0), "black", "P1+ "),
                (dict(state="P1", omega_deg=-5.0), "tab:blue", "P1- "),
            ],
            _INSETS_6,
            3.0,
        ),
        (
            "fig8a",
            "3D singlet, Dx = 2L, Dy = 4a, a = L/32",
            [(dict(state="P1", a_over_dy=A_OVER_DY, w_max=6.0), None, "")],
            [],
            6.0,
        ),
        (
            "fig8b",
            "3D doublet, Dx = 2L, Dy = 4a, a = L/32",
            [(dict(state="P2", a_over_dy=A_OVER_DY, w_max=6.0), None, "")],
            [],
            6.0,
        ),
    ]
    for name, title, kws, insets, w_max in specs:
        datasets = [(figures.phase_boundaries(D=D, **kw), c, pre) for kw, c, pre in kws]
        params = {"D": D, "scenes": [kw for kw, _, _ in kws], "source": "analytic boundaries"}
        _phase_figure(name, title, datasets, insets, out_dir, params, w_max)
        written.append(name)
        _log(progress, f"[{time.perf_counter() - t0:5.0f} s] {name}")
    for name, omega in (("fig5a", 0.0), ("fig5b", 5.0)):  # dynamics from F (jaxhair.dynamics)
        dynamics_plot.fig5(out_dir, name, omega)
        written.append(name)
        _log(progress, f"[{time.perf_counter() - t0:5.0f} s] {name}")
    _laplace_figure(out_dir)
    written.append("laplace")
    _log(progress, f"[{time.perf_counter() - t0:5.0f} s] laplace")
    return written
