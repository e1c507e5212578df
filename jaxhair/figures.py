"""Data and matplotlib drawings for the paper's figures (all from the analytic core).

Each ``*_data`` function returns plain numpy arrays (degrees for angles, for plotting and saving);
each ``plot_*`` function draws such data on a matplotlib Axes. :func:`write_figure` saves a PNG with
its data (.npz) and a JSON side file of parameters.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxhair
from jaxhair import analytic, boundaries, discrete, programs, stability, stored, suspended
from jaxhair import pressure as pr
from jaxhair.params import HairParams, Scene

DEG = math.pi / 180.0
FIG3_WS = (0.25, 1 / math.sqrt(2), 1.25, 1.75, 2.25)
FIG3_COLOURS = ("red", "orange", "green", "blue", "magenta")


# ---------------------------------------------------------------- Fig. 3: F(s0)


def free_energy_curves(theta_deg, ws=FIG3_WS, D=2.0, n_s0=201):
    """F(s0) of P1 at one Young angle for several w (paper Fig. 3), with the pinning test at
    each s0 (alpha - psi_tip < theta) so depinned parts can be drawn dotted."""
    scene = Scene("P1")
    s0 = np.linspace(0.0, 1.0, n_s0)
    w = jnp.asarray(ws)[:, None]
    p = HairParams(theta=jnp.asarray(theta_deg * DEG), w=w, D=jnp.asarray(D))
    energy = np.asarray(analytic.free_energy(scene, p, jnp.asarray(s0)[None, :]))
    sh = analytic.shape_fixed_s0(scene, p, jnp.asarray(s0)[None, :])
    pinned = np.asarray(sh.alpha - sh.psi_tip < theta_deg * DEG)
    return {"s0": s0, "w": np.asarray(ws), "energy": energy, "pinned": pinned}


def plot_free_energy_curves(ax, data, theta_deg):
    """Draw F(s0) for each w of ``data`` (pinned parts solid, paper Fig. 3) on ``ax`` at the
    contact angle ``theta_deg`` [deg]."""
    for i, (w, colour) in enumerate(zip(data["w"], FIG3_COLOURS, strict=False)):
        e, pin = data["energy"][i], data["pinned"][i]
        ax.plot(data["s0"], np.where(pin, e, np.nan), color=colour, label=f"w = {w:.3g}")
        ax.plot(data["s0"], np.where(pin, np.nan, e), color=colour, ls=":")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("$s_0 / L$")
    ax.set_ylabel(r"$\mathcal{F} / \gamma L$")
    ax.set_title(rf"P$_1$, $\theta_Y$ = {theta_deg:g}$^\circ$, D/L = 2 (dotted: depinned)")
    ax.legend(fontsize=8)


# ---------------------------------------------------------------- phase boundaries


def _deg(x):
    return np.degrees(np.asarray(x))


def _curve_points(curve):
    ok = np.asarray(curve.valid)
    return np.stack([_deg(curve.theta)[ok], np.asarray(curve.w)[ok]], axis=1)


def _boundary_program(state, three_d, n):
    """Every boundary curve of one state as one traced function of (D, omega, a_over_dy, w_max),
    for a stored program (:func:`jaxhair.programs.run_stored`): a new process then neither
    traces nor compiles the boundary solvers again. Returns a dict of arrays."""
    # P1 always uses the tilted scene (omega may be 0): vertical and inclined figures then share
    # one compiled program.
    scene = Scene(state, tilted=state == "P1", three_d=three_d)

    def program(D, omega, a, w_max):
        out = {}
        theta_c, w_c, ok = boundaries.critical_point(scene, D, omega, a)
        out["critical"] = {"theta": theta_c, "w": w_c, "valid": ok}
        ws = jnp.linspace(0.02, w_max, n)
        out["P->F"] = boundaries.fold_curve(scene, ws, D, omega, a)._asdict()
        if state == "P1":
            s0 = np.concatenate([np.linspace(0.0, 0.98, n - 8), 1 - np.geomspace(0.02, 1e-4, 8)])
            depin = boundaries.depinning_curve(scene, s0, D, omega, a)
            out["P1->C (depinning)"] = depin._asdict()
            w_cusp = jnp.where(depin.valid[0], depin.w[0], 0.02)
            ws_c = jnp.linspace(w_cusp, w_max, n)
            out["P1->C (s0->0)"] = boundaries.collapse_curve(scene, ws_c, D, omega, a)._asdict()
        else:
            out["P2->U"] = boundaries.collapse_curve(scene, ws, D, 0.0, a)._asdict()
            out["U->C"] = boundaries.unzip_collapse_curve(scene, ws, a)._asdict()
        out["F unstable"] = boundaries.suspended_limit(scene, jnp.abs(omega), a)
        return out

    return program


def phase_boundaries(state="P1", D=2.0, omega_deg=0.0, a_over_dy=None, w_max=3.0, n=60):
    """Boundary curves of one state, solved from their defining equations (no grid contouring).

    Returns ``{"curves": {name: array (k, 2) of [theta_deg, w]}, "critical_point": ...,
    "cusp": ...}``. Names: ``"P->F"`` (fold), ``"P1->C (s0->0)"``, ``"P1->C (depinning)"``,
    ``"P2->U"``, ``"U->C"``, ``"F unstable"`` (below this theta F is not metastable).
    The solvers run as one stored program per (state, 2D/3D, n).
    """
    three_d = a_over_dy is not None
    a = 0.0 if a_over_dy is None else float(a_over_dy)
    args = tuple(jnp.asarray(x, float) for x in (D, omega_deg * DEG, a, w_max))
    key = f"figures.phase_boundaries/{state}/{three_d}/{n}"
    raw = programs.run_stored(key, _boundary_program(state, three_d, n), *args)
    raw = jax.tree.map(np.asarray, raw)
    out = {"curves": {}, "critical_point": None, "cusp": None}
    crit = raw.pop("critical")
    w_lo = float(crit["w"]) if bool(crit["valid"]) else 0.05
    if bool(crit["valid"]):
        out["critical_point"] = {"theta_deg": float(_deg(crit["theta"])), "w": float(crit["w"])}
    f_line = float(_deg(raw.pop("F unstable")))
    for name, curve in raw.items():
        pts = _curve_points(boundaries.Curve(**curve))
        if name == "P->F" and state == "P1":
            pts = pts[pts[:, 1] >= w_lo - 1e-12]
        out["curves"][name] = pts
    if state == "P1" and bool(raw["P1->C (depinning)"]["valid"][0]):
        depin = raw["P1->C (depinning)"]
        out["cusp"] = {"theta_deg": float(_deg(depin["theta"][0])), "w": float(depin["w"][0])}
    out["curves"]["F unstable"] = np.array([[f_line, 0.0], [f_line, w_max]])
    return out


_STYLE = {
    "P->F": dict(color="black", ls="--"),
    "P1->C (depinning)": dict(color="black", ls="--"),
    "P1->C (s0->0)": dict(color="black", ls="--"),
    "P2->U": dict(color="black", ls="--"),
    "U->C": dict(color="black", ls="-."),
    "F unstable": dict(color="red", ls="--"),
    "F->P (tip depinning)": dict(color="red", ls="-"),  # Laplace pressure (jaxhair.laplace)
}


def plot_phase_boundaries(ax, data, *, colour=None, label_prefix="", annotate=True):
    """Draw the boundary curves of ``data["curves"]`` (theta [deg] against w) on ``ax``, with
    the critical point and cusp marked where ``annotate``."""
    for name, pts in data["curves"].items():
        if len(pts) == 0:
            continue
        style = dict(_STYLE.get(name, {}))
        if colour is not None and name != "F unstable":
            style["color"] = colour
        ax.plot(pts[:, 0], pts[:, 1], lw=1.4, label=f"{label_prefix}{name}", **style)
        if annotate and len(pts) > 4:
            _arrow(ax, pts, name, style["color"])
    for key, marker in (("critical_point", "o"), ("cusp", "s")):
        if data.get(key):
            pt = data[key]
            ax.plot(pt["theta_deg"], pt["w"], marker, color=colour or "black", ms=6)
            ax.annotate(
                key.replace("_", " "),
                (pt["theta_deg"], pt["w"]),
                xytext=(6, -10),
                textcoords="offset points",
                fontsize=7,
            )
    ax.set_xlabel(r"$\theta_Y$ (deg)")
    ax.set_ylabel(r"$w = \sqrt{\gamma/K}\,L$")


_ARROW_TEXT = {
    "P->F": ("P→F", +1),
    "P1->C (depinning)": ("P₁→C", -1),
    "P1->C (s0->0)": ("P₁→C", -1),
    "P2->U": ("P₂→U", -1),
    "U->C": ("U→C", -1),
    "F unstable": ("F→P/C", -1),
    "F->P (tip depinning)": ("F→P", -1),
}


def _arrow(ax, pts, name, colour):
    """A small arrow across the curve at its middle, pointing in theta toward the state the
    transition goes to (+1: higher theta), as in the paper's captions."""
    text, direction = _ARROW_TEXT.get(name, (name, 0))
    i = len(pts) // 2
    x, y = pts[i]
    dx = 4.0 * direction
    ax.annotate(
        "",
        xy=(x + dx, y),
        xytext=(x, y),
        arrowprops=dict(arrowstyle="->", color=colour, lw=1.0),
    )
    ax.annotate(
        text, (x + dx, y), fontsize=7, color=colour, xytext=(2, 3), textcoords="offset points"
    )


