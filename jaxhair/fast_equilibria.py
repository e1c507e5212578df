"""Fast exact equilibria: Newton continuation of the shape along s0, joint Newton at the roots.

:func:`jaxhair.analytic.equilibria` brackets every shape solve (a multisection root in the
elliptic unknown at each of 65 scan points, then nested multisection for every equilibrium):
robust, but some 10^5 evaluations of the elastica per point. This module computes the same
equilibria from about 260:

1. Continuation in s0. At s0 = 1 the shape is known in closed form (straight hair, alpha = pi/2:
   k = cos(pi/4 - Omega/2)). Stepping s0 down through the scan grid and, next to s0 = 1, extra
   nodes that resolve the elastica's boundary layer, the elliptic unknown
   z = log(1 - m) + 2 w (1 - s0) (:mod:`jaxhair.elastica`) is extrapolated quadratically from
   the last three nodes and corrected by Newton's method on the shape residual g (2 corrections
   per node, 5 in the boundary layer and next to s0 = 0: the measured need plus one). Because
   the branch starts at the unique straight solution and follows it continuously, it is the
   physical branch that the bracketed solver selects (the root nearest m = 1). The whole
   continuation is one ``lax.scan`` with one forward-mode evaluation per step (one program
   site: a small compiled program).
2. theta_eq at every grid node locates the sign changes of theta_eq - theta exactly as the
   bracketed scan does (same grid, same selection of the lowest-s0 roots); the extra nodes
   inside a root's grid interval narrow its start.
3. Each root is polished by Newton's method on the pair (g, theta_eq - theta) in (z, s0) with the
   exact 2x2 Jacobian (forward-mode autodiff), kept inside its scan interval; the Jacobian's
   last evaluation gives d theta_eq / d s0 along the branch. The continuation polishes the
   first 2 roots of a point (no benchmark point has more); a point with more is not certified.

Every step is checked: a Newton correction that does not bring the residual below ``_TOL``, a
node that leaves the physical side (v = K - u <= 0), a non-finite value, more sign changes
than polished roots, or a root that does not converge inside its interval sets
``certified = False``. :func:`equilibria_fast` repairs exactly those points: first with the
bracketed solver's own shape solve at every node (the reference, so the nodes are certified by
construction) and Newton-polished roots (all ``max_roots``), then, where a root still does not
converge, with the bracketed solver itself. Its results are the bracketed solver's wherever the
continuation is not certified (about 0.5 % of random P1 points, 0 % of P2: small D, where the
P1 branch ends before s0 = 0).

Fixed iteration counts throughout (no data-dependent loops), so a vmapped batch costs the same
per point whatever the parameters, and the compiled program is shared by all batches of one
shape. :func:`equilibria_fast` splits batches of 64 points or more over the machine's cores
(one XLA execution per thread).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic as an
from jaxhair.params import HairParams, Scene

__all__ = ["FastEquilibria", "equilibria_fast", "equilibria_newton"]

# Continuation schedule: Newton corrections of z per node. Measured on 2048 random points per
# state (w log-uniform 0.1 .. 100, starting from fully converged nodes), the corrections needed
# to reach |g| < 1e-10 are at most 4 within 3 grid steps of s0 = 1 (the elastica's boundary
# layer: u = w (1 - s0) grows from 0 to O(1) and z moves by O(1)), 3 up to 8 steps from s0 = 1
# and within 5 of s0 = 0 (the lower segment vanishes), 4 at s0 = 0, and 2 elsewhere (except on
# P1 branches that end early, which the repair tier takes). So: _N_CORRECT_HARD on the nodes
# within _HARD_TOP grid steps of s0 = 1 and _HARD_BOTTOM of s0 = 0, _N_CORRECT elsewhere.
_N_CORRECT = 2
_N_CORRECT_HARD = 5
_HARD_TOP = 8
_HARD_BOTTOM = 5
# the boundary layer: extra nodes at 1 - _SPAN h 2^(-j/2), j = 1 .. _N_EXTRA (h the grid step)
_SPAN = 4
_N_EXTRA = 16
# joint Newton steps per root (the Jacobian of the last one gives dtheta_eq/ds0)
_N_POLISH = 5
# roots polished per point by the continuation path (no random point of the benchmark has more
# than 2 sign changes of theta_eq - theta; a point with more goes to the repair tier)
_FAST_SLOTS = 2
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
    """(g, theta_eq) and their exact Jacobian in (z, s0): one forward pass, two tangents."""

    def f(x):
        return jnp.stack(_g_theta(state, x[0], x[1], w, D, om))

    val, lin = jax.linearize(f, jnp.stack([z, s0]))
    eye = jnp.eye(2, dtype=val.dtype)
    jac = jnp.stack([lin(eye[0]), lin(eye[1])], axis=1)
    # The barrier keeps XLA from fusing (and so recomputing) the whole elastica evaluation into
    # every consumer of these few numbers: measured 30x slower without it.
    return jax.lax.optimization_barrier((val, jac))


class _Path(NamedTuple):
    """The static continuation path (numpy; see _schedule)."""

    s0: np.ndarray  # one entry per Newton correction, from s0 = 1 down to 0
    first: np.ndarray  # the entry is the first correction at a new node (z is predicted there)
    nodes: np.ndarray  # every node, ascending, ending with s0 = 1
    node_entry: np.ndarray  # the last entry of every node below 1
    grid_pos: np.ndarray  # position of every grid node in ``nodes``


def _schedule(n_scan):
    """Continuation path: the scan grid, plus extra nodes in the boundary layer next to s0 = 1
    (at 1 - _SPAN h 2^(-j/2), j = 1 .. _N_EXTRA, h the grid step)."""
    h = 1.0 / n_scan
    grid = np.linspace(0.0, 1.0, n_scan + 1)
    d = _SPAN * h * 2.0 ** (-np.arange(1, _N_EXTRA + 1) / 2.0)
    on_grid = np.min(np.abs(d[:, None] - h * np.arange(1, _SPAN + 1)[None, :]), 1) < 1e-3 * h
    nodes = np.sort(np.concatenate([1.0 - d[~on_grid], grid]))
    down = nodes[:-1][::-1]  # the path, below s0 = 1
    hard = (down > 1.0 - _HARD_TOP * h - 1e-3 * h) | (down < _HARD_BOTTOM * h + 1e-3 * h)
    counts = np.where(hard, _N_CORRECT_HARD, _N_CORRECT)
    s0 = np.repeat(down, counts)
    first = np.zeros(s0.shape, bool)
    first[np.concatenate([[0], np.cumsum(counts)[:-1]])] = True
    node_entry = (np.cumsum(counts) - 1)[::-1]  # ascending, as ``nodes[:-1]``
    grid_pos = np.array([int(np.argmin(np.abs(nodes - x))) for x in grid])
    return _Path(s0, first, nodes, node_entry, grid_pos)


def _extrapolate(s_h, z_h, n_h, s):
    """z at s from the last (up to) three continuation nodes ``(s_h, z_h)`` (newest last):
    quadratic (Lagrange) through three, linear through two, constant from one."""
    (sa, sb, sc), (za, zb, zc) = s_h, z_h
    quad = (
        za * (s - sb) * (s - sc) / ((sa - sb) * (sa - sc))
        + zb * (s - sa) * (s - sc) / ((sb - sa) * (sb - sc))
        + zc * (s - sa) * (s - sb) / ((sc - sa) * (sc - sb))
    )
    lin = zc + (zc - zb) * (s - sc) / (sc - sb)
    z = jnp.where(n_h >= 3, quad, jnp.where(n_h >= 2, lin, zc))
    return jnp.where(jnp.isfinite(z), z, zc)


def _continuation(state, path, w, D, om):
    """z on the physical branch at every entry of the path (see _schedule), from the straight
    hair at s0 = 1: at a new node z is extrapolated from the previous nodes, then every entry is
    one Newton correction of the shape residual g in z (one forward-mode evaluation: a single
    program site for the whole continuation, which keeps the compiled program small)."""
    dtype = w.dtype
    z1 = jnp.log(jnp.sin(0.25 * jnp.pi - 0.5 * om) ** 2)
    one = jnp.ones((), dtype)

    def step(carry, entry):
        s_h, z_h, n_h, s_cur, z = carry
        s0, new = entry
        pushed = (
            jnp.stack([s_h[1], s_h[2], s_cur]),
            jnp.stack([z_h[1], z_h[2], z]),
            jnp.minimum(n_h + 1, 3),
        )
        s_h, z_h, n_h = (jnp.where(new, a, b) for a, b in zip(pushed, (s_h, z_h, n_h), strict=True))
        z_lo, z_hi = an.z_range(w * (1.0 - s0), an._V_MAX)
        z = jnp.where(new, _extrapolate(s_h, z_h, n_h, s0), z)
        z = jnp.clip(z, z_lo, z_hi)
        g, dg = jax.jvp(lambda x: _g_theta(state, x, s0, w, D, om)[0], (z,), (jnp.ones_like(z),))
        g, dg = jax.lax.optimization_barrier((g, dg))  # see _jac
        dz = jnp.where(dg != 0, -g / jnp.where(dg != 0, dg, 1.0), 0.0)
        z = jnp.clip(z + jnp.clip(dz, -4.0, 4.0), z_lo, z_hi)
        return (s_h, z_h, n_h, s0, z), z

    init = (jnp.stack([one + 2, one + 1, one]), jnp.stack([z1, z1, z1]), 0, one, z1)
    _, z_path = jax.lax.scan(step, init, path)
    return z_path


def _scan_point(state, max_roots, path, bracketed, th, w, D, om):
    """Shapes at every node of the path and the start of every root's polish. The node shapes
    come from the continuation, or (``bracketed``, the repair of uncertified points) from the
    bracketed shape solve of :mod:`jaxhair.analytic` itself, which then certifies them."""
    dtype = w.dtype
    nodes = jnp.asarray(path.nodes, dtype)
    # s0 = 1: straight hair, k = cos(pi/4 - Omega/2), u = 0 so z = log(1 - k^2)
    z1 = jnp.log(jnp.sin(0.25 * jnp.pi - 0.5 * om) ** 2)
    if bracketed:
        sols = jax.vmap(lambda s0: an._solve_shape(state, s0, w, D, om))(nodes)
        z_all = sols.shape.log_m1 + 2.0 * w * (1.0 - nodes)
        z_all = jnp.where(jnp.isfinite(z_all), z_all, z1)
        converged = jnp.ones(nodes.shape, bool)
    else:
        entries = (jnp.asarray(path.s0, dtype), jnp.asarray(path.first))
        z_path = _continuation(state, entries, w, D, om)
        z_all = jnp.concatenate([z_path[path.node_entry], z1[None]])

        # flags of the shape at every node (in_range, clearance, finiteness), as the bracketed
        # scan computes them, and the residual g of the continuation's z there
        def node(z, s0):
            g = an._angles(state, z, s0, w, D, om)[0]
            return g, an._finish_shape(state, z, jnp.abs(g) < _TOL, jnp.abs(g), s0, w, D, om)

        g_all, sols = jax.vmap(node)(z_all, nodes)
        # s0 = 1 is the straight hair exactly
        converged = ((jnp.abs(g_all) < _TOL) & (sols.up.v > 0)).at[-1].set(True)
    # theta_eq(1) = pi/2 + Omega exactly
    t_all = an.shape_theta_eq(sols.shape).at[-1].set(0.5 * jnp.pi + om)
    # P1 regions without a shape (NO_ROOT from the geometry) are expected; a node whose Newton
    # failed elsewhere is not certified
    geometric_fail = (sols.shape.reason & an.SHAPE_CLEARANCE) != 0
    v_all = jnp.where(sols.shape.ok, t_all, jnp.nan) - th
    c_all = ((v_all[1:] < 0) != (v_all[:-1] < 0)) & jnp.isfinite(v_all[1:] + v_all[:-1])

    # roots: the sign changes on the scan grid, as the bracketed solver selects them
    gp = path.grid_pos
    values = v_all[gp]
    change = ((values[1:] < 0) != (values[:-1] < 0)) & jnp.isfinite(values[1:] + values[:-1])
    order = jnp.argsort(~change, stable=True)[:max_roots]
    lo, hi = nodes[gp][order], nodes[gp][order + 1]

    # each root's start: the first sign change among the nodes inside its grid interval (the
    # extra nodes resolve the boundary layer, where z moves fast), interpolated linearly in s0
    # and quadratically in z
    j = jnp.arange(c_all.shape[0])
    lo_pos, hi_pos = jnp.asarray(gp)[order], jnp.asarray(gp)[order + 1]
    inside = c_all[None, :] & (j[None, :] >= lo_pos[:, None]) & (j[None, :] < hi_pos[:, None])
    k = jnp.where(jnp.any(inside, 1), jnp.argmax(inside, 1), lo_pos)
    f_lo, f_hi = v_all[k], v_all[k + 1]
    denom = f_hi - f_lo
    frac = jnp.where(denom != 0, -f_lo / jnp.where(denom != 0, denom, 1.0), 0.5)
    frac = jnp.where(jnp.isfinite(frac), jnp.clip(frac, 0.0, 1.0), 0.5)
    s_start = nodes[k] + frac * (nodes[k + 1] - nodes[k])
    k0 = jnp.where(k + 2 <= nodes.shape[0] - 1, k, k - 1)
    idx = jnp.stack([k0, k0 + 1, k0 + 2])
    z0 = _extrapolate(nodes[idx], z_all[idx], 3, s_start)
    z0 = jnp.where(jnp.isfinite(z0), z0, z1)
    return _Scan(
        z0,
        s_start,
        lo,
        hi,
        change[order],
        jnp.sum(change),
        sols.shape.reason[gp],
        converged | geometric_fail,
        jnp.isfinite(t_all) | geometric_fail | bracketed,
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
    """Joint Newton on (g, theta_eq - theta) in (z, s0), s0 kept in [lo, hi]. Returns the
    final (z, s0), the residual and d theta_eq / d s0 along the branch at the last iterate
    before the final step (one Jacobian site for the loop and the slope: the final step only
    shrinks the residual further, quadratically)."""

    def body(_, carry):
        x, _, _ = carry
        (g, t), jac = _jac(state, x[0], x[1], w, D, om)
        r0, r1 = g, t - th
        det = jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
        safe = jnp.where(det != 0, det, 1.0)
        dz = jnp.where(det != 0, -(jac[1, 1] * r0 - jac[0, 1] * r1) / safe, 0.0)
        ds = jnp.where(det != 0, -(jac[0, 0] * r1 - jac[1, 0] * r0) / safe, 0.0)
        x = jnp.stack([x[0] + jnp.clip(dz, -4.0, 4.0), jnp.clip(x[1] + ds, lo, hi)])
        res = jnp.maximum(jnp.abs(r0), jnp.abs(r1))
        gz, gs = jac[0, 0], jac[0, 1]
        dteq = jac[1, 1] - jac[1, 0] * gs / jnp.where(gz != 0, gz, 1.0)
        return x, res, dteq

    dtype = w.dtype
    x0 = jnp.stack([z0, s_start])
    x, res, dteq = jax.lax.fori_loop(
        0, _N_POLISH, body, (x0, jnp.full((), jnp.inf, dtype), jnp.zeros((), dtype))
    )
    return x[0], x[1], res, dteq


def _roots(state, max_roots, slots, sc, th, th_pin, w, D, om):
    """Polished roots and observables of one point from its scan: the first ``slots`` roots
    (a point with more sign changes is not certified), the other slots empty."""
    dtype = w.dtype
    n = min(slots, max_roots)
    pol = jax.vmap(lambda *a: _polish(state, *a, th, w, D, om))
    z_r, s_r, res_r, dteq = pol(sc.z0[:n], sc.s_start[:n], sc.lo[:n], sc.hi[:n])

    def observables(z, x):
        sol = an._finish_shape(state, z, jnp.ones((), bool), jnp.zeros((), dtype), x, w, D, om)
        energy = an._energy(sol, x, w, D, th)
        x_tip = an._geometry(sol, x, w, om).x_tip
        return sol.shape, energy, x_tip

    sh, energy, x_tip = jax.vmap(observables)(z_r, s_r)

    def pad(a):  # empty slots: no sign change, values masked below
        return jnp.concatenate([a, jnp.zeros((max_roots - n,) + a.shape[1:], a.dtype)])

    z_r, s_r, res_r, dteq, sh, energy, x_tip = jax.tree_util.tree_map(
        pad, (z_r, s_r, res_r, dteq, sh, energy, x_tip)
    )
    change = sc.change & (jnp.arange(max_roots) < n)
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
        jnp.all(sc.node_converged)
        & jnp.all(~change | (res_r < _TOL))
        & jnp.all(sc.node_finite)
        & (sc.n_change <= n)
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


@partial(jax.jit, static_argnums=0, static_argnames=("n_scan", "max_roots", "bracketed_nodes"))
def equilibria_newton(
    scene: Scene,
    params: HairParams,
    *,
    n_scan: int = 64,
    max_roots: int = 4,
    bracketed_nodes: bool = False,
):
    """Equilibria by Newton continuation (see the module docstring), batched over the broadcast
    shape of the parameters, with a ``certified`` flag per point. Uncertified points are to be
    repaired (:func:`equilibria_fast` does that). ``bracketed_nodes=True`` is the repair's first
    tier: the node shapes from the bracketed shape solve of :mod:`jaxhair.analytic` instead of
    the continuation, and all ``max_roots`` roots polished."""
    _, w, D, theta_shape, theta_pin, omega = an._broadcast_inputs(scene, params, 0.0)
    shape = w.shape
    th, th_pin, w, D, omega = (a.reshape(-1) for a in (theta_shape, theta_pin, w, D, omega))
    path = _schedule(n_scan)
    scan = jax.vmap(partial(_scan_point, scene.state, max_roots, path, bracketed_nodes))(
        th, w, D, omega
    )
    # the roots are polished in a second batch, not inside the scan's program
    # the continuation polishes _FAST_SLOTS roots per point; the repair tier all of them
    slots = max_roots if bracketed_nodes else _FAST_SLOTS
    out = jax.vmap(partial(_roots, scene.state, max_roots, slots))(scan, th, th_pin, w, D, omega)
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), out)


def _subset(params, shape, idx):
    """The parameter points ``idx`` of a batch of broadcast ``shape``, flat."""
    return jax.tree_util.tree_map(
        lambda a: np.broadcast_to(np.asarray(a, float), shape).reshape(-1)[idx], params
    )


def _padded(bad):
    """``bad`` padded to a power of two with its first index, so that the compiled programs of
    the repair batches are reused (a few sizes per session, each as small as it can be: the
    first repair tier took 2.9 ms for one point and 18.8 ms for eight, measured on 2 cores)."""
    size = 1 << int(len(bad) - 1).bit_length()
    return np.concatenate([bad, np.full(size - len(bad), bad[0])])


def _merge(tree, bad, sub, shape):
    """``tree`` (batch ``shape``) with the flat points ``bad`` replaced by ``sub``'s first ones."""

    def one(full, part):
        full = np.array(full)
        flat = full.reshape((-1,) + full.shape[len(shape) :])
        flat[bad] = np.asarray(part)[: len(bad)]
        return flat.reshape(full.shape)

    return jax.tree_util.tree_map(one, tree, sub)


