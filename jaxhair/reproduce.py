"""``jaxhair reproduce``: the paper's figures 3, 4, 6 and 8 on the default scene (D/L = 2), and
Fig. 5 from the chain dynamics of :mod:`jaxhair.dynamics`, and ``laplace.png`` (Sec. "The
effect of Laplace Pressure"); beyond the paper, ``drop.png`` and ``hysteresis.png`` (a finite
drop on a row of tilted hairs and its hysteresis loop, :mod:`jaxhair.drop`)."""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import contourpy
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair import (  # noqa: E402
    discrete,
    drop,
    drop_plot,
    dynamics_plot,
    figures,
    laplace,
    minimise,
    stability,
    sweep,
)
from jaxhair.params import HairParams, Scene  # noqa: E402

__all__ = [
    "A_OVER_DY",
    "D",
    "DEG",
    "DROP_SCENE",
    "LAPLACE_BATCH",
    "LAPLACE_EDGE_TOL",
    "LAPLACE_GRID_THETA",
    "LAPLACE_GRID_W",
    "LAPLACE_P",
    "edge_polylines",
    "laplace_edges",
    "laplace_verdict",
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
    ("F", 120.0, 2.0, "(a) w < w$_B$: straight F"),
    ("F", 160.0, 2.6, "(b) w > w$_B$: buckled, pinned F"),
    ("P1", 120.0, 2.6, "(c) tip depinned: P"),
]

# ---------------------------------------------------------------- P1-metastable edges under P
#
# The discrete P1 verdict under pressure is jaxhair.sweep's (discrete=True, N = 16 segments,
# mesh n_lower = N/2, minimised from stability.DEFAULT_STARTS and the F state, classified by
# Hessian, KKT and Gibbs tests, best over the starts): `partial_metastable`. Its edges are
# solved as curves by :func:`laplace_edges` (why this way: its docstring).
LAPLACE_MAP_N = 16
# the coarse grid of laplace_edges: (theta_deg lo, hi, n), (w lo, hi, n): 4 deg x 0.214 in w;
# 38 x 14 points at each of the three pressures fill two calls of LAPLACE_BATCH points
LAPLACE_GRID_THETA = (30.0, 178.0, 38)
LAPLACE_GRID_W = (3.0 / 14, 3.0, 14)
# each edge point is refined until its bracket is at most this wide (deg, w), so it lies
# within half of that of a flip of the verdict: under a pixel of laplace.png (~0.23 deg and
# ~0.006 in w). From the grid's 4 deg and 0.214 two rounds reach it when the ~150 brackets
# of the three pressures get 5 points each (36-fold).
LAPLACE_EDGE_TOL = (0.15, 0.008)
# points per verdict call: the grid and every refinement round go in calls of this many
# points, so that all of them run one compiled minimiser / classification / F-state program
LAPLACE_BATCH = 800


