"""Geometry of a liquid interface under a Laplace pressure: circular arcs and polygon areas.

Units: lengths in L, pressure ``P = p L / gamma`` (so an arc has radius 1/P), energies in
gamma L per unit depth. Pure functions of arrays, no jaxhair imports (the discrete energy,
:func:`jaxhair.discrete.energy`, calls them when ``Scene.pressure`` is on).

Conventions (module :mod:`jaxhair.laplace` and PHYSICS.md, "Laplace pressure"):

* P > 0: the liquid (above the interface) is at the higher pressure; every interface is the
  arc of radius 1/P on its chord, bulging to the RIGHT of the chord directed from the tip of
  hair n to its contact point on hair n+1, i.e. into the gas. P < 0: the arc bulges into the
  liquid (gas at the higher pressure, e.g. suction).
* The grand potential of an interface with chord ``c`` is ``length - P x (liquid area)``.
  The liquid area is measured from a fixed level Z_ref above everything:
  ``A = D Z_ref - int_path z dx + A_seg``, where the path runs from the tip of hair n along the
  chord to the contact point and then up the wetted part of hair n+1 to its tip (one period),
  and ``A_seg`` is the signed area between the chord and the arc. So, up to the constant
  ``-P D Z_ref``, ``length - P A = c g(c P / 2) + P int_path z dx`` with
  ``c g(u) = (1/P)(arcsin u + u sqrt(1 - u^2))`` (:func:`arc_energy`).
* The arc of radius 1/P is the stationary point of ``length - P x area`` for fixed ends, so the
  derivatives of :func:`arc_energy` with respect to the chord's ends are the line tensions along
  the arc's end tangents (envelope theorem): autodiff of the energy gives the interface forces
  on the hairs and the pressure load on the wetted hair; none is written by hand.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

__all__ = [
    "arc_energy",
    "arc_crosses",
    "arc_half_angle",
    "arc_leaves_gap",
    "arc_length",
    "arc_lowest_z",
    "arc_points",
    "arc_sag",
    "chord_z_dx",
    "fits",
    "polyline_z_dx",
    "segment_area",
]

# g(u) = int_0^1 sqrt(1 - u^2 t^2) dt = sum_n c_n u^(2n): Maclaurin coefficients of
# (arcsin u + u sqrt(1 - u^2)) / (2u). Used for |u| < _SERIES_U, where the closed form cancels
# (0/0 at u = 0); 12 terms leave a remainder below (0.25)^24 ~ 3e-15 relative.
_SERIES_U = 0.25
_N_SERIES = 12


def _g_coefficients(n):
    out = []
    for j in range(n):
        asin_c = math.comb(2 * j, j) / (4**j * (2 * j + 1))  # arcsin: u^(2j+1)
        sqrt_c = math.comb(2 * j, j) / (4**j * (1 - 2 * j))  # sqrt(1 - x): x^j
        out.append(0.5 * (asin_c + sqrt_c))
    return np.array(out)


_G = _g_coefficients(_N_SERIES)


def _g(u):
    """g(u) = (arcsin u + u sqrt(1 - u^2)) / (2u), g(0) = 1; even in u; NaN for |u| > 1."""
    u2 = u * u
    series = jnp.zeros_like(u)
    for c in _G[::-1]:
        series = series * u2 + c
    big = jnp.abs(u) >= _SERIES_U
    ub = jnp.where(big, u, 0.5)
    closed = (jnp.arcsin(ub) + ub * jnp.sqrt(jnp.maximum(1.0 - ub * ub, 0.0))) / (2.0 * ub)
    return jnp.where(big, closed, series)


def arc_energy(c, P):
    """``length - P x (arc-chord area)`` of the arc of radius 1/P on a chord of length ``c``
    [gamma L]: ``c g(c P/2)``; ``c`` at P = 0 (continuous, even in P), ``c - c^3 P^2/24 + ...``.
    NaN where ``|P| c / 2 > 1`` (no such arc; see :func:`fits`)."""
    return c * _g(0.5 * c * P)


def fits(c, P):
    """Whether an arc of radius 1/|P| spans the chord ``c``: ``|P| c / 2 < 1``."""
    return jnp.abs(0.5 * c * P) < 1.0


def arc_half_angle(c, P):
    """Half the angle the arc subtends, ``phi = arcsin(c P / 2)`` [rad], signed like P: the
    arc's tangent at each end makes the angle phi with the chord (for the F chord of length D
    this is the paper's beta)."""
    return jnp.arcsin(0.5 * c * P)


