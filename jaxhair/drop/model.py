"""A 2D drop on a finite row of hairs: its layout, geometry, energy and liquid area, and the
reduced energy in which the area constraint fixes the cap (model: :mod:`jaxhair.drop`).

Variables are the scaled curvatures ``q`` (M, N) of every hair of the row, on the fixed mesh of
:mod:`jaxhair.chain.fixed_mesh` (its exact geometry; hair n rooted at (n D, 0), clamped at
psi = Omega), and the arc lengths ``contacts`` (M - 1, 2) of every gap's two contacts (a on hair
g, b on hair g + 1; 1 = the tip), of which only the free ones (slid below the tip: a partially
suspended gap) are variables. Where the drop sits and which contacts slide is traced, not
static (:class:`DropLayout`: one-hot edge hairs, a mask of the gaps under the drop, masks of the
free contacts), so one compiled program serves every span and state of a row and a protocol
whose edges jump or whose gaps depin never recompiles.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair.chain import fixed_mesh
from jaxhair.drop import cap
from jaxhair.params import HairParams

__all__ = [
    "N_FEATURES",
    "DropLayout",
    "Tips",
    "area",
    "cap_angle",
    "cap_angle_value",
    "effective",
    "energy",
    "energy_at",
    "feature_parts",
    "features",
    "hair_contacts",
    "contact_positions",
    "hair_features",
    "lagrangian",
    "layout",
    "per_hair",
    "pinned_contacts",
    "sliding",
    "tips",
]


class DropLayout(NamedTuple):
    """Where the drop sits on a row of M hairs, how much liquid it holds and which gap contacts
    slide (a pytree of float arrays, traced).

    Attributes:
        left: (M,) one-hot of the left edge hair (the drop's leftmost hair).
        right: (M,) one-hot of the right edge hair.
        under: (M - 1,) 1 for every gap under the drop (left <= gap < right), else 0.
        area: liquid area A [L^2 per unit depth]: everything between the free surface and the
            interfaces below it.
        free_a, free_b: (M - 1,) 1 where the contact of gap g on hair g (its right side: ``a``)
            or on hair g + 1 (its left side: ``b``) has slid below the tip and moves freely along
            the hair (a partially suspended gap: P1+ has b free, P1- has a free, P2 both); 0
            where it is pinned at the tip. Only gaps under the drop can have free contacts.
    """

    left: jax.Array
    right: jax.Array
    under: jax.Array
    area: jax.Array
    free_a: jax.Array
    free_b: jax.Array


def layout(
    n_hairs: int, i_left: int, i_right: int, area, dtype=None, free_a=None, free_b=None
) -> DropLayout:
    """The :class:`DropLayout` of a drop whose edges sit on hairs ``i_left < i_right`` of a row
    of ``n_hairs`` (host side; raises ``ValueError`` naming the bad argument). ``free_a``,
    ``free_b`` (M - 1,) mark the sliding contacts (default none: every gap F); they are cleared
    outside the drop."""
    n_hairs, i_left, i_right = int(n_hairs), int(i_left), int(i_right)
    if n_hairs < 3:
        raise ValueError(f"n_hairs must be >= 3 (a drop and a dry hair beside it), got {n_hairs}")
    if not 0 <= i_left < i_right <= n_hairs - 1:
        raise ValueError(
            f"edges must satisfy 0 <= i_left < i_right <= n_hairs - 1 = {n_hairs - 1}, got "
            f"i_left = {i_left}, i_right = {i_right}"
        )
    dtype = jnp.result_type(float) if dtype is None else dtype
    eye = np.eye(n_hairs)
    gaps = np.arange(n_hairs - 1)
    under = ((gaps >= i_left) & (gaps < i_right)).astype(float)
    free = []
    for name, mask in (("free_a", free_a), ("free_b", free_b)):
        mask = np.zeros(n_hairs - 1) if mask is None else np.asarray(mask, float)
        if mask.shape != (n_hairs - 1,):
            raise ValueError(f"{name} must have shape ({n_hairs - 1},), got {mask.shape}")
        free.append(jnp.asarray((mask > 0.5) * under, dtype))
    return DropLayout(
        jnp.asarray(eye[i_left], dtype),
        jnp.asarray(eye[i_right], dtype),
        jnp.asarray(under, dtype),
        jnp.asarray(area, dtype),
        *free,
    )


def pinned_contacts(n_hairs: int, dtype=None):
    """Contacts of a row with every gap end at its tip: ones of shape (M - 1, 2), columns
    (a on hair g, b on hair g + 1) [L]."""
    dtype = jnp.result_type(float) if dtype is None else dtype
    return jnp.ones((int(n_hairs) - 1, 2), dtype)


class Tips(NamedTuple):
    """Tip positions ``x``, ``z`` (M,) in the row's frame and tip angles ``psi`` (M,) [L, rad]."""

    x: jax.Array
    z: jax.Array
    psi: jax.Array


def tips(q, params: HairParams) -> Tips:
    """Tips of every hair of the row (hair n rooted at x = n D)."""
    geo = fixed_mesh.geometry(q, params.omega)
    n = q.shape[0]
    roots = params.D * jnp.arange(n, dtype=q.dtype)
    return Tips(roots + geo.x[:, -1], geo.z[:, -1], geo.psi[:, -1])


N_FEATURES = 10
"""What the interfaces see of one hair (:func:`hair_features`): tip (x, z), its right contact
(x, z), its left contact (x, z), the shoelace integrals from each contact to the tip, and the
wetted lengths below the tip on each side."""


def _lens_series(turn):
    """(turn - sin turn) / turn^3 = 1/3! - turn^2/5! + ... by Horner through turn^16 (relative
    error below 1e-16 for |turn| <= pi, derivatives of every order accurate at 0)."""
    t2 = turn * turn
    acc = jnp.ones_like(turn)
    for k in range(8, 0, -1):
        acc = 1.0 - acc * t2 / ((2 * k + 2) * (2 * k + 3))
    return acc / 6.0


def _arc_shoelace(x0, z0, x1, z1, ell, turn):
    """int (x dz - z dx) along a circular arc of length ``ell`` from (x0, z0) to (x1, z1) whose
    tangent angle psi (from +z toward +x) grows by ``turn``: the chord's term minus twice the
    lens between arc and chord (psi growing turns the tangent clockwise, so the arc bulges to
    the left of its chord), lens = ell^2 (turn - sin turn) / (2 turn^2)."""
    return x0 * z1 - x1 * z0 - ell * ell * turn * _lens_series(turn)


def _shoelace_to_tip(geo1, c, xc, zc):
    """int_c^1 (x dz - z dx) along one hair (geometry rows of length N + 1) from its point at
    arc length ``c`` (position xc, zc) to its tip, in the hair's own frame: exact for the
    piecewise-linear psi, whose segments are circular arcs."""
    n = geo1.psi.shape[-1] - 1
    h = 1.0 / n
    psi, x, z = geo1.psi, geo1.x, geo1.z
    dpsi = psi[1:] - psi[:-1]
    seg = _arc_shoelace(x[:-1], z[:-1], x[1:], z[1:], h, dpsi)
    i = jnp.clip(jnp.floor(jax.lax.stop_gradient(c) * n).astype(jnp.int32), 0, n - 1)
    above = jnp.arange(n) > i
    rest = h - (c - i * h)
    part = _arc_shoelace(xc, zc, x[i + 1], z[i + 1], rest, dpsi[i] / h * rest)
    return jnp.sum(jnp.where(above, seg, 0.0)) + part


def hair_features(q_row, c_right, c_left, omega):
    """What the interfaces see of one hair (:data:`N_FEATURES` numbers, in the hair's own frame,
    root at the origin), from its scaled curvatures ``q_row`` (N,) and the arc lengths of its
    right and left contacts: tip x, z; right contact x, z; left contact x, z; the shoelace
    integrals int_c^1 (x dz - z dx) from each contact to the tip; the wetted lengths 1 - c."""
    geo = fixed_mesh.geometry(q_row[None, :], omega)
    two = fixed_mesh.Geometry(*(jnp.concatenate([g, g]) for g in geo))
    xc, zc = fixed_mesh.contact_points(two, jnp.stack([c_right, c_left]))
    row = fixed_mesh.Geometry(geo.psi[0], geo.x[0], geo.z[0])
    g_right = _shoelace_to_tip(row, c_right, xc[0], zc[0])
    g_left = _shoelace_to_tip(row, c_left, xc[1], zc[1])
    return jnp.stack(
        [
            geo.x[0, -1],
            geo.z[0, -1],
            xc[0],
            zc[0],
            xc[1],
            zc[1],
            g_right,
            g_left,
            1.0 - c_right,
            1.0 - c_left,
        ]
    )


def per_hair(contacts, where: DropLayout):
    """The gaps' contacts by hair (M,): each hair's right contact (gap n's ``a``; 1 for the
    last hair) and left contact (gap n - 1's ``b``; 1 for the first), and whether each slides
    (the masks of ``where``, 0 where a hair has no such gap)."""
    one = jnp.ones((1,), contacts.dtype)
    zero = jnp.zeros((1,), contacts.dtype)
    return (
        jnp.concatenate([contacts[:, 0], one]),
        jnp.concatenate([one, contacts[:, 1]]),
        jnp.concatenate([where.free_a, zero]),
        jnp.concatenate([zero, where.free_b]),
    )


def sliding(where: DropLayout):
    """(M - 1, 2) bool: which gap contacts slide, columns (a on hair g, b on hair g + 1) as in
    the contacts array; the flat solver variables list the a column, then the b column."""
    return jnp.stack([where.free_a, where.free_b], axis=-1) > 0.5


def effective(c, free):
    """A contact's arc length where it slides (``free`` = 1), the tip (1, derivative 0) where it
    is pinned (``free`` = 0)."""
    return 1.0 + free * (c - 1.0)


def hair_contacts(contacts, where: DropLayout):
    """Per hair (M,): its right and left contacts (:func:`per_hair`) with pinned contacts put at
    the tip (:func:`effective`): what :func:`hair_features` takes."""
    c_right, c_left, free_right, free_left = per_hair(contacts, where)
    return effective(c_right, free_right), effective(c_left, free_left)


def contact_positions(f, D):
    """Row-frame positions (xa, za, xb, zb) (M - 1,) of every gap's two contacts from the hairs'
    features ``f`` (M, N_FEATURES): a on hair g, b on hair g + 1."""
    roots = D * jnp.arange(f.shape[0], dtype=f.dtype)
    return roots[:-1] + f[:-1, 2], f[:-1, 3], roots[1:] + f[1:, 4], f[1:, 5]


def features(q, contacts, params: HairParams, where: DropLayout):
    """:func:`hair_features` of every hair of the row, (M, N_FEATURES)."""
    c_right, c_left = hair_contacts(contacts, where)
    one = lambda qr, cr, cl: hair_features(qr, cr, cl, params.omega)  # noqa: E731
    return jax.vmap(one)(q, c_right, c_left)


class _Parts(NamedTuple):
    """What the cap's half-angle acts on: the edge chord ``c``, the gap chords ``c_gap`` between
    the gaps' contacts (masked to 0 outside the drop), the polygon area between the edge chord
    and the liquid's lower boundary (hairs above their contacts, the gap chords), the bending
    energy and the wetting energy -cos(theta_Y) x (wetted hair length)."""

    c: jax.Array
    c_gap: jax.Array
    polygon: jax.Array
    bending: jax.Array
    wetting: jax.Array


def _parts(q, contacts, params: HairParams, where: DropLayout) -> _Parts:
    f = features(q, contacts, params, where)
    return feature_parts(f, 0.5 * jnp.sum(q * q) / params.w**2, params, where)


def feature_parts(f, bending, params: HairParams, where: DropLayout) -> _Parts:
    """What the cap acts on, from the hairs' :func:`hair_features` ``f`` (M, N_FEATURES) alone
    (and the bending energy): the interfaces see the hairs only through these, which is the
    structure of the Hessian (:mod:`jaxhair.drop.solve`)."""
    roots = params.D * jnp.arange(f.shape[0], dtype=f.dtype)
    x, z = roots + f[:, 0], f[:, 1]
    xa, za, xb, zb = contact_positions(f, params.D)
    # shoelace integrals in the row's frame: int (X0 + x) dz - z dx = local + X0 (z_tip - z_c)
    ga = f[:-1, 6] + roots[:-1] * (z[:-1] - za)  # down hair g from its tip to contact a
    gb = f[1:, 7] + roots[1:] * (z[1:] - zb)  # up hair g + 1 from contact b to its tip
    xl, zl = jnp.dot(where.left, x), jnp.dot(where.left, z)
    xr, zr = jnp.dot(where.right, x), jnp.dot(where.right, z)
    c = jnp.sqrt((xr - xl) ** 2 + (zr - zl) ** 2)
    dxg, dzg = xb - xa, zb - za
    c_gap = where.under * jnp.sqrt(dxg * dxg + dzg * dzg)
    # shoelace along the liquid's lower boundary from left to right (per gap: down hair g to
    # its contact, the chord to hair g + 1's contact, up to its tip), back along the edge chord
    lower = jnp.sum(where.under * (xa * zb - xb * za - ga + gb))
    polygon = 0.5 * (lower + (xr * zl - xl * zr))
    wet = jnp.sum(where.under * (f[:-1, 8] + f[1:, 9]))
    return _Parts(c, c_gap, polygon, bending, -jnp.cos(params.theta) * wet)


def _area_of(parts: _Parts, phi):
    _, sag = cap.gap_arc(parts.c_gap, cap.cap_curvature(parts.c, phi))
    return parts.polygon + cap.cap_area(parts.c, phi) + jnp.sum(sag)


def _energy_of(parts: _Parts, phi):
    arcs, _ = cap.gap_arc(parts.c_gap, cap.cap_curvature(parts.c, phi))
    return parts.bending + parts.wetting + cap.cap_length(parts.c, phi) + jnp.sum(arcs)


def _contacts(q, contacts):
    return pinned_contacts(q.shape[0], q.dtype) if contacts is None else contacts


def area(q, params: HairParams, where: DropLayout, phi, contacts=None):
    """Liquid area [L^2] of the drop with cap half-angle ``phi``: the polygon between the edge
    chord and the liquid's lower boundary (the hairs above the gaps' ``contacts`` (M - 1, 2),
    default every gap end at its tip, and the chords between them), the cap above the edge
    chord, and the arcs of curvature P = 2 sin(phi) / c sagging into every gap under it."""
    return _area_of(_parts(q, _contacts(q, contacts), params, where), phi)


def energy_at(q, params: HairParams, where: DropLayout, phi, contacts=None):
    """Free energy [gamma L per unit depth] of the drop with cap half-angle ``phi``, relative to
    the dry straight row: bending of every hair, the cap's length, the gap arcs' lengths and the
    wetting energy -cos(theta_Y) per unit length of hair wetted below a tip (the sliding
    contacts of partially suspended gaps; none while every gap end is at its tip)."""
    return _energy_of(_parts(q, _contacts(q, contacts), params, where), phi)


_ROUNDS = 64  # safeguarded Newton steps on phi: bisection alone halves pi 64 times (~1e-19)


def _solve_phi(parts: _Parts, target):
    f = lambda phi: _area_of(parts, phi) - target  # noqa: E731
    df = jax.grad(f)
    lo0 = jnp.asarray(cap.PHI_MIN, parts.c.dtype)
    hi0 = jnp.asarray(np.pi - cap.PHI_MIN, parts.c.dtype)

    def body(_, carry):
        lo, hi, phi = carry
        val = f(phi)
        lo = jnp.where(val < 0.0, phi, lo)
        hi = jnp.where(val < 0.0, hi, phi)
        step = phi - val / df(phi)
        inside = (step > lo) & (step < hi) & jnp.isfinite(step)
        return lo, hi, jnp.where(inside, step, 0.5 * (lo + hi))

    _, _, phi = jax.lax.fori_loop(0, _ROUNDS, body, (lo0, hi0, 0.5 * (lo0 + hi0)))
    return phi


@jax.custom_jvp
def _cap_angle(q, contacts, params: HairParams, where: DropLayout):
    return _solve_phi(_parts(q, contacts, params, where), where.area)


@_cap_angle.defjvp
def _cap_angle_jvp(primals, tangents):
    q, contacts, params, where = primals
    phi = _cap_angle(q, contacts, params, where)

    def residual(q_, c_, p_, w_):
        return _area_of(_parts(q_, c_, p_, w_), phi) - w_.area

    _, d_residual = jax.jvp(residual, primals, tangents)
    d_area_d_phi = jax.grad(lambda a: _area_of(_parts(q, contacts, params, where), a))(phi)
    return phi, -d_residual / d_area_d_phi


def cap_angle(q, params: HairParams, where: DropLayout, contacts=None):
    """The cap's half-angle phi [rad] that gives the drop its area ``where.area`` (the area
    grows monotonically with phi), by safeguarded Newton in [PHI_MIN, pi - PHI_MIN]; it sits at
    a bound where no angle gives that area (too little liquid to cover the polygon below the
    chord, or far too much). Derivatives of every order, in ``q`` and the ``contacts`` alike, by
    the implicit function theorem, d phi = -(dA at fixed phi) / (dA/dphi), never through the
    iterations."""
    return _cap_angle(q, _contacts(q, contacts), params, where)


def cap_angle_value(q, params: HairParams, where: DropLayout, contacts=None):
    """:func:`cap_angle` without its derivative rule (for solvers that differentiate the
    Lagrangian instead, :func:`lagrangian`): the same safeguarded Newton iterations."""
    return _solve_phi(_parts(q, _contacts(q, contacts), params, where), where.area)


def lagrangian(q, phi, multiplier, params: HairParams, where: DropLayout, contacts=None):
    """E(q, phi) - multiplier (A(q, phi) - A0) [gamma L], with q (and the contacts) and phi
    independent. At a drop's cap angle with multiplier = its pressure P, its gradient in q is
    the gradient of the reduced :func:`energy` and its derivative in phi vanishes
    (d|cap| = P dA along phi, for the cap and the gap arcs alike); its Hessian in (q, phi),
    restricted to the tangent space of the area constraint, is the reduced energy's Hessian."""
    parts = _parts(q, _contacts(q, contacts), params, where)
    return _energy_of(parts, phi) - multiplier * (_area_of(parts, phi) - where.area)


def energy(q, params: HairParams, where: DropLayout, contacts=None):
    """The drop's free energy at its area [gamma L]: :func:`energy_at` with the cap half-angle
    :func:`cap_angle`. Minimising it over ``q`` and the free contacts is the area-constrained
    minimisation; its gradient is that of the Lagrangian E - P (A - A0), P the cap's
    curvature."""
    contacts = _contacts(q, contacts)
    phi = cap_angle(q, params, where, contacts)
    return energy_at(q, params, where, phi, contacts)
