"""Scalar root finding: jit/vmap friendly, differentiable by the implicit function theorem.

:func:`solve_root` runs a fixed number of multisection rounds (no data-dependent while loops), so
a vmapped batch costs the same as one point, and it returns a ``found`` flag instead of raising.
The residual is traced once (inside one ``fori_loop`` body), which keeps compile times small even
when the residual is itself an elliptic-function solve. Derivatives with respect to anything the
residual closes over come from ``jax.lax.custom_root`` (dx = -(dg/dp)/(dg/dx) dp), never from
differentiating through the iterations.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = [
    "Root",
    "solve_root",
]


class Root(NamedTuple):
    """A root ``x`` of a scalar function, whether a sign change was ``found``, and the
    ``residual``: the larger |value| at the two ends of the final bracket. It is ~0 at a true root
    and stays large where the "sign change" is a jump of a discontinuous function."""

    x: jax.Array
    found: jax.Array
    residual: jax.Array


def _pick(values, from_end):
    """Index of the first (or last) interval whose end values differ in sign; a zero counts as
    positive so a root sitting on a node is seen once. NaN never makes a sign change."""
    neg = values < 0
    change = (neg[1:] != neg[:-1]) & jnp.isfinite(values[1:]) & jnp.isfinite(values[:-1])
    idx = jnp.arange(change.shape[0])
    if from_end:
        i = jnp.max(jnp.where(change, idx, -1))
    else:
        i = jnp.min(jnp.where(change, idx, change.shape[0]))
    return jnp.clip(i, 0, change.shape[0] - 1), jnp.any(change)


def _multisection(fun, grid, n_rounds, from_end):
    n = grid.shape[0]
    t = jnp.linspace(0.0, 1.0, n, dtype=grid.dtype)

    def body(r, carry):
        lo, hi, f_lo, f_hi, found = carry
        # Round 0 scans the caller's grid; later rounds subdivide the current bracket.
        pts = jnp.where(r == 0, grid, lo + (hi - lo) * t)
        vals = jax.vmap(fun)(pts)
        i, ok = _pick(vals, from_end)
        keep = (r > 0) & ~ok  # a later round without a sign change keeps its bracket
        lo = jnp.where(keep, lo, pts[i])
        hi = jnp.where(keep, hi, pts[i + 1])
        f_lo = jnp.where(keep, f_lo, vals[i])
        f_hi = jnp.where(keep, f_hi, vals[i + 1])
        return lo, hi, f_lo, f_hi, jnp.where(r == 0, ok, found)

    zero = jnp.zeros((), grid.dtype)
    lo, hi, f_lo, f_hi, found = jax.lax.fori_loop(
        0, n_rounds + 1, body, (grid[0], grid[-1], zero, zero, jnp.array(False))
    )
    # Final regula falsi step inside the (tiny) bracket.
    denom = f_hi - f_lo
    frac = jnp.where(denom != 0, -f_lo / jnp.where(denom != 0, denom, 1.0), 0.5)
    x = lo + jnp.clip(frac, 0.0, 1.0) * (hi - lo)
    # aux travels as floats: custom_root gives boolean aux outputs a wrong tangent type when
    # it is itself differentiated (nested solves).
    return x, (found.astype(x.dtype), jnp.maximum(jnp.abs(f_lo), jnp.abs(f_hi)))


def solve_root(fun, grid, *, n_rounds: int = 18, from_end: bool = False) -> Root:
    """Root of the scalar ``fun`` at the first (``from_end``: last) sign change on ``grid``.

    ``grid`` is a sorted 1D array; each of the ``n_rounds`` refinement rounds subdivides the
    bracket into ``len(grid) - 1`` parts, so the bracket shrinks by ``(len(grid)-1)**n_rounds``.
    Without a sign change ``found`` is False and ``x`` is meaningless. Differentiable through
    ``fun``'s closure; the grid is not differentiated.
    """
    grid = jax.lax.stop_gradient(jnp.asarray(grid))

    def solve(f, _guess):
        return _multisection(f, grid, n_rounds, from_end)

    def tangent_solve(g, y):
        return y / g(jnp.ones_like(y))

    x, (found, residual) = jax.lax.custom_root(fun, grid[0], solve, tangent_solve, has_aux=True)
    return Root(x, found > 0.5, residual)
