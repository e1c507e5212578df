"""Batched L-BFGS minimisation of the discrete hair energy (:mod:`jaxhair.discrete`).

One call minimises a whole batch of parameter points (one jit compilation per scene, mesh,
options and batch size) and returns one :class:`MinimiseResult` for the batch. Nothing inside
jitted code raises: failures are integer codes (:func:`failure_reason` turns them into text on
the host) and a point that did not converge is never labelled as an equilibrium.

Design (the measurements behind each choice are in ``benchmarks/RESULTS.md``):

* **Own L-BFGS as a one-evaluation state machine.** Every step evaluates energy and gradient
  once per member, at the trial point of that member's backtracking line search; accepting,
  shrinking the step or starting a new direction is decided per member. Under ``vmap`` a nested
  line-search loop makes every member wait for the slowest line search of the batch; here no
  member ever waits inside an iteration. (``optax.lbfgs`` and ``jaxopt.LBFGS`` nest a zoom line
  search in each iteration; both were measured slower, see RESULTS.md.)
* **Approximate-Wolfe acceptance.** At the required gradient norm (1e-9) the energy decrease of
  a step, ~|g|^2 w^2, is below the rounding of E (~1e-16), so a plain Armijo test fails on
  noise. A step is also accepted when E did not rise by more than rounding and the slope along
  the search direction fell (Hager & Zhang's approximate Wolfe conditions).
* **Preconditioning by scaling.** The scaled curvatures q have Hessian ~I/w^2; zeta (the s0
  variable) has curvature of order one, so the solver works on (w zeta, q) with an initial
  inverse Hessian w^2 I. Iterations are independent of N (scaled curvatures, PHYSICS.md) and
  of w to first order.
* **Device-side work queue.** The batch waits for its slowest member in any vmapped loop. The
  solver instead runs ``slots`` members at a time; every ``chunk`` steps the finished ones write
  their result and take the next pending points, so the only waiting left is the tail of the
  last ``slots`` points. Everything stays inside one jitted ``while_loop`` (no host round trips).
* **L-BFGS memory in a ring shared by the batch** (see :class:`Memory`): the history update is a
  single in-place dynamic-update-slice.

Units: energies in gamma L per hair (gamma Dy L in 3D), lengths in L, angles in radians.
"""

from __future__ import annotations

import dataclasses
import math
import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import discrete, precision, results
from jaxhair.params import HairParams, Scene, check_s0, validate_params
from jaxhair.results import RESULTS, STATES

__all__ = [
    "COARSE_MESH",
    "FAILURES",
    "HAIRS_TOUCH",
    "LEVELS_DISAGREE",
    "LINESEARCH",
    "MAX_ITER",
    "NONFINITE",
    "NOT_MINIMUM",
    "OK",
    "STATE_C",
    "STATE_F",
    "STATE_NAMES",
    "STATE_NONE",
    "STATE_P1",
    "STATE_P2",
    "STATE_U",
    "TRUST_REGION",
    "TRACE_COUNT",
    "Iterate",
    "Memory",
    "MinimiseResult",
    "RawSolution",
    "SolverOptions",
    "default_options",
    "empty_raw",
    "empty_state",
    "failure_reason",
    "minimise",
    "minimise_batch",
    "minimise_point",
    "queue_slots",
    "run_cached",
    "solve_batch_plain",
    "solve_batch_queue",
    "state_name",
    "select_rows",
    "step",
    "summary",
    "work_queue",
]

# ---------------------------------------------------------------- codes
# Aliases of the one table (jaxhair.results): the failure codes of MinimiseResult.failure.

OK = RESULTS.successful
MAX_ITER = RESULTS.max_iter
LINESEARCH = RESULTS.linesearch
TRUST_REGION = RESULTS.trust_region  # jaxhair.newton's globalisation gave up (same results)
NONFINITE = RESULTS.nonfinite
COARSE_MESH = RESULTS.coarse_mesh
HAIRS_TOUCH = RESULTS.hairs_touch
NOT_MINIMUM = RESULTS.not_minimum
LEVELS_DISAGREE = RESULTS.levels_disagree
FAILURES = (
    OK,
    MAX_ITER,
    LINESEARCH,
    TRUST_REGION,
    NONFINITE,
    COARSE_MESH,
    HAIRS_TOUCH,
    NOT_MINIMUM,
    LEVELS_DISAGREE,
)
_FAILURES = {c: results.message(c, ok="converged") for c in FAILURES}

STATE_NONE = STATES.none
STATE_P1 = STATES.P1
STATE_P2 = STATES.P2
STATE_F = STATES.F
STATE_C = STATES.C
STATE_U = STATES.U
STATE_NAMES = {c: results.state_name(c) for c in range(6)}

failure_reason = results.decoder(
    FAILURES, ok="converged", unknown="unknown failure code", combined=False
)
failure_reason.__doc__ = "Readable text for a failure code (host side)."
state_name = results.state_name


