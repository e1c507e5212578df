"""Batched, jitted drivers of the chain's stability (at fixed theta, at fixed contacts, F and U),
the critical point under pressure, and the stability of the exact periodic P1 / P2
(:mod:`jaxhair.chain`)."""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import analytic, laplace
from jaxhair.chain.bloch import (
    edge_spectra,
    stability,
    wavenumbers,
)
from jaxhair.chain.cell import (
    ChainSpec,
    Gap,
    p1_spec,
    p2_spec,
)
from jaxhair.chain.periodic import (
    encode_hair,
    from_analytic,
    from_f_solution,
    polish,
    polish_at_contacts,
)
from jaxhair.chain.pinning import (
    pinning,
)
from jaxhair.closed_forms import young_from_cassie
from jaxhair.params import HairParams, Scene

__all__ = [
    "CriticalPoint",
    "edges_at_contact",
    "f_stability",
    "from_u_start",
    "periodic_stability",
    "pressure_critical_point",
    "stability_at_contact",
    "stability_at_theta",
    "u_stability",
]


# ---------------------------------------------------------------- batched drivers


# The batched fields, in HairParams order (a_over_dy before pressure), rebuilt in that order.
_CHAIN_FIELDS = ("theta", "w", "D", "omega", "a_over_dy")


def _batch(spec: ChainSpec, params: HairParams, *extra):
    """(shape, flat leaves, number of HairParams leaves): params broadcast with ``extra``."""
    if params.pressure is not None and not spec.pressure:  # pytree structure: known outside jit
        raise ValueError(
            "params.pressure is set but the spec has no pressure terms: build it with "
            "pressure=True (e.g. p1_spec(..., pressure=True))"
        )
    names = _CHAIN_FIELDS + (("pressure",) if params.pressure is not None else ())
    fields = [getattr(params, name) for name in names]
    leaves = [jnp.asarray(v, float) for v in (*fields, *extra)]
    shape = jnp.broadcast_shapes(*(v.shape for v in leaves))
    flat = [jnp.broadcast_to(v, shape).reshape(-1) for v in leaves]
    return shape, flat, len(names)


def _unbatch(shape, tree):
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), tree)


@partial(jax.jit, static_argnums=0, static_argnames=("n_iter",))
def stability_at_theta(spec: ChainSpec, params: HairParams, s0, k, n_iter: int = 8):
    """P1/P2 state at the given theta: start from the exact shape at contact ``s0`` (the
    equilibrium's s0, e.g. from :func:`jaxhair.analytic.equilibria`), Newton on the discrete
    energy at fixed theta, then :func:`stability` over cell wavenumbers ``k``. ``params``
    leaves and ``s0`` broadcast together (batch); returns ``(Polished, Stability)``."""
    shape, flat, n_p = _batch(spec, params, s0)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish(from_analytic(spec, p, v[n_p]), spec, p, n_iter)
        return pol, stability(pol.x, spec, p, k)

    return _unbatch(shape, jax.vmap(one)(*flat))


@partial(jax.jit, static_argnums=0, static_argnames=("n_iter",))
def stability_at_contact(spec: ChainSpec, params: HairParams, s0, k, n_iter: int = 8):
    """P1/P2 equilibrium parametrised by its contact point ``s0`` (passes through folds):
    exact shape at s0, Newton on the shape at fixed s0 (:func:`polish_at_contacts`), theta set
    to the resulting equilibrium angle, then :func:`stability` over ``k``. ``params.theta`` is
    ignored; batched like :func:`stability_at_theta`. Returns ``(Polished, Stability)``."""
    shape, flat, n_p = _batch(spec, params, s0)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish_at_contacts(from_analytic(spec, p, v[n_p]), spec, p, n_iter)
        p = dataclasses.replace(p, theta=_young(spec, pol.theta, p))
        return pol, stability(pol.x, spec, p, k)

    return _unbatch(shape, jax.vmap(one)(*flat))


