"""Stability of discrete minima from Hessian eigenvalues, state classification and verdict maps.

The discrete free energy :func:`jaxhair.discrete.energy` of one hair is minimised by
:func:`jaxhair.minimise.minimise`; this module decides what the minimiser found.

**Free variables and metric.** The solver works in ``y = (zeta, q)`` with s0 = sin(zeta)^2 and
the scaled curvatures q_i = dpsi_i / sqrt(h_i) (PHYSICS.md). The Hessian is reported in the
physical variables ``(s0, q)``: at a critical point the change zeta -> s0 is exact,

    H_s = J^T H_y J + (dE/dzeta) d2zeta/ds0^2 e_0 e_0^T,   J = diag(dzeta/ds0, 1, ..., 1),

and in these variables the bending block is I/w^2 on every mesh, so the eigenvalues are those
of the second variation in the metric ds0^2 + int (d dpsi/ds)^2 ds and converge as N grows (the
same metric as :mod:`jaxhair.chain`). Units: energy per (unit of that metric), i.e. gamma L
(gamma Dy L in 3D) with lengths in L and angles in rad. The reported ``stiffness`` is the
Schur complement of the s0 entry, the curvature of the reduced discrete energy
E_red(s0) = min_q E(s0, q); it equals sin(theta) d theta_eq/d s0 (paper eq. stabilityYoung,
since dF/ds0 = cos(theta) - cos(theta_eq(s0))) to O(h^2). Near a fold the smallest eigenvalue
is stiffness / (1 + |dq/ds0|^2) to leading order, so it vanishes like d theta_eq/d s0.

**Bounds (KKT).** Where s0 sits at 0 or 1 (within ``end_tol``) the segment group of zero
length carries no geometry: its curvatures enter only their bending term (Hessian block
exactly I/w^2) and couple to zeta only, and zeta is stationary for every shape. The one-sided
condition is the sign of the derivative of the reduced energy into the interior,
``kkt_multiplier = -dE_red/ds0`` at s0 = 1 and ``+dE_red/ds0`` at s0 = 0, obtained exactly
from the zeta Schur complement S = H_zz - w^2 |H_z,zero|^2: with s0 = sin(zeta)^2,
d2E_red/dzeta2 = -2 dE_red/ds0 at zeta = pi/2 and +2 dE_red/ds0 at zeta = 0, so in both cases
the multiplier is S/2 [gamma L per L]. At s0 = 1 it is exactly -(cos(theta) + sin(Omega)) for
the straight hair (theta the Cassie angle in 3D). The bound is strongly active when the
multiplier is > 0; the critical cone then has ds0 = 0 and second-order stability is the
Hessian on the remaining curvatures (the segment group of non-zero length).

**Pinning.** Gibbs test at the tip, alpha - psi_tip < theta_pin (paper eq. depin; anti-Cassie
angle in 3D), from :func:`jaxhair.discrete.observables`. Required for interior states, for F
(the interface then pulls the tip of hair n at pi/2 - Omega) and for U (the bridging interface
of the unzipped doublet, the U -> C test); not for C (a depinned tip also collapses).

**Classification.** Every batch point gets a state code (F, C, P1, P1+, P1-, P2, U or none)
and a reason code (:data:`REASONS`, :func:`reason_text`); ``metastable`` is True for reasons
``INTERIOR``, ``UPPER_BOUND`` and ``LOWER_BOUND``. Nothing raises inside jitted code.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic, discrete, minimise, precision, results
from jaxhair.params import HairParams, Scene, root_angle
from jaxhair.results import RESULTS, STATES
from jaxhair.verdicts import analytic_verdict_grid

__all__ = [
    "DEFAULT_STARTS",
    "DEPINNED",
    "FLOODS",
    "HAIRS_TOUCH",
    "INTERIOR",
    "INTERIOR_STATES",
    "KKT_WRONG_SIGN",
    "LOWER_BOUND",
    "METASTABLE_REASONS",
    "NOT_CONVERGED",
    "REASONS",
    "STATE_C",
    "STATE_F",
    "STATE_NAMES",
    "STATE_NONE",
    "STATE_P1",
    "STATE_P1_MINUS",
    "STATE_P1_PLUS",
    "STATE_P2",
    "STATE_U",
    "UNSTABLE",
    "UPPER_BOUND",
    "Classification",
    "DiscreteVerdict",
    "HessianStability",
    "away_from_boundaries",
    "best_over_starts",
    "classify",
    "discrete_verdict_grid",
    "exact_start",
    "free_hessian",
    "reason_text",
    "state_name",
]

# ---------------------------------------------------------------- codes
# Aliases of the one table (jaxhair.results): state codes and the verdict codes of
# Classification.reason.

STATE_NONE = STATES.none
STATE_P1 = STATES.P1
STATE_P2 = STATES.P2
STATE_F = STATES.F
STATE_C = STATES.C
STATE_U = STATES.U
STATE_P1_PLUS = STATES.P1_plus
STATE_P1_MINUS = STATES.P1_minus
STATE_NAMES = {c: results.state_name(c) for c in range(8)}
INTERIOR_STATES = (STATE_P1, STATE_P2, STATE_P1_PLUS, STATE_P1_MINUS)

INTERIOR = RESULTS.successful
UPPER_BOUND = RESULTS.upper_bound
LOWER_BOUND = RESULTS.lower_bound
DEPINNED = RESULTS.depinned
UNSTABLE = RESULTS.unstable
KKT_WRONG_SIGN = RESULTS.kkt_wrong_sign
HAIRS_TOUCH = RESULTS.hairs_touch
FLOODS = RESULTS.floods
NOT_CONVERGED = RESULTS.not_converged
REASONS = {
    INTERIOR: "converged interior minimum: Hessian positive definite on the free variables, "
    "tip pinned",
    **{
        c: results.message(c)
        for c in (UPPER_BOUND, LOWER_BOUND, DEPINNED, UNSTABLE, KKT_WRONG_SIGN, HAIRS_TOUCH, FLOODS)
    },
    NOT_CONVERGED: results.message(NOT_CONVERGED),
}
METASTABLE_REASONS = results.METASTABLE

DEFAULT_STARTS = (0.05, 0.25, 0.5, 0.75, 0.95)


state_name = results.state_name


def reason_text(code, failure=None) -> str:
    """Readable reason (host side); with ``failure`` (a :mod:`jaxhair.minimise` failure code)
    the minimiser's own reason is appended for ``NOT_CONVERGED``."""
    text = REASONS.get(int(code), f"unknown reason code {int(code)}")
    if int(code) == NOT_CONVERGED and failure is not None:
        text += f" ({minimise.failure_reason(failure)})"
    return text


