"""Implicit differentiation of discrete minimisers of the discrete rod energy.

A converged minimiser ``y*`` of the discrete energy E(y; p) satisfies grad_y E(y*(p); p) = 0. By
the implicit function theorem its derivative in the parameters p = (theta, w, D, omega, a/Dy) is

    H dy = -(d grad_y E / dp) dp,        H = d^2 E / dy^2 at y*,

with H the same Hessian whose smallest eigenvalue decides stability. :func:`implicit_y` attaches
this derivative to a solution found by any optimiser (a ``jax.custom_jvp``, so ``jax.jvp``,
``jax.jacfwd``, ``jax.grad`` and ``jax.jacrev`` work, under ``jit`` and ``vmap``); nothing is
differentiated through optimiser iterations. :func:`solution` returns the observables of the
solution as differentiable functions of p:

* s0, psi0, psi_tip, alpha, x_tip: functions of y(p) (chain rule through the IFT derivative);
* the energy by the envelope theorem, dE/dp = dE/dp at fixed y (no solve; it stays finite at a
  fold, where E(p) has a square-root branch point but a finite slope along the branch);
* the smallest Hessian eigenvalue by d lambda = v^T (dH/dp + dH/dy dy/dp) v (``eigh``'s
  derivative rule, v the eigenvector; first derivatives are exact for a simple eigenvalue).

Units: energies in gamma L per hair (gamma Dy L in 3D), lengths in L, angles in radians; the
Hessian is in the variables y = (zeta, q) of :mod:`jaxhair.discrete`.

Ends (F at s0 = 1, C or U at s0 = 0). With s0 = sin(zeta)^2 every end point is stationary for
every p, and a metastable end stays at the end under small changes of p: its derivative has
d zeta = 0 and the curvatures of the zero-length segment group (which enter only the bending
term, at their minimum 0) are fixed too. The solve is then restricted to the remaining free block
(zeta within ``end_tol`` in s0 of an end is snapped to it exactly, as the minimiser labels it).

Folds. At a fold of the discrete solution branch the reduced free energy E_red(s0) = min_q E
has zero curvature and dy/dp diverges. The flag is set, and every derivative except the
energy's is NaN (never a huge number), when either

* ``|d theta_eq/d s0| < fold_tol`` (default :data:`FOLD_TOL` = 1e-3 rad per unit s0, the same
  threshold as :data:`jaxhair.design.DEFAULT_FOLD_TOL`, so the discrete and analytic flags can
  be compared). The discrete slope is read from the Schur complement of zeta, which is the
  curvature of E_red in zeta: d^2 E_red/d zeta^2 = sin^2(2 zeta) sin(theta) d theta_eq/d s0 at an
  equilibrium (dE_red/ds0 = cos theta - cos theta_eq). It converges to the analytic slope at
  O(h^2). Why this and not the raw smallest eigenvalue of H: in zeta the curvature also vanishes
  as s0 (1 - s0) -> 0 at perfectly regular equilibria near the ends (zeta ~ sqrt(s0)), so a
  threshold on lambda_min would flag those; the slope is the variable-independent measure.
  Within the threshold ds0/dtheta = 1/(d theta_eq/d s0) exceeds 1/fold_tol = 1e3 L/rad, and a
  first-order prediction is valid only over |d theta| ~ fold_tol^2 / (2 |theta_eq''|) ~ 1e-7
  rad (theta_eq'' ~ -4.7 at the P1 -> F fold of w = 1.8, D = 2), far below any useful design
  step; beyond it the branch may not even exist.
* the smallest eigenvalue of the free curvature block K_q (the shape at fixed s0) falls below
  ``fold_tol / w^2``: 1/w^2 is the exact bending eigenvalue of the scaled curvatures (every
  eigenvalue of K_q is 1/w^2 plus a rank-few interface correction), so this is a condition
  number of K_q above 1e3, a fixed-s0 shape fold.

A saddle (negative curvature, ``stable`` False) still has a regular IFT derivative, which is
returned; its ``reason`` carries :data:`IMPLICIT_SADDLE` as a warning.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import discrete, minimise, results
from jaxhair.params import HairParams, Scene, wetting_angles
from jaxhair.results import RESULTS

__all__ = [
    "END_TOL",
    "FOLD_TOL",
    "IMPLICIT_NEAR_FOLD",
    "IMPLICIT_NOT_FINITE",
    "IMPLICIT_NOT_STATIONARY",
    "IMPLICIT_OK",
    "IMPLICIT_SADDLE",
    "STATIONARY_TOL",
    "ImplicitSolution",
    "energy_hessian",
    "free_mask",
    "implicit_reason",
    "implicit_y",
    "minimise_differentiable",
    "solution",
]

FOLD_TOL = 1e-3
"""Fold threshold on |d theta_eq/d s0| [rad per unit s0] and on w^2 lambda_min(K_q) (module
docstring)."""
END_TOL = 1e-8
"""s0 within this of 0 or 1 is an end (as :class:`jaxhair.minimise.SolverOptions`)."""
STATIONARY_TOL = 1e-7
"""Largest |grad_y E| of the free block accepted as stationary: 100 x the minimiser's default
gtol (1e-9). The IFT derivative is the derivative of the exact stationary point; at a residual r
the point is off by ~r/lambda and the derivative by ~r |E'''| / lambda^2 relative, i.e. below
1e-4 for r <= 1e-7 and lambda >~ 1e-1."""

# Reason bits (combined with |): derivatives are NaN for NEAR_FOLD, NOT_STATIONARY, NOT_FINITE.
# Aliases of the one table, jaxhair.results.RESULTS.
IMPLICIT_OK = RESULTS.successful
IMPLICIT_NEAR_FOLD = RESULTS.near_fold
IMPLICIT_NOT_STATIONARY = RESULTS.not_stationary
IMPLICIT_NOT_FINITE = RESULTS.nonfinite
IMPLICIT_SADDLE = RESULTS.saddle  # warning only: the derivative of a saddle is regular and returned

_CODES = (IMPLICIT_NEAR_FOLD, IMPLICIT_NOT_STATIONARY, IMPLICIT_NOT_FINITE, IMPLICIT_SADDLE)
_REASONS = {c: results.message(c) for c in _CODES}

implicit_reason = results.decoder(_CODES, ok="ok", unknown="unknown implicit code", combined=True)
implicit_reason.__doc__ = (
    "Readable text for a ``reason`` code of :class:`ImplicitSolution` (host side)."
)


def energy_hessian(scene: Scene, params: HairParams, mesh: discrete.Mesh, y):
    """Hessian d^2 E/dy^2 of :func:`jaxhair.discrete.energy` [gamma L per unit y^2], (n, n).

    Dense, by forward-over-reverse autodiff (n = mesh.n_vars, ~N gradient costs).
    """
    return jax.hessian(discrete.energy, argnums=3)(scene, params, mesh, y)


def free_mask(mesh: discrete.Mesh, y, end_tol=END_TOL):
    """(free, end) of ``y``: :func:`jaxhair.discrete.free_variables` with this module's
    default ``end_tol``."""
    return discrete.free_variables(mesh, y, end_tol)


def _snap(y, mesh, end_tol):
    """y with zeta set exactly onto its end (s0 = 0 or 1) and the zero-length curvatures to 0."""
    free, end = free_mask(mesh, y, end_tol)
    # the nearest multiple of pi/2 (s0 = sin^2 zeta is pi-periodic; keeping the branch keeps
    # the signs of sin zeta and cos zeta, i.e. of the segment increments)
    zeta = jnp.where(end != 0, 0.5 * math.pi * jnp.round(y[0] / (0.5 * math.pi)), y[0])
    y = y.at[0].set(zeta)
    return jnp.where(free | (jnp.arange(mesh.n_vars) == 0), y, 0.0)


class _Analysis(NamedTuple):
    """Hessian analysis at a point (no derivatives): flags and the solve's pieces."""

    free: jax.Array
    end: jax.Array
    dtheta_eq_ds0: jax.Array
    lam_q: jax.Array
    grad_norm: jax.Array
    reason: jax.Array


def _analyse(scene, params, mesh, y, H, g, fold_tol, end_tol):
    """Flags from the Hessian H and gradient g at y (see the module docstring)."""
    free, end = free_mask(mesh, y, end_tol)
    fq = free.at[0].set(False)  # the free curvatures
    # K_q on the free curvatures, with the fixed ones replaced by the bending value 1/w^2 so that
    # they neither couple nor set the smallest eigenvalue
    inv_w2 = 1.0 / params.w**2
    mq = fq[:, None] & fq[None, :]
    Kq = jnp.where(mq, H, 0.0) + jnp.diag(jnp.where(fq, 0.0, inv_w2))
    Kq = Kq[1:, 1:]
    lam_q = jnp.linalg.eigvalsh(Kq)[0]
    # Schur complement of zeta: curvature of E_red(zeta) (interior only)
    hzq = jnp.where(fq[1:], H[0, 1:], 0.0)
    schur = H[0, 0] - hzq @ jnp.linalg.solve(Kq, hzq)
    theta_shape, _ = wetting_angles(scene, params)
    s2z = jnp.sin(2.0 * y[0]) ** 2
    interior = end == 0
    slope = schur / jnp.where(interior, s2z * jnp.sin(theta_shape), 1.0)
    slope = jnp.where(interior, slope, jnp.nan)
    gnorm = jnp.sqrt(jnp.sum(jnp.where(free, g, 0.0) ** 2))
    finite = jnp.all(jnp.isfinite(H)) & jnp.all(jnp.isfinite(g))
    near = (lam_q < fold_tol * inv_w2) | (interior & (jnp.abs(slope) < fold_tol))
    saddle = (lam_q < 0) | (interior & (schur < 0))
    reason = (
        jnp.where(finite & near, IMPLICIT_NEAR_FOLD, 0)
        | jnp.where(finite & (gnorm > STATIONARY_TOL), IMPLICIT_NOT_STATIONARY, 0)
        | jnp.where(finite, 0, IMPLICIT_NOT_FINITE)
        | jnp.where(finite & saddle & ~near, IMPLICIT_SADDLE, 0)
    )
    return _Analysis(free, end, slope, lam_q, gnorm, reason.astype(jnp.int32))


_NAN_BITS = IMPLICIT_NEAR_FOLD | IMPLICIT_NOT_STATIONARY | IMPLICIT_NOT_FINITE


@partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _y_of_p(scene, mesh, params, y_star, free, bad):
    return y_star


@_y_of_p.defjvp
def _y_of_p_jvp(scene, mesh, primals, tangents):
    """H dy = -(d grad E/dp) dp on the free block (fixed variables: dy = 0); NaN if ``bad``."""
    params, y_star, free, bad = primals
    dparams = tangents[0]  # y_star, free, bad are constants: their tangents are ignored
    # the primal again through the rule, so that higher derivatives see y(p)
    y = _y_of_p(scene, mesh, params, y_star, free, bad)

    def grad_y(p):
        return jax.grad(discrete.energy, argnums=3)(scene, p, mesh, y)

    _, b = jax.jvp(grad_y, (params,), (dparams,))
    H = energy_hessian(scene, params, mesh, y)
    mfree = free[:, None] & free[None, :]
    A = jnp.where(mfree, H, 0.0) + jnp.diag(jnp.where(free, 0.0, 1.0))
    rhs = jnp.where(free, -b, 0.0)
    # symmetric diagonal scaling: H_zz ~ s0 (1 - s0) is small near the ends while the curvature
    # block is ~1/w^2; equilibrating keeps the LU solve accurate
    d = 1.0 / jnp.sqrt(jnp.maximum(jnp.abs(jnp.diag(A)), 1e-300))
    dy = d * jnp.linalg.solve(A * d[:, None] * d[None, :], d * rhs)
    return y, jnp.where(bad, jnp.nan, dy)


def _prepare(scene, params, mesh, y_star, fold_tol, end_tol):
    """Snapped constant y_star, its Hessian analysis and Hessian (no derivatives)."""
    sg = jax.lax.stop_gradient
    ys = _snap(sg(jnp.asarray(y_star)), mesh, end_tol)
    ps = jax.tree.map(sg, params)
    H = energy_hessian(scene, ps, mesh, ys)
    g = jax.grad(discrete.energy, argnums=3)(scene, ps, mesh, ys)
    return ys, _analyse(scene, ps, mesh, ys, H, g, fold_tol, end_tol), H


def _attach(scene, params, mesh, ys, an):
    return _y_of_p(scene, mesh, params, ys, an.free, (an.reason & _NAN_BITS) != 0)


def implicit_y(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    y_star,
    *,
    fold_tol=FOLD_TOL,
    end_tol=END_TOL,
):
    """The discrete minimiser y(params) [variables of :mod:`jaxhair.discrete`] with implicit
    derivatives.

    ``y_star`` is a converged stationary point at ``params`` (e.g. ``MinimiseResult.y``); it is
    treated as a constant (``stop_gradient``) and returned (snapped exactly onto an end when
    within ``end_tol`` of one), while derivatives in any leaf of ``params`` come from
    H dy = -(d grad E/dp) dp (module docstring), NaN when flagged (:func:`solution` reports the
    flags). One point (scalar parameter leaves); vmap for batches. ``fold_tol`` and ``end_tol``
    may be traced (no recompilation when they change).
    """
    ys, an, _ = _prepare(scene, params, mesh, y_star, fold_tol, end_tol)
    return _attach(scene, params, mesh, ys, an)


@partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _envelope_energy(scene, mesh, params, y):
    return discrete.energy(scene, params, mesh, y)


@_envelope_energy.defjvp
def _envelope_energy_jvp(scene, mesh, primals, tangents):
    params, y = primals
    dparams, _ = tangents  # envelope theorem: grad_y E = 0 at a minimiser, the y tangent drops
    return jax.jvp(lambda p: discrete.energy(scene, p, mesh, y), (params,), (dparams,))


class ImplicitSolution(NamedTuple):
    """A discrete solution as a differentiable function of the parameters.

    Differentiable fields (jax.grad / jacfwd through :func:`solution`):
        y: the minimiser in the variables of :mod:`jaxhair.discrete`.
        s0: contact height [L]. psi0, psi_tip: psi(s0), psi(1) [rad]. alpha: interface force
            direction [rad]. x_tip: horizontal tip displacement [L].
        energy: free energy per hair relative to F [gamma L; gamma Dy L in 3D] (envelope
            theorem: finite at a fold).
        eig_min: smallest eigenvalue of the Hessian d^2E/dy^2 [gamma L per unit y^2]; > 0 is a
            (strict) local minimum.

    Diagnostics (no derivatives):
        dtheta_eq_ds0: discrete d theta_eq/d s0 [rad per L] from the Schur complement of zeta
            (NaN at an end); compare :func:`jaxhair.design.equilibrium_sensitivity`.
        lam_q: smallest eigenvalue of the free curvature block (fixed-s0 shape stability).
        end: 0 interior, -1 at s0 = 0 (C or U), +1 at s0 = 1 (F).
        stable: eig_min > 0.
        near_fold: the fold flag (module docstring); derivatives other than the energy's are
            NaN when it is set.
        grad_norm: |grad_y E| on the free variables at y_star.
        reason: bit flags (:func:`implicit_reason`); 0 when clean.
    """

    y: jax.Array
    s0: jax.Array
    psi0: jax.Array
    psi_tip: jax.Array
    alpha: jax.Array
    x_tip: jax.Array
    energy: jax.Array
    eig_min: jax.Array
    dtheta_eq_ds0: jax.Array
    lam_q: jax.Array
    end: jax.Array
    stable: jax.Array
    near_fold: jax.Array
    grad_norm: jax.Array
    reason: jax.Array


def solution(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    y_star,
    *,
    fold_tol=FOLD_TOL,
    end_tol=END_TOL,
) -> ImplicitSolution:
    """Observables of the discrete solution ``y_star`` as differentiable functions of ``params``.

    ``y_star``: a converged minimiser at ``params`` (``MinimiseResult.y``; treated as a constant).
    One point (scalar leaves), pure, jit/vmap-able; see :class:`ImplicitSolution` and the module
    docstring for the derivative rules, the end handling and the fold flag.
    """
    ys, an, H0 = _prepare(scene, params, mesh, y_star, fold_tol, end_tol)
    y = _attach(scene, params, mesh, ys, an)
    ob = discrete.observables(scene, params, mesh, y)
    # smallest eigenvalue as v^T H(y(p), p) v with the eigenvector v of H(y*) held fixed: the
    # value is lambda_min, its first derivative v^T dH v is exact for a simple eigenvalue
    # (second derivatives would miss the eigenvector's rotation), and it costs one
    # Hessian-vector product instead of differentiating the dense Hessian
    lam0, vecs = jnp.linalg.eigh(H0)
    v = vecs[:, 0]

    def grad_y(yy):
        return jax.grad(discrete.energy, argnums=3)(scene, params, mesh, yy)

    lam = v @ jax.jvp(grad_y, (y,), (v,))[1]
    return ImplicitSolution(
        y=y,
        s0=ob.s0,
        psi0=ob.psi0,
        psi_tip=ob.psi_tip,
        alpha=ob.alpha,
        x_tip=ob.x_tip,
        energy=_envelope_energy(scene, mesh, params, y),
        eig_min=lam,
        dtheta_eq_ds0=an.dtheta_eq_ds0,
        lam_q=an.lam_q,
        end=an.end,
        stable=lam0[0] > 0,
        near_fold=(an.reason & IMPLICIT_NEAR_FOLD) != 0,
        grad_norm=an.grad_norm,
        reason=an.reason,
    )


def minimise_differentiable(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    y0=None,
    *,
    s0=0.5,
    options: minimise.SolverOptions | None = None,
    fold_tol=FOLD_TOL,
):
    """Minimise one point (:func:`jaxhair.minimise.minimise_point`, no gradients through its
    iterations) and return ``(MinimiseResult, ImplicitSolution)``; the latter differentiates in
    ``params``. Pure and jit/vmap-able; ``end_tol`` is the solver's."""
    options = minimise.default_options() if options is None else options
    ps = jax.tree.map(jax.lax.stop_gradient, params)
    res = minimise.minimise_point(scene, ps, mesh, y0, s0=s0, options=options)
    sol = solution(scene, params, mesh, res.y, fold_tol=fold_tol, end_tol=options.end_tol)
    return res, sol