# ---------------------------------------------------------------- options and state


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """Static solver settings (hashable; changing one recompiles).

    Attributes:
        gtol: target Euclidean norm of dE/dy in the variables of :mod:`jaxhair.discrete`.
        max_iter: accepted iterations per point before ``MAX_ITER``.
        max_evals: energy evaluations per point before ``MAX_ITER``.
        memory: L-BFGS pairs kept.
        max_backtracks: step shrinkings per line search before a steepest-descent restart
            (and, if that fails too, ``LINESEARCH``).
        c1: Armijo constant.
        max_step: largest trial step (Euclidean, in the scaled solver variables).
        f_noise: relative energy rounding tolerated by the approximate-Wolfe acceptance.
        slots: most points iterated at once by the work queue (also capped at max(32, B/8)).
        chunk: steps between two refills of the work queue.
        end_tol: s0 within this of 0 or 1 is reported as the end state (F, C or U).
        hessian_check: second-order test of the result: ``"ends"`` (default; exact and cheap,
            for points at s0 = 0 or 1, which are always stationary), ``"all"`` (Cholesky of
            the full Hessian at every point, ~N gradient costs) or ``"none"``.
        memory_dtype: storage of the L-BFGS pairs, ``"float32"`` (default) or ``"float64"``.
            The pairs only shape the search direction (inner products are taken in the working
            precision; convergence is judged on the float64 gradient); single precision
            halves the memory traffic of the two-loop recursion (measured 7% faster at N = 64,
            same evaluation counts).
    """

    gtol: float = 1e-9
    max_iter: int = 500
    max_evals: int = 2000
    memory: int = 10
    max_backtracks: int = 20
    c1: float = 1e-4
    max_step: float = 1.0
    f_noise: float = 1e-12
    slots: int = 128
    chunk: int = 4
    end_tol: float = 1e-8
    hessian_check: str = "ends"
    memory_dtype: str = "float32"

    def __post_init__(self):
        if self.hessian_check not in ("ends", "all", "none"):
            raise ValueError(
                f"hessian_check must be 'ends', 'all' or 'none', got {self.hessian_check!r}"
            )
        if self.memory_dtype not in ("float32", "float64"):
            raise ValueError(
                f"memory_dtype must be 'float32' or 'float64', got {self.memory_dtype!r}"
            )
        for name in ("max_iter", "max_evals", "memory", "slots", "chunk"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")


def default_options(dtype=None) -> SolverOptions:
    """Default :class:`SolverOptions` for the working ``dtype`` (default: JAX's float).

    float64: ``gtol = 1e-9``, ``f_noise = 1e-12``. Narrower floats cannot reach those (the
    gradient's rounding is ~1e3 eps), so float32 uses ``gtol = 1e-4``, ``f_noise = 1e-6``:
    measured on 100 P1 points (``benchmarks/EXTREMES.md``), all converge, energies agree with
    float64 to 3e-7 and s0 to 2e-4, where the float64 defaults let none converge.
    """
    dtype = jnp.result_type(float) if dtype is None else jnp.dtype(dtype)
    if jnp.finfo(dtype).bits >= 64:
        return SolverOptions()
    return SolverOptions(gtol=1e-4, f_noise=1e-6)


class Iterate(NamedTuple):
    """Per-point state of the L-BFGS state machine (leading axis: batch).

    ``x`` is in the scaled solver variables; ``fresh`` marks a point whose first evaluation
    (at ``x``, with ``t = 0``) is still pending.
    """

    x: jax.Array
    f: jax.Array
    g: jax.Array
    gg: jax.Array
    d: jax.Array
    dd: jax.Array
    gd: jax.Array
    t: jax.Array
    gamma: jax.Array
    k: jax.Array
    nfev: jax.Array
    nback: jax.Array
    fresh: jax.Array
    done: jax.Array
    code: jax.Array


class Memory(NamedTuple):
    """L-BFGS pairs in a ring shared by the whole batch: step j writes row ``j mod m``.

    A member that did not accept a step writes its row with ``rho = 0``, which removes the pair
    from the two-loop recursion. Sharing the ring index keeps the history update a single
    in-place dynamic-update-slice (a per-member ring needs a scatter; rolling copies the
    history every step). The ring axis leads so that each pair is a contiguous (B, n) slab.
    """

    S: jax.Array  # (m, B, n)
    Y: jax.Array  # (m, B, n)
    rho: jax.Array  # (m, B)
    head: jax.Array  # () int32: next row to write


def _dot(a, b):
    """Inner product along the last axis, as (a * b) @ ones.

    Measured on XLA:CPU (batched solver, N = 64): a batched ``dot`` runs as a loop of tiny BLAS
    calls, and ``sum(a * b, -1)`` goes to a reduction kernel whose thread-pool dispatch cost
    ~15% more end to end than this single matrix-vector product.
    """
    return (a * b) @ jnp.ones(a.shape[-1], a.dtype)


def _step_length(dd, opt):
    """First trial step for a direction of squared norm ``dd``: 1, capped at max_step."""
    return jnp.minimum(1.0, opt.max_step / jnp.maximum(jnp.sqrt(dd), 1e-300))


def _two_loop(g, mem: Memory, gamma):
    """-H g for the L-BFGS inverse Hessian (batched), pairs read newest first.

    Rolled into two ``fori_loop``s: the same run time as the unrolled recursion (measured),
    20% less compile time. (A Gram-matrix form with one fused contraction, a doubled ring read
    as one contiguous window, and a shift-register memory were all measured slower.)
    """
    m = mem.rho.shape[0]
    wdt = mem.S.dtype  # working precision of the recursion = storage precision of the pairs
    rho = mem.rho.astype(wdt)

    def newest_first(j, carry):
        q, alpha = carry
        i = (mem.head - 1 - j) % m
        a = rho[i] * _dot(mem.S[i], q)
        return q - a[:, None] * mem.Y[i], alpha.at[i].set(a)

    q, alpha = jax.lax.fori_loop(0, m, newest_first, (g.astype(wdt), jnp.zeros_like(rho)))

    def oldest_first(j, r):
        i = (mem.head + j) % m
        b = rho[i] * _dot(mem.Y[i], r)
        return r + mem.S[i] * (alpha[i] - b)[:, None]

    r = jax.lax.fori_loop(0, m, oldest_first, gamma.astype(wdt)[:, None] * q)
    return -r.astype(g.dtype)


def empty_state(x0, h0, opt: SolverOptions):
    """State whose first step evaluates the starting points ``x0`` (B, n) (``fresh``)."""
    B, n = x0.shape
    m = opt.memory
    zeros_i = jnp.zeros((B,), jnp.int32)
    it = Iterate(
        x=x0,
        f=jnp.zeros((B,), x0.dtype),
        g=jnp.zeros_like(x0),
        gg=jnp.zeros((B,), x0.dtype),
        d=jnp.zeros_like(x0),
        dd=jnp.zeros((B,), x0.dtype),
        gd=jnp.zeros((B,), x0.dtype),
        t=jnp.zeros((B,), x0.dtype),
        gamma=h0,
        k=zeros_i,
        nfev=zeros_i,
        nback=zeros_i,
        fresh=jnp.ones((B,), bool),
        done=jnp.zeros((B,), bool),
        code=zeros_i,
    )
    mdt = jnp.float32 if opt.memory_dtype == "float32" else x0.dtype
    mem = Memory(
        S=jnp.zeros((m, B, n), mdt),
        Y=jnp.zeros((m, B, n), mdt),
        rho=jnp.zeros((m, B), x0.dtype),
        head=jnp.zeros((), jnp.int32),
    )
    return it, mem


def step(vg, it: Iterate, mem: Memory, h0, w, opt: SolverOptions):
    """One energy evaluation per member: the trial point of its line search (batched).

    ``vg`` maps (B, n) scaled variables x (x_0 = w zeta, x_i = q_i) to (energy (B,),
    gradient (B, n)); ``w`` (B,) converts that gradient to dE/dy for the convergence test.
    """
    xt = it.x + it.t[:, None] * it.d
    ft, gt = vg(xt)
    live = ~it.done
    gdt = _dot(gt, it.d)
    ggt = _dot(gt, gt)
    finite = jnp.isfinite(ft) & jnp.isfinite(ggt)  # any non-finite component makes ggt so
    armijo = ft <= it.f + opt.c1 * it.t * it.gd
    noise = opt.f_noise * (1.0 + jnp.abs(it.f))
    approx = (ft <= it.f + noise) & (jnp.abs(gdt) <= 0.9 * jnp.abs(it.gd))
    accept = live & (it.fresh | (finite & (armijo | approx)))
    bad_start = live & it.fresh & ~finite

    # memory pair (skipped unless the curvature s.y is safely positive)
    s = xt - it.x
    yv = gt - it.g
    sy = _dot(s, yv)
    yy = _dot(yv, yv)
    good = accept & ~it.fresh & (sy > 1e-16 * it.t * jnp.sqrt(it.dd * yy))  # |s| = t |d|
    rho_row = jnp.where(good, 1.0 / jnp.where(good, sy, 1.0), 0.0)
    gamma = jnp.where(good, sy / jnp.where(good, yy, 1.0), it.gamma)

    # rejected: shrink the step by safeguarded quadratic interpolation
    denom = 2.0 * (ft - it.f - it.gd * it.t)
    t_quad = -it.gd * it.t**2 / jnp.where(denom > 0, denom, 1.0)
    t_back = jnp.where(finite & (denom > 0), jnp.clip(t_quad, 0.1 * it.t, 0.5 * it.t), 0.1 * it.t)
    nback = it.nback + 1
    exhausted = live & ~accept & (nback > opt.max_backtracks)
    had_memory = jnp.any(mem.rho > 0, axis=0)
    restart = exhausted & had_memory  # retry once from steepest descent with an empty memory
    fail = exhausted & ~had_memory

    m = mem.rho.shape[0]
    head = mem.head
    # only curvature pairs that are used are stored; others are zeroed (always finite)
    s = jnp.where(good[:, None], s, 0.0)
    yv = jnp.where(good[:, None], yv, 0.0)
    upd = jax.lax.dynamic_update_index_in_dim
    rho = upd(mem.rho, rho_row, head, axis=0)
    new_mem = Memory(
        S=upd(mem.S, s.astype(mem.S.dtype), head, axis=0),
        Y=upd(mem.Y, yv.astype(mem.Y.dtype), head, axis=0),
        rho=jnp.where(restart[None, :], 0.0, rho),
        head=(head + 1) % m,
    )
    gamma = jnp.where(restart, h0, gamma)

    x = jnp.where(accept[:, None], xt, it.x)
    f = jnp.where(accept, ft, it.f)
    g = jnp.where(accept[:, None], gt, it.g)
    gg = jnp.where(accept, ggt, it.gg)
    d_new = _two_loop(g, new_mem, gamma)
    gd_new = _dot(g, d_new)
    dd_new = _dot(d_new, d_new)
    descent = gd_new < 0
    d_new = jnp.where(descent[:, None], d_new, -gamma[:, None] * g)
    gd_new = jnp.where(descent, gd_new, -gamma * gg)
    dd_new = jnp.where(descent, dd_new, gamma**2 * gg)
    t_new = _step_length(dd_new, opt)

    k = it.k + (accept & ~it.fresh)
    nfev = it.nfev + live
    gy2 = ggt + (w**2 - 1.0) * gt[:, 0] ** 2  # |dE/dy|^2: dE/dzeta = w dE/dx_0
    conv = accept & finite & (gy2 <= opt.gtol**2)
    budget = accept & ~conv & ((k >= opt.max_iter) | (nfev >= opt.max_evals))
    budget = budget | (live & ~accept & (nfev >= opt.max_evals))
    moved = accept | restart
    code = jnp.where(bad_start, NONFINITE, it.code)
    code = jnp.where(budget, MAX_ITER, jnp.where(fail, LINESEARCH, code))
    new = Iterate(
        x=x,
        f=f,
        g=g,
        gg=gg,
        d=jnp.where(moved[:, None], d_new, it.d),
        dd=jnp.where(moved, dd_new, it.dd),
        gd=jnp.where(moved, gd_new, it.gd),
        t=jnp.where(moved, t_new, t_back),
        gamma=gamma,
        k=k,
        nfev=nfev,
        nback=jnp.where(moved, 0, nback),
        fresh=it.fresh & ~live,
        done=it.done | conv | budget | fail | bad_start,
        code=code.astype(jnp.int32),
    )
    return new, new_mem


# ---------------------------------------------------------------- batched drivers


def _to_x(y, w):
    """Solver variables x = (w zeta, q) from y = (zeta, q) (batched, w of shape (B,))."""
    return y.at[:, 0].multiply(w)


def _to_y(x, w):
    return x.at[:, 0].divide(w)


def _scaled_vg(scene: Scene, params: HairParams, mesh: discrete.Mesh):
    """Batched energy and gradient in the solver variables x = (w zeta, q)."""

    def one(x, p):
        unscale = jnp.concatenate([(1.0 / p.w)[None], jnp.ones(mesh.n_vars - 1, x.dtype)])
        f, g = jax.value_and_grad(discrete.energy, argnums=3)(scene, p, mesh, x * unscale)
        return f, g * unscale

    return lambda X: jax.vmap(one)(X, params)


class RawSolution(NamedTuple):
    """Per-point output of the batched L-BFGS drivers (y in the variables of discrete)."""

    y: jax.Array
    energy: jax.Array
    grad_norm: jax.Array
    iterations: jax.Array
    evaluations: jax.Array
    code: jax.Array


def _raw(it: Iterate, w) -> RawSolution:
    return RawSolution(
        y=_to_y(it.x, w),
        energy=it.f,
        grad_norm=jnp.sqrt(it.gg + (w**2 - 1.0) * it.g[:, 0] ** 2),
        iterations=it.k,
        evaluations=it.nfev,
        code=it.code,
    )


def solve_batch_plain(scene: Scene, params: HairParams, mesh: discrete.Mesh, y0, options):
    """Reference driver: one vmapped ``while_loop`` over the batch until every member is done.

    Pure and jit/vmap-able (``params`` leaves and ``y0`` carry a leading batch axis). Every
    member iterates until the slowest has finished; :func:`solve_batch_queue` avoids that.
    """
    w = jnp.asarray(params.w, y0.dtype)
    vg = _scaled_vg(scene, params, mesh)
    h0 = w**2
    it, mem = empty_state(_to_x(y0, w), h0, options)

    def body(carry):
        return step(vg, *carry, h0, w, options)

    it, _ = jax.lax.while_loop(lambda c: ~jnp.all(c[0].done), body, (it, mem))
    return _raw(it, w)


def work_queue(n_points: int, slots: int, chunk: int, start, step, done, record, refill, out0):
    """The device-side work queue shared by the batched solvers (L-BFGS here, Newton in
    :mod:`jaxhair.newton`): ``slots`` points iterate at once; every ``chunk`` steps the finished
    ones write their result and take the next pending points. One jittable ``while_loop``.

    Args:
        n_points: B, the points to solve (indices 0 .. B-1).
        slots: W, the points solved side by side.
        chunk: K, the solver steps between two refills.
        start: ``idx (W,) -> state``, the solver state of slots starting points ``idx``.
        step: ``state -> state``, one solver step of every slot.
        done: ``state -> (W,) bool``, the slots whose point has finished.
        record: ``state -> RawSolution`` of the slots (rows of unfinished slots are dropped).
        refill: ``(state, take_new (W,) bool, owner (W,) int) -> state``: the slots where
            ``take_new`` start point ``owner`` afresh; slots with ``owner < 0`` stay idle
            (their ``done`` must read True).
        out0: the RawSolution with B rows the results are written into.
    """
    B, W, K = n_points, slots, chunk
    owner0 = jnp.arange(W, dtype=jnp.int32)
    carry0 = (start(owner0), owner0, out0, jnp.asarray(W, jnp.int32))

    def body(carry):
        state, owner, out, nxt = carry
        state = jax.lax.fori_loop(0, K, lambda _, s: step(s), state)
        # record finished points (scatter; rows of unfinished slots are dropped)
        finished = done(state) & (owner >= 0)
        dest = jnp.where(finished, owner, B)
        out = jax.tree.map(lambda o, r: o.at[dest].set(r, mode="drop"), out, record(state))
        # refill: the k-th free slot takes pending point nxt + k
        free = finished | (owner < 0)
        rank = jnp.cumsum(free) - 1
        cand = nxt + rank
        take_new = free & (cand < B)
        new_owner = jnp.where(take_new, cand, jnp.where(free, -1, owner)).astype(jnp.int32)
        nxt = jnp.minimum(nxt + jnp.sum(free), B).astype(jnp.int32)
        return refill(state, take_new, new_owner), new_owner, out, nxt

    carry = jax.lax.while_loop(lambda c: jnp.any(c[1] >= 0), body, carry0)
    return carry[2]


def queue_slots(n_points: int, slots: int) -> int:
    """Slots of the work queue for a batch of ``n_points``: at most ``slots``, and no more than
    B/8 (down to 32) so that the tail -- the last W points, which wait for their slowest --
    stays a small part of the batch (measured: 512 points, 64 slots 97 us/point, 128 slots
    118 us/point)."""
    return max(1, min(int(slots), max(32, n_points // 8), n_points))


def empty_raw(n_points: int, n_vars: int, dtype) -> RawSolution:
    """A RawSolution of zeros with ``n_points`` rows (the queue's output buffer)."""
    return RawSolution(
        y=jnp.zeros((n_points, n_vars), dtype),
        energy=jnp.zeros((n_points,), dtype),
        grad_norm=jnp.zeros((n_points,), dtype),
        iterations=jnp.zeros((n_points,), jnp.int32),
        evaluations=jnp.zeros((n_points,), jnp.int32),
        code=jnp.zeros((n_points,), jnp.int32),
    )


def select_rows(mask, new, old):
    """Per slot (leading axis), ``new`` where ``mask`` else ``old``, leaf by leaf."""
    return jax.tree.map(
        lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), new, old
    )


def solve_batch_queue(scene: Scene, params: HairParams, mesh: discrete.Mesh, y0, options):
    """Work-queue driver: ``options.slots`` points iterate at once; finished slots are refilled.

    Pure and jittable; ``params`` leaves have shape (B,), ``y0`` (B, n). Equivalent to
    :func:`solve_batch_plain` point by point (each point follows the same iterates; only the
    ring-memory slot alignment differs, which does not change the arithmetic).
    """
    B, n = y0.shape
    W = queue_slots(B, options.slots)
    dtype = y0.dtype
    w_all = jnp.broadcast_to(jnp.asarray(params.w, dtype), (B,))
    x0_all = _to_x(y0, w_all)
    h0_all = w_all**2

    def take(idx):
        """Gather slot inputs for point indices ``idx`` (clipped; unused entries harmless)."""
        j = jnp.clip(idx, 0, B - 1)
        return (
            jax.tree.map(lambda a: jnp.broadcast_to(a, (B,))[j], params),
            w_all[j],
            x0_all[j],
            h0_all[j],
        )

    def start(idx):
        p, w, x0, h0 = take(idx)
        it, mem = empty_state(x0, h0, options)
        return it, mem, p, w, h0

    def step_(state):
        it, mem, p, w, h0 = state
        it, mem = step(_scaled_vg(scene, p, mesh), it, mem, h0, w, options)
        return it, mem, p, w, h0

    def refill(state, take_new, owner):
        it, mem, p, w, h0 = state
        p_n, w_n, x0_n, h0_n = take(owner)
        it_n, _ = empty_state(x0_n, h0_n, options)
        it = select_rows(take_new, it_n, it)
        it = it._replace(done=it.done | (owner < 0))
        mem = mem._replace(rho=jnp.where(take_new[None, :], 0.0, mem.rho))
        p, w, h0 = select_rows(take_new, (p_n, w_n, h0_n), (p, w, h0))
        return it, mem, p, w, h0

    return work_queue(
        B,
        W,
        max(1, int(options.chunk)),
        start,
        step_,
        lambda s: s[0].done,
        lambda s: _raw(s[0], s[3]),
        refill,
        empty_raw(B, n, dtype),
    )


# ---------------------------------------------------------------- results


class MinimiseResult(NamedTuple):
    """Minimisation result for a batch (every field has the batch shape in front).

    Attributes:
        psi: rod angles at the N + 1 nodes, root first [rad].
        s: arc length of the nodes (node ``mesh.n_lower`` is s0) [L].
        s0: contact height on the neighbouring hair [L].
        energy: discrete free energy per hair relative to F [gamma L; gamma Dy L in 3D].
        alpha: direction of the interface force on the tip from +z [rad].
        psi0: psi(s0) [rad].
        psi_tip: psi(1) [rad].
        x_tip: horizontal tip displacement [L].
        pinned: Gibbs pinning test at the tip (paper eq. depin; anti-Cassie angle in 3D).
        state: state code (:func:`state_name`): P1/P2 for an interior minimum, F when s0 = 1,
            C (P1) or U (P2) when s0 = 0, ``STATE_NONE`` whenever ``converged`` is False.
        converged: gradient norm below ``gtol``, no failure, and (where checked) the point is
            a local minimum. Only converged points carry a state.
        stable: the second-order test passed (see ``SolverOptions.hessian_check``); True where
            it was not performed.
        iterations: accepted L-BFGS iterations.
        evaluations: energy-and-gradient evaluations.
        grad_norm: Euclidean norm of dE/dy at the returned point.
        failure: failure code (:func:`failure_reason`); ``OK`` (0) when converged.
        y: the minimiser in the variables of :mod:`jaxhair.discrete` (for warm starts).
        wall_time: wall-clock seconds of the batch's solve, compilation excluded (host
            measured; NaN from the pure :func:`minimise_point` and :func:`minimise_batch`).
            Per point: ``wall_time / size``.
        compile_time: seconds spent compiling in this call (0 when the executable was cached;
            NaN from the pure functions).

    A single mesh gives no error estimate: :func:`jaxhair.extrapolate.solve` solves on a
    sequence of meshes (each warm-started from the previous) and returns per-point error
    estimates of the energy, s0, alpha, psi0 and psi_tip with the run time of the whole call,
    with or without Richardson extrapolation.
    """

    psi: jax.Array
    s: jax.Array
    s0: jax.Array
    energy: jax.Array
    alpha: jax.Array
    psi0: jax.Array
    psi_tip: jax.Array
    x_tip: jax.Array
    pinned: jax.Array
    state: jax.Array
    converged: jax.Array
    stable: jax.Array
    iterations: jax.Array
    evaluations: jax.Array
    grad_norm: jax.Array
    failure: jax.Array
    y: jax.Array
    wall_time: jax.Array
    compile_time: jax.Array


def _second_order(scene, p, mesh, y, mode):
    """(checked, stable) for one point.

    ``"ends"``: at s0 = 0 and 1 every (zeta, q = 0 on the zero-length part) is stationary, so
    a first-order test cannot tell a metastable F/C/U from an unstable one. There the block of
    the Hessian on the curvatures of the zero-length segment group is exactly I/w^2 and its
    other couplings vanish, so the Schur complement of zeta is H_zz - w^2 |H_zq|^2: one
    Hessian-vector product. ``"all"``: Cholesky of the full Hessian (~N gradient costs).
    """
    if mode == "none":
        return jnp.zeros((), bool), jnp.ones((), bool)

    def e(v):
        return discrete.energy(scene, p, mesh, v)

    if mode == "all":
        L = jnp.linalg.cholesky(jax.hessian(e)(y))
        return jnp.ones((), bool), jnp.all(jnp.isfinite(L))
    e0 = jnp.zeros_like(y).at[0].set(1.0)
    hv = jax.jvp(jax.grad(e), (y,), (e0,))[1]
    schur = hv[0] - p.w**2 * jnp.sum(hv[1:] ** 2)
    return jnp.ones((), bool), schur > 0


def _finish(scene, mesh, options, params, raw: RawSolution) -> MinimiseResult:
    """Observables, labels and failure checks for one point (vmapped by the callers)."""
    y = raw.y
    ob = discrete.observables(scene, params, mesh, y)
    psi = discrete.node_angles(scene, params, mesh, y)
    at_one = ob.s0 >= 1.0 - options.end_tol
    at_zero = ob.s0 <= options.end_tol
    at_end = at_one | at_zero
    mode = options.hessian_check
    if mode == "ends":
        checked, stable = _second_order(scene, params, mesh, y, "ends")
        checked = checked & at_end
        stable = stable | ~at_end
    else:
        checked, stable = _second_order(scene, params, mesh, y, mode)
    code = raw.code
    # only the segments above s0 are approximated by the rule (below s0 psi is linear: exact)
    coarse = jnp.max(jnp.abs(jnp.diff(psi[mesh.n_lower :]))) > 0.5 * math.pi
    code = jnp.where((code == OK) & coarse, COARSE_MESH, code)
    code = jnp.where((code == OK) & ob.touching, HAIRS_TOUCH, code)
    code = jnp.where((code == OK) & checked & ~stable, NOT_MINIMUM, code)
    converged = (code == OK) & (raw.grad_norm <= options.gtol)
    interior = STATE_P1 if scene.state == "P1" else STATE_P2
    zero = STATE_C if scene.state == "P1" else STATE_U
    state = jnp.where(at_one, STATE_F, jnp.where(at_zero, zero, interior))
    state = jnp.where(converged, state, STATE_NONE).astype(jnp.int32)
    return MinimiseResult(
        psi=psi,
        s=discrete.node_arclengths(mesh, y),
        s0=ob.s0,
        energy=raw.energy,
        alpha=ob.alpha,
        psi0=ob.psi0,
        psi_tip=ob.psi_tip,
        x_tip=ob.x_tip,
        pinned=ob.pinned,
        state=state,
        converged=converged,
        stable=stable,
        iterations=raw.iterations,
        evaluations=raw.evaluations,
        grad_norm=raw.grad_norm,
        failure=code.astype(jnp.int32),
        y=y,
        wall_time=jnp.full((), jnp.nan, y.dtype),
        compile_time=jnp.full((), jnp.nan, y.dtype),
    )


_FIELDS = ("theta", "w", "D", "omega", "a_over_dy", "pressure")


def _flat_params(params: HairParams, shape, dtype) -> HairParams:
    """Every leaf broadcast to ``shape`` and flattened to (prod(shape),)."""
    B = math.prod(shape)
    return HairParams(
        **{
            f: jnp.broadcast_to(jnp.asarray(getattr(params, f), dtype), shape).reshape(B)
            for f in _FIELDS
            if getattr(params, f) is not None  # pressure: None means none (no leaf)
        }
    )


def _default_start(scene, mesh, params, s0):
    return discrete.initial_guess(scene, params, mesh, s0)


@partial(jax.jit, static_argnums=(0, 1))
def _default_starts(scene, mesh, params, s0):
    return jax.vmap(lambda p, s: _default_start(scene, mesh, p, s))(params, s0)


def _batch_inputs(scene, params, mesh, y0, s0):
    """(batch shape, params flattened to (B,), starting points (B, n_vars)) for the drivers.

    The batch shape broadcasts the ``params`` leaves, ``s0`` and the leading axes of ``y0``;
    without ``y0`` the start is the straight hair at contact height ``s0``.
    """
    dtype = jnp.result_type(float)
    leaves = [getattr(params, f) for f in _FIELDS]
    shape = jnp.broadcast_shapes(*(jnp.shape(v) for v in leaves if v is not None))
    shape = jnp.broadcast_shapes(shape, jnp.shape(s0))
    if y0 is not None:
        shape = jnp.broadcast_shapes(shape, jnp.shape(y0)[:-1])
    B = math.prod(shape)
    pf = _flat_params(params, shape, dtype)
    if y0 is None:
        s0f = jnp.broadcast_to(jnp.asarray(s0, dtype), shape).reshape(B)
        y0f = _default_starts(scene, mesh, pf, s0f)
    else:
        y0f = jnp.broadcast_to(jnp.asarray(y0, dtype), shape + (mesh.n_vars,))
        y0f = y0f.reshape(B, mesh.n_vars)
    return shape, pf, y0f


def _unflatten(result: MinimiseResult, shape) -> MinimiseResult:
    return jax.tree.map(lambda a: a.reshape(shape + a.shape[1:]), result)


def minimise_batch(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    y0,
    *,
    options: SolverOptions | None = None,
    queue: bool = True,
) -> MinimiseResult:
    """The batched solver as a pure function: no compile cache, no timing (jit it yourself).

    ``params`` leaves have shape (B,) and ``y0`` (B, ``mesh.n_vars``); every result field has
    the batch axis B in front, ``wall_time`` and ``compile_time`` are NaN. Use it to put
    several solves (other scenes or meshes) into one compiled program: compilation, not the
    solve, dominates small batches. ``queue=True`` runs the work-queue driver
    (:func:`solve_batch_queue`) that :func:`minimise` uses; ``queue=False`` one vmapped loop
    (:func:`solve_batch_plain`): the same iterates, a smaller program (cheaper to compile),
    but every member waits for the slowest.
    """
    options = default_options(y0.dtype) if options is None else options
    driver = solve_batch_queue if queue else solve_batch_plain
    raw = driver(scene, params, mesh, y0, options)
    return jax.vmap(lambda p, r: _finish(scene, mesh, options, p, r))(params, raw)


def minimise_point(scene, params, mesh, y0=None, *, s0=0.5, options=None) -> MinimiseResult:
    """Minimise one parameter point (scalar ``params`` leaves): a pure, jit/vmap-able function.

    Arguments as :func:`minimise`; ``y0`` (length ``mesh.n_vars``) defaults to the straight
    hair at contact height ``s0``. The same iterates as :func:`minimise`, without the work
    queue (:func:`minimise_batch` with ``queue=False`` on a batch of one); ``wall_time`` and
    ``compile_time`` are NaN.
    """
    shape, pf, y0f = _batch_inputs(scene, params, mesh, y0, s0)
    return _unflatten(minimise_batch(scene, pf, mesh, y0f, options=options, queue=False), shape)


TRACE_COUNT = {"minimise": 0}  # incremented on every trace of the batched core (tests)
_COMPILED = {}  # (scene, mesh, options, batch size, dtype) -> executable, least recent first
# Executables kept (the least recently used is dropped): each holds ~500 memory maps of the
# process (runtime.memory_map_count) and jax.clear_caches() does not release these, so a long
# session over many meshes or batch sizes must not keep them all (vm.max_map_count).
MAX_COMPILED = 8


@partial(jax.jit, static_argnums=(0, 1, 2))
def _minimise_core(scene, mesh, options, params, y0):
    TRACE_COUNT["minimise"] += 1  # Python side effect: runs only when jit (re)traces
    return minimise_batch(scene, params, mesh, y0, options=options)


def minimise(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    y0=None,
    *,
    s0=0.5,
    options: SolverOptions | None = None,
) -> MinimiseResult:
    """Minimise the discrete energy at every point of a batch of parameters.

    Args:
        scene: static structure (state, tilt, 2D/3D).
        params: :class:`HairParams`; leaves broadcast to the batch shape.
        mesh: discretisation (:func:`jaxhair.discrete.mesh`).
        y0: optional starting points, shape ``batch + (mesh.n_vars,)`` (or one vector for
            all); default: straight hairs at contact height ``s0`` (broadcast to the batch).
        options: :class:`SolverOptions`; default :func:`default_options` of the dtype.

    Returns one :class:`MinimiseResult` with the batch shape. One compilation per scene, mesh,
    options and batch size (the last ``MAX_COMPILED`` are kept); ``wall_time`` is the solve time
    of the whole batch, ``compile_time`` the compilation time paid by this call. For an error
    estimate of the discretisation (and Richardson extrapolation in N) use
    :func:`jaxhair.extrapolate.solve`.
    """
    validate_params(scene, params)  # host side, before anything is traced (tracers pass)
    if y0 is None:
        check_s0(s0)
    shape, pf, y0f = _batch_inputs(scene, params, mesh, y0, s0)
    options = default_options(y0f.dtype) if options is None else options
    return run_cached(_COMPILED, _minimise_core, scene, mesh, options, pf, y0f, shape)


def run_cached(cache, core, scene, mesh, options, pf, y0f, shape) -> MinimiseResult:
    """Run the jitted batched ``core(scene, mesh, options, params, y0)`` through the executable
    ``cache`` (one executable per scene, mesh, options, batch size and dtype; the least
    recently used dropped past ``MAX_COMPILED``), timing the solve and any compilation; the
    host driver of :func:`minimise` and :func:`jaxhair.newton.minimise_newton`."""
    if options.hessian_check != "none":
        precision.warn_float32_verdict(y0f, what="a minimum verdict (second-order test)")
    jax.block_until_ready((pf, y0f))
    key = (scene, mesh, options, math.prod(shape), jnp.dtype(y0f.dtype).name)
    compile_time = 0.0
    executable = cache.pop(key, None)
    if executable is None:
        t0 = time.perf_counter()
        executable = core.lower(scene, mesh, options, pf, y0f).compile()
        compile_time = time.perf_counter() - t0
    cache[key] = executable  # now the most recently used
    while len(cache) > MAX_COMPILED:
        del cache[next(iter(cache))]
    t1 = time.perf_counter()
    res = jax.block_until_ready(executable(pf, y0f))
    t2 = time.perf_counter()
    dtype = y0f.dtype
    return _unflatten(res, shape)._replace(
        wall_time=jnp.asarray(t2 - t1, dtype), compile_time=jnp.asarray(compile_time, dtype)
    )


def summary(result: MinimiseResult) -> str:
    """Host-side one-paragraph summary: counts per state and per failure reason."""
    st = np.asarray(result.state).ravel()
    fc = np.asarray(result.failure).ravel()
    parts = [f"{np.sum(st == c)} {state_name(c)}" for c in sorted(set(st.tolist()))]
    fails = [f"{np.sum(fc == c)} x {failure_reason(c)}" for c in sorted(set(fc.tolist())) if c]
    text = f"{st.size} points: " + ", ".join(parts)
    if fails:
        text += "; failures: " + "; ".join(fails)
    return text
