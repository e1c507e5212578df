"""Closed-form results of the paper: critical point, depinning curve, cusp, rigid inclined hairs,
buckling, and the 3D Cassie / anti-Cassie angles.

All functions take radians and lengths in units of the hair length L, broadcast like numpy, and are
jit/vmap/grad compatible. Those that are implicit in their unknown (depinning, cusp, inverse Cassie)
are solved by bracketed bisection + Newton and differentiate by the implicit function theorem.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from jaxhair.batching import vectorize
from jaxhair.elliptic import ellipk, ellipkinc
from jaxhair.params import anti_cassie_angle, cassie_angle  # their home: params.wetting_angles
from jaxhair.roots import solve_root

__all__ = [
    "anti_cassie_angle",
    "buckling_w",
    "cassie_angle",
    "critical_w",
    "cusp",
    "depinning_rhs",
    "depinning_w",
    "laplace_beta",
    "rigid_inclined_s0",
    "young_from_anti_cassie",
    "young_from_cassie",
    "young_from_cassie_clamped",
]


def critical_w(D):
    """Critical point of the P1 <-> F transition at theta = 90 deg: ``w0 = sqrt(L/D)``
    (paper eq. criticalPoint). ``D`` in units of L."""
    return jnp.sqrt(1.0 / jnp.asarray(D))


def young_from_cassie(theta_c, a_over_dy):
    """Invert :func:`cassie_angle` for theta_Y. It increases monotonically in theta_Y, since
    d/dtheta [sin + (pi - theta) cos] = -(pi - theta) sin < 0. NaN where theta_c is below the
    smallest reachable Cassie angle ``arccos(-1 + 2 pi a/Dy)``."""
    return _invert_increasing(cassie_angle, theta_c, a_over_dy)


def young_from_anti_cassie(theta_bar, a_over_dy):
    """Invert :func:`anti_cassie_angle` for theta_Y (increasing, since d/dtheta [sin - theta cos]
    = theta sin > 0). NaN where theta_bar is outside the reachable range."""
    return _invert_increasing(anti_cassie_angle, theta_bar, a_over_dy)


def young_from_cassie_clamped(theta_c, a_over_dy):
    """:func:`young_from_cassie` with the package's one clamp: a Cassie angle below the smallest
    reachable one (``cassie_angle(eps)``, i.e. ``arccos(-1 + 2 pi a/Dy)`` to rounding, reached
    at theta_Y = 0) maps to theta_Y = 0 instead of NaN. There the anti-Cassie pinning angle is
    0, so the tip is never pinned; the clamp keeps residuals that use theta_Y finite and
    continuous on both sides of the reachable range (a root bracket there is not lost, and
    gradients stay finite). A point of the clamped region is no equilibrium: check results
    with the unclamped map."""
    # the inverse's bracket starts at eps (_invert_increasing): clamp onto it
    eps = jnp.finfo(jnp.result_type(theta_c, float)).eps
    t_min = cassie_angle(eps, a_over_dy)
    reachable = theta_c >= t_min
    inverse = young_from_cassie(jnp.where(reachable, theta_c, t_min), a_over_dy)
    return jnp.where(reachable, inverse, 0.0)


@partial(jax.jit, static_argnums=0)
def _invert_increasing(angle_fn, target, a_over_dy):
    target, a_over_dy = jnp.broadcast_arrays(jnp.asarray(target), jnp.asarray(a_over_dy))
    tiny = jnp.finfo(jnp.result_type(target, float)).eps

    def one(tc, a):
        lo, hi = tiny, jnp.pi - tiny
        root = solve_root(lambda t: angle_fn(t, a) - tc, jnp.linspace(lo, hi, 8), n_rounds=19)
        reachable = (tc >= angle_fn(lo, a)) & (tc <= angle_fn(hi, a))
        return jnp.where(reachable, root.x, jnp.nan)

    return vectorize(one, target, a_over_dy)


def rigid_inclined_s0(theta, D, omega):
    """Contact point of P1+ on rigid inclined hairs, ``s0 = L - D cos(Omega - theta)/sin(theta)``
    (paper eq. rigidInclined), valid for 90 deg < theta < 90 deg + Omega."""
    return 1.0 - D * jnp.cos(omega - theta) / jnp.sin(theta)


def laplace_beta(D, R):
    """Angle beta by which a drop of radius R bulges between hairs: ``sin beta = D / (2R)``
    (paper eq. beta)."""
    return jnp.arcsin(jnp.asarray(D) / (2.0 * jnp.asarray(R)))


def buckling_w(beta):
    """Euler buckling threshold of F under Laplace pressure, ``w_B = pi / sqrt(8 sin beta)``."""
    return jnp.pi / jnp.sqrt(8.0 * jnp.sin(beta))


def _tip_integral(theta):
    """``K(m) - F(arcsin(tan(theta/2)) | m)`` with modulus ``cos(theta/2)`` (m = cos^2(theta/2)),
    the arc length (in lambda) of the elastica between the pinned tip and a contact at Young angle
    theta; real for theta <= 90 deg."""
    m = jnp.cos(0.5 * theta) ** 2
    return ellipk(m) - ellipkinc(jnp.arcsin(jnp.clip(jnp.tan(0.5 * theta), -1.0, 1.0)), m)


def depinning_rhs(theta, lam_over_D):
    """Right-hand side of paper eq. depinExplicit, ``L/lambda`` as a function of theta [rad] and
    ``lambda/D``. Its monotonic decrease in theta is the paper's argument that Q1 is never stable.
    Real for ``2 (lambda/D) sqrt(cos theta) <= 1`` and theta < 90 deg; NaN outside."""
    sc = jnp.sqrt(jnp.cos(theta))
    arg = -2.0 * lam_over_D * sc
    return (jnp.arccos(arg) + theta - jnp.pi) / (2.0 * sc) + _tip_integral(theta)


@jax.jit
def depinning_w(theta, D, w_max=50.0):
    """The P1 -> C depinning curve of vertical 2D hairs, paper eq. depinExplicit solved for w at
    given theta (< 90 deg) and D: the root of ``w = depinning_rhs(theta, 1/(w D))``.

    The root is searched on ``[2 sqrt(cos theta)/D, w_max]`` (below the lower end the arccos has
    no real value). Returns NaN where no root exists in that range.
    """
    theta, D = jnp.broadcast_arrays(jnp.asarray(theta, dtype=float), jnp.asarray(D, dtype=float))

    def one(th, d):
        w_lo = 2.0 * jnp.sqrt(jnp.cos(th)) / d

        def res(w):
            return depinning_rhs(th, 1.0 / (w * d)) - w

        grid = jnp.geomspace(w_lo * (1.0 + 1e-12), w_max, 16)
        root = solve_root(res, grid, n_rounds=14)
        ok = root.found & (th < 0.5 * jnp.pi)
        return jnp.where(ok, root.x, jnp.nan)

    return vectorize(one, theta, D)


@jax.jit
def cusp(D):
    """Cusp of the P1 -> C boundary (paper eq. cusp): the lowest Young angle with a metastable
    P1 for vertical 2D hairs. Solves ``K - F(arcsin tan(theta/2)) = 2/(D sqrt(cos theta))`` for
    theta in (0, 90 deg); returns ``(theta_cusp, w_cusp)`` with ``w_cusp = 2/(D sqrt(cos theta))``.
    """
    D = jnp.asarray(D, dtype=float)
    eps = jnp.finfo(D.dtype).eps

    def one(d):
        def res(th):
            return _tip_integral(th) - 2.0 / (d * jnp.sqrt(jnp.cos(th)))

        grid = jnp.linspace(1e-6, 0.5 * jnp.pi - 1e3 * eps, 16, dtype=D.dtype)
        root = solve_root(res, grid, n_rounds=14)
        th = jnp.where(root.found, root.x, jnp.nan)
        return th, 2.0 / (d * jnp.sqrt(jnp.cos(th)))

    return vectorize(one, D)