@partial(jax.jit, static_argnums=0, static_argnames=("n_iter",))
def edges_at_contact(spec: ChainSpec, params: HairParams, s0, n_iter: int = 8):
    """Like :func:`stability_at_contact` but only the real k = 0 and k = pi blocks: returns
    ``(theta, lam_0, lam_pi, pin_margin, grad_norm)``, the cheap path for locating band edges
    once a wavenumber scan has shown the extremes sit at the ends of [0, pi]."""
    shape, flat, n_p = _batch(spec, params, s0)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish_at_contacts(from_analytic(spec, p, v[n_p]), spec, p, n_iter)
        p = dataclasses.replace(p, theta=_young(spec, pol.theta, p))
        lam = edge_spectra(pol.x, spec, p)[:, 0]
        pin = pinning(pol.x, spec, p)
        margin = jnp.min(jnp.where(jnp.isnan(pin), jnp.inf, pin))
        return pol.theta, lam[0], lam[1], margin, pol.grad_norm

    return _unbatch(shape, jax.vmap(one)(*flat))


def from_u_start(spec: ChainSpec, params: HairParams):
    """One periodic U cell (:func:`u_spec`) sampled from the exact zero-pressure doublet shape
    at s0 = 0 (:func:`jaxhair.analytic.psi_profile`: hair 0 bends toward hair 1 across the tip
    gap, hair 1 is its mirror image); scalar ``params``, vertical roots. Polish with
    :func:`polish` (under pressure the shape moves)."""
    if spec.gaps != (Gap("tip", "tip"), Gap(flooded=True)) or spec.pieces[0] != spec.pieces[1]:
        raise ValueError("expected a u_spec cell")
    n = spec.pieces[0][0]
    prm = HairParams(params.theta, params.w, params.D, 0.0 * params.w)
    s = jnp.arange(n + 1) / n
    psi = analytic.psi_profile(Scene("P2"), prm, 0.0 * params.w, s).at[0].set(0.0)
    return jnp.concatenate([encode_hair(psi, [], (n,)), encode_hair(-psi, [], (n,))])


_STARTS = {"F": from_f_solution, "U": from_u_start}


@partial(jax.jit, static_argnums=(0, 1), static_argnames=("n_iter",))
def _solved_stability(state: str, spec: ChainSpec, params: HairParams, k, n_iter: int):
    shape, flat, n_p = _batch(spec, params)

    def one(*v):
        p = HairParams(*v[:n_p])
        pol = polish(_STARTS[state](spec, p), spec, p, n_iter)
        return pol, stability(pol.x, spec, p, k)

    return _unbatch(shape, jax.vmap(one)(*flat))


def f_stability(spec: ChainSpec, params: HairParams, k, n_iter: int = 12):
    """The F state of every hair alike (:func:`from_f_solution`, then Newton on the periodic
    energy, :func:`polish`) and its stability over cell wavenumbers ``k`` (k = 0: every hair
    bends alike, the single-hair F of :mod:`jaxhair.laplace`; k = pi: neighbours in antiphase).
    ``params`` leaves broadcast together (batch); returns ``(Polished, Stability)``;
    ``Stability.pin_margin`` is the Gibbs margin of the tips' two faces (< 0: F -> C or P)."""
    return _solved_stability("F", spec, params, k, n_iter=n_iter)


def u_stability(spec: ChainSpec, params: HairParams, k, n_iter: int = 12):
    """The unzipped doublet U (:func:`u_spec`; start :func:`from_u_start`, then Newton) and its
    stability over cell wavenumbers ``k`` (per cell of two hairs), batched like
    :func:`f_stability`. ``Stability.pin_margin`` is the Gibbs margin of the bridging arc at the
    tips (< 0: U -> C, the paper's bridging interface depinning, here with the arc's angle);
    ``floods``: the bridging arc reaches the substrate."""
    return _solved_stability("U", spec, params, k, n_iter=n_iter)


# one program instead of eager dispatch of its root scan (seconds per call on the host)
_psi_tip = jax.jit(laplace.psi_tip)