# ---------------------------------------------------------------- Hessian on the free variables


class HessianStability(NamedTuple):
    """Second-order data of one configuration (see the module docstring for variables/units).

    Attributes:
        hessian: Hessian on the free variables in (s0, q) [gamma L]; rows and columns of the
            variables that are not free (s0 and the zero-length curvatures at a bound) are
            zero except for a diagonal entry above every eigenvalue of the free block.
        free: which of the ``mesh.n_vars`` variables are free.
        eigenvalues: ascending eigenvalues of the free block, padded with +inf to n_vars.
        min_eigenvalue: the smallest of them [gamma L].
        kkt_multiplier: at a bound, the derivative of the reduced energy into the interior
            [gamma L per L] (> 0: a one-sided minimum); NaN in the interior.
        stiffness: interior only, d2E_red/ds0^2 (the Schur complement of s0) [gamma L per L^2],
            = sin(theta) d theta_eq/d s0 to O(h^2); NaN at a bound.
        bound: +1 at s0 = 1, -1 at s0 = 0, 0 in the interior.
        grad_norm: |dE/dy| at the configuration (y = (zeta, q)).
    """

    hessian: jax.Array
    free: jax.Array
    eigenvalues: jax.Array
    min_eigenvalue: jax.Array
    kkt_multiplier: jax.Array
    stiffness: jax.Array
    bound: jax.Array
    grad_norm: jax.Array