def laplace_verdict(theta_deg, w, P, *, batch=LAPLACE_BATCH):
    """The discrete P1 verdict under pressure at arbitrary points (arrays, broadcast):
    exactly the verdict of :func:`jaxhair.sweep.sweep` with ``discrete=True, n_segments=16,
    pressure=P`` on a grid (the same function of jaxhair.sweep with the same scene, mesh,
    starts, options and end tolerance), in calls of ``batch`` points (padded by repeating the
    last one). Returns the fields of :class:`jaxhair.stability.DiscreteVerdict` as numpy
    arrays of the points' shape."""
    dtype = np.dtype(jnp.result_type(float))  # as sweep.sweep's arrays
    theta_deg, w, P = np.broadcast_arrays(*(np.asarray(x, dtype) for x in (theta_deg, w, P)))
    shape, n = theta_deg.shape, theta_deg.size
    m = max(-(-n // batch), 1) * batch

    def pad(a):
        a = a.ravel()
        return np.concatenate([a, np.repeat(a[-1:], m - n)]) if n else np.ones(m, dtype)

    th, ww, pp = pad(theta_deg * DEG), pad(w), pad(P)
    # sweep.sweep's configuration of a discrete sweep under pressure (its defaults)
    scene = Scene("P1", tilted=True, pressure=True)
    mesh = discrete.mesh(LAPLACE_MAP_N, n_lower=LAPLACE_MAP_N // 2)
    opts = dataclasses.replace(minimise.default_options(), hessian_check="none", end_tol=1e-8)
    dev = sweep.device_mesh()
    spacing, zero = np.full(batch, D, dtype), np.zeros(batch, dtype)
    parts = []
    for i in range(0, m, batch):
        s = slice(i, i + batch)
        p = HairParams(th[s], ww[s], spacing, zero, zero, pp[s])
        dv, _ = sweep._discrete_verdicts(  # noqa: SLF001 - the sweep's verdict itself
            scene, mesh, opts, stability.DEFAULT_STARTS, 1e-8, dev, p
        )
        parts.append(dv)
    return {
        k: np.concatenate([np.asarray(getattr(v, k)) for v in parts])[:n].reshape(shape)
        for k in stability.DiscreteVerdict._fields
    }


_KEEP = ("reason", "state", "s0", "min_eigenvalue")


def laplace_edges(
    pressures,
    *,
    theta_grid=LAPLACE_GRID_THETA,
    w_grid=LAPLACE_GRID_W,
    tol=LAPLACE_EDGE_TOL,
    batch=LAPLACE_BATCH,
    max_rounds=12,
):
    """Edges of the discrete P1-metastable region at each pressure, solved as curves.

    What is solved. The edge is where the discrete verdict ``partial_metastable``
    (:func:`laplace_verdict`, jaxhair.sweep's) changes. That verdict is the best over six
    minimisations of a classification with a precedence of reasons, so different continuous
    quantities end it on different stretches of the edge (the reason code of the outside point,
    ``reason_out``, tells which): on the hydrophobic side the interior minimum ends at a fold
    (its smallest Hessian eigenvalue falls like a square root, and beyond it there is no
    minimum whose eigenvalue could be evaluated: every start slides to F, UPPER_BOUND); on the
    hydrophilic side at large w its contact point reaches s0 = 0 (the minimum becomes C,
    LOWER_BOUND); at small w the tip depins (the Gibbs margin theta - (alpha - psi_tip)
    changes sign, DEPINNED). So the root is sought of the verdict itself, by multisection: no
    model of which quantity decides is needed, no margin is interpolated, and every edge point
    is the midpoint of a bracket whose two ends were evaluated and differ (inside True, outside
    False): within half the bracket (``tol``) of a flip of the verdict.

    Method (marching squares with solved vertices). The verdict is computed on a coarse grid
    (``theta_grid`` x ``w_grid``). Every grid edge whose two ends differ holds a flip: along a
    grid row it is a root in theta at that w, along a grid column a root in w at that theta
    (the latter resolve the stretches nearly parallel to the theta axis: the bottom of the
    region and its tip, which roots in theta at fixed w would sample badly or miss). Each such
    bracket is refined by multisection along its grid line, all brackets of all pressures in
    one batch per round (as many points per bracket as fill ``batch``; each round keeps the
    first flip from the inside end) until it is narrower than ``tol`` (deg for rows, w for
    columns). The curve joins these points in the order marching squares gives the grid edges
    (contourpy on the grid verdict, whose vertices are the edges' midpoints): each drawn
    vertex is a solved edge point, each segment a chord inside one grid cell. A curve ends
    where it leaves the grid (the region goes on beyond the figure); nothing is drawn where
    the grid holds no flip, and no point is interpolated across.

    Why not contour a continuous margin on a finer grid: no single continuous quantity gives
    the verdict (above), and a contour of an interpolated margin would not be a point where the
    verdict itself was seen to change.

    Returns ``{P: {...}}`` with numpy arrays over the brackets: ``theta_deg``, ``w`` (the
    edge points), ``axis`` (0: on a grid row, a root in theta; 1: on a column, a root in w),
    ``theta_in``, ``w_in``, ``theta_out``, ``w_out`` (the final bracket's ends: verdict True,
    False), ``reason_out``, ``state_out`` (the outside verdict's reason and state codes),
    ``s0_in``, ``min_eigenvalue_in`` (the inside minimum's contact point and smallest
    Hessian eigenvalue), ``converged`` (bracket within ``tol``); ``lines`` (a list of index
    arrays into those, one per drawn curve), ``grid`` (``theta_deg``, ``w``,
    ``partial_metastable``, ``reason``).
    """
    pressures = tuple(float(P) for P in pressures)
    th = np.linspace(*theta_grid[:2], int(theta_grid[2]))
    ws = np.linspace(*w_grid[:2], int(w_grid[2]))
    T, W = np.meshgrid(th, ws)
    Pg = np.asarray(pressures)[:, None, None]
    g = laplace_verdict(T[None], W[None], Pg, batch=batch)
    meta = g["partial_metastable"]

    # brackets: every grid edge whose ends differ, as (pressure, a = inside end, b = outside)
    br = []
    for axis, (da, db) in enumerate(((0, 1), (1, 0))):
        n_w, n_t = meta.shape[1] - da, meta.shape[2] - db
        i, j = np.meshgrid(np.arange(n_w), np.arange(n_t), indexing="ij")
        a_in = meta[:, i, j]
        b_in = meta[:, i + da, j + db]
        for k, ii, jj in zip(*np.nonzero(a_in != b_in), strict=True):
            one, two = (ii, jj), (ii + da, jj + db)
            inside, outside = (one, two) if a_in[k, ii, jj] else (two, one)
            br.append((k, axis, inside, outside))
    nb = len(br)
    kk = np.array([b[0] for b in br], int)
    axis = np.array([b[1] for b in br], int)
    a = np.array([[T[b[2]], W[b[2]]] for b in br], float).reshape(nb, 2)
    b = np.array([[T[b[3]], W[b[3]]] for b in br], float).reshape(nb, 2)
    P_b = np.asarray(pressures)[kk] if nb else np.zeros(0)
    ends = {}
    for side, pick in (("in", 2), ("out", 3)):
        ends[side] = {f: np.array([g[f][b_[0]][b_[pick]] for b_ in br]) for f in _KEEP}
    lo, hi = np.zeros(nb), np.ones(nb)
    span = np.abs(b - a)[np.arange(nb), axis]  # deg (rows) or w (columns)
    tol_b = np.asarray(tol, float)[axis]
    for _ in range(int(max_rounds)):
        act = np.flatnonzero((hi - lo) * span > tol_b)
        if act.size == 0:
            break
        K = max(batch // act.size, 1)
        tau = lo[act, None] + (hi - lo)[act, None] * np.arange(1, K + 1) / (K + 1)
        pts = a[act, None, :] + tau[..., None] * (b - a)[act, None, :]
        v = laplace_verdict(pts[..., 0], pts[..., 1], P_b[act, None], batch=batch)
        out = ~v["partial_metastable"]
        has = out.any(-1)
        j = np.where(has, np.argmax(out, -1), K)  # first outside point (K: the old hi)
        new_hi = np.where(has, np.take_along_axis(tau, np.minimum(j, K - 1)[:, None], 1)[:, 0],
                          hi[act])  # fmt: skip
        prev = np.take_along_axis(tau, np.maximum(j - 1, 0)[:, None], 1)[:, 0]
        new_lo = np.where(j > 0, prev, lo[act])
        for f in _KEEP:
            vals = v[f]
            ends["out"][f][act] = np.where(
                has, np.take_along_axis(vals, np.minimum(j, K - 1)[:, None], 1)[:, 0],
                ends["out"][f][act],
            )  # fmt: skip
            ends["in"][f][act] = np.where(
                j > 0, np.take_along_axis(vals, np.maximum(j - 1, 0)[:, None], 1)[:, 0],
                ends["in"][f][act],
            )  # fmt: skip
        lo[act], hi[act] = new_lo, new_hi
    p_in = a + lo[:, None] * (b - a)
    p_out = a + hi[:, None] * (b - a)
    mid = 0.5 * (p_in + p_out)

    out = {}
    for k, P in enumerate(pressures):
        sel = np.flatnonzero(kk == k)
        index = {}  # grid edge (axis, i, j) -> bracket index
        for n in sel:
            (i0, j0), (i1, j1) = br[n][2], br[n][3]
            index[(axis[n], min(i0, i1), min(j0, j1))] = n
        lines = []
        gen = contourpy.contour_generator(x=th, y=ws, z=meta[k].astype(float), line_type="Separate")
        for line in gen.lines(0.5):
            idx = []
            for x, y in line:
                i = int(np.argmin(np.abs(ws - y)))
                if abs(ws[i] - y) <= 1e-9 * max(1.0, abs(y)):  # on row i: a root in theta
                    key = (0, i, int(np.searchsorted(th, x)) - 1)
                else:  # on a column: a root in w
                    key = (1, int(np.searchsorted(ws, y)) - 1, int(np.argmin(np.abs(th - x))))
                idx.append(index[key])
            lines.append(np.searchsorted(sel, np.asarray(idx, int)))
        out[P] = {
            "theta_deg": mid[sel, 0],
            "w": mid[sel, 1],
            "axis": axis[sel],
            "theta_in": p_in[sel, 0],
            "w_in": p_in[sel, 1],
            "theta_out": p_out[sel, 0],
            "w_out": p_out[sel, 1],
            "reason_out": ends["out"]["reason"][sel].astype(np.int32),
            "state_out": ends["out"]["state"][sel].astype(np.int32),
            "s0_in": ends["in"]["s0"][sel],
            "min_eigenvalue_in": ends["in"]["min_eigenvalue"][sel],
            "converged": ((hi - lo) * span <= tol_b)[sel],
            "lines": lines,
            "grid": {
                "theta_deg": th,
                "w": ws,
                "partial_metastable": meta[k],
                "reason": g["reason"][k],
            },
        }
    return out


def edge_polylines(edge):
    """The drawn curves of one pressure's edge (:func:`laplace_edges`): arrays (k, 2) of
    [theta_deg, w], the solved edge points in marching-squares order."""
    pts = np.stack([edge["theta_deg"], edge["w"]], 1)
    return [pts[i] for i in edge["lines"] if len(i) > 1]


# offsets [points] of the labels in the diagram: the panels' marks, and the P = 0 critical
# point and cusp (into the empty region left of each, off the P > 0 curves)
_PANEL_LABEL_OFFSETS = ((-26, 3), (-12, 10), (4, 4))
_POINT_LABEL_OFFSETS = {"critical point": (-72, -3), "cusp": (-30, -3)}


def _draw_panel(ax, prof, title, n_hairs=3):
    """One schematic panel: ``n_hairs`` hairs (green), the interface arcs between them (blue)
    and the substrate (grey), at equal aspect, with its title."""
    for x, z in prof["hairs"][:n_hairs]:
        ax.plot(x, z, color="green", lw=2.0, solid_capstyle="round")
    for x, z in prof["interface"][: n_hairs - 1]:
        ax.plot(x, z, color="royalblue", lw=1.5)
    xs = np.concatenate([x for x, _ in prof["hairs"][:n_hairs]])
    lo, hi = float(xs.min()) - 0.25, float(xs.max()) + 0.25
    ax.plot([lo, hi], [0.0, 0.0], color="0.4", lw=2.0)
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.08, 1.08)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_color("0.7")
    ax.set_title(title, fontsize=8.5, pad=3, linespacing=1.25)


def _laplace_figure(out_dir, w_max=3.0):
    """Fig. 4a's P1 diagram at each pressure overlaid: at P = 0 the analytic boundaries, at
    P > 0 the edges of the discrete P1-metastable region (dashed; solved as curves by
    :func:`laplace_edges`) and the F lines of jaxhair.laplace (F -> P by tip depinning,
    90 + beta below w_B, the buckling flexibility w_B); above it, three panels: discrete
    states under P = 0.2 for the schematic's three panels (their points marked a, b, c)."""
    # layout [figure fraction]: the panels in a row across the whole width above the diagram
    # (outside its axes: nothing overlaps a curve), the legend right of the diagram
    fig = plt.figure(figsize=(10.0, 8.0))
    row = fig.add_gridspec(1, 3, left=0.03, right=0.985, top=0.865, bottom=0.745, wspace=0.1)
    ax = fig.add_axes((0.075, 0.065, 0.625, 0.63))
    base = figures.phase_boundaries(D=D, state="P1")
    # no arrows on the P = 0 curves (the legend names them; here they would sit on the P > 0
    # curves), and the two point labels moved into the empty space left of their points
    figures.plot_phase_boundaries(ax, base, colour="black", label_prefix="P = 0: ", annotate=False)
    for text in ax.texts:
        if text.get_text() in _POINT_LABEL_OFFSETS:
            text.xyann = _POINT_LABEL_OFFSETS[text.get_text()]
            text.set_fontsize(8)
    ws = np.linspace(w_max / 150, w_max, 150)
    blob = {"P0": base}
    colours = ("black", "tab:blue", "tab:orange", "tab:red")
    edges = laplace_edges([P for P in LAPLACE_P if P > 0])
    for P, col in zip(LAPLACE_P, colours, strict=True):
        th = np.asarray(laplace.depinning_theta(w=ws, P=P, D=D, omega=0.0)) / DEG
        ax.plot(th, ws, color=col, lw=1.2, label=f"P = {P:g}: F->P (tip depinning)")
        wb = float(laplace.buckling_w(P, D))
        if wb < w_max:
            ax.axhline(wb, color=col, ls=":", lw=1.0, label=f"P = {P:g}: w_B = {wb:.3f}")
        blob[f"P={P:g}"] = {"F->P (tip depinning)": np.stack([th, ws], 1), "buckling_w": wb}
        if P > 0:
            edge = edges[float(P)]
            for line in edge_polylines(edge):
                ax.plot(line[:, 0], line[:, 1], color=col, ls="--", lw=1.2)
            ax.plot([], [], color=col, ls="--", lw=1.2, label=f"P = {P:g}: P1 metastable edge")
            blob[f"P={P:g}"]["edge"] = {k: v for k, v in edge.items() if k != "lines"}
            blob[f"P={P:g}"]["edge"]["curves"] = {
                str(n): line for n, line in enumerate(edge_polylines(edge))
            }
    panels = {}
    p_panels = 0.2
    for i, (state, theta, w, label) in enumerate(_LAPLACE_PANELS):
        prof = figures.pressure_profile_points(state, theta * DEG, w, D, 0.0, p_panels)
        verdict = "metastable" if prof["metastable"] else "not metastable"
        title = (
            f"{label}\n$\\theta_Y$ = {theta:g}°, w = {w:g}\n"
            f"discrete: {prof['state']}, {verdict}, s$_0$ = {prof['s0']:.2f}"
        )
        _draw_panel(fig.add_subplot(row[0, i]), prof, title)
        ax.plot(theta, w, "x", color="green", ms=7, mew=1.5)
        ax.annotate(
            label[:3], (theta, w), xytext=_PANEL_LABEL_OFFSETS[i], textcoords="offset points",
            fontsize=9, color="green", fontweight="bold",
        )  # fmt: skip
        key = label.replace("$_B$", "_B")  # the JSON's keys as before the mathtext
        panels[key] = {"s0": prof["s0"], "psi_tip_deg": prof["psi_tip"] / DEG}
        panels[key].update(state=prof["state"], metastable=prof["metastable"])
    ax.set_xlim(30, 180)
    ax.set_ylim(0, w_max)
    wb = float(laplace.buckling_w(p_panels, D))
    fig.suptitle(
        "Laplace pressure, D/L = 2: P$_1$ diagram at P = 0 (analytic) and P > 0 (discrete, "
        f"N = {LAPLACE_MAP_N}: dashed, the edges of the P$_1$-metastable region); F lines at "
        f"each P\nabove: the schematic's three panels, discrete states at P = {p_panels:g} "
        f"(w$_B$ = {wb:.3f}), marked (a), (b), (c) in the diagram",
        fontsize=9.5,
        y=0.985,
    )
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    params = {
        "D": D,
        "pressures": list(LAPLACE_P),
        "panels_pressure": p_panels,
        "panels": panels,
        "edges": {
            "method": "marching squares on a coarse grid of the discrete verdict "
            "partial_metastable (jaxhair.sweep, pressure model), each vertex solved by "
            "multisection of the verdict along its grid line: the midpoint of a bracket whose "
            "ends were evaluated inside (True) and outside (False)",
            "n_segments": LAPLACE_MAP_N,
            "grid_theta_deg": list(LAPLACE_GRID_THETA),
            "grid_w": list(LAPLACE_GRID_W),
            "tol_deg_w": list(LAPLACE_EDGE_TOL),
            "max_bracket_deg": max(
                float(np.max(np.abs(e["theta_out"] - e["theta_in"]), initial=0.0))
                for e in edges.values()
            ),
            "max_bracket_w": max(
                float(np.max(np.abs(e["w_out"] - e["w_in"]), initial=0.0)) for e in edges.values()
            ),
            "points": {f"{P:g}": int(len(e["theta_deg"])) for P, e in edges.items()},
            "all_within_tol": all(bool(e["converged"].all()) for e in edges.values()),
        },
        "source": "analytic P1 boundaries at P = 0, the discrete P1 verdict (jaxhair.sweep, "
        "pressure model) at P > 0, its edges solved by multisection along rays, "
        "jaxhair.laplace F lines, discrete states (jaxhair.suspended / minimiser) for the panels",
    }
    figures.write_figure(fig, out_dir, "laplace", blob, params)
    plt.close(fig)


def reproduce(out_dir, progress=True):
    """Write fig3a-c, fig4a-b, fig5a-b, fig6, fig8a-b, laplace and (beyond the paper) drop and
    hysteresis (PNG + .npz + .json) into ``out_dir``."""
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
    written += _drop_figures(out_dir)
    _log(progress, f"[{time.perf_counter() - t0:5.0f} s] drop, hysteresis (beyond the paper)")
    return written


# Finite drops (beyond the paper, jaxhair.drop): one drop and the hysteresis loop of a drop on
# 24 tilted hairs, theta_Y = 120 deg, w = 1, Omega = 5 deg.
DROP_SCENE = {"theta_deg": 120.0, "w": 1.0, "omega_deg": 5.0, "hairs": 24}


def _drop_figures(out_dir):
    sc = DROP_SCENE
    th, om = sc["theta_deg"] * DEG, sc["omega_deg"] * DEG
    title = (
        f"beyond the paper: theta_Y = {sc['theta_deg']:.0f} deg, w = {sc['w']}, D = {D}, "
        f"Omega = {sc['omega_deg']} deg, {sc['hairs']} hairs"
    )
    one = drop.equilibrium(th, sc["w"], D, om, n_hairs=sc["hairs"], area=60.0)
    fig = drop_plot.plot_drop(one, D, om, title=title + ", A = 60 L^2")
    meta = {**sc, "D": D, "area": 60.0, "source": "jaxhair.drop (beyond the paper)"}
    figures.write_figure(fig, out_dir, "drop", {"q": np.asarray(one.result.q)}, meta)
    plt.close(fig)
    loop = drop.hysteresis(
        th, sc["w"], D, om, n_hairs=sc["hairs"], area_min=8.0, area_max=120.0, steps=100
    )
    summary = drop.loop_summary(loop)
    fig = drop_plot.plot_loop(loop, D=D, omega=om, title=title)
    data = {"area": loop.area, "theta_left": loop.theta_left, "theta_right": loop.theta_right}
    meta = {**sc, "D": D, "area_min": 8.0, "area_max": 120.0, "steps": 100, **summary}
    meta["source"] = "jaxhair.drop.hysteresis (beyond the paper)"
    figures.write_figure(fig, out_dir, "hysteresis", data, meta)
    plt.close(fig)
    return ["drop", "hysteresis"]
