"""Sensitivities on the analytic core: equilibria (d s0/d p), boundary points (d theta_Y/d p),
and the cusp for any tilt, 2D or 3D (see :mod:`jaxhair.design`)."""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import analytic, boundaries
from jaxhair.closed_forms import (
    young_from_anti_cassie,
)
from jaxhair.design._common import (
    _FD_STEP,
    _W_CUSP_GRID,
    DEFAULT_FOLD_TOL,
    _attach,
    _clearance,
    _fields,
    _profile,
    _refine,
    _shape,
    _shape_angle,
    _vectorize,
    _young,
)
from jaxhair.params import HairParams, Scene

__all__ = [
    "BOUNDARIES",
    "BoundarySensitivity",
    "CuspPoint",
    "EquilibriumSensitivity",
    "Partials",
    "boundary_sensitivity",
    "cusp_point",
    "equilibrium_sensitivity",
    "hair_clearance",
]

# ============================================================== equilibrium sensitivity


class EquilibriumSensitivity(NamedTuple):
    """Derivatives of the interior equilibria s0 of F(s0) (root axis last, as
    :class:`jaxhair.analytic.Equilibria`).

    Attributes:
        s0, valid, stable, pinned: as in :func:`jaxhair.analytic.equilibria`.
        dtheta_eq_ds0: d theta_eq/d s0 at the equilibrium (shape angle; > 0 is stable).
        ds0_dtheta: d s0/d theta_Y [1/rad] = (d theta_shape/d theta_Y) / (d theta_eq/d s0).
        ds0_dw, ds0_dD, ds0_domega, ds0_da_over_dy: d s0 / d(w, D, omega, a/Dy) at fixed theta_Y.
            ``ds0_domega`` is the derivative at the scene's omega (0 for an untilted scene) and
            NaN for P2; ``ds0_da_over_dy`` is 0 in 2D.
        near_fold: the equilibrium is valid but ``|dtheta_eq_ds0| < fold_tol``: the derivatives
            diverge there and are NaN.
    """

    s0: jax.Array
    valid: jax.Array
    stable: jax.Array
    pinned: jax.Array
    dtheta_eq_ds0: jax.Array
    ds0_dtheta: jax.Array
    ds0_dw: jax.Array
    ds0_dD: jax.Array
    ds0_domega: jax.Array
    ds0_da_over_dy: jax.Array
    near_fold: jax.Array


@partial(jax.jit, static_argnums=0, static_argnames=("n_scan", "max_roots"))
def equilibrium_sensitivity(
    scene: Scene,
    params: HairParams,
    fold_tol=DEFAULT_FOLD_TOL,
    *,
    n_scan: int = 64,
    max_roots: int = 4,
) -> EquilibriumSensitivity:
    """Implicit derivatives of every interior equilibrium s0(theta_Y, w, D, omega, a/Dy).

    The equilibrium condition is ``theta_eq(s0; w, D, omega) = theta_shape(theta_Y, a/Dy)``
    (Young angle in 2D, Cassie angle in 3D), so by the IFT ``d s0/d q = -g_q / g_s0`` with
    ``g_s0 = d theta_eq/d s0``. Where ``|g_s0| < fold_tol`` (default
    :data:`DEFAULT_FOLD_TOL` = 1e-3 rad per unit s0) the equilibrium is at (or within
    ~fold_tol^2 in theta of) a fold and every derivative is returned as NaN with ``near_fold``
    True. Slots without an equilibrium (``valid`` False) are NaN too. Batched like
    :func:`jaxhair.analytic.equilibria`.
    """
    eq = analytic.equilibria(scene, params, n_scan=n_scan, max_roots=max_roots)
    omega = params.omega if scene.tilted else jnp.zeros_like(jnp.asarray(params.w, float))
    th, w, D, om, a = (
        jnp.broadcast_to(jnp.asarray(x, float)[..., None], eq.s0.shape)
        for x in jnp.broadcast_arrays(
            *(jnp.asarray(v, float) for v in (params.theta, params.w, params.D, omega)),
            jnp.asarray(params.a_over_dy, float),
        )
    )
    state, three_d = scene.state, scene.three_d

    def one(s0, th_, w_, D_, om_, a_):
        s0 = jnp.where(jnp.isfinite(s0), s0, 0.5)

        def teq(x, ww, dd, oo):
            sh = _shape(state, x, ww, dd, oo)
            return analytic.shape_theta_eq(sh)

        g = jax.jacfwd(teq, argnums=(0, 1, 2, 3))(s0, w_, D_, om_)
        c_th, c_a = jax.jacfwd(lambda t, aa: _shape_angle(three_d, t, aa), argnums=(0, 1))(th_, a_)
        return g, c_th, c_a

    (g_s, g_w, g_D, g_om), c_th, c_a = _vectorize(one, eq.s0, th, w, D, om, a)
    near = eq.valid & (jnp.abs(g_s) < fold_tol)
    bad = near | ~eq.valid
    inv = jnp.where(bad, jnp.nan, 1.0 / jnp.where(bad, 1.0, g_s))
    ds0_domega = -g_om * inv if state == "P1" else jnp.full_like(inv, jnp.nan)
    return EquilibriumSensitivity(
        s0=eq.s0,
        valid=eq.valid,
        stable=eq.stable,
        pinned=eq.pinned,
        dtheta_eq_ds0=jnp.where(eq.valid, g_s, jnp.nan),
        ds0_dtheta=c_th * inv,
        ds0_dw=-g_w * inv,
        ds0_dD=-g_D * inv,
        ds0_domega=ds0_domega,
        ds0_da_over_dy=c_a * inv,
        near_fold=near,
    )