class CriticalPoint(NamedTuple):
    """The critical point of P1 under a Laplace pressure (:func:`pressure_critical_point`).

    Attributes:
        theta: its Young angle [rad]: where the F tip depins on the face the P1 contact
            reaches (hair n+1's left face) at ``w``, ``pi/2 + beta + psi_tip(w)`` with the
            exact, signed F tip angle (:func:`jaxhair.laplace.psi_tip`), which the discrete
            equilibrium angle at s0 -> 1 approaches. For tilted hairs under pressure the F hair
            is bent (|psi_tip| > |Omega|), so this lies above the paper's
            ``pi/2 + beta + Omega`` (:func:`jaxhair.laplace.critical_theta`) for Omega > 0
            (0.26 deg at P = 0.1, D = 2, Omega = 5 deg) and below it for Omega < 0; the two
            agree for Omega = 0 (below w_B) or P = 0.
        w: its flexibility, extrapolated to s0 -> 1 (NaN if no bracket was found).
        w_eps: the w where the discrete fold sits at s0 = 1 - eps, one per ``eps``.
        theta_eps: the discrete equilibrium angle there [rad].
        eps: the distances 1 - s0 used.
        found: a sign change of the k = 0 eigenvalue was bracketed for every eps.
        pinned: the F tip is also pinned on its other face (hair n's right face, where the
            interface leaves the tip: ``pi/2 + beta - psi_tip <= theta``), as a critical
            point needs (as :func:`jaxhair.boundaries.critical_point`): False for Omega < 0
            (P1-), whose tip leans away from the interface and depins there first.
    """

    theta: float
    w: float
    w_eps: np.ndarray
    theta_eps: np.ndarray
    eps: np.ndarray
    found: bool
    pinned: bool


