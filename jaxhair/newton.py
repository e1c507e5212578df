"""Batched Newton minimisation of the discrete hair energy with its structured Hessian.

The same problem, results and result codes as :mod:`jaxhair.minimise` (one
:class:`~jaxhair.minimise.MinimiseResult` per batch, one compilation per scene, mesh, options
and batch size), with Newton steps instead of L-BFGS ones: the exact Hessian of
:mod:`jaxhair.hessian` (O(N) to form and to solve with, never an N x N matrix), so the
iterations converge quadratically and their number depends on neither N nor w.

Design:

* **Globalisation by a Levenberg-Marquardt shift** (a trust region in the Euclidean norm of the
  scaled variables x = (w zeta, q)): the step solves (H + mu I) p = -g. A trial is accepted when
  the energy fell by at least ``eta`` of the quadratic model's predicted decrease; mu follows
  Nielsen's rule (times max(1/3, 1 - (2 rho - 1)^3) after a success, rho the ratio of actual to
  predicted decrease, and set to 0 below ``min_shift``: pure Newton, quadratic convergence;
  times 2, 4, 8, ... after consecutive rejections, from at least 100 ``min_shift``). A step
  with non-positive predicted decrease (the shifted matrix indefinite along it) is never
  taken, so a saddle is approached only along directions that lower the energy, as with a
  line search; :func:`inertia_ok` then tells a minimum from a saddle (``hessian_check``).
  Steps are capped at ``max_step``. At rounding level, where the decrease ~|g|^2 is below the
  energy's rounding, a trial is also accepted when E did not rise by more than ``f_noise`` and
  the gradient norm fell (as the approximate-Wolfe test of the L-BFGS solver).
* **One evaluation per step and member**: energy, gradient and the structured Hessian at the
  trial point (one forward-over-reverse pass plus the chord's derivatives), then one solve; no
  member waits inside an iteration. Batches run through the work queue of
  :func:`jaxhair.minimise.work_queue`, so a slow point does not hold the batch.
* **Bounds** s0 = 0 and 1 as in :mod:`jaxhair.discrete`: zeta makes them regular points.

Scenes with Laplace pressure are refused (:func:`jaxhair.hessian.supported`): use
:func:`jaxhair.minimise.minimise`. Units as in :mod:`jaxhair.minimise`.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import discrete, hessian, minimise
from jaxhair.params import HairParams, Scene, check_s0, validate_params
from jaxhair.results import RESULTS

__all__ = [
    "TRACE_COUNT",
    "NewtonOptions",
    "NewtonState",
    "default_newton_options",
    "inertia_ok",
    "minimise_newton",
    "minimise_newton_batch",
    "newton_step",
    "solve_batch_newton",
]


@dataclasses.dataclass(frozen=True)
class NewtonOptions:
    """Static settings of the Newton solver (hashable; changing one recompiles).

    Attributes:
        gtol: target Euclidean norm of dE/dy (the variables of :mod:`jaxhair.discrete`).
        max_iter: accepted steps per point before ``MAX_ITER``.
        max_evals: evaluations per point before ``MAX_ITER``.
        eta: accepted if the decrease is at least ``eta`` x the predicted decrease.
        min_shift: shifts below it become 0 (pure Newton); a rejection raises mu to >= it.
        max_shift: mu past it ends the point with ``RESULTS.trust_region``.
        max_resolves: solves with a raised mu per step where the shifted Hessian is not
            positive definite along the step (no evaluation between them).
        queue, slots, chunk: run through the work queue of :mod:`jaxhair.minimise` (at most
            ``slots`` points at a time, also capped at max(32, B/8); refilled every ``chunk``
            steps), or as one vmapped loop (``queue=False``).
        max_step: largest step (Euclidean norm in x = (w zeta, q)).
        f_noise: relative energy rounding tolerated at rounding level (module docstring).
        end_tol: s0 within this of 0 or 1 is reported as the end state (F, C or U).
        hessian_check: ``"structured"`` (default: the inertia of the structured Hessian at
            every interior point, O(N), :func:`inertia_ok`; the one Hessian-vector test of
            :mod:`jaxhair.minimise` at s0 = 0 and 1), ``"ends"`` (as :mod:`jaxhair.minimise`)
            or ``"none"``.
    """

    gtol: float = 1e-9
    max_iter: int = 100
    max_evals: int = 200
    eta: float = 1e-4
    min_shift: float = 1e-5
    max_shift: float = 1e10
    max_resolves: int = 6
    queue: bool = True
    slots: int = 128
    chunk: int = 2
    max_step: float = 1.0
    f_noise: float = 1e-12
    end_tol: float = 1e-8
    hessian_check: str = "structured"

    def __post_init__(self):
        if self.hessian_check not in ("structured", "ends", "none"):
            raise ValueError(
                f"hessian_check = {self.hessian_check!r} is not allowed; allowed values are "
                "'structured', 'ends', 'none'"
            )
        for name in ("max_iter", "max_evals", "slots", "chunk"):
            if int(getattr(self, name)) < 1:
                raise ValueError(
                    f"{name} = {getattr(self, name)!r} is outside the allowed range >= 1"
                )


def default_newton_options(dtype=None) -> NewtonOptions:
    """Default :class:`NewtonOptions` for ``dtype``: float32 gets the tolerances of
    :func:`jaxhair.minimise.default_options` (gtol 1e-4, f_noise 1e-6)."""
    lb = minimise.default_options(dtype)
    return NewtonOptions(gtol=lb.gtol, f_noise=lb.f_noise)


class NewtonState(NamedTuple):
    """Per-point state of the Newton iteration (leading axis: batch); x in (w zeta, q)."""

    x: jax.Array
    f: jax.Array
    g: jax.Array
    hess: hessian.StructuredHessian
    p: jax.Array
    pred: jax.Array
    mu: jax.Array
    mu_kept: jax.Array
    nu: jax.Array
    k: jax.Array
    nfev: jax.Array
    fresh: jax.Array
    done: jax.Array
    code: jax.Array


def _dot(a, b):
    return jnp.sum(a * b, axis=-1)


def _evaluate(scene, mesh, p, x):
    """(E, dE/dx, structured Hessian in y) at scaled point x of one member."""
    y = x.at[0].divide(p.w)
    f, g, H = hessian.value_grad_hessian(scene, p, mesh, y)
    return f, g.at[0].divide(p.w), H


def _scaled_matvec(H, w, v):
    """(D H D) v, D = diag(1/w, 1, ...): the Hessian in x = (w zeta, q)."""
    u = hessian.matvec(H, v.at[0].divide(w))
    return u.at[0].divide(w)


def _direction(H, g, mu, w, n_lower, opt):
    """Step p from (H + mu I) p = -g, capped at ``max_step``, its predicted decrease and the
    shift used. Where the shifted matrix is not positive definite along p (zeta's Schur
    complement s <= 0, or a non-positive predicted decrease), mu is raised and the step solved
    again (up to ``max_resolves`` times, no energy evaluation): to mu + 1.1 |s| + min_shift,
    enough for s (whose derivative in mu is >= 1) once the curvature block is definite, and
    at least 8 mu."""

    def attempt(m):
        p, schur = hessian.solve_shifted(H, -g, m, n_lower, zeta_scale=w)
        norm = jnp.sqrt(_dot(p, p))
        p = p * jnp.minimum(1.0, opt.max_step / jnp.maximum(norm, 1e-300))
        pred = -(_dot(g, p) + 0.5 * _dot(p, _scaled_matvec(H, w, p)))
        ok = jnp.isfinite(pred) & (pred > 0) & (schur > 0) & jnp.all(jnp.isfinite(p))
        return p, pred, ok, schur

    def cond(c):
        return ~c[3] & (c[5] < opt.max_resolves) & (c[4] <= opt.max_shift)

    def body(c):
        _, _, _, _, m, n, schur = c
        raise_to = m + 1.1 * jnp.where(jnp.isfinite(schur), jnp.abs(schur), 0.0) + opt.min_shift
        m = jnp.maximum(raise_to, 8.0 * m)
        p, pred, ok, schur = attempt(m)
        return p, pred, ok, ok, m, n + 1, schur

    p, pred, ok, schur = attempt(mu)
    c = jax.lax.while_loop(cond, body, (p, pred, ok, ok, mu, jnp.int32(0), schur))
    p, pred, ok, _, mu, _, _ = c
    return jnp.where(ok, p, 0.0), jnp.where(ok, pred, -1.0), mu


def newton_step(scene: Scene, mesh: discrete.Mesh, params, st: NewtonState, opt: NewtonOptions):
    """One evaluation per member at its trial point ``x + p``; accept or reject, adapt mu, and
    solve for the next step (batched: ``params`` leaves and every field have the batch axis)."""
    xt = st.x + st.p
    ft, gt, Ht = jax.vmap(lambda p, x: _evaluate(scene, mesh, p, x))(params, xt)
    live = ~st.done
    w = params.w
    ggt = _dot(gt, gt)
    finite = jnp.isfinite(ft) & jnp.isfinite(ggt)
    actual = st.f - ft
    good = (st.pred > 0) & (actual >= opt.eta * st.pred)
    noise = opt.f_noise * (1.0 + jnp.abs(st.f))
    flat = (st.pred > 0) & (ft <= st.f + noise) & (ggt < _dot(st.g, st.g))
    accept = live & (st.fresh | (finite & (good | flat)))
    bad_start = live & st.fresh & ~finite
    rejected = live & ~accept & ~bad_start

    # Nielsen's update: mu x max(1/3, 1 - (2 rho - 1)^3) on success (nu back to 2), mu x nu and
    # nu x 2 on failure: no oscillation between a shrink and a rejection
    rho = actual / jnp.where(st.pred > 0, st.pred, 1.0)
    factor = jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * jnp.clip(rho, 0.0, 1.0) - 1.0) ** 3)
    mu_acc = jnp.where(good, st.mu_kept * factor, st.mu_kept)
    mu_acc = jnp.where(mu_acc < opt.min_shift, 0.0, mu_acc)
    mu_acc = jnp.where(st.fresh, st.mu, mu_acc)
    mu_rej = jnp.maximum(st.nu * st.mu_kept, 100.0 * opt.min_shift)
    nu = jnp.where(accept, 2.0, jnp.where(rejected, 2.0 * st.nu, st.nu))
    mu = jnp.where(accept, mu_acc, jnp.where(rejected, mu_rej, st.mu))
    # after a good step, pure Newton is tried first (quadratic convergence wherever the
    # Hessian is positive definite); the kept mu is where a rejection restarts from
    mu_try = jnp.where(accept & (st.fresh | (rho > 0.25)), 0.0, mu)

    def sel(a, b):
        return jnp.where(accept.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)

    x = sel(xt, st.x)
    f = sel(ft, st.f)
    g = sel(gt, st.g)
    H = jax.tree.map(sel, Ht, st.hess)
    p, pred, mu_used = jax.vmap(
        lambda H_, g_, m_, w_: _direction(H_, g_, m_, w_, mesh.n_lower, opt)
    )(H, g, mu_try, w)
    mu_kept = jnp.maximum(mu, mu_used)
    k = st.k + (accept & ~st.fresh)
    nfev = st.nfev + live
    gy2 = _dot(g, g) + (w**2 - 1.0) * g[:, 0] ** 2  # |dE/dy|^2: dE/dzeta = w dE/dx_0
    conv = accept & finite & (gy2 <= opt.gtol**2)
    budget = live & ~conv & ((k >= opt.max_iter) | (nfev >= opt.max_evals))
    gave_up = live & ~conv & (mu_kept > opt.max_shift)
    code = jnp.where(bad_start, RESULTS.nonfinite, st.code)
    code = jnp.where(budget, RESULTS.max_iter, jnp.where(gave_up, RESULTS.trust_region, code))
    return NewtonState(
        x=x,
        f=f,
        g=g,
        hess=H,
        p=p,
        pred=pred,
        mu=mu_used,
        mu_kept=mu_kept,
        nu=nu,
        k=k,
        nfev=nfev,
        fresh=st.fresh & ~live,
        done=st.done | conv | budget | gave_up | bad_start,
        code=code.astype(jnp.int32),
    )


def _zero_hessian(B, mesh, dt):
    """A StructuredHessian of zeros for B members (the first trial is always accepted)."""
    N = mesh.n_segments
    z = lambda *shape: jnp.zeros((B,) + shape, dt)  # noqa: E731
    return hessian.StructuredHessian(
        inv_w2=z(),
        sqrt_h=z(N),
        band_diag=z(N),
        band_off=z(N - 1),
        u=z(N, 2),
        c=z(2, 2),
        border=z(mesh.n_vars),
    )


def _initial(mesh, x0):
    """State whose first step evaluates the starting points ``x0`` (B, n) (``fresh``)."""
    B = x0.shape[0]
    dt = x0.dtype
    zi = jnp.zeros((B,), jnp.int32)
    zf = jnp.zeros((B,), dt)
    return NewtonState(
        x=x0,
        f=zf,
        g=jnp.zeros_like(x0),
        hess=_zero_hessian(B, mesh, dt),
        p=jnp.zeros_like(x0),
        pred=zf,
        mu=zf,
        mu_kept=zf,
        nu=jnp.full((B,), 2.0, dt),
        k=zi,
        nfev=zi,
        fresh=jnp.ones((B,), bool),
        done=jnp.zeros((B,), bool),
        code=zi,
    )


def _raw(st: NewtonState, w) -> minimise.RawSolution:
    return minimise.RawSolution(
        y=st.x.at[:, 0].divide(w),
        energy=st.f,
        grad_norm=jnp.sqrt(_dot(st.g, st.g) + (w**2 - 1.0) * st.g[:, 0] ** 2),
        iterations=st.k,
        evaluations=st.nfev,
        code=st.code,
    )


def solve_batch_newton(scene: Scene, params: HairParams, mesh: discrete.Mesh, y0, options):
    """The Newton iteration on a batch (``params`` leaves (B,), ``y0`` (B, n)); returns
    :class:`jaxhair.minimise.RawSolution`. Pure and jittable. ``options.queue``: through the
    work queue of :func:`jaxhair.minimise.work_queue` (``slots`` points at a time, refilled
    every ``chunk`` steps), else one vmapped ``while_loop`` until the slowest member is done
    (the same iterates point by point)."""
    B, n = y0.shape
    dt = y0.dtype
    params = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, dt), (B,)), params)
    w_all = params.w
    x0_all = y0.at[:, 0].multiply(w_all)
    if not options.queue:
        st = jax.lax.while_loop(
            lambda s: ~jnp.all(s.done),
            lambda s: newton_step(scene, mesh, params, s, options),
            _initial(mesh, x0_all),
        )
        return _raw(st, w_all)

    def take(idx):
        j = jnp.clip(idx, 0, B - 1)
        return jax.tree.map(lambda a: a[j], params), x0_all[j]

    def start(idx):
        p, x0 = take(idx)
        return _initial(mesh, x0), p

    def step(state):
        st, p = state
        return newton_step(scene, mesh, p, st, options), p

    def refill(state, take_new, owner):
        st, p = state
        p_n, x0_n = take(owner)
        st = minimise.select_rows(take_new, _initial(mesh, x0_n), st)
        st = st._replace(done=st.done | (owner < 0))
        return st, minimise.select_rows(take_new, p_n, p)

    return minimise.work_queue(
        B,
        minimise.queue_slots(B, options.slots),
        max(1, int(options.chunk)),
        start,
        step,
        lambda s: s[0].done,
        lambda s: _raw(s[0], s[1].w),
        refill,
        minimise.empty_raw(B, n, dt),
    )


def inertia_ok(H: hessian.StructuredHessian, n_lower: int):
    """Whether the structured Hessian (one point) is positive definite, in O(N).

    With M = L S invertible, H_qq = M^T (T1 + U C U^T) M, T1 = (1/w^2) L^{-T} S^{-2} L^{-1} + B
    symmetric tridiagonal (a congruence: same inertia). T1's inertia is the sign count of its
    LDL^T pivots (Sylvester); the rank-two term's by Haynsworth's inertia additivity on the
    bordered matrix [[T1, V], [V^T, -diag(1/c)]] (V C V^T = U C U^T, c the eigenvalues of C);
    zeta's by the sign of its Schur complement. Segment lengths are floored at 1e-300 x the
    largest, so a zero-length segment group (s0 = 0 or 1, where those curvatures decouple with
    curvature 1/w^2) counts as positive, as it is.
    """
    dt = H.border.dtype
    h = H.sqrt_h**2
    h = jnp.maximum(h, 1e-300 * jnp.max(h))
    ih = 1.0 / h
    # L^{-1} u = (u_i - u_{i-1}); T = L^{-T} diag(1/h) L^{-1}: diag ih_i + ih_{i+1}, off -ih_{i+1}
    ih_next = jnp.concatenate([ih[1:], jnp.zeros((1,), dt)])
    d = H.inv_w2 * (ih + ih_next) + H.band_diag
    off = -H.inv_w2 * ih[1:] + H.band_off

    def pivot(prev, i):
        di = d[i] - jnp.where(i > 0, off[jnp.maximum(i - 1, 0)] ** 2 / prev, 0.0)
        return di, di

    _, piv = jax.lax.scan(pivot, jnp.ones((), dt), jnp.arange(d.shape[0]))
    neg_t1 = jnp.sum(piv <= 0)
    cval, cvec = jnp.linalg.eigh(H.c)
    keep = jnp.abs(cval) > 1e-300
    V = H.u @ cvec  # columns scaled by the eigen-directions of C
    safe_c = jnp.where(keep, cval, 1.0)
    tinv_v = jax.lax.linalg.tridiagonal_solve(
        jnp.concatenate([jnp.zeros((1,), dt), off]),
        d,
        jnp.concatenate([off, jnp.zeros((1,), dt)]),
        V,
    )
    small = -jnp.diag(1.0 / safe_c) - V.T @ tinv_v
    # a zero eigenvalue of C drops its term: -1 on both sides of the inertia count
    small = jnp.where(keep[:, None] & keep[None, :], small, -jnp.eye(2, dtype=dt))
    sv = jnp.linalg.eigvalsh(small)
    neg_small = jnp.sum(sv < 0)
    neg_dinv = jnp.sum(jnp.where(keep, -1.0 / safe_c, -1.0) < 0)
    # inertia(T1 + V' c V'^T) = inertia(T1) + inertia(small) - inertia(-diag(1/c))
    neg_qq = neg_t1 + neg_small - neg_dinv
    _, schur = hessian.solve_shifted(H, jnp.zeros_like(H.border), 0.0, n_lower)
    return (neg_qq == 0) & (schur > 0) & jnp.all(piv != 0)


def _finish(scene, mesh, options, params, raw):
    """minimise's labels and checks, plus the structured second-order test."""
    check = "none" if options.hessian_check == "none" else "ends"
    base = dataclasses.replace(
        minimise.SolverOptions(), gtol=options.gtol, end_tol=options.end_tol, hessian_check=check
    )
    res = minimise._finish(scene, mesh, base, params, raw)
    if options.hessian_check != "structured":
        return res
    H = hessian.structured_hessian(scene, params, mesh, raw.y)
    interior = (res.s0 > options.end_tol) & (res.s0 < 1.0 - options.end_tol)
    pd = inertia_ok(H, mesh.n_lower)
    failed = res.converged & interior & ~pd
    code = jnp.where(failed, RESULTS.not_minimum, res.failure).astype(jnp.int32)
    return res._replace(
        failure=code,
        converged=res.converged & ~failed,
        stable=jnp.where(interior, pd, res.stable),
        state=jnp.where(failed, minimise.STATE_NONE, res.state).astype(jnp.int32),
    )