# ============================================================== boundary sensitivity


class Partials(NamedTuple):
    """Partial derivatives of one quantity in the curve parameter ``at`` (w, or s0 for the
    depinning curve; NaN for the cusp) and in D, omega, a/Dy."""

    at: jax.Array
    D: jax.Array
    omega: jax.Array
    a_over_dy: jax.Array


class BoundarySensitivity(NamedTuple):
    """A boundary point and its derivatives.

    Attributes:
        theta: Young angle of the boundary [rad]. w, s0: the point's flexibility and contact point.
        valid: the boundary exists there (as in :mod:`jaxhair.boundaries`).
        dtheta: :class:`Partials` of theta.
        dsolved: :class:`Partials` of the unknown the boundary solves for: s0 at the fold, w on the
            depinning curve and at the cusp (zero for the collapse and U -> C lines).
        denominator: the IFT denominator of that root (fold: d^2 theta_eq/d s0^2; depinning/cusp:
            d(pinning margin)/d w), NaN where there is no root.
        singular: ``|denominator| < tol``: the boundary point is degenerate (e.g. the fold merging
            with the critical point) and all derivatives are NaN.
    """

    theta: jax.Array
    w: jax.Array
    s0: jax.Array
    valid: jax.Array
    dtheta: Partials
    dsolved: Partials
    denominator: jax.Array
    singular: jax.Array


BOUNDARIES = ("fold", "collapse", "depinning", "cusp", "unzip")


def boundary_sensitivity(
    scene: Scene, boundary: str, at, D, omega=0.0, a_over_dy=0.0, *, tol=1e-6
) -> BoundarySensitivity:
    """Derivatives of a phase-boundary point by the IFT.

    Args:
        scene: a P1 scene (``"unzip"``: P2). ``scene.three_d`` selects the Cassie mapping; omega
            is always live (derivatives at omega = 0 are meaningful for an untilted scene).
        boundary: ``"fold"`` (P1 -> F, theta = max_s0 theta_eq; ``at`` = w), ``"collapse"``
            (s0 -> 0; ``at`` = w), ``"depinning"`` (``at`` = s0 in [0, 1); the w is solved),
            ``"cusp"`` (``at`` ignored; depinning at s0 = 0 with w solved), ``"unzip"`` (U -> C;
            ``at`` = w).
        at: 1D array (or scalar) of the curve parameter. D, omega, a_over_dy: scalars.
        tol: singularity threshold on the IFT denominator.

    Values come from the solvers in :mod:`jaxhair.boundaries` (the cusp from
    :func:`cusp_point`); derivatives from explicit IFT formulas. At the fold the envelope theorem
    gives d theta/d q = d theta_eq/d q at fixed s0 (the fold's own s0-derivative, ``dsolved``,
    diverges where d^2 theta_eq/d s0^2 -> 0).
    """
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary = {boundary!r} is not allowed; allowed values are {BOUNDARIES}")
    if (boundary == "unzip") != (scene.state == "P2"):
        raise ValueError(
            f"boundary {boundary!r} needs state {'P2' if boundary == 'unzip' else 'P1'}"
        )
    at = jnp.atleast_1d(jnp.asarray(at, float))
    args = tuple(jnp.asarray(x, float) for x in (D, omega, a_over_dy))
    return _boundary_sensitivity(scene.three_d, boundary, at, *args, tol)