def pressure_critical_point(
    P,
    D,
    omega=0.0,
    *,
    n_lower: int = 16,
    n_upper: int = 16,
    eps=(4e-3, 2e-3, 1e-3),
    w_range=(0.05, 20.0),
    n_grid: int = 32,
    rounds: int = 7,
    edges=None,
) -> CriticalPoint:
    """Critical point of P1 under pressure P (one point, host level): where the P1 -> F fold
    leaves s0 = 1, the w with d theta_eq/d s0 (s0 -> 1) = 0, where F depins on that face.
    The paper gives only its theta (90 deg + beta + Omega, exact for vertical hairs); its w
    comes from the discrete singlet (:func:`p1_spec` with
    pressure, N = n_lower + n_upper): for each ``eps`` the w where the periodic (k = 0)
    eigenvalue of the equilibrium at s0 = 1 - eps changes sign (multisection on a log grid of
    ``n_grid`` points over ``w_range``, ``rounds`` refinements), then the quadratic
    extrapolation of w(eps) to eps = 0 (1 - s0_fold is linear in w - w_c; three eps by default).
    At P = 0 this reproduces 1/sqrt(D) (eq. criticalPoint) to ~1e-6 (tests/test_chain_pressure.py).
    ``P``, ``D``, ``omega`` [rad] are floats. Each call runs ``rounds + 1`` batched solves of
    ``n_grid x len(eps)`` equilibria (one compiled program per spec and batch size) with
    ``edges`` (default :func:`edges_at_contact`; :func:`jaxhair.stored.pressure_critical_point`
    passes its stored program, which a new process neither traces nor compiles again)."""
    spec = p1_spec(n_lower, n_upper, pressure=True)
    eps = np.asarray(eps, float)
    n_e = eps.size
    lo = np.full(n_e, w_range[0])
    hi = np.full(n_e, w_range[1])
    found = np.ones(n_e, bool)
    theta_eps = np.full(n_e, np.nan)
    t = np.linspace(0.0, 1.0, n_grid)
    for r in range(rounds + 1):
        if r == 0:  # log grid first: the bracket may span decades
            w = np.exp(np.log(lo)[:, None] + np.log(hi / lo)[:, None] * t)
        else:
            w = lo[:, None] + (hi - lo)[:, None] * t
        s0 = np.broadcast_to(1.0 - eps[:, None], w.shape)
        prm = HairParams(
            jnp.full(w.size, 0.5 * math.pi),
            jnp.asarray(w.ravel()),
            jnp.full(w.size, float(D)),
            jnp.full(w.size, float(omega)),
            jnp.zeros(w.size),
            jnp.full(w.size, float(P)),
        )
        theta, lam0, _, _, _ = (edges or edges_at_contact)(spec, prm, jnp.asarray(s0.ravel()))
        lam0 = np.asarray(lam0).reshape(w.shape)
        theta = np.asarray(theta).reshape(w.shape)
        neg = lam0 < 0
        i = np.argmax(neg, axis=1)
        ok = neg[np.arange(n_e), i] & (i > 0) & ~neg[np.arange(n_e), np.maximum(i - 1, 0)]
        found &= ok
        i = np.maximum(i, 1)
        lo, hi = w[np.arange(n_e), i - 1], w[np.arange(n_e), i]
        theta_eps = theta[np.arange(n_e), i]
    w_eps = 0.5 * (lo + hi)
    if n_e >= 3 and np.allclose(eps[:3], eps[0] / np.array([1.0, 2.0, 4.0])):
        w_c = (8.0 * w_eps[2] - 6.0 * w_eps[1] + w_eps[0]) / 3.0  # quadratic in eps, eps_0 = 4e
    elif n_e >= 2:
        w_c = w_eps[-1] - eps[-1] * (w_eps[-1] - w_eps[-2]) / (eps[-1] - eps[-2])
    else:
        w_c = w_eps[-1]
    ok = bool(found.all())
    w_c = float(w_c) if ok else math.nan
    # the P1 contact reaches the tip on hair n+1's left face: Gibbs angle pi/2 + beta + psi_tip
    # with psi_tip signed (laplace.depinning_theta takes |psi_tip|: the face leaned away from)
    psi_c = float(_psi_tip(w_c, float(P), float(D), float(omega)))
    beta = float(laplace.beta(float(P), float(D)))
    theta_c = 0.5 * math.pi + beta + psi_c
    # Gibbs on the other face (the interface leaves hair n's tip there): marginal for Omega = 0
    pinned = ok and 0.5 * math.pi + beta - psi_c <= theta_c + 1e-9
    return CriticalPoint(theta_c, w_c, w_eps, theta_eps, eps, ok, pinned)


def _young(spec: ChainSpec, theta_shape, params):
    """Young angle whose shape angle is ``theta_shape`` (itself in 2D, Cassie inverse in 3D)."""
    if not spec.three_d:
        return theta_shape
    # unclamped on purpose: a shape angle below the reachable Cassie range has no Young angle
    # (NaN), and a stability verdict there would be meaningless
    return young_from_cassie(theta_shape, params.a_over_dy)


def periodic_stability(state: str, params: HairParams, *, n_lower=16, n_upper=16, k=None):
    """Stability against all wavelengths of the stable periodic P1 (``state="P1"``) or P2
    (``"P2"``) equilibrium at the given parameters (batched, 2D). The equilibrium s0 comes from
    :func:`jaxhair.analytic.equilibria` (its stable root; NaN and ``stable=False`` where there is
    none), then :func:`stability_at_theta`. Returns ``(s0, Polished, Stability)``."""
    if state not in ("P1", "P2"):
        raise ValueError(f"state must be 'P1' or 'P2', got {state!r}")
    spec = p1_spec(n_lower, n_upper) if state == "P1" else p2_spec(n_lower, n_upper)
    eq = analytic.equilibria(Scene(state, tilted=state == "P1"), params)
    stable = np.asarray(eq.stable)
    s0 = np.where(stable, np.asarray(eq.s0), np.nan)
    s0 = np.where(stable.any(-1), np.nanmax(np.where(stable, s0, -np.inf), axis=-1), np.nan)
    k = wavenumbers() if k is None else k
    pol, st = stability_at_theta(spec, params, jnp.asarray(s0), k)
    return s0, pol, st
