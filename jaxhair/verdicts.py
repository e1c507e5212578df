"""The analytic metastability verdict on a (theta, w) grid (the physics that sweeps map).

The fixed-s0 shape does not depend on theta: for each w, theta_eq(s0), alpha - psi_tip and the
theta-free part of F(s0) are computed once on a fine s0 grid, and every theta of the row is then
read off by interpolation (a stable equilibrium is an upward crossing of theta_eq(s0) = theta,
paper eq. stabilityYoung; it is pinned if alpha - psi_tip < theta_pin, eq. depin). This costs one
row of shape solves per w instead of a root search per point. Moved here from
:mod:`jaxhair.sweep` (which re-exports it) so that :mod:`jaxhair.stability` and
:mod:`jaxhair.design` use it without importing the sweep driver.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import analytic
from jaxhair.params import HairParams, Scene, root_angle, wetting_angles
from jaxhair.results import STATES, interior_state

__all__ = ["AnalyticVerdict", "analytic_verdict_grid"]


class AnalyticVerdict(NamedTuple):
    """Analytic metastability at each grid point (arrays of the grid's shape).

    Attributes:
        partial_metastable: a stable, pinned interior equilibrium of the scene's state exists.
        s0: its contact point (the lowest-energy one if several), NaN if none.
        energy: its free energy F(s0) [gamma L], NaN if none.
        suspended_metastable: F (s0 = 1) is a one-sided minimum, theta_shape > pi/2 + Omega.
        n_equilibria: number of interior equilibria (stable or not) found on the s0 grid.
        outcome: state code (:class:`jaxhair.results.STATES`) of where the system is or goes:
            the scene's interior state (P1, P1+, P1- by the sign of omega, or P2) where it is
            metastable, else F where F is, else C for P1 (no pinned stable singlet: the
            interface falls to the substrate); ``none`` for P2 (U or C: not decided here).
        complete: False where the exact shape could not be computed at some s0 of the grid for
            a non-geometric reason (an equilibrium may then be missing from the verdict).
    """

    partial_metastable: jax.Array
    s0: jax.Array
    energy: jax.Array
    suspended_metastable: jax.Array
    n_equilibria: jax.Array
    outcome: jax.Array
    complete: jax.Array


def _row_profile(scene, w, D, omega, s0):
    """theta_eq, alpha - psi_tip and the theta-free energy F(s0) + (1 - s0) cos theta on s0."""
    p = HairParams(theta=jnp.zeros_like(w), w=w, D=D, omega=omega)
    sc = Scene(scene.state, tilted=scene.state == "P1")  # P2 needs vertical roots
    sh = analytic.shape_fixed_s0(sc, p, s0)
    teq = jnp.where(sh.ok, analytic.shape_theta_eq(sh), jnp.nan)
    f0 = analytic.free_energy(sc, HairParams(jnp.pi / 2, w, D, omega), s0)  # cos(pi/2) = 0
    # geometric failures (no physical shape there) are answers; any other failure may hide one
    geometric = analytic.SHAPE_NO_ROOT | analytic.SHAPE_CLEARANCE | analytic.SHAPE_IMPRECISE
    complete = ~jnp.any((sh.reason & ~geometric) != 0)
    return teq, sh.alpha - sh.psi_tip, f0, complete


def _point_verdict(
    teq, beta, f0, s0, theta_shape, theta_pin, omega, interior_state, fallback, complete
):
    v = teq - theta_shape
    up = (v[:-1] < 0) & (v[1:] >= 0)  # upward crossing: d theta_eq/d s0 > 0, stable
    crossing = ((v[:-1] < 0) != (v[1:] < 0)) & jnp.isfinite(v[:-1] + v[1:])
    frac = jnp.clip(v[:-1] / jnp.where(v[:-1] == v[1:], 1.0, v[:-1] - v[1:]), 0.0, 1.0)

    def lerp(a):
        return a[:-1] + frac * (a[1:] - a[:-1])

    s_star = lerp(s0)
    pinned = lerp(beta) < theta_pin
    energy = lerp(f0) - (1.0 - s_star) * jnp.cos(theta_shape)
    interior = (s_star > 1e-9) & (s_star < 1.0 - 1e-9)
    good = up & crossing & pinned & interior & jnp.isfinite(energy)
    best = jnp.argmin(jnp.where(good, energy, jnp.inf))
    found = jnp.any(good)
    suspended = theta_shape > 0.5 * jnp.pi + omega
    return AnalyticVerdict(
        partial_metastable=found,
        s0=jnp.where(found, s_star[best], jnp.nan),
        energy=jnp.where(found, energy[best], jnp.nan),
        suspended_metastable=suspended,
        n_equilibria=jnp.sum(crossing & interior),
        outcome=jnp.where(found, interior_state, jnp.where(suspended, STATES.F, fallback)).astype(
            jnp.int32
        ),
        complete=jnp.asarray(complete) & jnp.ones_like(found),
    )


@partial(jax.jit, static_argnums=0, static_argnames=("n_s0",))
def analytic_verdict_grid(scene: Scene, params: HairParams, *, n_s0: int = 257) -> AnalyticVerdict:
    """Analytic verdict on a grid: ``params.w`` (and D, omega, a/Dy) of shape ``(n_w,)`` or
    scalar, ``params.theta`` of shape ``(n_theta,)``; the result has shape ``(n_w, n_theta)``.
    The s0 grid of ``n_s0`` points gives s0 to O(1/n_s0^2) by linear interpolation."""
    theta = jnp.atleast_1d(jnp.asarray(params.theta, float))
    w = jnp.atleast_1d(jnp.asarray(params.w, float))
    D, omega, a = (
        jnp.broadcast_to(jnp.asarray(x, float), w.shape)
        for x in (params.D, root_angle(scene, params), params.a_over_dy)
    )
    s0 = jnp.linspace(0.0, 1.0, n_s0, dtype=w.dtype)

    fallback = STATES.none if scene.state == "P2" else STATES.C

    def row(w_, D_, om_, a_):
        teq, beta, f0, complete = _row_profile(scene, w_, D_, om_, s0)
        th_shape, th_pin = wetting_angles(scene, HairParams(theta, w_, D_, om_, a_))
        inside = interior_state(scene.state, scene.tilted, om_)

        def point(ts, tp):
            return _point_verdict(teq, beta, f0, s0, ts, tp, om_, inside, fallback, complete)

        return jax.vmap(point)(th_shape, th_pin)

    return jax.vmap(row)(w, D, omega, a)
