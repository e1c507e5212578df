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
    N_FEATURES,
    DropLayout,
    _area_of,
    _energy_of,
    _solve_phi,
    area,
    cap_angle_value,
    effective,
    energy_at,
    feature_parts,
    hair_features,
    per_hair,
    pinned_contacts,
    sliding,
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
        contacts: (M - 1, 2) arc lengths of every gap's contacts (a on hair g, b on hair g + 1)
            [L]; 1 for a contact pinned at its tip.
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
    contacts: jax.Array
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


def _layout_vars(n_hairs, n_seg):
    """Index of every solver variable x = (q row by row, a (M - 1), b (M - 1)) in the per-hair
    blocks V = (q_n, right contact, left contact) (M, N + 2), flattened: hair n's right
    contact is gap n's a, its left contact gap n - 1's b."""
    per = n_seg + 2
    hair = jnp.arange(n_hairs)[:, None] * per
    idx_q = (hair + jnp.arange(n_seg)[None, :]).reshape(-1)
    gaps = jnp.arange(n_hairs - 1)
    return jnp.concatenate([idx_q, gaps * per + n_seg, (gaps + 1) * per + n_seg + 1])


def _split(x, n_hairs, n_seg):
    """(q (M, N), contacts (M - 1, 2)) from the solver's flat variables."""
    k = n_hairs * n_seg
    q = x[:k].reshape(n_hairs, n_seg)
    return q, jnp.stack([x[k : k + n_hairs - 1], x[k + n_hairs - 1 :]], axis=-1)


def _reduced(params: HairParams, where: DropLayout, shape):
    """(value, derivatives) of the reduced energy of the flat variables x = (q, a, b): the value
    E(q, c, phi*(q, c)); the derivatives (value, gradient, Hessian) from the Lagrangian in
    (x, phi) at the multiplier P (module :mod:`jaxhair.drop.model`, :func:`lagrangian`): plain
    autodiff of a function without the root inside, so the Hessian compiles as that of any
    energy. The interfaces see a hair only through its :func:`jaxhair.drop.model.hair_features`
    (tip, contacts, shoelace integrals, wetted lengths), so the Hessian is assembled from one
    jet of those per hair (its block of the matrix) and one of the interfaces in the features:
    J^T H_u J + sum_k dL/du_k d2 u_k / dV2 (block diagonal) + I / w^2 on the curvatures. Pinned
    contacts are not variables: their rows and columns are replaced by a diagonal above the
    Gershgorin bound of the rest (no step, no eigenvalue below the true spectrum's)."""

    n_hairs, n_seg = shape
    per = n_seg + 2
    index = _layout_vars(n_hairs, n_seg)
    free_contacts = sliding(where).T.reshape(-1)  # the flat order: a column, then b

    def value(x):
        q, contacts = _split(x, n_hairs, n_seg)
        phi = cap_angle_value(q, params, where, contacts)
        return energy_at(q, params, where, phi, contacts)

    def feature_one(v, free_r, free_l):  # one hair's features from V_n, pinned contacts at 1
        c_right, c_left = effective(v[n_seg], free_r), effective(v[n_seg + 1], free_l)
        f = hair_features(v[:n_seg], c_right, c_left, params.omega)
        return f, f

    def feature_jet(v, free_r, free_l):  # (features, d f / dV, d2 f / dV2), one trace
        def first(u):
            jac, f = jax.jacfwd(feature_one, has_aux=True)(u, free_r, free_l)
            return jac, (jac, f)

        hes, (jac, f) = jax.jacfwd(first, has_aux=True)(v)
        return f, jac, hes

    def interfaces(u, where_):  # (E, A) of the interfaces at u = (features flat, phi)
        parts = feature_parts(u[:-1].reshape(n_hairs, N_FEATURES), 0.0, params, where_)
        return jnp.stack([_energy_of(parts, u[-1]), _area_of(parts, u[-1])])

    def interface_jet(u):  # (gradients, Hessians) of (E, A), one trace
        def first(v):
            jac = jax.jacrev(interfaces)(v, where)
            return jac, jac

        hes, jac = jax.jacfwd(first, has_aux=True)(u)
        return jac, hes

    def derivatives(x):
        q, contacts = _split(x, n_hairs, n_seg)
        c_right, c_left, free_r, free_l = per_hair(contacts, where)
        v = jnp.concatenate([q, c_right[:, None], c_left[:, None]], axis=-1)  # (M, N + 2)
        f, jac, hes = jax.vmap(feature_jet)(v, free_r, free_l)  # (M, F), (M, F, V), (M, F, V, V)
        bending = 0.5 * jnp.sum(q * q) / params.w**2
        parts = feature_parts(f, bending, params, where)
        phi = _solve_phi(parts, where.area)
        kappa = cap.cap_curvature(parts.c, phi)
        u = jnp.concatenate([f.reshape(-1), phi[None]])
        jac_u, hes_u = interface_jet(u)
        gu = jac_u[0] - kappa * jac_u[1]  # the Lagrangian E - P (A - A0), P held fixed
        hu = hes_u[0] - kappa * hes_u[1]
        au = jac_u[1]
        gf = gu[:-1].reshape(n_hairs, N_FEATURES)
        # chain rule through the features; J = d f / d V is block diagonal (hair by hair)
        n_v = n_hairs * per
        bend_grad = jnp.concatenate([q / params.w**2, jnp.zeros((n_hairs, 2), x.dtype)], -1)
        g_v = bend_grad.reshape(-1) + jnp.einsum("mc,mcn->mn", gf, jac).reshape(-1)
        huf = hu[:-1, :-1].reshape(n_hairs, N_FEATURES, n_hairs, N_FEATURES)
        h_vv = jnp.einsum("acn,acbd,bdk->anbk", jac, huf, jac)
        blocks = jnp.einsum("mc,mcij->mij", gf, hes)  # sum_c dL/df_c d2 f_c / dV2, per hair
        h_vv = h_vv + jnp.einsum("mij,mk->mikj", blocks, jnp.eye(n_hairs, dtype=x.dtype))
        bend_diag = jnp.concatenate(
            [jnp.ones((n_hairs, n_seg), x.dtype), jnp.zeros((n_hairs, 2), x.dtype)], -1
        )
        h_vv = h_vv.reshape(n_v, n_v) + jnp.diag(bend_diag.reshape(-1)) / params.w**2
        flat_j = lambda w_: jnp.einsum("mcn,mc->mn", jac, w_.reshape(n_hairs, N_FEATURES))  # noqa: E731
        h_vp = flat_j(hu[:-1, -1]).reshape(-1)
        a_v = flat_j(au[:-1]).reshape(-1)
        # back to the solver's variables, then the constraint's tangent space
        g = g_v[index]
        h_xx, h_xp, a_x = h_vv[index][:, index], h_vp[index], a_v[index]
        dphi = -a_x / au[-1]  # d phi* / d x on the constraint
        hred = h_xx + jnp.outer(h_xp, dphi) + jnp.outer(dphi, h_xp)
        hred = hred + hu[-1, -1] * jnp.outer(dphi, dphi)
        return _energy_of(parts, phi), g, _pin(hred, free_contacts)

    return value, derivatives