def free_hessian(scene: Scene, params: HairParams, mesh: discrete.Mesh, y, *, end_tol=1e-8):
    """Hessian of :func:`jaxhair.discrete.energy` on the free variables at ``y`` (one point,
    scalar ``params`` leaves; vmap/jit-able), with the KKT test where s0 is at a bound.

    ``y`` should be a critical point (e.g. ``MinimiseResult.y``); the change of variables
    zeta -> s0 keeps the gradient term, so a residual gradient of order gtol changes the
    interior eigenvalues by O(gtol) only. Returns :class:`HessianStability`.
    """
    y = jnp.asarray(y)
    n = mesh.n_vars

    def e(v):
        return discrete.energy(scene, params, mesh, v)

    g = jax.grad(e)(y)
    h = jax.hessian(e)(y)
    zeta = y[0]
    idx = jnp.arange(n)
    free, bound = discrete.free_variables(mesh, y, end_tol)
    at_one, at_zero = bound == 1, bound == -1
    at_end = at_one | at_zero

    # interior: (zeta, q) -> (s0, q); ds0/dzeta = sin(2 zeta), d2zeta/ds0^2 = -2 cos/sin^3(2 zeta)
    s2 = jnp.sin(2.0 * zeta)
    s2 = jnp.where(jnp.abs(s2) > 1e-300, s2, 1.0)  # only at a bound, where it is not used
    jac = jnp.ones((n,), y.dtype).at[0].set(1.0 / s2)
    h_int = h * jac[:, None] * jac[None, :]
    h_int = h_int.at[0, 0].add(g[0] * (-2.0 * jnp.cos(2.0 * zeta) / s2**3))
    h_qq = h_int[1:, 1:]
    stiffness = h_int[0, 0] - h_int[0, 1:] @ jnp.linalg.solve(h_qq, h_int[1:, 0])

    # bound: Schur complement of zeta over the zero-length group (block exactly I/w^2)
    zero_grp = ~free & (idx >= 1)
    schur = h[0, 0] - params.w**2 * jnp.sum(jnp.where(zero_grp, h[0], 0.0) ** 2)

    hf = jnp.where(at_end, h, h_int)
    both = free[:, None] & free[None, :]
    m = jnp.where(both, hf, 0.0)
    big = 1.0 + jnp.sum(jnp.abs(m))  # above every eigenvalue of the free block (Gershgorin)
    m = m + jnp.diag(jnp.where(free, 0.0, big))
    ev = jnp.linalg.eigvalsh(m)
    ev = jnp.where(idx < jnp.sum(free), ev, jnp.inf)
    nan = jnp.full((), jnp.nan, y.dtype)
    return HessianStability(
        hessian=m,
        free=free,
        eigenvalues=ev,
        min_eigenvalue=ev[0],
        kkt_multiplier=jnp.where(at_end, 0.5 * schur, nan),
        stiffness=jnp.where(at_end, nan, stiffness),
        bound=bound,
        grad_norm=jnp.linalg.norm(g),
    )


# ---------------------------------------------------------------- classification


