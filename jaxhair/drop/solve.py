"""One equilibrium drop: Newton's method on the area-constrained energy with its exact Hessian,
and the drop's verdict (:class:`DropResult`; model: :mod:`jaxhair.drop`)."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair.drop import cap
from jaxhair.drop.margins import Margins, margins
from jaxhair.drop.model import (
    DropLayout,
    _area_of,
    _energy_of,
    _solve_phi,
    area,
    cap_angle_value,
    energy_at,
    tip_parts,
    tips,
)
from jaxhair.params import HairParams
from jaxhair.results import RESULTS, combine

__all__ = ["DropResult", "solve", "solve_batch"]

GTOL = 1e-10
"""Target of the largest gradient component |dE/dq| [gamma L / sqrt(L)]: Newton converges
quadratically, so the last step takes it from ~1e-6 to below this."""

MAX_ITER = 60
MAX_HALVINGS = 40
ARMIJO = 1e-4


class DropResult(NamedTuple):
    """One equilibrium drop (a pytree; leading batch axes under :func:`solve_batch`).

    Attributes:
        q: (M, N) scaled curvatures of every hair at the solution.
        margins: :class:`jaxhair.drop.Margins` (angles, pressure, every Gibbs margin).
        energy: free energy [gamma L per unit depth] relative to the dry straight row.
        area: the solution's liquid area [L^2] (the target, to ~1e-13 unless the cap angle sits
            at a bound: ``reason`` says cap_out_of_range).
        tip_x, tip_z, tip_psi: (M,) every hair's tip [L, rad].
        converged: the largest gradient component reached ``GTOL``.
        iterations: Newton iterations taken.
        grad_norm: the largest gradient component at the end.
        min_eigenvalue: smallest eigenvalue of the area-constrained Hessian (its metric: the
            bending Hessian is I/w^2), > 0 at a strict minimum.
        reason: RESULTS codes OR-ed (:func:`jaxhair.results.message` reads them): nonfinite,
            max_iter or linesearch (the solve), unstable (min_eigenvalue <= 0), depinned (an end
            of a gap under the drop slides down into it), floods (a gap arc reaches the
            substrate), edge_advances / edge_recedes (an edge cannot stay on its tip),
            cap_out_of_range (no cap holds the area on this span).
        metastable: ``reason == 0``: a converged strict minimum where every contact holds.
    """

    q: jax.Array
    margins: Margins
    energy: jax.Array
    area: jax.Array
    tip_x: jax.Array
    tip_z: jax.Array
    tip_psi: jax.Array
    converged: jax.Array
    iterations: jax.Array
    grad_norm: jax.Array
    min_eigenvalue: jax.Array
    reason: jax.Array
    metastable: jax.Array


def _reduced(params: HairParams, where: DropLayout, shape):
    """(value, derivatives) of the reduced energy of flat curvatures x: the value E(q, phi*(q));
    the derivatives (value, gradient, Hessian) from the Lagrangian in (q, phi) at the
    multiplier P (module :mod:`jaxhair.drop.model`, :func:`lagrangian`): plain autodiff of a
    function without the root inside, so the Hessian compiles as that of any energy."""

    def value(x):
        q = x.reshape(shape)
        return energy_at(q, params, where, cap_angle_value(q, params, where))

    n_hairs, n_seg = shape
    roots = params.D * jnp.arange(n_hairs)

    def tip_one(q_row):  # one hair's tip relative to its root (a row of one hair, rooted at 0)
        t = tips(q_row[None, :], params)
        tip = jnp.stack([t.x[0], t.z[0]])
        return tip, tip

    def tip_jet(q_row):  # (tip, d tip / dq, d2 tip / dq2) with one trace of the geometry
        def first(v):
            jac, tip = jax.jacfwd(tip_one, has_aux=True)(v)
            return jac, (jac, tip)

        hes, (jac, tip) = jax.jacfwd(first, has_aux=True)(q_row)
        return tip, jac, hes

    def interfaces(u, where_):  # (E, A) of the interfaces at u = (x_0, z_0, ..., phi)
        parts = tip_parts(u[:-1:2], u[1:-1:2], 0.0, where_)
        return jnp.stack([_energy_of(parts, u[-1]), _area_of(parts, u[-1])])

    def interface_jet(u):  # (value, gradients, Hessians) of (E, A), one trace
        def first(v):
            jac = jax.jacrev(interfaces)(v, where)
            return jac, jac

        hes, jac = jax.jacfwd(first, has_aux=True)(u)
        return jac, hes

    def derivatives(x):
        q = x.reshape(shape)
        tip, jac, hes = jax.vmap(tip_jet)(q)  # (M, 2), (M, 2, N), (M, 2, N, N)
        tx, tz = roots + tip[:, 0], tip[:, 1]
        bending = 0.5 * jnp.dot(x, x) / params.w**2
        parts = tip_parts(tx, tz, bending, where)
        phi = _solve_phi(parts, where.area)
        kappa = cap.cap_curvature(parts.c, phi)
        u = jnp.concatenate([jnp.stack([tx, tz], axis=-1).reshape(-1), phi[None]])
        jac_u, hes_u = interface_jet(u)
        gu = jac_u[0] - kappa * jac_u[1]  # the Lagrangian E - P (A - A0), P held fixed
        hu = hes_u[0] - kappa * hes_u[1]
        au = jac_u[1]
        gt = gu[:-1].reshape(n_hairs, 2)
        # chain rule through the tips; J = d tips / d q is block diagonal (hair by hair)
        g = x / params.w**2 + jnp.einsum("mc,mcn->mn", gt, jac).reshape(-1)
        hut = hu[:-1, :-1].reshape(n_hairs, 2, n_hairs, 2)
        h_qq = jnp.einsum("acn,acbd,bdk->anbk", jac, hut, jac)
        blocks = jnp.einsum("mc,mcij->mij", gt, hes)  # sum_c dL/dT_c d2 T_c / dq2, per hair
        h_qq = h_qq + jnp.einsum("mij,mk->mikj", blocks, jnp.eye(n_hairs, dtype=x.dtype))
        n_vars = n_hairs * n_seg
        h_qq = h_qq.reshape(n_vars, n_vars) + jnp.eye(n_vars, dtype=x.dtype) / params.w**2
        flat_j = lambda v: jnp.einsum("mcn,mc->mn", jac, v.reshape(n_hairs, 2)).reshape(-1)  # noqa: E731
        h_qp = flat_j(hu[:-1, -1])
        a_q = flat_j(au[:-1])
        dphi = -a_q / au[-1]  # d phi* / d q on the constraint
        hred = h_qq + jnp.outer(h_qp, dphi) + jnp.outer(dphi, h_qp)
        hred = hred + hu[-1, -1] * jnp.outer(dphi, dphi)
        return _energy_of(parts, phi), g, hred

    return value, derivatives


def _newton(value, derivatives, x0, gtol, max_iter):
    """Minimise from ``x0`` by Newton steps on the exact Hessian, shifted by
    mu = max(0, 1e-8 - lambda_min) where it is not positive definite, with Armijo backtracking
    (halvings). Every function is traced once (one call site each: the compile time of a drop
    is that of one Hessian). Returns (x, (f, g, h) at x, converged, iterations, linesearch
    failed)."""
    n = x0.shape[0]

    def cond(carry):
        return ~carry[2]

    def body(carry):
        x, it, _, done, failed, exhausted = carry[:6]
        f, g, h = derivatives(x)
        small = jnp.max(jnp.abs(g)) < gtol
        stop = small | (it >= max_iter)
        lam, vec = jnp.linalg.eigh(h)
        shift = jnp.maximum(0.0, 1e-8 - lam[0])
        step = -vec @ ((vec.T @ g) / (lam + shift))
        slope = jnp.dot(g, step)
        # near the minimum the decrease ~ |g|^2 / lambda falls below the rounding of E: accept
        # a step whose energy is within 64 ulp of the Armijo line
        slack = 64.0 * jnp.finfo(x.dtype).eps * (1.0 + jnp.abs(f))

        def bad(c):
            t, f_new, k = c
            worse = ~(f_new <= f + ARMIJO * t * slope + slack) | ~jnp.isfinite(f_new)
            return worse & (k < MAX_HALVINGS) & ~stop

        def halve(c):
            t, _, k = c
            return 0.5 * t, value(x + 0.5 * t * step), k + 1

        inf = jnp.asarray(jnp.inf, x.dtype)
        t, f_new, _ = jax.lax.while_loop(bad, halve, (2.0 * jnp.ones((), x.dtype), inf, 0))
        ok = (f_new <= f + ARMIJO * t * slope + slack) & jnp.isfinite(f_new)
        moved = ok & ~stop
        x_new = jnp.where(moved, x + t * step, x)
        failed = ~ok & ~stop
        finished = stop | failed
        return x_new, it + moved, finished, small, failed, it >= max_iter, f, g, h

    dtype = x0.dtype
    init = (
        x0,
        jnp.asarray(0),
        jnp.asarray(False),
        jnp.asarray(False),
        jnp.asarray(False),
        jnp.asarray(False),
        jnp.zeros((), dtype),
        jnp.zeros((n,), dtype),
        jnp.zeros((n, n), dtype),
    )
    x, it, _, done, failed, _, f, g, h = jax.lax.while_loop(cond, body, init)
    return x, (f, g, h), done, it, failed


def _result(x, fgh, shape, params, where, converged, iterations, failed):
    q = x.reshape(shape)
    phi = cap_angle_value(q, params, where)
    m = margins(q, params, where, phi)
    e, g, h = fgh
    lam = jnp.linalg.eigvalsh(h)
    t = tips(q, params)
    finite = jnp.isfinite(e) & jnp.all(jnp.isfinite(q)) & jnp.isfinite(phi)
    at_bound = (phi <= cap.PHI_MIN * (1 + 1e-9)) | (phi >= jnp.pi - cap.PHI_MIN * (1 + 1e-9))
    gap_ok = jnp.all(jnp.where(jnp.isnan(m.gaps), 0.0, m.gaps) >= 0.0)
    reason = combine(
        jnp.where(finite, 0, RESULTS.nonfinite),
        jnp.where(converged | failed, 0, RESULTS.max_iter),
        jnp.where(failed, RESULTS.linesearch, 0),
        jnp.where(lam[0] > 0.0, 0, RESULTS.unstable),
        jnp.where(gap_ok, 0, RESULTS.depinned),
        jnp.where(jnp.any(m.floods), RESULTS.floods, 0),
        jnp.where(
            (m.advance_left < 0) | (m.advance_right < 0) | (m.touch_left < 0) | (m.touch_right < 0),
            RESULTS.edge_advances,
            0,
        ),
        jnp.where((m.recede_left < 0) | (m.recede_right < 0), RESULTS.edge_recedes, 0),
        jnp.where(at_bound, RESULTS.cap_out_of_range, 0),
    ).astype(jnp.int32)
    return DropResult(
        q,
        m,
        e,
        area(q, params, where, phi),
        t.x,
        t.z,
        t.psi,
        converged,
        iterations,
        jnp.max(jnp.abs(g)),
        lam[0],
        reason,
        reason == 0,
    )


@functools.partial(jax.jit, static_argnames=("gtol", "max_iter"))
def solve(q0, params: HairParams, where: DropLayout, *, gtol=GTOL, max_iter=MAX_ITER):
    """The equilibrium drop nearest ``q0`` ((M, N) scaled curvatures; zeros: straight hairs) for
    the hairs ``params`` (theta_Y, w, D, omega; scalars) and the drop ``where``
    (:func:`jaxhair.drop.layout`): Newton on the area-constrained energy
    :func:`jaxhair.drop.energy`, whose exact Hessian (the Lagrangian's, on the area
    constraint's tangent space) is also the stability test. Jitted; the shapes of ``q0`` are
    the only static structure, so every span and area of one row shares one program. Returns
    :class:`DropResult`."""
    shape = q0.shape
    value, derivatives = _reduced(params, where, shape)
    x, fgh, conv, it, failed = _newton(value, derivatives, q0.reshape(-1), gtol, max_iter)
    return _result(x, fgh, shape, params, where, conv, it, failed)


@functools.partial(jax.jit, static_argnames=("gtol", "max_iter"))
def solve_batch(q0, params: HairParams, where: DropLayout, *, gtol=GTOL, max_iter=MAX_ITER):
    """:func:`solve` vmapped over a leading batch axis of ``q0``, of every ``params`` leaf and of
    every ``where`` leaf (a batch of drops: areas, spans, angles)."""
    one = lambda q, p, w: solve(q, p, w, gtol=gtol, max_iter=max_iter)  # noqa: E731
    return jax.vmap(one)(q0, params, where)