# ---------------------------------------------------------------- hair profiles


def hair_profile_points(state, theta, w, D, omega=0.0, s0=None, n=120):
    """Hair and interface polylines of a periodic state, for drawing: returns ``{"hairs": [(x,
    z), ...], "interface": [(x, z), ...]}`` for three hairs. ``s0=None`` takes the stable,
    pinned equilibrium at (theta, w) if there is one (else returns None)."""
    scene = Scene(state, tilted=state == "P1")
    p = HairParams(theta=jnp.asarray(theta), w=jnp.asarray(w), D=jnp.asarray(D), omega=omega)
    if s0 is None:
        eq = stored.equilibria(scene, p)
        good = eq.stable & eq.pinned
        if not good.any():
            return None
        s0 = float(eq.s0[good][0])
    s = jnp.linspace(0.0, 1.0, n)
    psi = analytic.psi_profile(scene, p, s0, s)
    x, z = (np.asarray(a) for a in analytic.hair_curve(psi, s))
    i0 = int(np.argmin(np.abs(np.asarray(s) - s0)))
    hairs, interface = [], []
    for j in range(3):
        sign = -1.0 if (state == "P2" and j % 2) else 1.0
        hairs.append((j * D + sign * x, z))
    for j in range(3):
        xa, za = hairs[j][0][-1], z[-1]
        if state == "P1":
            xb, zb = (j + 1) * D + x[i0], z[i0]
        else:
            nxt = (j + 1) * D + (-1.0 if (j + 1) % 2 else 1.0) * x
            if j % 2 == 0:  # tips of a facing pair are joined
                xb, zb = nxt[-1], z[-1]
            else:
                xa, za, xb, zb = hairs[j][0][i0], z[i0], nxt[i0], z[i0]
        interface.append((np.array([xa, xb]), np.array([za, zb])))
    return {"hairs": hairs, "interface": interface, "s0": s0}