class Classification(NamedTuple):
    """Verdict on each batch point of a minimisation (every field has the batch shape).

    Attributes:
        state: state code (:func:`state_name`) of the configuration reached: F (s0 = 1),
            C (P1, s0 = 0), U (P2, s0 = 0), P1 / P1+ / P1- (tilted P1 by the sign of omega:
            P1+ for omega > 0, root tilted toward the hair the interface runs to) or P2;
            ``STATE_NONE`` where the minimiser did not converge.
        metastable: the state is a (one-sided at a bound) local minimum and, where required
            (module docstring), pinned: reason INTERIOR, UPPER_BOUND or LOWER_BOUND.
        min_eigenvalue: smallest Hessian eigenvalue on the free variables [gamma L].
        kkt_multiplier: derivative of the reduced energy into the interior at a bound
            [gamma L per L]; NaN in the interior.
        stiffness: d2E_red/ds0^2 in the interior [gamma L per L^2]; NaN at a bound.
        pinned: Gibbs test at the tip (paper eq. depin; anti-Cassie angle in 3D).
        reason: reason code (:func:`reason_text`).
        s0: contact height [L].
        energy: discrete free energy per hair relative to F [gamma L; gamma Dy L in 3D].
        converged: the minimiser reached its gradient target (first-order point).
        iterations: accepted L-BFGS iterations.
        failure: the minimiser's failure code (:func:`jaxhair.minimise.failure_reason`).
        outcome: state code of where the system is or goes (:func:`jaxhair.results.outcome`):
            the state itself if metastable, C if depinned, the interior state if the energy
            decreases from a bound into the interior, else ``STATE_NONE`` (not decided).
    """

    state: jax.Array
    metastable: jax.Array
    min_eigenvalue: jax.Array
    kkt_multiplier: jax.Array
    stiffness: jax.Array
    pinned: jax.Array
    reason: jax.Array
    s0: jax.Array
    energy: jax.Array
    converged: jax.Array
    iterations: jax.Array
    failure: jax.Array
    outcome: jax.Array


def _classify_one(scene, mesh, end_tol, p, y, failure, energy, iterations):
    st = free_hessian(scene, p, mesh, y, end_tol=end_tol)
    ob = discrete.observables(scene, p, mesh, y)
    # NOT_MINIMUM is minimise's own second-order verdict on a converged point: judged here
    first_order = (failure == minimise.OK) | (failure == minimise.NOT_MINIMUM)
    touching = ob.touching | (failure == minimise.HAIRS_TOUCH)
    at_end = st.bound != 0
    need_pin = (st.bound == 1) | ((st.bound == -1) & (scene.state == "P2"))
    pin_ok = ob.pinned | ~need_pin
    hess_ok = st.min_eigenvalue > 0
    # every finding as a flag; the reported reason is the most important one (results.PRECEDENCE:
    # touching > floods > not converged > KKT sign > unstable > depinned), else the bound it
    # sits at. Under pressure a doublet at s0 = 0 always floods (its lower arc spans two roots
    # and sags below them): U itself is judged by jaxhair.chain.u_stability
    pin_bad = jnp.where(at_end, ~pin_ok, ~ob.pinned)
    flags = results.combine(
        jnp.where(touching, RESULTS.hairs_touch, 0),
        # flooding decides only for a stationary point (an iterate that stopped anywhere
        # with its arc below the substrate says nothing)
        jnp.where(ob.floods & first_order & ~touching, RESULTS.floods, 0),
        jnp.where(first_order | touching, 0, RESULTS.not_converged),
        jnp.where(at_end & ~(st.kkt_multiplier > 0), RESULTS.kkt_wrong_sign, 0),
        jnp.where(~hess_ok, RESULTS.unstable, 0),
        jnp.where(pin_bad, RESULTS.depinned, 0),
    )
    note = jnp.where(st.bound == 1, UPPER_BOUND, jnp.where(st.bound == -1, LOWER_BOUND, INTERIOR))
    reason = jnp.where(flags != 0, results.primary(flags), note).astype(jnp.int32)

    interior = results.interior_state(scene.state, scene.tilted, root_angle(scene, p))
    zero = STATE_U if scene.state == "P2" else STATE_C
    state = jnp.where(st.bound == 1, STATE_F, jnp.where(st.bound == -1, zero, interior))
    state = jnp.where(first_order, state, STATE_NONE).astype(jnp.int32)
    metastable = (reason == INTERIOR) | (reason == UPPER_BOUND) | (reason == LOWER_BOUND)
    return Classification(
        outcome=results.outcome(state, reason, interior),
        state=state,
        metastable=metastable,
        min_eigenvalue=st.min_eigenvalue,
        kkt_multiplier=st.kkt_multiplier,
        stiffness=st.stiffness,
        pinned=ob.pinned,
        reason=reason,
        s0=ob.s0,
        energy=energy,
        converged=first_order,
        iterations=iterations,
        failure=failure,
    )


