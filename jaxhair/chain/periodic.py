"""Periodic states of the chain: cells sampled from the exact solutions, and Newton polishes of
the one-cell energy at fixed theta or at fixed contacts (:mod:`jaxhair.chain`)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic, laplace
from jaxhair.chain.cell import (
    ChainSpec,
    Gap,
    _cell_energy,
    energy,
)
from jaxhair.params import HairParams, Scene, pressure_value, wetting_angles

__all__ = [
    "Polished",
    "encode_hair",
    "from_analytic",
    "from_f_solution",
    "node_arclengths",
    "polish",
    "polish_at_contacts",
]


# ---------------------------------------------------------------- periodic states


def node_arclengths(s0, pieces):
    """Node arc lengths of a hair cut at contact ``s0`` into ``pieces = (n_lower, n_upper)``
    uniform segments (traceable in s0)."""
    n1, n2 = pieces
    t1 = jnp.arange(n1 + 1) / n1
    t2 = jnp.arange(1, n2 + 1) / n2
    return jnp.concatenate([s0 * t1, s0 + (1.0 - s0) * t2])


def encode_hair(psi, contacts, pieces):
    """Hair variables (contacts, q) from node angles ``psi`` (root first, N + 1) on the mesh cut
    at ``contacts`` (lower first) into ``pieces``; q_i = dpsi_i / sqrt(h_i)."""
    one = jnp.ones_like(psi[0])
    bounds = [0.0 * one, *(jnp.asarray(c) for c in contacts), one]
    reps = np.asarray(pieces)
    lengths = jnp.stack([bounds[j + 1] - bounds[j] for j in range(len(reps))])
    sqh = jnp.repeat(jnp.sqrt(lengths / reps), reps, total_repeat_length=int(reps.sum()))
    q = jnp.diff(psi) / sqh
    if not contacts:
        return q
    return jnp.concatenate([jnp.stack([jnp.asarray(c) for c in contacts]), q])


def _kind(spec: ChainSpec) -> str:
    two = all(len(p) == 2 for p in spec.pieces)
    if spec.gaps == (Gap("tip", "free"),) and two:
        return "P1"
    if spec.gaps == (Gap("tip", "tip"), Gap("free", "free")) and two:
        if spec.pieces[0] != spec.pieces[1]:
            raise ValueError("the doublet's two hairs need the same mesh")
        return "P2"
    raise ValueError("expected a p1_spec or p2_spec cell")


def from_analytic(spec: ChainSpec, params: HairParams, s0):
    """One periodic P1 or P2 cell sampled at the mesh nodes from the exact fixed-s0 shape
    (:func:`jaxhair.analytic.psi_profile`); scalar ``params`` and ``s0`` (vmap for batches).
    P2 uses vertical roots (its mirror symmetry needs omega = 0). Polish the result with
    :func:`polish` (fixed theta) or :func:`polish_at_contacts` (fixed s0)."""
    kind = _kind(spec)
    tilted = kind == "P1"
    omega = params.omega if tilted else 0.0 * params.w
    scene = Scene(kind, tilted=tilted, three_d=False)
    prm = HairParams(params.theta, params.w, params.D, omega)
    pieces = spec.pieces[0]
    psi = analytic.psi_profile(scene, prm, s0, node_arclengths(s0, pieces))
    psi = psi.at[0].set(omega)
    x0 = encode_hair(psi, [s0], pieces)
    return x0 if kind == "P1" else jnp.concatenate([x0, encode_hair(-psi, [s0], pieces)])


def from_f_solution(spec: ChainSpec, params: HairParams):
    """One periodic F cell (:func:`f_spec`) sampled from the exact F hair of
    :func:`jaxhair.laplace.psi_profile` (eq. fullySuspendedLaplace: buckled above w_B, bent
    for Omega != 0) for P > 0, the straight hair at Omega otherwise; scalar ``params``. Polish
    with :func:`polish`."""
    if spec.gaps != (Gap("tip", "tip"),) or len(spec.pieces[0]) != 1:
        raise ValueError("expected an f_spec cell")
    n = spec.pieces[0][0]
    P = pressure_value(params)
    s = jnp.arange(n + 1) / n
    p_safe = jnp.where(P > 0, P, 1.0)
    bent = laplace.psi_profile(s, params.w, p_safe, params.D, params.omega)
    psi = jnp.where(P > 0, bent, 0.0 * s + params.omega)
    return encode_hair(psi.at[0].set(params.omega), [], (n,))


class Polished(NamedTuple):
    """A critical point of the periodic (one-cell) energy.

    Attributes:
        x: cell variables.
        theta: the contact angle of the equilibrium [rad] (the input theta for :func:`polish`;
            the one that makes the fixed contacts an equilibrium for :func:`polish_at_contacts`;
            the Cassie angle in 3D).
        theta_spread: for :func:`polish_at_contacts`, the spread of cos(theta) over the free
            contacts (zero for a uniform state, where all give the same angle); 0 otherwise.
        grad_norm: norm of the gradient in the variables that were solved for.
    """

    x: jax.Array
    theta: jax.Array
    theta_spread: jax.Array
    grad_norm: jax.Array


def polish(x_cell, spec: ChainSpec, params: HairParams, n_iter: int = 8) -> Polished:
    """Newton's method on the periodic (K = 1) energy at fixed theta from ``x_cell`` (e.g.
    :func:`from_analytic`): it converges to the nearby critical point, minimum or saddle. A
    critical point of the cell is one of every chain of copies (translation symmetry). Near a
    fold the discrete equilibrium may not exist at a given theta; use
    :func:`polish_at_contacts` there."""
    fun = lambda v: energy(v, spec, params)  # noqa: E731
    grad, hess = jax.grad(fun), jax.hessian(fun)
    x = jax.lax.fori_loop(0, n_iter, lambda _, v: v - jnp.linalg.solve(hess(v), grad(v)), x_cell)
    theta, _ = wetting_angles(Scene(three_d=spec.three_d), params)
    return Polished(x, theta, jnp.zeros_like(theta), jnp.linalg.norm(grad(x)))


def polish_at_contacts(x_cell, spec: ChainSpec, params: HairParams, n_iter: int = 8) -> Polished:
    """Newton on the shape variables with every free contact held fixed, then the angle that
    makes the contacts an equilibrium: theta enters the energy only through -cos(theta) times
    the wetted length, linear in each contact with slope +cos(theta), so dE/dc_i = 0 gives
    cos(theta) = -dE_rest/dc_i (E_rest: the energy without the theta terms). This parametrises
    the equilibria by their contact point and passes through folds, where theta(s0) turns and
    Newton at fixed theta has no root. ``params.theta`` is ignored. Needs free contacts."""
    idx, cidx = spec.shape_indices, spec.contact_indices
    if cidx.size == 0:
        raise ValueError("polish_at_contacts needs a cell with free contacts")
    fun = lambda v: _cell_energy(v, v, spec, params, wet=False)  # noqa: E731
    grad, hess = jax.grad(fun), jax.hessian(fun)

    def step(_, v):
        return v.at[idx].add(-jnp.linalg.solve(hess(v)[np.ix_(idx, idx)], grad(v)[idx]))

    x = jax.lax.fori_loop(0, n_iter, step, x_cell)
    g = grad(x)
    cos_t = -g[cidx]
    theta = jnp.arccos(jnp.clip(jnp.mean(cos_t), -1.0, 1.0))
    return Polished(x, theta, jnp.max(cos_t) - jnp.min(cos_t), jnp.linalg.norm(g[idx]))