def arc_length(c, P):
    """Arc length ``2 phi / P`` [L] (``c`` at P = 0)."""
    u = 0.5 * c * P
    # 2 arcsin(u)/P = c arcsin(u)/u; arcsin(u)/u by its series near 0
    u2 = u * u
    series = 1.0 + u2 / 6.0 + 3.0 * u2 * u2 / 40.0 + 5.0 * u2**3 / 112.0 + 35.0 * u2**4 / 1152.0
    big = jnp.abs(u) >= 0.05  # series remainder < 63/2816 u^10 ~ 2e-15 there
    ub = jnp.where(big, u, 0.5)
    return c * jnp.where(big, jnp.arcsin(ub) / ub, series)


def segment_area(c, P):
    """Signed area between chord and arc [L^2], ``R^2 (phi - sin phi cos phi)`` with R = 1/P:
    positive (bulge into the gas) for P > 0; ``c^3 P / 12`` for small P."""
    return (arc_length(c, P) - arc_energy(c, P)) / jnp.where(P != 0, P, 1.0) * (P != 0)


def arc_sag(c, P):
    """Depth of the arc below its chord's midpoint [L], ``R (1 - cos phi)`` (signed like P)."""
    u = 0.5 * c * P
    return 0.5 * c * u / (1.0 + jnp.sqrt(jnp.maximum(1.0 - u * u, 0.0)))


def chord_z_dx(xa, za, xb, zb):
    """Line integral of z dx along the straight chord from (xa, za) to (xb, zb) [L^2]."""
    return 0.5 * (za + zb) * (xb - xa)


def polyline_z_dx(x, z):
    """Line integral of z dx along the polyline through the nodes (x[i], z[i]) [L^2]: the
    (signed) area under it, exact for the polygon (its derivative in the nodes is the normal
    pressure load on each straight segment, shared equally by its two ends)."""
    return jnp.sum(0.5 * (z[1:] + z[:-1]) * (x[1:] - x[:-1]))


def arc_points(xa, za, xb, zb, P, n: int = 33):
    """``n`` points (x, z) on the arc of radius 1/P from (xa, za) to (xb, zb), bulging to the
    right of the directed chord for P > 0 (for plots and the crossing flags)."""
    dx, dz = xb - xa, zb - za
    c = jnp.sqrt(dx * dx + dz * dz)
    t = jnp.linspace(0.0, 1.0, n)
    # point on the chord plus the circle's offset along the right normal (dz, -dx)/c: the
    # offset of a circle of radius R through both ends at chord parameter t is
    # sqrt(R^2 - (t - 1/2)^2 c^2) - sqrt(R^2 - c^2/4), written without cancellation
    u = 0.5 * c * P
    a = (t - 0.5) * c * P  # (t - 1/2) c / R, signed with P
    root_a = jnp.sqrt(jnp.maximum(1.0 - a * a, 0.0))
    root_u = jnp.sqrt(jnp.maximum(1.0 - u * u, 0.0))
    # (sqrt(1 - a^2) - sqrt(1 - u^2)) / P = (u^2 - a^2) / (P (sqrt(1-a^2) + sqrt(1-u^2)))
    safe_p = jnp.where(P != 0, P, 1.0)
    off = jnp.where(P != 0, (u * u - a * a) / (safe_p * (root_a + root_u)), 0.0)
    nx, nz = dz / c, -dx / c
    return xa + t * dx + off * nx, za + t * dz + off * nz


def _orient(ax, az, bx, bz, cx, cz):
    """Twice the signed area of the triangle (a, b, c): > 0 when c is left of a -> b."""
    return (bx - ax) * (cz - az) - (bz - az) * (cx - ax)