# Batches of at least this many points are split over the machine's cores: a vmapped batch of a
# few hundred points keeps XLA:CPU on one core (measured: 1.25 cores busy at 256 points), while
# two halves run from two threads take 0.55x the time on 2 cores.
_MIN_SPLIT = 64


def _n_workers():
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _newton_threaded(scene, params, kw):
    """equilibria_newton, its batch split into equal chunks run from one thread per core (each
    chunk is its own XLA execution, so the cores work in parallel). Host-side."""
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in jax.tree_util.tree_leaves(params)))
    n = int(np.prod(shape))
    workers = min(_n_workers(), n // (_MIN_SPLIT // 2))
    if workers < 2:
        return equilibria_newton(scene, params, **kw)
    size = -(-n // workers)
    idx = np.minimum(np.arange(workers * size), n - 1)  # the last chunk padded with point n-1
    chunks = [_subset(params, shape, idx[i * size : (i + 1) * size]) for i in range(workers)]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        parts = list(
            pool.map(lambda c: jax.tree.map(np.asarray, equilibria_newton(scene, c, **kw)), chunks)
        )
    return jax.tree.map(lambda *a: np.concatenate(a)[:n].reshape(shape + a[0].shape[1:]), *parts)


def equilibria_fast(scene: Scene, params: HairParams, *, n_scan: int = 64, max_roots: int = 4):
    """All interior equilibria, as :func:`jaxhair.analytic.equilibria` (same fields, same roots),
    from the Newton path; points it cannot certify are repaired in two tiers: the bracketed
    solver's own shape solve at every node with Newton-polished roots
    (``equilibria_newton(..., bracketed_nodes=True)``), then, for what is still uncertified,
    the bracketed solver itself. Host-side (not jittable: the repair batches are gathered on the
    host). Returns ``(Equilibria, certified)`` with ``certified`` the continuation's flag per
    point (False where a repair tier was used)."""
    kw = dict(n_scan=n_scan, max_roots=max_roots)
    res = jax.tree.map(np.asarray, _newton_threaded(scene, params, kw))
    certified = res.certified
    shape = certified.shape
    eq = res.equilibria
    bad = np.flatnonzero(~certified.reshape(-1))
    if not len(bad):
        return jax.tree.map(jnp.asarray, (eq, certified))
    rep = equilibria_newton(scene, _subset(params, shape, _padded(bad)), bracketed_nodes=True, **kw)
    eq = _merge(eq, bad, rep.equilibria, shape)
    still = bad[~np.asarray(rep.certified)[: len(bad)]]
    if len(still):
        ref = an.equilibria(scene, _subset(params, shape, _padded(still)), **kw)
        eq = _merge(eq, still, ref, shape)
    return jax.tree.map(jnp.asarray, (eq, certified))
