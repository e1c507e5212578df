"""Shared constants and scalar building blocks of the design modules (shape at fixed s0 with
the tilt live, theta_eq and the pinning margin, clearance, energy, the batched multisection root
solver and the IFT re-attachment). Private to :mod:`jaxhair.design`."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxhair import analytic
from jaxhair.batching import vectorize
from jaxhair.closed_forms import (
    anti_cassie_angle,
    cassie_angle,
    young_from_cassie_clamped,
)
from jaxhair.params import HairParams, Scene
from jaxhair.roots import solve_root

__all__ = [
    "DEFAULT_FOLD_TOL",
    "DEG",
    "_FD_STEP",
    "_W_CUSP_GRID",
    "_attach",
    "_clearance",
    "_energy_from_shape",
    "_fields",
    "_multisolve",
    "_pin_angle",
    "_profile",
    "_profile_jvp",
    "_refine",
    "_safe",
    "_shape",
    "_shape_angle",
    "_softmin",
    "_teq_margin",
    "_tscene",
    "_vectorize",
    "_x_upper_from_shape",
    "_young",
]

DEFAULT_FOLD_TOL = 1e-3
"""Default threshold on |d theta_eq/d s0| [rad per unit s0/L] below which an equilibrium counts
as at a fold (its s0-derivatives are then at least 1/fold_tol = 1000 L/rad and are returned as
NaN with ``near_fold``)."""

DEG = math.pi / 180.0
_W_CUSP_GRID = (0.05, 18.0, 48)  # geomspace for the depinning root in w at s0 = 0 (u < 18.7)
_FD_STEP = 1e-5  # central-difference step for IFT denominators (absolute in s0, relative in w)


# ============================================================== scalar building blocks


def _tscene(state="P1"):
    """Shapes are always solved with the tilt live, so d/d omega exists at omega = 0."""
    return Scene(state, tilted=state == "P1")


def _shape(state, s0, w, D, omega):
    """The fixed-s0 shape, with SHAPE_CLEARANCE (tip at or past the next hair) not counted as a
    failure: the designs compute the clearance themselves and constrain it (a penalty), so the
    objectives must stay finite and smooth across clearance = 0; verifications use the
    unmodified analytic core, which rejects such shapes."""
    p = HairParams(theta=jnp.zeros_like(w), w=w, D=D, omega=omega)
    sh = analytic.shape_fixed_s0(_tscene(state), p, s0)
    clear_only = sh.reason == (analytic.SHAPE_NO_ROOT | analytic.SHAPE_CLEARANCE)
    return sh._replace(ok=sh.ok | clear_only, reason=jnp.where(clear_only, 0, sh.reason))


def _shape_angle(three_d, theta_y, a):
    return cassie_angle(theta_y, a) if three_d else theta_y


def _pin_angle(three_d, theta_y, a):
    return anti_cassie_angle(theta_y, a) if three_d else theta_y


def _young(three_d, theta_shape, a):
    """Young angle from the shape angle; in 3D the inverse Cassie map with the package's one
    clamp (:func:`jaxhair.closed_forms.young_from_cassie_clamped`: theta_Y = 0 below the
    smallest reachable Cassie angle, where the anti-Cassie pinning angle is 0, so the tip is
    never pinned; it keeps residuals finite and continuous)."""
    return young_from_cassie_clamped(theta_shape, a) if three_d else theta_shape


def _teq_margin(three_d, sh, a):
    """(theta_eq in the shape angle, pinning margin (alpha - psi_tip) - theta_pin(theta_Y(s0)))
    from a shape; NaN where the shape solve failed. The margin is < 0 where the tip is pinned."""
    teq = jnp.where(sh.ok, analytic.shape_theta_eq(sh), jnp.nan)
    ty = _young(three_d, jnp.where(sh.ok, teq, 1.0), a)
    margin = jnp.where(sh.ok, (sh.alpha - sh.psi_tip) - _pin_angle(three_d, ty, a), jnp.nan)
    return teq, margin


def _profile(state, three_d, s0, w, D, omega, a):
    """_teq_margin at s0 (any shape: one batched shape solve)."""
    return _teq_margin(three_d, _shape(state, s0, w, D, omega), a)


def _profile_jvp(state, three_d, s0, w, D, omega, a):
    """_profile and its s0-derivatives: ((teq, margin), (dteq, dmargin))."""
    return jax.jvp(
        lambda s: _profile(state, three_d, s, w, D, omega, a), (s0,), (jnp.ones_like(s0),)
    )


def _safe(sh):
    """The shape with k of failed solves replaced by 0.5 (finite values and gradients there;
    the callers mask the result)."""
    return sh._replace(k=jnp.where(sh.ok, sh.k, 0.5))


def _x_upper_from_shape(sh, s0, w):
    """x-extent of the hair above the contact point, integral of sin psi over [s0, 1]
    (:func:`jaxhair.analytic.shape_x_extent`, closed form). Elementwise on batched shapes."""
    return analytic.shape_x_extent(_safe(sh), s0, w)


def _fields(three_d, s0, w, D, omega, a):
    """(theta_eq, pinning margin, x-extent above s0) of P1 from one (batched) shape solve."""
    sh = _shape("P1", s0, w, D, omega)
    teq, margin = _teq_margin(three_d, sh, a)
    return teq, margin, _x_upper_from_shape(sh, s0, w)


def _clearance(s0, w, D, omega, a_over_L):
    """Horizontal gap between the tip of hair n and the contact point on hair n+1, less the hair
    diameter: ``D + x(s0) - x_tip - 2a/L = D - int_{s0}^1 sin psi ds - 2a/L``. It is positive iff
    the interface leaves the tip downward (z_tip > z(s0)), i.e. the analytic shape is
    geometrically consistent and the tip does not reach the neighbour; at s0 = 0 it is the
    ``x_tip < D`` test."""
    sh = _shape("P1", s0, w, D, omega)
    return D - _x_upper_from_shape(sh, s0, w) - 2.0 * a_over_L


def _energy_from_shape(sh, s0, w, D, theta_shape):
    """F(s0) [gamma L] from a shape (:func:`jaxhair.analytic.shape_energy`, the one home of
    the corrected eq. freeEnergyExplicit); NaN where the shape solve failed. Elementwise on
    batched shapes. Checked against :func:`jaxhair.analytic.free_energy` in every
    robust-design verification."""
    f = analytic.shape_energy(_safe(sh), s0, w, D, theta_shape)
    return jnp.where(sh.ok, f, jnp.nan)


def _multisolve(res, grids, n_rounds):
    """Roots of several scalar problems at once, without gradients: ``res`` maps points of shape
    (P, n) to residuals (P, n) in one batched evaluation (no vmap, so the residual is traced
    once); row p is searched on ``grids[p]`` (sorted either way) for its first sign change, then
    each bracket is cut into n - 1 parts for ``n_rounds`` rounds and finished by regula falsi.
    Returns (x, found) of shape (P,)."""
    grids = jax.lax.stop_gradient(grids)
    P, n = grids.shape
    t = jnp.linspace(0.0, 1.0, n, dtype=grids.dtype)

    def pick(vals):
        neg = vals < 0
        ch = (neg[:, 1:] != neg[:, :-1]) & jnp.isfinite(vals[:, 1:] + vals[:, :-1])
        return jnp.argmax(ch, axis=1), jnp.any(ch, axis=1)

    def at(a, i):
        return jnp.take_along_axis(a, i[:, None], axis=1)[:, 0]

    def body(r, carry):
        lo, hi, f_lo, f_hi, found = carry
        pts = jnp.where(r == 0, grids, lo[:, None] + (hi - lo)[:, None] * t)
        vals = res(pts)
        i, ok = pick(vals)
        keep = (r > 0) & ~ok
        lo_n, hi_n = at(pts, i), at(pts, i + 1)
        f_lo_n, f_hi_n = at(vals, i), at(vals, i + 1)
        return (
            jnp.where(keep, lo, lo_n),
            jnp.where(keep, hi, hi_n),
            jnp.where(keep, f_lo, f_lo_n),
            jnp.where(keep, f_hi, f_hi_n),
            jnp.where(r == 0, ok, found),
        )

    z = jnp.zeros((P,), grids.dtype)
    init = (grids[:, 0], grids[:, -1], z, z, jnp.zeros((P,), bool))
    lo, hi, f_lo, f_hi, found = jax.lax.fori_loop(0, n_rounds + 1, body, init)
    den = f_hi - f_lo
    frac = jnp.where(den != 0, -f_lo / jnp.where(den != 0, den, 1.0), 0.5)
    x = lo + jnp.clip(frac, 0.0, 1.0) * (hi - lo)
    return jax.lax.stop_gradient(x), found


def _softmin(a, b, tau):
    return -tau * jnp.logaddexp(-a / tau, -b / tau)


def _attach(x_fixed, r_live, r_x):
    """Re-attach IFT derivatives to a root found without gradients: one Newton step whose value
    is x (r ~ 0) and whose derivative is -r_p / r_x."""
    r_x = jax.lax.stop_gradient(r_x)
    safe = jnp.abs(r_x) > 1e-300
    return jnp.where(safe, x_fixed - r_live / jnp.where(safe, r_x, 1.0), x_fixed)


def _refine(fun, lo, hi, n=8, n_rounds=12):
    """Root of ``fun`` bracketed in [lo, hi] (either order), without gradients."""
    t = jnp.linspace(0.0, 1.0, n, dtype=jnp.result_type(lo, float))
    grid = jax.lax.stop_gradient(lo + (hi - lo) * t)
    root = solve_root(fun, grid, n_rounds=n_rounds)
    return jax.lax.stop_gradient(root.x), root.found


_vectorize = vectorize  # the one vectorising helper (jaxhair.batching)