@partial(jax.jit, static_argnums=(0, 1, 2))
def _classify_flat(scene, mesh, end_tol, params, y, failure, energy, iterations):
    return jax.vmap(partial(_classify_one, scene, mesh, end_tol))(
        params, y, failure, energy, iterations
    )


def classify(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    result: minimise.MinimiseResult,
    *,
    end_tol: float = 1e-8,
) -> Classification:
    """Classify every point of a :func:`jaxhair.minimise.minimise` result (batch shape of
    ``result.s0``; ``params`` broadcast to it). Hessian eigenvalues on the free variables, the
    KKT test at s0 = 0 or 1, the Gibbs pinning test and the minimiser's failure code decide
    the reason (module docstring). One compilation per scene, mesh and batch size. Run the
    minimiser with ``SolverOptions(hessian_check="none")`` or ``"ends"``: either way a
    converged point is judged here."""
    shape = tuple(result.s0.shape)
    dtype = result.y.dtype
    precision.warn_float32_verdict(dtype, what="a discrete stability verdict")
    B = math.prod(shape)
    out = _classify_flat(
        scene,
        mesh,
        float(end_tol),
        minimise._flat_params(params, shape, dtype),
        result.y.reshape(B, -1),
        result.failure.reshape(B),
        result.energy.reshape(B),
        result.iterations.reshape(B),
    )
    return jax.tree.map(lambda a: a.reshape(shape), out)


# ---------------------------------------------------------------- starting points


def _shape_scene(scene: Scene) -> Scene:
    """The 2D scene of the fixed-s0 shape (the shape does not depend on theta or the 3D map)."""
    return Scene(scene.state, tilted=scene.tilted)


def exact_start(scene: Scene, params: HairParams, mesh: discrete.Mesh, s0):
    """Starting variables at contact height ``s0``: the exact fixed-s0 shape
    (:func:`jaxhair.analytic.psi_profile`, independent of theta) at the mesh nodes, or the
    straight hair where that shape solve fails and at s0 = 1. One point (scalar leaves);
    vmap for batches."""
    sc = _shape_scene(scene)
    p = HairParams(params.theta, params.w, params.D, root_angle(scene, params))
    y = discrete.initial_guess(sc, p, mesh, s0, psi_fn=lambda s: analytic.psi_profile(sc, p, s0, s))
    straight = discrete.initial_guess(sc, p, mesh, s0)
    # at s0 = 1 the upper curvatures are dpsi / sqrt(h2) with h2 = cos(pi/2)^2 ~ 4e-33: use
    # the exact straight hair there (the F configuration) rather than amplified rounding
    exact = jnp.all(jnp.isfinite(y)) & (s0 < 1.0)
    return jnp.where(exact, y, straight)


@partial(jax.jit, static_argnums=(0, 1))
def _starts(scene, mesh, w, D, omega, s0):
    """(n_w, n_starts, n_vars) exact starting shapes."""

    def row(w_, D_, om_):
        p = HairParams(jnp.zeros_like(w_), w_, D_, om_)
        return jax.vmap(lambda s: exact_start(scene, p, mesh, s))(s0)

    return jax.vmap(row)(w, D, omega)


# ---------------------------------------------------------------- verdict maps