def pressure_profile_points(state, theta, w, D, omega=0.0, pressure=0.1, n_segments=32):
    """Hairs and interface arcs of the discrete state under a Laplace pressure, for drawing
    (same keys as :func:`hair_profile_points`, plus ``"state"``, ``"metastable"``,
    ``"psi_tip"``). ``state`` ``"F"`` is the discrete F state (jaxhair.suspended); ``"P1"`` the
    discrete minimum reached from the stable zero-pressure equilibrium (or s0 = 0.9), which may
    slide to F or C."""
    scene = Scene("P1", tilted=True, pressure=True)
    p = HairParams(
        theta=jnp.asarray(theta), w=jnp.asarray(w), D=jnp.asarray(D),
        omega=jnp.asarray(omega), a_over_dy=jnp.asarray(0.0), pressure=jnp.asarray(pressure),
    )  # fmt: skip
    if state == "F":
        mesh = suspended.f_mesh(n_segments)
        f = stored.f_state(scene, p, mesh)
        y, name, meta, psi_tip = f.y, "F", bool(f.metastable), f.psi_tip
    else:
        mesh = discrete.mesh(n_segments, n_lower=n_segments // 2)
        eq = stored.equilibria(Scene("P1", tilted=True), p)
        good = eq.stable & eq.pinned & eq.valid
        s0 = float(eq.s0[good][0]) if good.any() else 0.9
        cl, y, psi_tip = stored.discrete_point(scene, p, mesh, s0)
        name, meta = stability.state_name(cl.state), bool(cl.metastable)
    x, z, s0_found = stored.profile(scene, p, mesh, y)
    n1 = mesh.n_lower
    hairs = [(j * D + x, z) for j in range(3)]
    interface = []
    for j in range(3):
        ax_, az_ = pr.arc_points(j * D + x[-1], z[-1], (j + 1) * D + x[n1], z[n1], pressure)
        interface.append((np.asarray(ax_), np.asarray(az_)))
    return {
        "hairs": hairs,
        "interface": interface,
        "s0": float(s0_found),
        "state": name,
        "metastable": meta,
        "psi_tip": float(psi_tip),
    }


def draw_profile_inset(ax, profile, bounds):
    """Draw hairs (green) and interface (blue) in an inset axes at ``bounds`` (axes coords)."""
    inset = ax.inset_axes(bounds)
    for x, z in profile["hairs"]:
        inset.plot(x, z, color="green", lw=1.5)
    for x, z in profile["interface"]:
        inset.plot(x, z, color="royalblue", lw=1.2)
    inset.set_aspect("equal")
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_title(f"s0 = {profile['s0']:.2f}", fontsize=6, pad=1)
    return inset


# ---------------------------------------------------------------- output


def write_figure(fig, out_dir, name, data, params):
    """Save ``name.png``, ``name.npz`` (flattened data) and ``name.json`` (parameters) in
    ``out_dir``, writing each to a temporary file first so an interrupted run leaves no
    partial file behind."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    flat = {}
    _flatten(data, "", flat)
    targets = {
        ".png": lambda f: fig.savefig(f, dpi=130, bbox_inches="tight", format="png"),
        ".npz": lambda f: np.savez(f, **flat),
        ".json": lambda f: f.write(
            json.dumps(
                {"figure": name, "jaxhair_version": jaxhair.__version__, **params}, indent=2
            ).encode()
        ),
    }
    for ext, write in targets.items():
        final = out_dir / f"{name}{ext}"
        tmp = out_dir / f".{name}{ext}.tmp"
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, final)


def _flatten(obj, prefix, out):
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(v, f"{prefix}{k}/" if prefix or k else k, out)
    elif obj is None:
        return
    else:
        out[prefix.rstrip("/").replace(" ", "_")] = np.asarray(obj)


__all__ = [
    "draw_profile_inset",
    "free_energy_curves",
    "hair_profile_points",
    "pressure_profile_points",
    "phase_boundaries",
    "plot_free_energy_curves",
    "plot_phase_boundaries",
    "write_figure",
]