def minimise_newton_batch(scene, params, mesh, y0, *, options=None):
    """The Newton solver as a pure function (jit it yourself), as
    :func:`jaxhair.minimise.minimise_batch`: ``params`` leaves (B,), ``y0`` (B, n_vars)."""
    hessian._check(scene)
    options = default_newton_options(y0.dtype) if options is None else options
    raw = solve_batch_newton(scene, params, mesh, y0, options)
    return jax.vmap(lambda p, r: _finish(scene, mesh, options, p, r))(params, raw)


TRACE_COUNT = {"newton": 0}
_COMPILED = {}


@partial(jax.jit, static_argnums=(0, 1, 2))
def _newton_core(scene, mesh, options, params, y0):
    TRACE_COUNT["newton"] += 1  # Python side effect: runs only when jit (re)traces
    return minimise_newton_batch(scene, params, mesh, y0, options=options)


def minimise_newton(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    y0=None,
    *,
    s0=0.5,
    options: NewtonOptions | None = None,
) -> minimise.MinimiseResult:
    """Minimise the discrete energy at every point of a batch with Newton steps.

    Arguments and result as :func:`jaxhair.minimise.minimise` (``iterations`` counts accepted
    Newton steps, ``evaluations`` energy-gradient-Hessian evaluations). Raises ``ValueError``
    for scenes with Laplace pressure (no structured Hessian there).
    """
    hessian._check(scene)
    validate_params(scene, params)
    if y0 is None:
        check_s0(s0)
    shape, pf, y0f = minimise._batch_inputs(scene, params, mesh, y0, s0)
    options = default_newton_options(y0f.dtype) if options is None else options
    return minimise.run_cached(_COMPILED, _newton_core, scene, mesh, options, pf, y0f, shape)