class DiscreteVerdict(NamedTuple):
    """Discrete metastability on a (n_w, n_theta) grid (numpy arrays; see
    :func:`discrete_verdict_grid`).

    Attributes:
        partial_metastable: a converged, stable, pinned interior minimum of the scene's state
            was found (comparable with :class:`jaxhair.sweep.AnalyticVerdict`).
        s0: its contact height, the lowest-energy one over the starts [L]; NaN if none.
        energy: its energy [gamma L]; NaN if none.
        suspended_metastable: the F end (s0 = 1, straight hair) is a one-sided KKT minimum,
            KKT multiplier -(cos theta_shape + sin Omega) > 0 (as the analytic field; the
            pinning of F is in ``suspended_pinned``).
        suspended_pinned: the F configuration passes the Gibbs test at the tip.
        state: state code of the lowest-energy metastable minimum found (the interior one when
            ``partial_metastable``, else the lowest-energy metastable end state), else
            ``STATE_NONE``.
        reason: reason code of that minimum; with no metastable minimum, the reason of the
            lowest-energy converged start (NOT_CONVERGED if none converged).
        min_eigenvalue, kkt_multiplier, pinned: of that point (see :class:`Classification`).
        n_metastable: number of starts that ended in a metastable minimum (any state).
        outcome: state code of where the system is or goes: that of the chosen minimum
            (:attr:`Classification.outcome`).
    """

    partial_metastable: np.ndarray
    s0: np.ndarray
    energy: np.ndarray
    suspended_metastable: np.ndarray
    suspended_pinned: np.ndarray
    state: np.ndarray
    reason: np.ndarray
    min_eigenvalue: np.ndarray
    kkt_multiplier: np.ndarray
    pinned: np.ndarray
    n_metastable: np.ndarray
    outcome: np.ndarray


def discrete_verdict_grid(
    scene: Scene,
    params: HairParams,
    *,
    n_segments: int = 32,
    n_lower: int = 1,
    rule: str = "trapezoid",
    starts=DEFAULT_STARTS,
    options: minimise.SolverOptions | None = None,
    end_tol: float = 1e-8,
) -> DiscreteVerdict:
    """Discrete verdict on a grid, in the convention of
    :func:`jaxhair.sweep.analytic_verdict_grid`: ``params.theta`` of shape (n_theta,),
    ``params.w`` (and D, omega, a/Dy) of shape (n_w,) or scalar; the result has shape
    (n_w, n_theta).

    How minima are found: every point is minimised from each contact height in ``starts``,
    each time from the exact fixed-s0 shape there (:func:`exact_start`). That shape depends on
    w, D and Omega but not on theta, so no analytic knowledge of the equilibria (or of the
    verdict) enters; it lies in the valley of the reduced energy E_red(s0), from which L-BFGS
    descends to the minimum whose basin in s0 contains the start. Each interior minimum's
    basin is the interval between its neighbouring maxima of E_red (or the ends), so starts
    spread over (0, 1) reach every minimum whose basin is wider than their spacing; a
    metastable P1 of the hydrophobic branch has basin [0, s0_max) and is reached from the
    lowest start. Among the starts that end in a metastable interior minimum the lowest-energy
    one is reported. The F end is tested directly: its configuration (s0 = 1, straight hair) is
    exact and is added as a last start.

    Cost: one :func:`jaxhair.minimise.minimise` call of batch n_w n_theta (len(starts) + 1)
    (the extra start is the F configuration, which converges at once) on
    ``discrete.mesh(n_segments, n_lower=n_lower, rule=rule)`` and one classification; both
    compile once per (scene, mesh, batch size). ``options.hessian_check`` is set to
    ``"none"`` (the second-order test is done here) and ``options.end_tol`` to ``end_tol``.
    """
    mesh = discrete.mesh(n_segments, n_lower=n_lower, rule=rule)
    base = minimise.default_options() if options is None else options
    opts = dataclasses.replace(base, hessian_check="none", end_tol=float(end_tol))
    dtype = jnp.result_type(float)
    theta = jnp.atleast_1d(jnp.asarray(params.theta, dtype))
    w = jnp.atleast_1d(jnp.asarray(params.w, dtype))
    n_t, n_w = theta.shape[0], w.shape[0]
    D, om, a = (
        jnp.broadcast_to(jnp.asarray(x, dtype), w.shape)
        for x in (params.D, root_angle(scene, params), params.a_over_dy)
    )
    # the last start is the F configuration itself (s0 = 1, straight): stationary to rounding,
    # so the minimiser accepts it at once and its classification is the discrete F verdict
    starts = tuple(float(s) for s in starts) + (1.0,)
    n_s = len(starts)
    y0 = _starts(scene, mesh, w, D, om, jnp.asarray(starts, dtype))  # (n_w, n_s, n)
    shape = (n_w, n_t, n_s)
    col = lambda v: v[:, None, None]  # noqa: E731 - (n_w,) against (n_w, n_t, n_s)
    pb = HairParams(
        theta=jnp.broadcast_to(theta[None, :, None], shape),
        w=jnp.broadcast_to(col(w), shape),
        D=jnp.broadcast_to(col(D), shape),
        omega=jnp.broadcast_to(col(om), shape),
        a_over_dy=jnp.broadcast_to(col(a), shape),
    )
    y0 = jnp.broadcast_to(y0[:, None], shape + (mesh.n_vars,))
    res = minimise.minimise(scene, pb, mesh, y0, options=opts)
    cl = jax.tree.map(np.asarray, classify(scene, pb, mesh, res, end_tol=end_tol))
    return best_over_starts(cl)


