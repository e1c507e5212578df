"""One table of result codes and one table of state codes for the whole package.

Every solve in jaxhair returns an integer ``reason`` (or ``failure``) field drawn from
:class:`RESULTS`, in the spirit of optimistix's ``RESULTS``: one enumeration whose members carry
their messages. Members are plain Python ints (so they work inside ``jit`` with ``jnp.where``),
each a distinct power of two, so that solvers which report several findings at once (the
analytic shape solve, the implicit-derivative analysis) combine them with ``|``
(:func:`combine`), and solvers that report one finding (the minimiser, the stability verdict)
pick the most important one (:func:`primary`).

Precedence (:data:`PRECEDENCE`, most important first): a broken model (non-finite numbers, no
shape, hairs touching) before an unfinished solve (not converged, budget, line search, mesh)
before a physical verdict on a finished solve (KKT sign, unstable, depinned) before the
warnings of the derivative analysis and of precision, and last the notes of a successful
bound minimum (``upper_bound``, ``lower_bound``). ``successful`` (0) has no bits.

The old per-module constants (``minimise.HAIRS_TOUCH``, ``stability.DEPINNED``,
``analytic.SHAPE_NO_ROOT``, ``implicit.IMPLICIT_NEAR_FOLD``, ...) and decoders
(:func:`jaxhair.minimise.failure_reason`, :func:`jaxhair.stability.reason_text`,
:func:`jaxhair.analytic.shape_failure_reason`, :func:`jaxhair.implicit.implicit_reason`) are
aliases of this table. ``HAIRS_TOUCH`` is one code everywhere.

States (:class:`STATES`, :func:`state_name`) label where a configuration is (F, C, U, P1,
P1+, P1-, P2, or none), and :func:`outcome` says where a found minimum is or goes.

This module imports nothing from jaxhair.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = [
    "METASTABLE",
    "PRECEDENCE",
    "RESULTS",
    "STATES",
    "combine",
    "decoder",
    "interior_state",
    "members",
    "message",
    "outcome",
    "primary",
    "state_name",
]


class RESULTS:
    """The result codes (class attributes, plain ints; distinct powers of two, 0 = success).

    Use ``RESULTS.hairs_touch`` etc.; :func:`message` gives the text of a code.
    """

    successful = 0
    # analytic shape solve (values fixed: Shape.reason)
    shape_no_root = 1
    shape_saturated = 2
    nonfinite = 4
    shape_imprecise = 8
    shape_clearance = 16
    # minimiser
    max_iter = 32
    linesearch = 64
    coarse_mesh = 128
    hairs_touch = 256
    not_minimum = 512
    levels_disagree = 1024
    # stability verdict of a minimiser result
    upper_bound = 2048
    lower_bound = 4096
    depinned = 8192
    unstable = 16384
    kkt_wrong_sign = 32768
    not_converged = 65536
    # implicit differentiation
    near_fold = 131072
    not_stationary = 262144
    saddle = 524288
    # completeness of the analytic equilibria (Equilibria.reason)
    eq_too_many_roots = 1048576
    eq_shape_failed = 2097152
    eq_root_failed = 4194304
    # Laplace pressure: the sag transition
    floods = 8388608
    # Newton minimiser (jaxhair.newton): its globalisation gave up
    trust_region = 16777216
    # finite drops (jaxhair.drop): an edge cannot stay on its tip; no cap holds the area
    edge_advances = 33554432
    edge_recedes = 67108864
    cap_out_of_range = 134217728
    contact_at_tip = 268435456


_MESSAGES = {
    RESULTS.successful: "ok",
    RESULTS.shape_no_root: "no physical root of the shape equations (hairs overlap or D too small)",
    RESULTS.shape_saturated: "elliptic parameter m within rounding of 1 (no longer raised: the "
    "shape is solved in log(1 - m) + 2u)",
    RESULTS.nonfinite: "non-finite value in the energy, gradient, Hessian or shape solution "
    "(invalid parameters or starting point?)",
    RESULTS.shape_imprecise: "imprecise: shape equations hold only to Shape.residual",
    RESULTS.shape_clearance: "P1 tip at or beyond the next hair (D - int_s0^1 sin psi ds <= 0)",
    RESULTS.max_iter: "iteration or evaluation budget exhausted before the gradient-norm target",
    RESULTS.linesearch: "line search failed to decrease the energy, even from steepest descent",
    RESULTS.coarse_mesh: "a segment turns by more than pi/2: mesh far too coarse, refine it",
    RESULTS.hairs_touch: "hairs touch (P2: 2 x_tip >= D; P1: tip beyond the next hair's "
    "contact point; under pressure also: the interface arc crosses a hair or the substrate)",
    RESULTS.not_minimum: "stationary but not a minimum (the second-order test failed)",
    RESULTS.levels_disagree: "meshes of an extrapolation disagree on the state (or one failed)",
    RESULTS.upper_bound: "s0 at the bound 1 (F): one-sided KKT minimum (energy rises into the "
    "interior), remaining Hessian positive definite, tip pinned",
    RESULTS.lower_bound: "s0 at the bound 0 (C for P1, U for P2): one-sided KKT minimum, "
    "remaining Hessian positive definite (U: bridging interface pinned)",
    RESULTS.depinned: "depinned: the Gibbs test alpha - psi_tip < theta_pin fails at the tip",
    RESULTS.unstable: "unstable: a non-positive Hessian eigenvalue on the free variables",
    RESULTS.kkt_wrong_sign: "s0 at a bound, but the energy decreases into the interior (KKT "
    "multiplier <= 0)",
    RESULTS.not_converged: "the minimiser did not converge",
    RESULTS.near_fold: "near a fold: |d theta_eq/d s0| or the shape curvature below fold_tol "
    "(derivatives NaN)",
    RESULTS.not_stationary: "y is not stationary (|grad E| > STATIONARY_TOL): not a converged "
    "solution (derivatives NaN)",
    RESULTS.saddle: "a saddle, not a minimum (smallest Hessian eigenvalue < 0); derivatives "
    "are those of the stationary point",
    RESULTS.eq_too_many_roots: "more equilibria than max_roots slots",
    RESULTS.eq_shape_failed: "the shape could not be computed at a scan point (non-finite values)",
    RESULTS.eq_root_failed: "an equilibrium was bracketed but its shape could not be computed",
    RESULTS.floods: "floods: the interface arc reaches the substrate (sag under pressure), the "
    "liquid wets the gap down to it (P1, F: C; the doublet's lower gap: U)",
    RESULTS.edge_advances: "a drop's edge advances: its free surface passes the edge hair's tip "
    "onto the outer face (Gibbs) or its cap touches down on the next hair's tip",
    RESULTS.edge_recedes: "a drop's edge recedes: its free surface and the edge gap's arc meet on "
    "the edge hair's tip, which dewets",
    RESULTS.cap_out_of_range: "no cap on this span holds the drop's area (half-angle at its bound: "
    "too little liquid for the span, or far too much)",
    RESULTS.contact_at_tip: "a contact sliding in a gap under a drop climbed back to its hair's "
    "tip, pushed upward (it pins there: the protocol re-solves with it pinned)",
    RESULTS.trust_region: "Newton's shift mu grew past max_shift without a decrease of the "
    "energy (no descent from the structured Hessian even close to steepest descent)",
}

_NAMES = {v: k for k, v in vars(RESULTS).items() if not k.startswith("_")}

PRECEDENCE = (
    RESULTS.nonfinite,
    RESULTS.shape_no_root,
    RESULTS.shape_saturated,
    RESULTS.shape_clearance,
    RESULTS.hairs_touch,
    RESULTS.floods,
    RESULTS.eq_shape_failed,
    RESULTS.eq_root_failed,
    RESULTS.eq_too_many_roots,
    RESULTS.not_converged,
    RESULTS.max_iter,
    RESULTS.linesearch,
    RESULTS.trust_region,
    RESULTS.coarse_mesh,
    RESULTS.levels_disagree,
    RESULTS.not_minimum,
    RESULTS.kkt_wrong_sign,
    RESULTS.unstable,
    RESULTS.depinned,
    RESULTS.cap_out_of_range,
    RESULTS.edge_advances,
    RESULTS.edge_recedes,
    RESULTS.contact_at_tip,
    RESULTS.near_fold,
    RESULTS.not_stationary,
    RESULTS.saddle,
    RESULTS.shape_imprecise,
    RESULTS.upper_bound,
    RESULTS.lower_bound,
)
"""Every non-zero code, most important first (see the module docstring)."""

METASTABLE = (RESULTS.successful, RESULTS.upper_bound, RESULTS.lower_bound)
"""Verdicts of a metastable minimum: an interior one, or a one-sided minimum at s0 = 1 or 0."""

_ALL_BITS = sum(PRECEDENCE)


def members(code) -> tuple:
    """The member codes set in ``code`` (host side), in precedence order."""
    code = int(code)
    return tuple(c for c in PRECEDENCE if code & c)


def message(code, *, ok: str = "ok", unknown: str = "unknown result code") -> str:
    """Readable text for a code or a combination of codes (host side): the messages of its
    members joined by "; " in precedence order; ``ok`` for 0; ``unknown`` (with the number)
    for bits outside the table."""
    code = int(code)
    if code == 0:
        return ok
    if code < 0 or code & ~_ALL_BITS:
        return f"{unknown} {code}"
    return "; ".join(_MESSAGES[c] for c in members(code))


def decoder(allowed, *, ok: str, unknown: str, combined: bool):
    """A decoder for a subset of the table (the old per-module decoders): ``allowed`` codes
    only (one of them, or with ``combined`` an OR of them); anything else is ``unknown``."""
    allowed = tuple(int(c) for c in allowed)
    mask = sum(c for c in allowed if c)

    def decode(code) -> str:
        c = int(code)
        if c == 0:
            return ok
        valid = (c & ~mask) == 0 and c > 0 if combined else c in allowed
        return message(c) if valid else f"{unknown} {c}"

    return decode


def combine(*codes):
    """Combine codes (traced or not) by bitwise or: the result carries every finding."""
    out = codes[0]
    for c in codes[1:]:
        out = out | c
    return out


def primary(code):
    """The most important member (by :data:`PRECEDENCE`) of a combined code, 0 if none; works
    on traced arrays (elementwise) and on Python ints."""
    if isinstance(code, int):
        return next((c for c in PRECEDENCE if code & c), RESULTS.successful)
    code = jnp.asarray(code)
    out = jnp.zeros_like(code)
    for c in reversed(PRECEDENCE):
        out = jnp.where((code & c) != 0, c, out)
    return out


# ---------------------------------------------------------------- states


class STATES:
    """State codes (class attributes, plain ints): where a configuration is."""

    none = 0
    P1 = 1
    P2 = 2
    F = 3
    C = 4
    U = 5
    P1_plus = 6
    P1_minus = 7


_STATE_NAMES = {
    STATES.none: "none",
    STATES.P1: "P1",
    STATES.P2: "P2",
    STATES.F: "F",
    STATES.C: "C",
    STATES.U: "U",
    STATES.P1_plus: "P1+",
    STATES.P1_minus: "P1-",
}


def state_name(code) -> str:
    """Readable label for a state code (host side): F, C, U, P1, P1+, P1-, P2 or none."""
    return _STATE_NAMES.get(int(code), f"unknown state code {int(code)}")


def interior_state(state: str, tilted: bool, omega):
    """State code of a scene's interior minimum: P2 for the doublet; for the singlet P1, or with
    tilted roots P1+ / P1- by the sign of the root angle ``omega`` (traced or not, elementwise).
    """
    if state == "P2":
        return jnp.asarray(STATES.P2)
    if not tilted:
        return jnp.asarray(STATES.P1)
    return jnp.where(omega > 0, STATES.P1_plus, jnp.where(omega < 0, STATES.P1_minus, STATES.P1))


def outcome(state, reason, interior_state):
    """Where the system is or goes, from a found minimum's ``state`` and verdict ``reason``
    (a :class:`STATES` / :class:`RESULTS` code each; traced arrays or ints, elementwise):

    * a metastable minimum (reason in :data:`METASTABLE`): its own state;
    * ``depinned``: C (the interface slips off the tip and the liquid wets the hairs down to
      the substrate; this holds for a P1 minimum, for F and for U);
    * ``floods`` (under pressure an arc reaches the substrate): U for the doublet (its lower
      gap floods; ``interior_state`` P2), else C;
    * ``kkt_wrong_sign`` (s0 at a bound, energy decreasing into the interior): the scene's
      interior state ``interior_state`` (P1, P1+, P1- or P2);
    * anything else (unstable, touching, not converged): ``STATES.none`` (not decided).

    A P1 minimum that rises to the tips is found by the minimiser as F (s0 = 1) and then is
    metastable there: its outcome is F.
    """
    meta = (reason == RESULTS.successful) | (reason == RESULTS.upper_bound)
    meta = meta | (reason == RESULTS.lower_bound)
    return jnp.where(
        meta,
        state,
        jnp.where(
            reason == RESULTS.depinned,
            STATES.C,
            jnp.where(
                reason == RESULTS.kkt_wrong_sign,
                interior_state,
                jnp.where(
                    reason == RESULTS.floods,
                    jnp.where(interior_state == STATES.P2, STATES.U, STATES.C),
                    STATES.none,
                ),
            ),
        ),
    ).astype(jnp.int32)
