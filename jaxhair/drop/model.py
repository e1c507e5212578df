"""A 2D drop on a finite row of hairs: its layout, geometry, energy and liquid area, and the
reduced energy in which the area constraint fixes the cap (model: :mod:`jaxhair.drop`).

Variables are the scaled curvatures ``q`` (M, N) of every hair of the row, on the fixed mesh of
:mod:`jaxhair.chain.fixed_mesh` (its exact geometry; hair n rooted at (n D, 0), clamped at
psi = Omega). Where the drop sits is traced, not static (:class:`DropLayout`: one-hot edge
hairs and a mask of the gaps under the drop), so one compiled program serves every span of a
row and a protocol whose edges jump never recompiles.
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
    "DropLayout",
    "Tips",
    "area",
    "cap_angle",
    "cap_angle_value",
    "energy",
    "energy_at",
    "lagrangian",
    "layout",
    "tip_parts",
    "tips",
]


class DropLayout(NamedTuple):
    """Where the drop sits on a row of M hairs, and how much liquid it holds (a pytree of float
    arrays, traced).

    Attributes:
        left: (M,) one-hot of the left edge hair (the drop's leftmost hair).
        right: (M,) one-hot of the right edge hair.
        under: (M - 1,) 1 for every gap under the drop (left <= gap < right), else 0.
        area: liquid area A [L^2 per unit depth]: everything between the free surface and the
            interfaces below it.
    """

    left: jax.Array
    right: jax.Array
    under: jax.Array
    area: jax.Array


def layout(n_hairs: int, i_left: int, i_right: int, area, dtype=None) -> DropLayout:
    """The :class:`DropLayout` of a drop whose edges sit on hairs ``i_left < i_right`` of a row
    of ``n_hairs`` (host side; raises ``ValueError`` naming the bad argument)."""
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
    return DropLayout(
        jnp.asarray(eye[i_left], dtype),
        jnp.asarray(eye[i_right], dtype),
        jnp.asarray(under, dtype),
        jnp.asarray(area, dtype),
    )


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


class _Parts(NamedTuple):
    """What the cap's half-angle acts on: the edge chord ``c``, the gap chords ``c_gap`` (masked
    to 0 outside the drop), the polygon area between the edge chord and the tips below it, and
    the bending energy."""

    c: jax.Array
    c_gap: jax.Array
    polygon: jax.Array
    bending: jax.Array


def _parts(q, params: HairParams, where: DropLayout) -> _Parts:
    t = tips(q, params)
    return tip_parts(t.x, t.z, 0.5 * jnp.sum(q * q) / params.w**2, where)


def tip_parts(x, z, bending, where: DropLayout) -> _Parts:
    """What the cap acts on, from the tips ``x``, ``z`` (M,) alone (and the bending energy):
    the interfaces see the hairs only through their tips, which is the structure of the
    Hessian (:mod:`jaxhair.drop.solve`)."""
    xl, zl = jnp.dot(where.left, x), jnp.dot(where.left, z)
    xr, zr = jnp.dot(where.right, x), jnp.dot(where.right, z)
    c = jnp.sqrt((xr - xl) ** 2 + (zr - zl) ** 2)
    dxg, dzg = x[1:] - x[:-1], z[1:] - z[:-1]
    c_gap = where.under * jnp.sqrt(dxg * dxg + dzg * dzg)
    # shoelace: along the tips from left to right (under the liquid), back along the chord
    cross = x[:-1] * z[1:] - x[1:] * z[:-1]
    polygon = 0.5 * (jnp.sum(where.under * cross) + (xr * zl - xl * zr))
    return _Parts(c, c_gap, polygon, bending)


def _area_of(parts: _Parts, phi):
    _, sag = cap.gap_arc(parts.c_gap, cap.cap_curvature(parts.c, phi))
    return parts.polygon + cap.cap_area(parts.c, phi) + jnp.sum(sag)


def _energy_of(parts: _Parts, phi):
    arcs, _ = cap.gap_arc(parts.c_gap, cap.cap_curvature(parts.c, phi))
    return parts.bending + cap.cap_length(parts.c, phi) + jnp.sum(arcs)


def area(q, params: HairParams, where: DropLayout, phi):
    """Liquid area [L^2] of the drop with cap half-angle ``phi``: the polygon between the edge
    chord and the tips, the cap above the chord, and the arcs of curvature P = 2 sin(phi) / c
    sagging into every gap under it."""
    return _area_of(_parts(q, params, where), phi)


def energy_at(q, params: HairParams, where: DropLayout, phi):
    """Free energy [gamma L per unit depth] of the drop with cap half-angle ``phi``, relative to
    the dry straight row: bending of every hair, the cap's length and the gap arcs' lengths.
    (The liquid touches the hairs only at their tips, so there is no wetting term.)"""
    return _energy_of(_parts(q, params, where), phi)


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
def cap_angle(q, params: HairParams, where: DropLayout):
    """The cap's half-angle phi [rad] that gives the drop its area ``where.area`` (the area
    grows monotonically with phi), by safeguarded Newton in [PHI_MIN, pi - PHI_MIN]; it sits at
    a bound where no angle gives that area (too little liquid to cover the polygon below the
    chord, or far too much). Derivatives of every order by the implicit function theorem,
    d phi = -(dA at fixed phi) / (dA/dphi), never through the iterations."""
    return _solve_phi(_parts(q, params, where), where.area)


@cap_angle.defjvp
def _cap_angle_jvp(primals, tangents):
    q, params, where = primals
    phi = cap_angle(q, params, where)
    residual = lambda q_, p_, w_: area(q_, p_, w_, phi) - w_.area  # noqa: E731
    _, d_residual = jax.jvp(residual, primals, tangents)
    d_area_d_phi = jax.grad(lambda a: area(q, params, where, a))(phi)
    return phi, -d_residual / d_area_d_phi


def cap_angle_value(q, params: HairParams, where: DropLayout):
    """:func:`cap_angle` without its derivative rule (for solvers that differentiate the
    Lagrangian instead, :func:`lagrangian`): the same safeguarded Newton iterations."""
    return _solve_phi(_parts(q, params, where), where.area)


def lagrangian(q, phi, multiplier, params: HairParams, where: DropLayout):
    """E(q, phi) - multiplier (A(q, phi) - A0) [gamma L], with q and phi independent. At a
    drop's cap angle with multiplier = its pressure P, its gradient in q is the gradient of the
    reduced :func:`energy` and its derivative in phi vanishes (d|cap| = P dA along phi, for the
    cap and the gap arcs alike); its Hessian in (q, phi), restricted to the tangent space of the
    area constraint, is the reduced energy's Hessian."""
    parts = _parts(q, params, where)
    return _energy_of(parts, phi) - multiplier * (_area_of(parts, phi) - where.area)


def energy(q, params: HairParams, where: DropLayout):
    """The drop's free energy at its area [gamma L]: :func:`energy_at` with the cap half-angle
    :func:`cap_angle`. Minimising it over ``q`` is the area-constrained minimisation; its
    gradient is that of the Lagrangian E - P (A - A0), P the cap's curvature."""
    return energy_at(q, params, where, cap_angle(q, params, where))