@partial(jax.jit, static_argnums=(0, 1))
def _boundary_sensitivity(three_d, boundary, at, D, omega, a, tol):
    nan = jnp.full_like(at, jnp.nan)
    zero = jnp.zeros_like(at)
    sc = Scene("P2" if boundary == "unzip" else "P1", tilted=boundary != "unzip", three_d=three_d)

    def teq_y(s0, w, D_, om, a_):  # Young angle whose shape angle is theta_eq(s0)
        sh = _shape("P1", s0, w, D_, om)
        return _young(three_d, analytic.shape_theta_eq(sh), a_)

    def young_and_margin(s0, w, D_, om, a_):  # one shape solve
        t, m = _profile("P1", three_d, s0, w, D_, om, a_)
        return _young(three_d, t, a_), m

    def young_and_slope(s0, w, D_, om, a_):  # one batched solve; slope by central difference
        h = _FD_STEP
        pts = jnp.stack([s0, jnp.minimum(s0 + h, 1.0), jnp.maximum(s0 - h, 0.0)])
        t = _profile("P1", False, pts, w, D_, om, 0.0)[0]
        return _young(three_d, t[0], a_), (t[1] - t[2]) / (pts[1] - pts[2])

    def jac(f, *x):
        return jax.jacfwd(f, argnums=(0, 1, 2, 3, 4))(*x)

    if boundary == "fold":
        curve = boundaries.fold_curve(sc, at, D, omega, a)
        gt, gs = jax.vmap(lambda w, s0: jac(young_and_slope, s0, w, D, omega, a))(at, curve.s0)
        gt, gs = gt[1:], gs  # theta: envelope (d/d s0 = 0 at the fold); gs = d slope/d(s0, ...)
        interior = curve.s0 < 1.0
        den = jnp.where(interior, gs[0], jnp.nan)
        sing = curve.valid & interior & (jnp.abs(gs[0]) < tol)
        inv = jnp.where(interior & ~sing, -1.0 / jnp.where(sing | ~interior, 1.0, gs[0]), 0.0)
        dth = Partials(*gt)
        dsol = Partials(gs[1] * inv, gs[2] * inv, gs[3] * inv, gs[4] * inv)
        theta, w_, s0 = curve.theta, at, curve.s0
        valid = curve.valid
    elif boundary == "collapse":
        curve = boundaries.collapse_curve(sc, at, D, omega, a)
        gt = jax.vmap(lambda w: jax.grad(teq_y, argnums=(1, 2, 3, 4))(0.0 * w, w, D, omega, a))(at)
        dth, dsol = Partials(*gt), Partials(zero, zero, zero, zero)
        theta, w_, s0, valid = curve.theta, at, zero, curve.valid
        den, sing = nan, jnp.zeros_like(valid)
    elif boundary in ("depinning", "cusp"):
        if boundary == "depinning":
            curve = boundaries.depinning_curve(sc, at, D, omega, a)
            theta, w_, s0, valid = curve.theta, curve.w, at, curve.valid
        else:
            cp = _cusp_scalar(three_d, D, omega, a, 0.0)
            theta, w_, valid = (jnp.broadcast_to(x, at.shape) for x in (cp.theta, cp.w, cp.valid))
            s0 = zero

        gt, gm = jax.vmap(lambda s0_, w: jac(young_and_margin, s0_, w, D, omega, a))(
            s0, jnp.where(valid, w_, 1.0)
        )
        den = jnp.where(valid, gm[1], jnp.nan)
        sing = valid & (jnp.abs(gm[1]) < tol)
        inv = -1.0 / jnp.where(sing | ~valid, 1.0, gm[1])
        dw = [gm[i] * inv for i in (0, 2, 3, 4)]  # dw/d(s0, D, omega, a)
        dth = Partials(*[gt[i] + gt[1] * dwi for i, dwi in zip((0, 2, 3, 4), dw, strict=True)])
        dsol = Partials(*dw)
        if boundary == "cusp":
            dth, dsol = dth._replace(at=nan), dsol._replace(at=nan)
    else:  # unzip, P2: theta_pin = pi/2 - psi_tip(s0 = 0), D-independent
        curve = boundaries.unzip_collapse_curve(sc, at, a)

        def th_unzip(w, a_):
            sh = _shape("P2", 0.0 * w, w, 3.0, 0.0)
            tp = 0.5 * jnp.pi - sh.psi_tip
            return young_from_anti_cassie(tp, a_) if three_d else tp

        g = jax.vmap(lambda w: jax.grad(th_unzip, argnums=(0, 1))(w, a))(at)
        dth = Partials(g[0], zero, nan, g[1] if three_d else zero)
        dsol = Partials(zero, zero, zero, zero)
        theta, w_, s0, valid = curve.theta, at, zero, curve.valid
        den, sing = nan, jnp.zeros_like(valid)

    def mask(x):
        return jnp.where(valid & ~sing, x, jnp.nan)

    return BoundarySensitivity(
        theta=theta,
        w=w_,
        s0=s0,
        valid=valid,
        dtheta=Partials(*map(mask, dth)),
        dsolved=Partials(*map(mask, dsol)),
        denominator=den,
        singular=sing,
    )