def _hold(h, held):
    """The Hessian with the rows and columns of ``held`` variables replaced by a diagonal
    above the Gershgorin bound of the others (no step along them, no eigenvalue below the
    others' spectrum)."""
    both = ~held[:, None] & ~held[None, :]
    h = jnp.where(both, h, 0.0)
    bound = 1.0 + jnp.max(jnp.sum(jnp.abs(h), axis=1))
    return h + jnp.diag(jnp.where(held, bound, 0.0))


def _pin(h, free_contacts):
    """The Hessian with the rows and columns of pinned contacts (not variables: the last
    2 (M - 1) of x) held (:func:`_hold`)."""
    n_q = h.shape[0] - free_contacts.shape[0]
    return _hold(h, jnp.concatenate([jnp.zeros(n_q, bool), ~free_contacts]))


def _newton(value, derivatives, x0, gtol, max_iter, lower, upper):
    """Minimise from ``x0`` by Newton steps on the exact Hessian, shifted by
    mu = max(0, 1e-8 - lambda_min) where it is not positive definite, with Armijo backtracking
    (halvings), inside the box ``lower <= x <= upper`` (the sliding contacts between root and
    tip) by projected Newton: a variable at its bound whose gradient pushes it outward is held
    there for the step (its row and column taken out as for a pinned contact), the gradient
    test is on the others, and the line search runs along the step projected on the box (a
    contact left at its tip is pinned by the protocol, one at its root floods). Every function
    is traced once (one call site each: the compile time of a drop is that of one Hessian).
    Returns
    (x, (f, projected g, h of the free variables) at x, converged, iterations, linesearch
    failed, blocked: the projected step does not move)."""
    n = x0.shape[0]

    def cond(carry):
        return ~carry[2]

    def body(carry):
        x, it, _, done, failed, blocked = carry[:6]
        f, g, h = derivatives(x)
        held = ((x >= upper) & (g < 0)) | ((x <= lower) & (g > 0))
        g = jnp.where(held, 0.0, g)
        h = _hold(h, held)
        small = jnp.max(jnp.abs(g)) < gtol
        lam, vec = jnp.linalg.eigh(h)
        shift = jnp.maximum(0.0, 1e-8 - lam[0])
        step = -vec @ ((vec.T @ g) / (lam + shift))
        step = jnp.where(held, 0.0, step)
        trial = lambda t: jnp.clip(x + t * step, lower, upper)  # noqa: E731 - projected path
        one = jnp.ones((), x.dtype)
        blocked = ~small & jnp.all(trial(one) == x)
        stop = small | (it >= max_iter) | blocked
        # near the minimum the decrease ~ |g|^2 / lambda falls below the rounding of E: accept
        # a step whose energy is within 64 ulp of the Armijo line
        slack = 64.0 * jnp.finfo(x.dtype).eps * (1.0 + jnp.abs(f))

        def armijo(t, f_new):
            decrease = jnp.dot(g, trial(t) - x)  # along the projected path
            return (f_new <= f + ARMIJO * decrease + slack) & jnp.isfinite(f_new)

        def bad(c):
            t, f_new, k = c
            return ~armijo(t, f_new) & (k < MAX_HALVINGS) & ~stop

        def halve(c):
            t, _, k = c
            return 0.5 * t, value(trial(0.5 * t)), k + 1

        inf = jnp.asarray(jnp.inf, x.dtype)
        t, f_new, _ = jax.lax.while_loop(bad, halve, (2.0 * one, inf, 0))
        ok = armijo(t, f_new)
        moved = ok & ~stop
        x_new = jnp.where(moved, trial(t), x)
        failed = ~ok & ~stop
        finished = stop | failed
        return x_new, it + moved, finished, small, failed, blocked, f, g, h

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
    x, it, _, done, failed, blocked, f, g, h = jax.lax.while_loop(cond, body, init)
    return x, (f, g, h), done, it, failed, blocked