def _crossings(px, pz, qx, qz):
    """Pairwise proper crossings of the segments of polyline p (rows) and polyline q (columns):
    the ends of each strictly on opposite sides of the other (touching ends do not count)."""
    a = (px[:-1, None], pz[:-1, None])
    b = (px[1:, None], pz[1:, None])
    c = (qx[None, :-1], qz[None, :-1])
    d = (qx[None, 1:], qz[None, 1:])
    o1, o2 = _orient(*a, *b, *c), _orient(*a, *b, *d)
    o3, o4 = _orient(*c, *d, *a), _orient(*c, *d, *b)
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def arc_lowest_z(xa, za, xb, zb, P):
    """Height of the lowest point of the arc of radius 1/|P| from (xa, za) to (xb, zb) [L]
    (bulging to the right of the directed chord for P > 0), exact: the circle's bottom where
    it lies on the arc, else the lower end. Written without the cancellation of
    ``centre_z - R`` at small P (the sag of a nearly flat arc), and equal to min(za, zb) at
    P = 0. The arc reaches the substrate where this is < 0 (the sag transition)."""
    dx, dz = xb - xa, zb - za
    c = jnp.sqrt(dx * dx + dz * dz)
    sgn = jnp.where(P < 0, -1.0, 1.0)
    bz = -sgn * dx / c  # bulge direction b = sign(P) x right normal (dz, -dx) / c: its z part
    u = jnp.abs(0.5 * c * P)
    root = jnp.sqrt(jnp.maximum(1.0 - u * u, 0.0))
    a = jnp.abs(P)
    safe_a = jnp.where(a > 0, a, 1.0)
    # the bottom (direction (0, -1)) lies within the arc's half angle phi of b iff b_z <= -cos phi
    on_arc = (a > 0) & (bz <= -root)
    # mid_z - (R + b_z h), R + b_z h = (c^2/4)/(R + h) + (1 + b_z) h, h = R sqrt(1 - u^2)
    depth = (0.25 * c * c * a / (1.0 + root)) + (1.0 + bz) * root / safe_a
    bottom = 0.5 * (za + zb) - depth
    return jnp.where(on_arc, jnp.minimum(bottom, jnp.minimum(za, zb)), jnp.minimum(za, zb))


def arc_crosses(
    left_x, left_z, node_a, right_x, right_z, node_b, P, n_arc: int = 33, *, substrate=True
):
    """Whether the interface arc of radius 1/P from node ``node_a`` of the left hair (x, z) to
    node ``node_b`` of the right hair (x already shifted by its root's position) leaves its gap:
    it dips below the substrate (z < 0, tested at the samples; only with ``substrate``, see
    :func:`arc_lowest_z` for the exact test) or properly crosses any segment of either hair,
    not only at its ends. The arc is sampled at ``n_arc`` points; its first (last) sampled
    segment is not tested against the hair segments that meet at its start (end) node, which
    it shares.
    ``node_a``, ``node_b`` are static ints. Lengths in L; one configuration (vmap for batches)."""
    ax, az = arc_points(left_x[node_a], left_z[node_a], right_x[node_b], right_z[node_b], P, n_arc)
    last = n_arc - 2
    hits = jnp.any(az[1:-1] < 0.0) if substrate else jnp.zeros((), bool)
    for hx, hz, node, row in ((left_x, left_z, node_a, 0), (right_x, right_z, node_b, last)):
        cross = _crossings(ax, az, hx, hz)
        n_seg = hx.shape[0] - 1
        for seg in (node - 1, node):  # the segments that share the arc's end node
            if 0 <= seg < n_seg:
                cross = cross.at[row, seg].set(False)
        hits = hits | jnp.any(cross)
    return hits


def arc_leaves_gap(hair_x, hair_z, n_contact, D, P, n_arc: int = 33):
    """Whether the P1 interface arc (radius 1/P, from the tip of hair n to the contact point,
    node ``n_contact``, of hair n+1 = the same nodes shifted by ``D``) leaves its gap anywhere:
    :func:`arc_crosses` with both hairs of the singlet. One point (vmap for batches)."""
    tip = hair_x.shape[0] - 1
    return arc_crosses(hair_x, hair_z, tip, D + hair_x, hair_z, n_contact, P, n_arc)
