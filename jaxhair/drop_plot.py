"""Figures of finite drops (beyond the paper): one drop on its row of hairs, and the hysteresis
loop of both edges (apparent angle against area) with the drop drawn at its jumps.

Host level (numpy, matplotlib); the numbers come from :mod:`jaxhair.drop`.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxhair.chain import fixed_mesh  # noqa: E402
from jaxhair.drop import Drop, Loop, loop_summary  # noqa: E402

__all__ = ["draw_drop", "plot_drop", "plot_loop"]

_DEG = 180.0 / math.pi


def _arc(xa, za, xb, zb, phi, bulge_left=True, n=80):
    """Points of the circular arc from a to b whose tangent makes ``phi`` with the chord,
    bulging to the chord's left (the cap) or right (a sagging gap arc)."""
    dx, dz = xb - xa, zb - za
    c = math.hypot(dx, dz)
    ex, ez = dx / c, dz / c
    nx, nz = (-ez, ex) if bulge_left else (ez, -ex)
    radius = c / (2.0 * math.sin(phi))
    cx = 0.5 * (xa + xb) - radius * math.cos(phi) * nx
    cz = 0.5 * (za + zb) - radius * math.cos(phi) * nz
    a0 = math.atan2(za - cz, xa - cx)
    a1 = math.atan2(zb - cz, xb - cx)
    if bulge_left:  # clockwise from a to b over the top
        while a1 > a0:
            a1 -= 2.0 * math.pi
    else:
        while a1 < a0:
            a1 += 2.0 * math.pi
    t = np.linspace(a0, a1, n)
    return cx + radius * np.cos(t), cz + radius * np.sin(t)


def _above(xs, zs, root, point, c):
    """Points of one hair from its contact at arc length ``c`` (position ``point``) to its
    tip."""
    s = np.linspace(0.0, 1.0, xs.shape[0])
    keep = s > c
    return np.concatenate([[point[0]], root + xs[keep]]), np.concatenate([[point[1]], zs[keep]])


def draw_drop(ax, drop: Drop, D, omega=0.0):
    """Draw the row (dry hairs grey, wetted ones dark), the cap, the gap arcs sagging between
    their contacts (at the tips, or slid down a hair: a partially suspended gap) and the liquid
    on ``ax``; equal axes, lengths in L."""
    r = drop.result
    q = np.asarray(r.q)
    geo = fixed_mesh.geometry(q, omega)
    xs, zs = np.asarray(geo.x), np.asarray(geo.z)
    n_hairs = q.shape[0]
    il, ir = drop.i_left, drop.i_right
    tx, tz = np.asarray(r.tip_x), np.asarray(r.tip_z)
    contacts = np.clip(np.asarray(r.contacts), 0.0, 1.0)
    roots = D * np.arange(n_hairs)
    xa, za = fixed_mesh.contact_points(geo, np.concatenate([contacts[:, 0], [1.0]]))
    xb, zb = fixed_mesh.contact_points(geo, np.concatenate([[1.0], contacts[:, 1]]))
    xa, za = roots + np.asarray(xa), np.asarray(za)  # hair n's right contact: gap n's a
    xb, zb = roots + np.asarray(xb), np.asarray(zb)  # hair n's left contact: gap n - 1's b
    phi = float(r.margins.phi)
    xc, zc = _arc(tx[il], tz[il], tx[ir], tz[ir], phi, True)
    kappa = float(r.margins.pressure)
    arcs, lower = [], []  # the liquid's lower boundary, left to right
    for g in range(il, ir):
        down = _above(xs[g], zs[g], roots[g], (xa[g], za[g]), contacts[g, 0])
        lower.append((down[0][::-1], down[1][::-1]))
        cg = math.hypot(xb[g + 1] - xa[g], zb[g + 1] - za[g])
        alpha = math.asin(min(1.0, 0.5 * kappa * cg))
        arc = _arc(xa[g], za[g], xb[g + 1], zb[g + 1], max(alpha, 1e-9), False, 30)
        arcs.append(arc)
        lower.append(arc)
        up = _above(xs[g + 1], zs[g + 1], roots[g + 1], (xb[g + 1], zb[g + 1]), contacts[g, 1])
        lower.append(up)
    lower_x = [seg[0] for seg in lower[::-1]]
    lower_z = [seg[1] for seg in lower[::-1]]
    lower_x = [x[::-1] for x in lower_x]
    lower_z = [z[::-1] for z in lower_z]
    px = np.concatenate([xc, *lower_x])
    pz = np.concatenate([zc, *lower_z])
    ax.fill(px, pz, color="#9ecae1", alpha=0.7, lw=0)
    ax.plot(xc, zc, color="#08519c", lw=1.5)
    for gx, gz in arcs:
        ax.plot(gx, gz, color="#08519c", lw=1.0)
    for n in range(n_hairs):
        wet = il <= n <= ir
        ax.plot(n * D + xs[n], zs[n], color="k" if wet else "0.6", lw=1.6 if wet else 1.0)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x / L")
    ax.set_ylabel("z / L")
    m = r.margins
    ax.set_title(
        f"theta_app {float(m.theta_left) * _DEG:.1f} / {float(m.theta_right) * _DEG:.1f} deg, "
        f"P = {float(m.pressure):.4f}",
        fontsize=9,
    )


def plot_drop(drop: Drop, D, omega=0.0, title=""):
    """A figure of one drop (:func:`draw_drop`)."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    draw_drop(ax, drop, D, omega)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_loop(loop: Loop, snapshots=(), D=2.0, omega=0.0, title=""):
    """The hysteresis loop: apparent angle of both edges against area (shrink branch dashed,
    grow branch solid, jumps marked), with the advancing / receding angles of
    :func:`jaxhair.drop.loop_summary` as lines; below it, the drops in ``snapshots``
    (:class:`jaxhair.drop.Drop`, e.g. just before the jumps)."""
    rows = 2 if snapshots else 1
    fig = plt.figure(figsize=(8, 3.6 * rows))
    ax = fig.add_subplot(rows, 1, 1)
    for edge, color in (("left", "#d62728"), ("right", "#1f77b4")):
        theta = getattr(loop, f"theta_{edge}") * _DEG
        for branch, style, label in ((-1, "--", "shrink"), (1, "-", "grow")):
            sel = loop.branch == branch
            ax.plot(
                loop.area[sel],
                theta[sel],
                style,
                color=color,
                lw=1.2,
                label=f"{edge} edge, {label}",
            )
        for j in loop.jumps:
            if j["edge"] == edge:
                ax.plot(
                    j["area"],
                    j["theta_deg"],
                    "v" if j["kind"] == "recede" else "^",
                    color=color,
                    ms=6,
                )
    s = loop_summary(loop)
    for key, ls in (("advancing_deg", ":"), ("receding_deg", "-.")):
        for edge in ("left", "right"):
            v = s[key][edge]
            if v is not None:
                ax.axhline(v, ls=ls, color="0.4", lw=0.8)
    ax.set_xlabel("liquid area A / L^2")
    ax.set_ylabel("apparent angle [deg]")
    ax.legend(fontsize=7, ncol=2)
    if title:
        ax.set_title(title, fontsize=10)
    if snapshots:
        n = len(snapshots)
        for k, d in enumerate(snapshots):
            axk = fig.add_subplot(rows, n, n + k + 1)
            draw_drop(axk, d, D, omega)
    fig.tight_layout()
    return fig
