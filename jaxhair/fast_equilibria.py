"""Fast exact equilibria: Newton continuation of the shape along s0, joint Newton at the roots.

:func:`jaxhair.analytic.equilibria` brackets every shape solve (a multisection root in the
elliptic unknown at each of 65 scan points, then nested multisection for every equilibrium):
robust, but some 10^5 evaluations of the elastica per point. This module computes the same
equilibria from a few hundred:

1. Continuation in s0. At s0 = 1 the shape is known in closed form (straight hair, alpha = pi/2:
   k = cos(pi/4 - Omega/2)). Stepping s0 down the same scan grid, the elliptic unknown
   z = log(1 - m) + 2 w (1 - s0) (:mod:`jaxhair.elastica`) is predicted from the exact tangent
   dz/ds0 = -(dg/ds0)/(dg/dz) of the shape residual g and corrected by Newton's method on g.
   Because the branch starts at the unique straight solution and follows it continuously, it is
   the physical branch that the bracketed solver selects (the root nearest m = 1).
2. theta_eq(s0) and its exact derivative at every scan point locate the sign changes of
   theta_eq - theta, exactly as the bracketed scan does (same grid, same selection of the
   lowest-s0 roots).
3. Each root is polished by Newton's method on the pair (g, theta_eq - theta) in (z, s0) with the
   exact 2x2 Jacobian (forward-mode autodiff), kept inside its scan interval.

Every step is checked: a Newton correction that does not bring the residual below ``tol``, a
point that leaves the physical side (v = K - u <= 0), a non-finite value, or a root that does
not converge inside its interval sets ``certified = False``. :func:`equilibria_fast` then
recomputes exactly those points with the bracketed solver (the fallback), so its results are
the bracketed solver's wherever the fast path is not certified.

Fixed iteration counts throughout (no data-dependent loops), so a vmapped batch costs the same
per point whatever the parameters, and the compiled program is shared by all batches of one
shape.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic as an
from jaxhair.params import HairParams, Scene

__all__ = ["FastEquilibria", "equilibria_fast", "equilibria_newton"]

# Newton corrections per scan step (the predictor is the exact tangent; 6 corrections certify 98.5%
# of random points with w up to 100, 3 only 67%), and joint Newton steps per root.
_N_CORRECT = 6
_N_POLISH = 6
# extra continuation nodes next to s0 = 1 (see _scan_point)
_N_EXTRA = 12
# residual [rad] below which a Newton solution counts as converged (the bracketed solver's own
# imprecision threshold)
_TOL = 1e-9


class FastEquilibria(NamedTuple):
    """:class:`jaxhair.analytic.Equilibria` from the Newton path, and whether it is certified
    (every Newton solve converged on the physical branch; else the bracketed solver's result
    is the reference)."""

    equilibria: an.Equilibria
    certified: jax.Array


def _g_theta(state, z, s0, w, D, om):
    """Shape residual g and theta_eq at (z, s0)."""
    g, (_, alpha, psi0, _, _) = an._angles(state, z, s0, w, D, om)
    return g, jnp.pi - alpha + psi0


def _jac(state, z, s0, w, D, om):
    """(g, theta_eq) and their exact Jacobian in (z, s0) by forward mode (two tangents)."""

    def f(x):
        g, t = _g_theta(state, x[0], x[1], w, D, om)
        out = jnp.stack([g, t])
        return out, out

    jac, val = jax.jacfwd(f, has_aux=True)(jnp.stack([z, s0]))
    # The barrier keeps XLA from fusing (and so recomputing) the whole elastica evaluation into
    # every consumer of these few numbers: measured 30x slower without it.
    return jax.lax.optimization_barrier((val, jac))


def _correct(state, z, s0, w, D, om, z_lo, z_hi):
    """Newton corrections of z at fixed s0; returns z and the final |g|."""

    def body(_, z):
        g, dg = jax.jvp(lambda x: _g_theta(state, x, s0, w, D, om)[0], (z,), (jnp.ones_like(z),))
        g, dg = jax.lax.optimization_barrier((g, dg))  # see _jac
        step = jnp.where(dg != 0, -g / jnp.where(dg != 0, dg, 1.0), 0.0)
        return jnp.clip(z + jnp.clip(step, -4.0, 4.0), z_lo, z_hi)

    z = jax.lax.fori_loop(0, _N_CORRECT, body, z)
    return z


def _scan_point(state, max_roots, grid, th, w, D, om):
    dtype = grid.dtype
    n = grid.shape[0]
    # s0 = 1: straight hair, k = cos(pi/4 - Omega/2), u = 0 so z = log(1 - k^2)
    z1 = jnp.log(jnp.sin(0.25 * jnp.pi - 0.5 * om) ** 2)

    def step(carry, s0):
        z_prev, s_prev, dz_prev = carry
        z_lo, z_hi = an.z_range(w * (1.0 - s0), an._V_MAX)
        z0 = jnp.clip(z_prev + dz_prev * (s0 - s_prev), z_lo, z_hi)
        z = _correct(state, z0, s0, w, D, om, z_lo, z_hi)
        (g, t), jac = _jac(state, z, s0, w, D, om)
        gz, gs = jac[0, 0], jac[0, 1]
        dz = jnp.where(gz != 0, -gs / jnp.where(gz != 0, gz, 1.0), 0.0)
        dt = jac[1, 1] + jac[1, 0] * dz  # total d theta_eq / d s0 along the branch
        return (z, s0, dz), (z, g, t, dt)

    # From s0 = 1 down to 0. Next to s0 = 1, z changes by O(1) while u = w (1 - s0) grows from 0
    # to O(1) (the elastica forms its boundary layer), which one grid step of u = w/n_scan does
    # not resolve for floppy hairs: extra nodes at geometrically shrinking distance from s0 = 1
    # (1 - h 2^-j, h the grid step) carry the branch there; only grid nodes are reported.
    h = 1.0 / (n - 1)
    extra = 1.0 - h * 2.0 ** -np.arange(_N_EXTRA, 0, -1)
    path = jnp.concatenate([jnp.asarray(extra, dtype), grid[::-1][1:]])
    init = (z1, jnp.ones((), dtype), jnp.zeros((), dtype))
    _, (z_n, g_n, t_n, _) = jax.lax.scan(step, init, path)
    z_n, g_n, t_n = (
        jnp.concatenate([a[:1] * 0 + b, a[_N_EXTRA:]])[::-1]
        for a, b in ((z_n, z1), (g_n, 0.0), (t_n, 0.5 * jnp.pi + om))
    )
    # flags of the shape at every scan point (in_range, clearance, finiteness), as the
    # bracketed scan computes them
    sols = jax.vmap(
        lambda z, s0, g: an._finish_shape(state, z, jnp.abs(g) < _TOL, jnp.abs(g), s0, w, D, om)
    )(z_n, grid, g_n)
    node_ok = sols.shape.ok
    up_v = sols.up.v
    converged_nodes = (jnp.abs(g_n) < _TOL) & (up_v > 0)
    # P1 regions without a shape (NO_ROOT from the geometry) are expected; a node whose Newton
    # failed elsewhere is not certified
    geometric_fail = (sols.shape.reason & an.SHAPE_CLEARANCE) != 0
    values = jnp.where(node_ok, t_n, jnp.nan) - th
    change = ((values[1:] < 0) != (values[:-1] < 0)) & jnp.isfinite(values[1:] + values[:-1])
    order = jnp.argsort(~change, stable=True)[:max_roots]

    i = order
    lo, hi = grid[i], grid[i + 1]
    f_lo, f_hi = values[i], values[i + 1]
    denom = f_hi - f_lo
    frac = jnp.where(denom != 0, -f_lo / jnp.where(denom != 0, denom, 1.0), 0.5)
    frac = jnp.where(jnp.isfinite(frac), jnp.clip(frac, 0.0, 1.0), 0.5)
    z0 = z_n[i] + frac * (z_n[i + 1] - z_n[i])
    z0 = jnp.where(jnp.isfinite(z0), z0, z1)
    s_start = lo + frac * (hi - lo)
    return _Scan(
        z0,
        s_start,
        lo,
        hi,
        change[order],
        jnp.sum(change),
        sols.shape.reason,
        converged_nodes | geometric_fail,
        jnp.isfinite(t_n) | geometric_fail,
    )


class _Scan(NamedTuple):
    z0: jax.Array
    s_start: jax.Array
    lo: jax.Array
    hi: jax.Array
    change: jax.Array
    n_change: jax.Array
    node_reason: jax.Array
    node_converged: jax.Array
    node_finite: jax.Array


def _polish(state, z0, s_start, lo, hi, th, w, D, om):
    """Joint Newton on (g, theta_eq - theta) in (z, s0), s0 kept in [lo, hi]."""

    def body(_, x):
        (g, t), jac = _jac(state, x[0], x[1], w, D, om)
        r0, r1 = g, t - th
        det = jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
        safe = jnp.where(det != 0, det, 1.0)
        dz = jnp.where(det != 0, -(jac[1, 1] * r0 - jac[0, 1] * r1) / safe, 0.0)
        ds = jnp.where(det != 0, -(jac[0, 0] * r1 - jac[1, 0] * r0) / safe, 0.0)
        return jnp.stack([x[0] + jnp.clip(dz, -4.0, 4.0), jnp.clip(x[1] + ds, lo, hi)])

    x = jax.lax.fori_loop(0, _N_POLISH, body, jnp.stack([z0, s_start]))
    (g, t), jac = _jac(state, x[0], x[1], w, D, om)
    res = jnp.maximum(jnp.abs(g), jnp.abs(t - th))
    gz, gs = jac[0, 0], jac[0, 1]
    dteq = jac[1, 1] - jac[1, 0] * gs / jnp.where(gz != 0, gz, 1.0)
    return x[0], x[1], res, dteq


def _roots(state, max_roots, sc, th, th_pin, w, D, om):
    """Polished roots and observables of one point from its scan."""
    dtype = w.dtype
    pol = jax.vmap(lambda *a: _polish(state, *a, th, w, D, om))
    z_r, s_r, res_r, dteq = pol(sc.z0, sc.s_start, sc.lo, sc.hi)

    def observables(z, x):
        sol = an._finish_shape(state, z, jnp.ones((), bool), jnp.zeros((), dtype), x, w, D, om)
        energy = an._energy(sol, x, w, D, th)
        x_tip = an._geometry(sol, x, w, om).x_tip
        return sol.shape, energy, x_tip

    sh, energy, x_tip = jax.vmap(observables)(z_r, s_r)
    change = sc.change
    sh = sh._replace(ok=sh.ok & (res_r < _TOL), residual=res_r)
    touching = (2.0 * x_tip >= D) if state == "P2" else (x_tip >= D)
    interior = change & (s_r > 1e-9) & (s_r < 1.0 - 1e-9)
    valid = interior & sh.ok
    touching = valid & touching
    valid = valid & ~touching
    geometric = an.SHAPE_NO_ROOT | an.SHAPE_CLEARANCE | an.SHAPE_IMPRECISE
    reason = (
        jnp.where(sc.n_change > max_roots, an.EQ_TOO_MANY_ROOTS, 0)
        | jnp.where(jnp.any((sc.node_reason & ~geometric) != 0), an.EQ_SHAPE_FAILED, 0)
        | jnp.where(
            jnp.any(interior & ~sh.ok & ((sh.reason & an.SHAPE_CLEARANCE) == 0)),
            an.EQ_ROOT_FAILED,
            0,
        )
    )
    certified = (
        jnp.all(sc.node_converged) & jnp.all(~change | (res_r < _TOL)) & jnp.all(sc.node_finite)
    )
    nan = jnp.nan
    eq = an.Equilibria(
        s0=jnp.where(valid, s_r, nan),
        energy=jnp.where(valid, energy, nan),
        alpha=jnp.where(valid, sh.alpha, nan),
        psi0=jnp.where(valid, sh.psi0, nan),
        psi_tip=jnp.where(valid, sh.psi_tip, nan),
        dtheta_ds0=jnp.where(valid, dteq, nan),
        stable=valid & (dteq > 0),
        pinned=valid & (sh.alpha - sh.psi_tip < th_pin),
        valid=valid,
        suspended_metastable=th > 0.5 * jnp.pi + om,
        touching=touching,
        complete=reason == an.EQ_COMPLETE,
        reason=reason,
    )
    return FastEquilibria(eq, certified)


@partial(jax.jit, static_argnums=0, static_argnames=("n_scan", "max_roots"))
def equilibria_newton(scene: Scene, params: HairParams, *, n_scan: int = 64, max_roots: int = 4):
    """Equilibria by Newton continuation (see the module docstring), batched over the broadcast
    shape of the parameters, with a ``certified`` flag per point. Uncertified points are to be
    recomputed by :func:`jaxhair.analytic.equilibria` (:func:`equilibria_fast` does that)."""
    _, w, D, theta_shape, theta_pin, omega = an._broadcast_inputs(scene, params, 0.0)
    grid = jnp.linspace(0.0, 1.0, n_scan + 1, dtype=w.dtype)
    shape = w.shape
    th, th_pin, w, D, omega = (a.reshape(-1) for a in (theta_shape, theta_pin, w, D, omega))
    scan = jax.vmap(partial(_scan_point, scene.state, max_roots, grid))(th, w, D, omega)
    # the roots are polished in a second batch, not inside the scan's program
    out = jax.vmap(partial(_roots, scene.state, max_roots))(scan, th, th_pin, w, D, omega)
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), out)


def equilibria_fast(scene: Scene, params: HairParams, *, n_scan: int = 64, max_roots: int = 4):
    """All interior equilibria, as :func:`jaxhair.analytic.equilibria` (same fields, same roots),
    from the Newton path; points it cannot certify are recomputed by the bracketed solver.
    Host-side (not jittable: the fallback batch is gathered on the host). Returns
    ``(Equilibria, certified)`` with ``certified`` the fast path's flag per point."""
    res = equilibria_newton(scene, params, n_scan=n_scan, max_roots=max_roots)
    certified = np.asarray(res.certified)
    eq = res.equilibria
    if certified.all():
        return eq, res.certified
    shape = certified.shape
    bad = np.flatnonzero(~certified.reshape(-1))
    # pad the fallback batch to a power of two (>= 8) so that its compiled program is reused
    size = max(8, 1 << int(len(bad) - 1).bit_length())
    idx = np.concatenate([bad, np.full(size - len(bad), bad[0])])
    flat_params = jax.tree_util.tree_map(
        lambda a: jnp.broadcast_to(jnp.asarray(a, float), shape).reshape(-1)[idx], params
    )
    ref = an.equilibria(scene, flat_params, n_scan=n_scan, max_roots=max_roots)
    ref = jax.tree_util.tree_map(lambda a: np.asarray(a)[: len(bad)], ref)

    def merge(fast, slow):
        fast = np.array(fast)
        flat = fast.reshape((-1,) + fast.shape[len(shape) :])
        flat[bad] = np.asarray(slow)
        return jnp.asarray(flat.reshape(fast.shape))

    return jax.tree_util.tree_map(merge, eq, ref), res.certified
