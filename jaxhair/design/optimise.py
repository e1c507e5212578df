"""The design optimisers (optax Adam with one best-so-far loop): :func:`robust_suspension` and
:func:`most_hydrophilic`, and their frozen, validated configurations."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxhair.design._common import (
    DEG,
)
from jaxhair.design.sensitivity import (
    _cusp_scalar,
)
from jaxhair.design.verify import (
    CuspVerification,
    WindowVerification,
    _verify_cusp,
    _verify_window,
)
from jaxhair.design.window import (
    P1Window,
    _window_scalar,
)

__all__ = [
    "CuspConfig",
    "RobustConfig",
    "HydrophilicDesign",
    "RobustDesign",
    "most_hydrophilic",
    "most_repellent",
    "robust_suspension",
]

# ============================================================== configurations


def _check_range(cls, name, value, lo, hi, allowed, closed_lo=False):
    """Host-side range check of a concrete config value (tracers and non-numbers pass: JAX
    rebuilds configs from its own leaves inside transformations)."""
    if isinstance(value, jax.core.Tracer):
        return
    try:
        arr = np.asarray(value, float)
    except (TypeError, ValueError):
        return
    bad = ~np.isfinite(arr) | ((arr < lo) if closed_lo else (arr <= lo)) | (arr >= hi)
    if np.any(bad):
        raise ValueError(
            f"{cls}.{name} = {float(arr[bad].flat[0])!r} is outside the allowed range {allowed}"
        )


class _Config:
    """Frozen configuration of a design objective: a pytree of traced numbers (changing one
    does not recompile), validated on construction, readable as ``cfg.name`` or
    ``cfg["name"]`` (the private objectives also accept plain dicts with these keys)."""

    def __getitem__(self, key):
        return getattr(self, key)

    def __post_init__(self):
        name = type(self).__name__
        for field, (lo, hi, allowed, closed_lo) in self._RANGES.items():
            _check_range(name, field, getattr(self, field), lo, hi, allowed, closed_lo)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RobustConfig(_Config):
    """Objective settings of :func:`robust_suspension` (see there for their meaning).

    Attributes:
        omega_max: largest tilt [rad], in (0, pi/2).
        tilt: 1.0 (tilt is a design variable) or 0.0 (omega = 0).
        tau: soft-min width of the margin [rad], > 0.
        barrier_weight: weight of the energy barrier [rad per gamma L], >= 0.
        min_clearance: smallest clearance between neighbouring hairs [L], >= 0.
        penalty: largest slope of the clearance penalty [rad per L], >= 0.
        constraint_width: width of the softplus constraint [L], > 0.
        margin_weight: weight of the margin [1], >= 0 (1 for :func:`robust_suspension`, 0 for
            :func:`most_repellent`).
        apparent_weight: weight of the P1's large-drop apparent angle [1], >= 0 (0 for
            :func:`robust_suspension`, 1 for :func:`most_repellent`).
        min_margin: smallest margin the design must keep [rad], >= 0 (a soft constraint of
            width ``tau``, slope at most ``margin_penalty``).
        margin_penalty: largest slope of the margin constraint [1], >= 0 (0: no constraint).
        max_spacing: largest spacing D [L], > 0 (a soft constraint of width
            ``constraint_width`` and slope at most ``penalty``; the default 1e6 is none).
    """

    omega_max: jax.Array = 30 * DEG
    tilt: jax.Array = 1.0
    tau: jax.Array = DEG
    barrier_weight: jax.Array = 0.0
    min_clearance: jax.Array = 0.02
    penalty: jax.Array = 5.0
    constraint_width: jax.Array = 0.002
    margin_weight: jax.Array = 1.0
    apparent_weight: jax.Array = 0.0
    min_margin: jax.Array = 0.0
    margin_penalty: jax.Array = 0.0
    max_spacing: jax.Array = 1e6

    _RANGES = {
        "omega_max": (0.0, math.pi / 2, "(0, pi/2) rad", False),
        "tilt": (0.0, 1.0 + 1e-12, "[0, 1]", True),
        "tau": (0.0, math.inf, "(0, inf) rad", False),
        "barrier_weight": (0.0, math.inf, "[0, inf)", True),
        "min_clearance": (0.0, math.inf, "[0, inf) L", True),
        "penalty": (0.0, math.inf, "[0, inf)", True),
        "constraint_width": (0.0, math.inf, "(0, inf) L", False),
        "margin_weight": (0.0, math.inf, "[0, inf)", True),
        "apparent_weight": (0.0, math.inf, "[0, inf)", True),
        "min_margin": (0.0, math.pi, "[0, pi) rad", True),
        "margin_penalty": (0.0, math.inf, "[0, inf)", True),
        "max_spacing": (0.0, math.inf, "(0, inf) L", False),
    }


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CuspConfig(_Config):
    """Objective settings of :func:`most_hydrophilic` (fields as :class:`RobustConfig`)."""

    omega_max: jax.Array = 30 * DEG
    min_clearance: jax.Array = 0.02
    penalty: jax.Array = 5.0
    constraint_width: jax.Array = 0.002
    tilt: jax.Array = 1.0

    _RANGES = {k: RobustConfig._RANGES[k] for k in ("omega_max", "min_clearance", "penalty")}
    _RANGES.update(constraint_width=RobustConfig._RANGES["constraint_width"])
    _RANGES.update(tilt=RobustConfig._RANGES["tilt"])


def _as_arrays(cfg):
    """The config with every number as a float array (one compiled objective for all values)."""
    return jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), cfg)


def _adam_best(value_and_grad, u, n_steps, learning_rate, record, score):
    """The design loop: optax Adam with a learning rate decaying by cosine to 5 % over
    ``n_steps``, keeping the best iterate met. ``value_and_grad(u) -> (value, grad, aux)``;
    ``record(u, value, aux)`` gives one row of the path; ``score(value, aux)`` a comparable
    (larger is better) or None where the iterate is no candidate. Stops early at a non-finite
    gradient. Returns ``(best, rows)``, best = ``(score, u, value, aux)`` or None."""
    opt = optax.adam(optax.cosine_decay_schedule(learning_rate, max(n_steps, 1), alpha=0.05))
    state = opt.init(u)
    rows, best = [], None
    for step in range(n_steps + 1):
        val, g, aux = value_and_grad(u)
        rows.append(record(u, val, aux))
        sc = score(val, aux)
        if sc is not None and (best is None or sc > best[0]):
            best = (sc, u, val, aux)
        if step == n_steps or not np.all(np.isfinite(np.asarray(g))):
            break
        updates, state = opt.update(g, state, u)
        u = optax.apply_updates(u, updates)
    return best, rows


# ============================================================== robust suspension (optax)


class RobustDesign(NamedTuple):
    """Result of :func:`robust_suspension`.

    Attributes:
        theta_y: the material's Young angle [rad].
        w, D, omega: optimal flexibility, spacing D/L and tilt [rad]. a_over_dy: 3D a/Dy (0 in 2D).
        L, spacing: hair length and spacing [m] for the given elastocapillary length (None if
            none was given): L = w lambda, spacing = D L.
        window: :class:`P1Window` at the optimum.
        objective: final objective (margin + barrier_weight * barrier - penalty; for
            :func:`most_repellent` theta* - penalties) [rad].
        path: dict of numpy arrays per step: ``w, D, omega, objective, margin, barrier, theta_lo,
            theta_hi, clearance, energy, apparent_angle`` (step 0 is the initial design).
        verification: :class:`jaxhair.design.WindowVerification` (a read-only mapping with
            ``.ok``; empty with ``verify=False``) from a fresh analytic forward solve at the
            optimum: equilibria at
            theta_Y (:func:`jaxhair.analytic.equilibria`),
            :func:`jaxhair.verdicts.analytic_verdict_grid` at theta_lo +- 0.5 deg, theta_Y,
            theta_hi +- 0.5 deg (and theta_Y over w/1.1..1.1 w),
            the barrier from :func:`jaxhair.analytic.free_energy`, the hair-to-hair distance on
            801-point polylines; and the discrete solve (``discrete_*`` keys: jaxhair.minimise at
            N = 128 from the analytic shape, then the Hessian of jaxhair.implicit.solution).
        verified: the equilibrium matches, the verdicts agree, the barrier agrees, the hairs
            are clear and the discrete solve confirms a stable, pinned P1 (``discrete_ok``).
    """

    theta_y: float
    w: float
    D: float
    omega: float
    a_over_dy: float
    L: float | None
    spacing: float | None
    window: P1Window
    objective: float
    path: dict
    verification: Mapping
    verified: bool


def _clearance_penalty(clearance, cfg):
    """Soft constraint clearance >= min_clearance: ``penalty * width * softplus((min_clearance -
    clearance) / width)`` [rad]. Its slope is at most ``penalty`` (rad per L), comparable to the
    objectives' own slopes, so Adam's step normalisation is not swamped by it; the optimum sits
    within a few ``width`` of the bound."""
    return _soft_bound(cfg["min_clearance"] - clearance, cfg["penalty"], cfg["constraint_width"])


def _soft_bound(violation, slope, width):
    """The soft constraint ``violation <= 0`` of every design objective: ``slope * width *
    softplus(violation / width)``, whose slope rises from 0 to at most ``slope`` over a few
    ``width`` around the bound."""
    return slope * width * jax.nn.softplus(violation / width)


def _margin_penalty(margin, cfg):
    """Soft constraint margin >= min_margin: ``margin_penalty * tau * softplus((min_margin -
    margin) / tau)`` [rad], zero for ``margin_penalty = 0`` (the robust objective)."""
    return _soft_bound(cfg["min_margin"] - margin, cfg["margin_penalty"], cfg["tau"])


def _to_design(u, omega_max, tilt):
    """(w, D, omega) from the unconstrained variables; ``tilt`` is 1.0 or 0.0 (traced, so tilted
    and vertical designs share one compiled objective)."""
    w = jnp.exp(u[0])
    D = jnp.exp(u[1])
    omega = tilt * omega_max * jnp.tanh(u[2])
    return w, D, omega


def _from_design(w, D, omega, omega_max):
    return jnp.array([math.log(w), math.log(D), math.atanh(omega / omega_max)])


@partial(jax.jit, static_argnames=("three_d", "n_scan"))
def _robust_value_and_grad(u, theta_y, a, a_over_L, cfg, *, three_d, n_scan):
    def loss(u):
        w, D, om = _to_design(u, cfg["omega_max"], cfg["tilt"])
        win = _window_scalar(three_d, n_scan, theta_y, w, D, om, a, a_over_L, cfg["tau"])
        pen = _clearance_penalty(win.clearance, cfg) + _margin_penalty(win.margin, cfg)
        pen = pen + _soft_bound(D - cfg["max_spacing"], cfg["penalty"], cfg["constraint_width"])
        obj = cfg["margin_weight"] * win.margin + cfg["barrier_weight"] * win.barrier - pen
        # the apparent angle is NaN where the P1 does not exist: there the margin (negative, a
        # distance to the window) and its constraint lead back, and the angle adds nothing
        app = jnp.where(win.exists, win.apparent_angle, 0.0)
        return -(obj + cfg["apparent_weight"] * app), win

    (val, win), g = jax.value_and_grad(loss, has_aux=True)(u)
    return val, g, win


def robust_suspension(
    theta_y,
    elastocapillary_length=None,
    *,
    three_d=False,
    a_over_dy=0.0,
    a_over_L=0.0,
    init=(1.5, 2.0, 0.0),
    tilt=True,
    omega_max=30 * DEG,
    barrier_weight=0.0,
    tau=DEG,
    min_clearance=0.02,
    penalty=5.0,
    constraint_width=0.002,
    n_steps=120,
    learning_rate=0.03,
    n_scan=64,
    verify=True,
) -> RobustDesign:
    """Choose hair length, spacing and tilt for a material of Young angle ``theta_y`` [rad] so
    that its P1 is as far as possible (in theta_Y) from the nearest P1 metastability boundary.

    Objective (maximised)::

        margin + barrier_weight * barrier
               - penalty * width * softplus((min_clearance - clearance) / width)

    with margin, barrier and clearance from :func:`p1_window` at (theta_y, w, D, omega): margin is
    the soft-min (width ``tau``) of the distances to the lower boundary (collapse s0 -> 0,
    depinning or a lower fold) and to the upper one (fold P1 -> F, depinning, or F); barrier is
    in gamma L, so ``barrier_weight`` is in rad per gamma L; width = ``constraint_width`` and the
    penalty's slope is at most ``penalty`` rad per L. Design variables, unconstrained for
    optax.adam: ``w = exp(u0)`` (hair length L = w lambda for the elastocapillary length lambda =
    sqrt(K/gamma) in 2D, sqrt(K/(gamma Dy)) in 3D), ``D = exp(u1)`` (spacing over L), ``omega =
    omega_max tanh(u2)`` (``tilt=False`` keeps omega = 0). ``init`` = (w, D, omega) should be a
    design where the P1 exists. The learning rate decays by cosine to 5 % over ``n_steps``; the
    best design met along the path is returned.

    Returns a :class:`RobustDesign` with the path and a fresh analytic and discrete verification.
    """
    cfg = RobustConfig(
        omega_max=omega_max,
        tilt=1.0 if tilt else 0.0,
        tau=tau,
        barrier_weight=barrier_weight,
        min_clearance=min_clearance,
        penalty=penalty,
        constraint_width=constraint_width,
    )
    return _window_design(
        theta_y, cfg, elastocapillary_length, three_d, a_over_dy, a_over_L, init, tilt,
        n_steps, learning_rate, n_scan, verify, feasible=lambda win: True,
    )  # fmt: skip


def most_repellent(
    theta_y,
    elastocapillary_length=None,
    *,
    min_margin=2 * DEG,
    max_spacing=4.0,
    three_d=False,
    a_over_dy=0.0,
    a_over_L=0.0,
    init=(1.5, 2.0, 0.0),
    tilt=True,
    omega_max=30 * DEG,
    tau=0.5 * DEG,
    margin_penalty=5.0,
    min_clearance=0.02,
    penalty=5.0,
    constraint_width=0.002,
    n_steps=120,
    learning_rate=0.03,
    n_scan=64,
    verify=True,
) -> RobustDesign:
    """The most water-repellent metastable P1 on a material of Young angle ``theta_y`` [rad]
    (typically hydrophilic, theta_y < 90 deg): maximise the large-drop apparent angle theta* of
    its P1 (cos theta* = -1 - E_P1 / D, :func:`jaxhair.apparent.apparent_angle`; E_P1 the P1's
    energy per hair relative to F, :class:`P1Window`'s ``energy``) over hair length, spacing and
    tilt, keeping the P1 metastable with a margin of at least ``min_margin`` [rad] to the nearest
    boundary of its window (so that a drop placed on the surface finds that P1, not C) and the
    spacing at most ``max_spacing`` [L].

    Objective (maximised)::

        theta* - margin_penalty * tau * softplus((min_margin - margin) / tau)
               - penalty * width * softplus((min_clearance - clearance) / width)
               - penalty * width * softplus((D - max_spacing) / width)

    The spacing bound is needed: E_P1 stays finite as the hairs thin out, so cos theta* =
    -1 - E_P1/D -> -1 and theta* -> 180 deg as D grows (Cassie-Baxter's vanishing solid
    fraction; measured: an unbounded run at theta_Y = 70 deg drifts from D = 2 to D = 7.4 in 60
    steps, theta* 140 -> 167 deg). What bounds D on a real surface is the drop's sag between
    hairs (a drop of radius R sags ~D^2 / (8 R) into each gap, a Laplace-pressure effect this
    zero-pressure objective does not contain): choose ``max_spacing`` from it.

    (the objective of :func:`robust_suspension` with ``margin_weight = 0``,
    ``apparent_weight = 1``: one compiled program serves both). Where the P1 does not exist
    (margin < 0) theta* is left out and the margin's penalty leads back into the window. The
    trade-off: theta* grows as E_P1 -> 0 (the interface held high, s0 -> 1), which is the
    P1 -> F fold, so the optimum rides ``min_margin`` below the fold (or at the clearance bound).
    Same variables, loop and verification as :func:`robust_suspension`; the best design met along
    the path whose margin is within ``tau`` of ``min_margin`` is returned (if none, the best one
    overall, and ``verified`` says whether its P1 holds). ``RobustDesign.window.apparent_angle``
    is the result; ``path['apparent_angle']`` its history.
    """
    cfg = RobustConfig(
        omega_max=omega_max,
        tilt=1.0 if tilt else 0.0,
        tau=tau,
        barrier_weight=0.0,
        min_clearance=min_clearance,
        penalty=penalty,
        constraint_width=constraint_width,
        margin_weight=0.0,
        apparent_weight=1.0,
        min_margin=min_margin,
        margin_penalty=margin_penalty,
        max_spacing=max_spacing,
    )

    def feasible(win):
        return bool(win.exists) and float(win.margin) >= float(min_margin) - float(tau)

    return _window_design(
        theta_y, cfg, elastocapillary_length, three_d, a_over_dy, a_over_L, init, tilt,
        n_steps, learning_rate, n_scan, verify, feasible=feasible,
    )  # fmt: skip


_PATH_KEYS = (
    "w",
    "D",
    "omega",
    "objective",
    "margin",
    "barrier",
    "theta_lo",
    "theta_hi",
    "clearance",
    "energy",
    "apparent_angle",
)


def _window_design(
    theta_y, cfg, elastocapillary_length, three_d, a_over_dy, a_over_L, init, tilt,
    n_steps, learning_rate, n_scan, verify, *, feasible,
) -> RobustDesign:  # fmt: skip
    """The Adam loop of the window objectives (:func:`robust_suspension`,
    :func:`most_repellent`): the best design met, feasible ones (``feasible(window)``) first,
    then its verification."""
    theta_y = float(theta_y)
    if not 0.0 < theta_y < math.pi:
        raise ValueError(f"theta_y = {theta_y!r} is outside the allowed range (0, pi) rad")
    omega_max = float(cfg.omega_max)
    cfg = _as_arrays(cfg)
    a = jnp.asarray(a_over_dy, float)
    aL = jnp.asarray(a_over_L, float)
    u = _from_design(*init, omega_max) if tilt else _from_design(init[0], init[1], 0.0, omega_max)
    kw = dict(three_d=three_d, n_scan=n_scan)

    def record(u, val, win):
        w, D, om = (float(x) for x in _to_design(u, omega_max, cfg.tilt))
        rec = (w, D, om, -float(val), float(win.margin), float(win.barrier))
        rec = rec + (float(win.theta_lo), float(win.theta_hi), float(win.clearance))
        return rec + (float(win.energy), float(win.apparent_angle))

    def score(val, win):
        if not np.isfinite(float(val)):
            return None
        return (feasible(win), -float(val))

    best, rows = _adam_best(
        lambda u: _robust_value_and_grad(u, jnp.asarray(theta_y), a, aL, cfg, **kw),
        u,
        n_steps,
        learning_rate,
        record,
        score,
    )
    (_, obj), u, _, win = best
    w, D, om = (float(x) for x in _to_design(u, omega_max, cfg.tilt))
    path = {k: np.asarray(v) for k, v in zip(_PATH_KEYS, zip(*rows, strict=True), strict=True)}
    ver = WindowVerification({})
    if verify:
        ver = _verify_window(three_d, theta_y, w, D, om, float(a), float(aL), win)
    verified = bool(ver) and bool(win.exists) and ver.ok
    lam = None if elastocapillary_length is None else float(elastocapillary_length)
    L = None if lam is None else w * lam
    return RobustDesign(
        theta_y=theta_y,
        w=w,
        D=D,
        omega=om,
        a_over_dy=float(a),
        L=L,
        spacing=None if L is None else D * L,
        window=jax.tree_util.tree_map(np.asarray, win),
        objective=obj,
        path=path,
        verification=ver,
        verified=verified,
    )


# ============================================================== most hydrophilic (optax)


class HydrophilicDesign(NamedTuple):
    """Result of :func:`most_hydrophilic`.

    Attributes:
        theta_cusp: cusp Young angle [rad] at the optimum: the lowest theta_Y with a metastable P1.
        theta_cusp_shape: the cusp in the shape angle (Cassie angle in 3D; = theta_cusp in 2D).
        w_cusp: the flexibility at the cusp. D, omega: optimal spacing D/L and tilt [rad].
        clearance: tip clearance at the cusp configuration (D - x_tip - 2a/L) [L].
        three_d, a_over_dy, a_over_L: the scene.
        path: dict of numpy arrays per step: ``D, omega, theta_cusp, w_cusp, clearance,
            objective``.
        verification: :class:`jaxhair.design.CuspVerification` (mapping with ``.ok``): fresh
            analytic and discrete forward solves at the optimum (see
            :func:`most_hydrophilic`).
        verified: all verification checks passed.
    """

    theta_cusp: float
    theta_cusp_shape: float
    w_cusp: float
    D: float
    omega: float
    clearance: float
    three_d: bool
    a_over_dy: float
    a_over_L: float
    path: dict
    verification: Mapping
    verified: bool


@partial(jax.jit, static_argnames=("three_d",))
def _cusp_value_and_grad(u, a, a_over_L, cfg, *, three_d):
    def loss(u):
        D = jnp.exp(u[0])
        om = cfg["tilt"] * cfg["omega_max"] * jnp.tanh(u[1])
        cp = _cusp_scalar(three_d, D, om, a, a_over_L)
        return cp.theta + _clearance_penalty(cp.clearance, cfg), (cp, D, om)

    (val, aux), g = jax.value_and_grad(loss, has_aux=True)(u)
    return val, g, aux


def most_hydrophilic(
    three_d=False,
    *,
    a_over_dy=0.25,
    a_over_L=None,
    tilt=True,
    init=(2.0, 0.0),
    omega_max=30 * DEG,
    min_clearance=0.02,
    penalty=5.0,
    constraint_width=0.002,
    n_steps=100,
    learning_rate=0.05,
    verify=True,
) -> HydrophilicDesign:
    """The most hydrophilic material that can hold a suspended P1: minimise the cusp angle (the
    lowest theta_Y with a metastable P1, :func:`cusp_point`) over the spacing D/L and the tilt.

    Constraint: neighbouring hairs must not touch at the cusp configuration (s0 = 0, the interface
    from the tip of hair n to the root of hair n+1): clearance ``D - x_tip - 2a/L >=
    min_clearance``, imposed as ``penalty * width * softplus((min_clearance - clearance)/width)``
    [rad] (width = ``constraint_width``; the optimum lands within a few width of the bound). Past
    clearance 0 the analytic shape puts the tip below the contact point (through the substrate or
    the neighbour): those solutions are unphysical, so the constraint is essential.

    2D: zero-thickness hairs (``a_over_L`` defaults to 0); without tilt the cusp found is checked
    against the closed form eq. cusp (:func:`jaxhair.closed_forms.cusp`). 3D: hairs of radius a
    with ``a_over_dy`` (default 0.25, paper Fig. 8) and ``a_over_L`` (default 1/32); the Young
    angle of the cusp is minimised (the inverse Cassie map is clamped at theta_Y = 0, which the 3D
    cusp approaches with strong negative tilt: then essentially any material holds a P1).
    Variables: D = exp(u0), omega = omega_max tanh(u1) (``tilt=False``: omega = 0); optax.adam
    with a cosine-decayed learning rate; the best feasible design along the path is returned.

    Verification (fresh forward solves at the optimum): at theta_cusp + 0.5 deg and
    w_cusp a stable, pinned P1 exists (:func:`jaxhair.analytic.equilibria`); at theta_cusp - 0.5
    deg :func:`jaxhair.verdicts.analytic_verdict_grid` finds no metastable P1 for any of 15 w in
    [w_cusp/3.3, 3.3 w_cusp]; the cusp agrees with the s0 = 0 point of the depinning curve
    (:func:`jaxhair.boundaries.depinning_curve`) where that is valid; the hairs at the cusp
    configuration keep a distance > 2a (801-point polylines) with the tip above the substrate;
    vertical 2D: equal to eq. cusp; and a discrete forward solve (jaxhair.minimise at N = 128 and
    the Hessian of jaxhair.implicit) at w_cusp, 0.5 deg above the cusp in the shape angle (=
    theta_cusp + 0.5 deg in 2D), finds that P1 converged, pinned, with a positive definite
    Hessian, no fold flag, and at the analytic s0 up to a shift of its equilibrium angle below
    0.25 deg (``discrete_*`` keys). Entries that cannot be tested are None (no Young angle below
    a cusp within 0.5 deg of 0).
    """
    if a_over_L is None:
        a_over_L = 1.0 / 32.0 if three_d else 0.0
    a = jnp.asarray(a_over_dy if three_d else 0.0, float)
    aL = jnp.asarray(a_over_L, float)
    cfg = CuspConfig(
        omega_max=omega_max,
        min_clearance=min_clearance,
        penalty=penalty,
        constraint_width=constraint_width,
        tilt=1.0 if tilt else 0.0,
    )
    cfg = _as_arrays(cfg)
    kw = dict(three_d=three_d)
    u = jnp.array([math.log(init[0]), math.atanh(init[1] / omega_max) if tilt else 0.0])
    keys = ("D", "omega", "theta_cusp", "w_cusp", "clearance", "objective")

    def record(u, val, aux):
        cp, D, om = aux
        return (float(D), float(om), float(cp.theta), float(cp.w), float(cp.clearance), float(val))

    def score(val, aux):
        cp = aux[0]
        if not (np.isfinite(float(val)) and bool(cp.valid)):
            return None
        feasible = float(cp.clearance) >= float(min_clearance) - 3.0 * float(constraint_width)
        return (feasible, -float(val))  # feasible first, then the lowest objective

    best, rows = _adam_best(
        lambda u: _cusp_value_and_grad(u, a, aL, cfg, **kw),
        u,
        n_steps,
        learning_rate,
        record,
        score,
    )
    if best is None:
        raise RuntimeError("most_hydrophilic: no valid cusp along the path (check init)")
    _, u, _, (cp, D, om) = best
    D, om = float(D), float(om)
    path = {k: np.asarray(v) for k, v in zip(keys, zip(*rows, strict=True), strict=True)}
    theta_c, w_c = float(cp.theta), float(cp.w)
    ver = CuspVerification({})
    if verify:
        ver = _verify_cusp(three_d, theta_c, w_c, D, om, float(a), float(aL))
    verified = bool(ver) and ver.ok
    return HydrophilicDesign(
        theta_cusp=theta_c,
        theta_cusp_shape=float(cp.theta_shape),
        w_cusp=w_c,
        D=D,
        omega=om,
        clearance=float(cp.clearance),
        three_d=three_d,
        a_over_dy=float(a),
        a_over_L=float(aL),
        path=path,
        verification=ver,
        verified=verified,
    )