# ============================================================== the cusp, any tilt, 2D or 3D


class CuspPoint(NamedTuple):
    """The cusp (depinning at s0 = 0): Young angle ``theta`` [rad], ``w``, the shape angle
    ``theta_shape`` (Cassie angle in 3D), the tip clearance at the cusp configuration
    (:func:`hair_clearance` at s0 = 0) and ``valid``."""

    theta: jax.Array
    w: jax.Array
    theta_shape: jax.Array
    clearance: jax.Array
    valid: jax.Array


def _cusp_scalar(three_d, D, omega, a, a_over_L):
    dtype = jnp.result_type(D, float)
    sg = jax.lax.stop_gradient
    Ds, oms, as_ = sg(D), sg(omega), sg(a)

    def m(w):
        return _profile("P1", three_d, jnp.zeros_like(w), w, Ds, oms, as_)[1]

    w_lo, w_hi, n = _W_CUSP_GRID
    grid = jnp.geomspace(w_lo, w_hi, n, dtype=dtype)
    vals = m(grid)
    # depinned (+) at small w, pinned (-) above: the first + -> - change is the cusp
    down = (vals[:-1] >= 0) & (vals[1:] < 0) & jnp.isfinite(vals[:-1] + vals[1:])
    i = jnp.argmax(down)
    found = jnp.any(down)
    w_c, ok = _refine(m, grid[i], grid[i + 1], n=8, n_rounds=14)
    # one live batched solve at w_c and w_c +- h (the latter without gradients, for central
    # differences in w), then first-order re-attachment (IFT) of the root
    h = _FD_STEP * w_c
    wp = jnp.stack([w_c, w_c + h, w_c - h])
    t_l, m_l, x_l = _fields(three_d, jnp.zeros_like(wp), wp, D, omega, a)
    dt, dm, dx = (sg((f[1] - f[2]) / (2.0 * h)) for f in (t_l, m_l, x_l))
    w_live = _attach(w_c, m_l[0], dm)
    dw = w_live - w_c
    t_shape = t_l[0] + dt * dw
    theta = _young(three_d, t_shape, a)
    clear = D - (x_l[0] + dx * dw) - 2.0 * a_over_L
    valid = found & ok & jnp.isfinite(theta)
    return CuspPoint(theta, w_live, t_shape, clear, valid)


@partial(jax.jit, static_argnums=0)
def cusp_point(scene: Scene, D, omega=0.0, a_over_dy=0.0, a_over_L=0.0) -> CuspPoint:
    """The cusp of the P1 -> C boundary for any tilt, in 2D or 3D: the w at which the tip of the
    s0 = 0 configuration is exactly at the Gibbs pinning limit, ``alpha - psi_tip =
    theta_pin(theta_Y)`` with ``theta_eq(0; w) = theta_shape(theta_Y)``; theta there is the lowest
    Young angle with a metastable P1 (checked against the boundary curves for omega in [-25, 15]
    deg, D = 1, 2). Equals :func:`jaxhair.closed_forms.cusp` for vertical 2D hairs and the s0 = 0
    point of :func:`jaxhair.boundaries.depinning_curve`; unlike the latter, in 3D the inverse
    Cassie map is clamped at theta_Y = 0 so a cusp close to theta_Y = 0 is still found.
    Differentiable (IFT) in D, omega, a/Dy. ``omega`` is used whatever ``scene.tilted`` says.
    ``a_over_L`` (hair radius over L) only enters the clearance. Broadcasts over its inputs."""
    return _vectorize(
        lambda d, o, a, aL: _cusp_scalar(scene.three_d, d, o, a, aL), D, omega, a_over_dy, a_over_L
    )


@jax.jit
def hair_clearance(s0, w, D, omega=0.0, a_over_L=0.0):
    """Clearance ``D - int_{s0}^1 sin psi ds - 2a/L`` [L] between the tip of hair n and the contact
    point on hair n+1 of the P1 shape (positive iff the configuration is geometrically possible and
    the tip does not reach the neighbour; at s0 = 0 this is the ``x_tip < D`` test). Simpson rule
    on 65 points; differentiable. Broadcasts."""
    return _vectorize(_clearance, s0, w, D, omega, a_over_L)