def best_over_starts(cl: Classification) -> DiscreteVerdict:
    """Pick, per grid point, the lowest-energy metastable minimum over the starts (last axis;
    the last start is the F configuration)."""
    f_end = jax.tree.map(lambda a: a[..., -1], cl)
    interior = cl.metastable & np.isin(cl.state, INTERIOR_STATES)
    i_int = np.argmin(np.where(interior, cl.energy, np.inf), axis=-1)
    found = interior.any(-1)
    i_any = np.argmin(np.where(cl.metastable, cl.energy, np.inf), axis=-1)
    i_conv = np.argmin(np.where(cl.converged, cl.energy, np.inf), axis=-1)
    any_meta = cl.metastable.any(-1)
    pick = np.where(found, i_int, np.where(any_meta, i_any, i_conv))

    def take(a):
        return np.take_along_axis(a, pick[..., None], axis=-1)[..., 0]

    state = np.where(any_meta, take(cl.state), STATE_NONE)
    reason = np.where(cl.converged.any(-1), take(cl.reason), NOT_CONVERGED)
    f_ok = (f_end.state == STATE_F) & (f_end.kkt_multiplier > 0)
    return DiscreteVerdict(
        partial_metastable=found,
        s0=np.where(found, take(cl.s0), np.nan),
        energy=np.where(found, take(cl.energy), np.nan),
        suspended_metastable=f_ok,
        suspended_pinned=f_end.pinned,
        state=state.astype(np.int32),
        reason=reason.astype(np.int32),
        min_eigenvalue=take(cl.min_eigenvalue),
        kkt_multiplier=take(cl.kkt_multiplier),
        pinned=take(cl.pinned),
        n_metastable=cl.metastable.sum(-1).astype(np.int32),
        outcome=np.where(cl.converged.any(-1), take(cl.outcome), STATE_NONE).astype(np.int32),
    )


def away_from_boundaries(
    scene: Scene,
    params: HairParams,
    *,
    dtheta: float = math.radians(0.5),
    dw: float = 0.02,
    n_sub: int = 5,
    n_s0: int = 257,
):
    """Grid points (n_w, n_theta) farther than ``dtheta`` [rad] in theta and ``dw`` in w from
    every analytic boundary: the analytic verdict (:func:`jaxhair.verdicts.analytic_verdict_grid`,
    both ``partial_metastable`` and ``suspended_metastable``) is the same at all
    ``n_sub x n_sub`` points of the box [theta +- dtheta] x [w +- dw] around the point. Grid
    convention as :func:`discrete_verdict_grid`; returns a numpy bool array."""
    theta = jnp.atleast_1d(jnp.asarray(params.theta, float))
    w = jnp.atleast_1d(jnp.asarray(params.w, float))
    ref = None
    same = None
    for ft in np.linspace(-1.0, 1.0, n_sub):
        for fw in np.linspace(-1.0, 1.0, n_sub):
            p = dataclasses.replace(params, theta=theta + ft * dtheta, w=w + fw * dw)
            v = analytic_verdict_grid(scene, p, n_s0=n_s0)
            cur = (np.asarray(v.partial_metastable), np.asarray(v.suspended_metastable))
            if ref is None:
                ref, same = cur, np.ones(cur[0].shape, bool)
            same &= (cur[0] == ref[0]) & (cur[1] == ref[1])
    return same