def _result(x, fgh, shape, params, where, converged, iterations, failed, blocked):
    q, contacts = _split(x, *shape)
    phi = cap_angle_value(q, params, where, contacts)
    m = margins(q, params, where, phi, contacts)
    e, g, h = fgh
    lam = jnp.linalg.eigvalsh(h)
    t = tips(q, params)
    finite = jnp.isfinite(e) & jnp.all(jnp.isfinite(x)) & jnp.isfinite(phi)
    climbed = jnp.any(sliding(where) & (m.contacts >= 1.0 - 1e-12))
    at_bound = (phi <= cap.PHI_MIN * (1 + 1e-9)) | (phi >= jnp.pi - cap.PHI_MIN * (1 + 1e-9))
    gap_ok = jnp.all(jnp.where(jnp.isnan(m.gaps), 0.0, m.gaps) >= 0.0)
    reason = combine(
        jnp.where(finite, 0, RESULTS.nonfinite),
        jnp.where(converged | failed | blocked, 0, RESULTS.max_iter),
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
        jnp.where(climbed, RESULTS.contact_at_tip, 0),
    ).astype(jnp.int32)
    return DropResult(
        q,
        m.contacts,
        m,
        e,
        area(q, params, where, phi, contacts),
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


def _solve_one(q0, contacts0, params, where, gtol, max_iter):
    shape = q0.shape
    value, derivatives = _reduced(params, where, shape)
    x0 = jnp.concatenate([q0.reshape(-1), contacts0[:, 0], contacts0[:, 1]])
    free = jnp.concatenate([jnp.zeros(q0.size, bool), sliding(where).T.reshape(-1)])
    lower = jnp.where(free, 0.0, -jnp.inf).astype(x0.dtype)
    upper = jnp.where(free, 1.0, jnp.inf).astype(x0.dtype)
    x0 = jnp.clip(x0, lower, upper)
    x, fgh, conv, it, failed, blocked = _newton(
        value, derivatives, x0, gtol, max_iter, lower, upper
    )
    return _result(x, fgh, shape, params, where, conv, it, failed, blocked)


_solve = jax.jit(_solve_one, static_argnames=("gtol", "max_iter"))


def solve(
    q0, params: HairParams, where: DropLayout, contacts0=None, *, gtol=GTOL, max_iter=MAX_ITER
):
    """The equilibrium drop nearest ``q0`` ((M, N) scaled curvatures; zeros: straight hairs) and
    ``contacts0`` ((M - 1, 2) arc lengths of the gaps' contacts, default all at the tips; only
    those ``where`` marks free move) for the hairs ``params`` (theta_Y, w, D, omega; scalars)
    and the drop ``where`` (:func:`jaxhair.drop.layout`): Newton on the area-constrained energy
    :func:`jaxhair.drop.energy`, whose exact Hessian (the Lagrangian's, on the area
    constraint's tangent space) is also the stability test. Jitted; the shapes of ``q0`` are
    the only static structure, so every span, area and set of sliding contacts of one row
    shares one program. Returns :class:`DropResult`."""
    q0 = jnp.asarray(q0)
    if contacts0 is None:
        contacts0 = pinned_contacts(q0.shape[-2], q0.dtype)
    return _solve(q0, jnp.asarray(contacts0, q0.dtype), params, where, gtol, max_iter)


def solve_batch(
    q0, params: HairParams, where: DropLayout, contacts0=None, *, gtol=GTOL, max_iter=MAX_ITER
):
    """:func:`solve` vmapped over a leading batch axis of ``q0``, of ``contacts0``, of every
    ``params`` leaf and of every ``where`` leaf (a batch of drops: areas, spans, angles)."""
    q0 = jnp.asarray(q0)
    if contacts0 is None:
        contacts0 = jnp.ones(q0.shape[:1] + (q0.shape[1] - 1, 2), q0.dtype)
    return _solve_batch(q0, jnp.asarray(contacts0, q0.dtype), params, where, gtol, max_iter)


@functools.partial(jax.jit, static_argnames=("gtol", "max_iter"))
def _solve_batch(q0, contacts0, params, where, gtol, max_iter):
    one = lambda q, c, p, w: _solve_one(q, c, p, w, gtol, max_iter)  # noqa: E731
    return jax.vmap(one)(q0, contacts0, params, where)
