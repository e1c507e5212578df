"""Derivatives of solutions and design problems on the analytic core (singlet P1).

Everything here is built on the exact fixed-s0 shape (:mod:`jaxhair.analytic`) and differentiates
by the implicit function theorem (IFT): a root ``x(p)`` of a residual ``r(x; p) = 0`` has
``dx/dp = -r_p / r_x``. Where the denominator ``r_x`` vanishes (a fold) the derivative diverges;
the functions below detect this and return a flag and NaN instead of a huge number.

Angles are radians, lengths in the hair length L; 3D scenes use the Cassie angle in the shape and
the anti-Cassie angle in the pinning test (paper eqs. hairCassie, hairantiCassie) and report Young
angles theta_Y. Only the singlet P1 is designed; of the doublet, the U -> C line is covered by
:func:`boundary_sensitivity`.

How derivatives are formed: roots are located without gradients (the bracketed solvers of
:mod:`jaxhair.boundaries` and :mod:`jaxhair.roots`, or a batched multisection here), then
re-attached to the parameters by one IFT step ``x - r(x; p) / r_x`` (value unchanged, derivative
``-r_p / r_x``) or, at stationary points (folds), by the envelope theorem. Partials of theta_eq
and of the pinning margin come from forward-mode autodiff through the exact shape. Where an
s0-derivative only serves as an IFT denominator (inside the design objectives), or a second
derivative is needed (the fold's own s0), it is a central difference with step 1e-5 of exact
values or exact first derivatives (~1e-9 relative); this keeps compile times down.

Sensitivities
-------------
* :func:`equilibrium_sensitivity` -- at each equilibrium s0 of F(s0): ``d s0/d theta_Y =
  (d theta_shape/d theta_Y) / (d theta_eq/d s0)`` and ``d s0/d(w, D, omega, a/Dy)``. At a fold of
  theta_eq(s0) (``|d theta_eq/d s0| < fold_tol``) these diverge: ``near_fold`` is set and the
  derivatives are NaN.
* :func:`boundary_sensitivity` -- the Young angle of a boundary point and its derivatives in the
  curve parameter (``at``: w, or s0 on the depinning curve) and in D, omega, a/Dy, for the fold
  (P1 -> F), s0 -> 0 collapse, depinning, cusp and U -> C; ``singular`` where the IFT denominator
  of the boundary's own root vanishes.

Design problems (each result carries a fresh forward verification at the optimum: analytic
equilibria and sweep verdicts, and a discrete solve, jaxhair.minimise at N = 128 + the Hessian of
jaxhair.implicit)
-----------------------------------------------------------------------------------------------
* :func:`p1_window` -- at a design (w, D, omega) and material theta_Y: the lower and upper Young
  angles of the P1 metastability window around theta_Y, the signed soft-min margin, the energy
  barrier P1 -> C and the clearance between neighbouring hairs.
* :func:`robust_suspension` -- optax (Adam) maximisation of the margin (plus an optional barrier
  term) over hair length (w = L/lambda), spacing D and tilt omega.
* :func:`most_hydrophilic` -- optax minimisation of the cusp Young angle (the lowest theta_Y with a
  metastable P1) over D and tilt, subject to neighbouring hairs not touching, 2D and 3D.
* :func:`cusp_point` -- the cusp for any tilt, 2D or 3D (depinning at s0 = 0).
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxhair import analytic, boundaries, discrete, implicit, minimise, sweep
from jaxhair.closed_forms import (
    anti_cassie_angle,
    cassie_angle,
    cusp,
    young_from_anti_cassie,
    young_from_cassie,
)
from jaxhair.elliptic import ellipe, ellipeinc, ellipj
from jaxhair.params import HairParams, Scene
from jaxhair.roots import solve_root

__all__ = [
    "DEFAULT_FOLD_TOL",
    "BoundarySensitivity",
    "CuspPoint",
    "EquilibriumSensitivity",
    "HydrophilicDesign",
    "P1Window",
    "Partials",
    "RobustDesign",
    "boundary_sensitivity",
    "cusp_point",
    "equilibrium_sensitivity",
    "hair_clearance",
    "most_hydrophilic",
    "p1_window",
    "robust_suspension",
]

DEFAULT_FOLD_TOL = 1e-3
"""Default threshold on |d theta_eq/d s0| [rad per unit s0/L] below which an equilibrium counts
as at a fold (its s0-derivatives are then at least 1/fold_tol = 1000 L/rad and are returned as
NaN with ``near_fold``)."""

DEG = math.pi / 180.0
_W_CUSP_GRID = (0.05, 18.0, 48)  # geomspace for the depinning root in w at s0 = 0 (u < 18.7)
_N_PROFILE = 65  # Simpson points for the hair's x-extent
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
    """Young angle from the shape angle; in 3D the inverse Cassie map, clamped to theta_Y = 0
    below the smallest reachable Cassie angle (where the anti-Cassie pinning angle is 0, so the
    tip is never pinned: the clamp keeps residuals finite and continuous)."""
    if not three_d:
        return theta_shape
    t_min = cassie_angle(jnp.zeros_like(theta_shape), a) + 1e-9
    y = young_from_cassie(jnp.maximum(theta_shape, t_min), a)
    return jnp.where(theta_shape > t_min, y, 0.0)


def _teq_margin(three_d, sh, a):
    """(theta_eq in the shape angle, pinning margin (alpha - psi_tip) - theta_pin(theta_Y(s0)))
    from a shape; NaN where the shape solve failed. The margin is < 0 where the tip is pinned."""
    teq = jnp.where(sh.ok, jnp.pi - sh.alpha + sh.psi0, jnp.nan)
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


def _simpson_weights(n, dtype):
    wts = np.ones(n)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    return jnp.asarray(wts / 3.0, dtype)


def _x_upper_from_shape(sh, s0, w):
    """x-extent of the hair above the contact point, integral of sin psi over [s0, 1], from the
    upper-segment elastica cos((alpha - psi(s))/2) = k cd(w (1 - s) | k^2) (Simpson, 65 points).
    Works elementwise on batched shapes."""
    return _upper_profile(sh, s0, w)[0]


def _upper_profile(sh, s0, w):
    """(x-extent above s0, sn and cn of w (1 - s0)): one ellipj call serves the clearance and
    the free energy."""
    dtype = jnp.result_type(s0, w, float)
    t = jnp.linspace(0.0, 1.0, _N_PROFILE, dtype=dtype)
    ex = lambda x: jnp.asarray(x)[..., None]  # noqa: E731
    s = ex(s0) + (1.0 - ex(s0)) * t
    k = ex(jnp.where(sh.ok, sh.k, 0.5))
    sn, cn, dn, _ = ellipj(ex(w) * (1.0 - s), k**2)
    psi = ex(sh.alpha) - 2.0 * jnp.arccos(jnp.clip(k * cn / dn, -1.0, 1.0))
    h = (1.0 - jnp.asarray(s0)) / (_N_PROFILE - 1)
    x = h * jnp.sum(_simpson_weights(_N_PROFILE, dtype) * jnp.sin(psi), axis=-1)
    return x, sn[..., 0], cn[..., 0]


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


def _energy_from_shape(sh, s0, w, D, theta_shape, sn_cn=None):
    """F(s0) [gamma L] of the corrected paper eq. freeEnergyExplicit (PHYSICS.md) from a shape:
    cos(alpha - psi_tip) - s0 cos(alpha - psi0) - (1 - s0)(cos theta + 2)
    + (4/w)[E(k) - E(chi0|k)] - D (1 - sin alpha), sin chi0 = cd(w (1 - s0)); chi0 is taken as
    atan2(cn, k' sn). Elementwise on batched shapes; ``sn_cn`` may pass sn, cn of w (1 - s0)
    already computed. Checked against :func:`jaxhair.analytic.free_energy` in every
    robust-design verification."""
    m = jnp.where(sh.ok, sh.k, 0.5) ** 2
    sn, cn = ellipj(w * (1.0 - s0), m)[:2] if sn_cn is None else sn_cn
    chi0 = jnp.arctan2(cn, jnp.sqrt(1.0 - m) * sn)
    f = (
        jnp.cos(sh.alpha - sh.psi_tip)
        - s0 * jnp.cos(sh.alpha - sh.psi0)
        - (1.0 - s0) * (jnp.cos(theta_shape) + 2.0)
        + (4.0 / w) * (ellipe(m) - ellipeinc(chi0, m))
        - D * (1.0 - jnp.sin(sh.alpha))
    )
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


def _vectorize(fun, *args):
    args = jnp.broadcast_arrays(*[jnp.asarray(a, dtype=jnp.result_type(float)) for a in args])
    shape = args[0].shape
    flat = [a.reshape(-1) for a in args]
    out = jax.vmap(fun)(*flat)
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), out)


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
            return jnp.pi - sh.alpha + sh.psi0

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
        return _young(three_d, jnp.pi - sh.alpha + sh.psi0, a_)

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


# ============================================================== the P1 window at a design


class P1Window(NamedTuple):
    """Metastability window of the singlet around a Young angle theta_Y at a design (w, D, omega).

    The P1 at theta_Y is the first upward crossing s_star of theta_eq(s0) = theta_shape (stable,
    eq. stabilityYoung). Following its branch down in s0, it ends at ``s_lo``: the last depinning
    point below s_star (tip pinning lost, eq. depin), a local minimum of theta_eq (lower fold), or
    s0 = 0 (collapse); up in s0 at ``s_hi``: the fold (max of theta_eq, P1 -> F), a depinning point,
    or s0 = 1 (F). theta_lo/theta_hi are the Young angles at these ends: the P1 boundaries crossed
    by changing the material at this design.

    Attributes:
        theta_lo, theta_hi: lower and upper boundary Young angles [rad].
        lo_kind: 0 collapse (s0 -> 0), 1 depinning, 2 lower fold.
        hi_kind: 0 fold (P1 -> F), 1 depinning, 2 F end (s0 -> 1).
        s_star, s_lo, s_hi: contact points of the P1 and of the two ends.
        exists: a stable, pinned P1 exists at theta_Y.
        margin_lo, margin_hi: theta_Y - theta_lo and theta_hi - theta_Y [rad].
        margin: signed soft-min distance [rad] to the nearest boundary,
            ``-tau log(exp(-margin_lo/tau) + exp(-margin_hi/tau))`` (<= min, within tau log 2)
            when the P1 exists; when it does not, a negative distance: theta_Y - theta_eq_min
            (below every equilibrium), theta_eq_max - theta_Y (above the fold), or minus the
            pinning margin at s_star (equilibrium exists but depinned).
        barrier: F(s_lo) - F(s_star) [gamma L; gamma Dy L in 3D]: the free-energy barrier from P1
            to the end of its branch on the way to C. F(s0) decreases on [0, s_star] (theta_eq <
            theta there), so this is the maximum of F between P1 and where the reduced path
            reaches C (s0 = 0, or the depinning point, past which nothing holds the interface).
        clearance: :func:`hair_clearance` at s_star (tip of hair n to hair n+1, less 2a/L).
    """

    theta_lo: jax.Array
    theta_hi: jax.Array
    lo_kind: jax.Array
    hi_kind: jax.Array
    s_star: jax.Array
    s_lo: jax.Array
    s_hi: jax.Array
    exists: jax.Array
    margin_lo: jax.Array
    margin_hi: jax.Array
    margin: jax.Array
    barrier: jax.Array
    clearance: jax.Array


def _window_scalar(three_d, n_scan, theta_y, w, D, omega, a, a_over_L, tau):
    dtype = jnp.result_type(w, float)
    sg = jax.lax.stop_gradient
    th_s_live = _shape_angle(three_d, theta_y, a)
    ths, ws, Ds, oms, as_ = (sg(x) for x in (th_s_live, w, D, omega, a))

    # ---- scan and the P1 itself (first upward crossing of theta_eq = theta_shape)
    grid = jnp.linspace(0.0, 1.0, n_scan + 1, dtype=dtype)
    teq_g = _shape("P1", grid, ws, Ds, oms)
    teq_g = jnp.where(teq_g.ok, jnp.pi - teq_g.alpha + teq_g.psi0, jnp.nan)
    v = teq_g - ths
    fin = jnp.isfinite(v[:-1] + v[1:])
    up = (v[:-1] < 0) & (v[1:] >= 0) & fin
    has_up = jnp.any(up)
    i = jnp.argmax(up)

    # ---- one batched multisection (no derivatives: the slope is a central difference):
    # P0 the P1 itself in its cell [g_i, g_i+1]; P1/P2 margin/slope roots below the cell
    # (grids run downward, so the first change is the last one); P3/P4 margin/slope above the
    # cell; P5/P6 margin/slope inside the cell (classified against s_star afterwards).
    n_sub = 13
    t = jnp.linspace(0.0, 1.0, n_sub, dtype=dtype)
    g_lo, g_hi = grid[i], grid[i + 1]
    below = g_lo * (1.0 - t)
    above = g_hi + (1.0 - 1e-7 - g_hi) * t
    cell = g_lo + (g_hi - g_lo) * t
    grids = jnp.stack([cell, below, below, above, above, cell, cell])
    kind = jnp.array([0, 1, 2, 1, 2, 1, 2])[:, None]  # 0 theta_eq - theta, 1 margin, 2 slope
    hs = 1e-6

    def res(pts):
        p_up, p_dn = jnp.minimum(pts + hs, 1.0), jnp.maximum(pts - hs, 0.0)
        teq, m = _profile(
            "P1", three_d, jnp.concatenate([pts, p_up, p_dn], axis=1), ws, Ds, oms, as_
        )
        n = pts.shape[1]
        slope = (teq[:, n : 2 * n] - teq[:, 2 * n :]) / (p_up - p_dn)
        return jnp.where(kind == 0, teq[:, :n] - ths, jnp.where(kind == 1, m[:, :n], slope))

    xs, found = _multisolve(res, grids, n_rounds=8)
    s_star = xs[0]
    in_dep, in_fold = xs[5], xs[6]
    f_in_dep, f_in_fold = found[5], found[6]
    # a root inside the P1's own cell is nearer to s_star than any outside it
    dep_below, dep_above = f_in_dep & (in_dep < s_star), f_in_dep & (in_dep > s_star)
    fold_below, fold_above = f_in_fold & (in_fold < s_star), f_in_fold & (in_fold > s_star)
    f_dep_lo, dep_lo = dep_below | found[1], jnp.where(dep_below, in_dep, xs[1])
    f_fold_lo, fold_lo = fold_below | found[2], jnp.where(fold_below, in_fold, xs[2])
    f_dep_hi, dep_hi = dep_above | found[3], jnp.where(dep_above, in_dep, xs[3])
    f_fold_hi, fold_hi = fold_above | found[4], jnp.where(fold_above, in_fold, xs[4])

    s_dep_lo = jnp.where(f_dep_lo, dep_lo, 0.0)
    s_fold_lo = jnp.where(f_fold_lo, fold_lo, 0.0)
    lo_is_dep = f_dep_lo & (s_dep_lo >= s_fold_lo)
    lo_is_fold = f_fold_lo & ~lo_is_dep
    s_lo = jnp.where(lo_is_dep, s_dep_lo, jnp.where(lo_is_fold, s_fold_lo, 0.0))
    lo_kind = jnp.where(lo_is_dep, 1, jnp.where(lo_is_fold, 2, 0))

    s_dep_hi = jnp.where(f_dep_hi, dep_hi, 1.0)
    s_fold_hi = jnp.where(f_fold_hi, fold_hi, 1.0)
    hi_is_dep = f_dep_hi & (s_dep_hi < s_fold_hi)
    hi_is_fold = f_fold_hi & ~hi_is_dep
    s_hi = jnp.where(hi_is_dep, s_dep_hi, jnp.where(hi_is_fold, s_fold_hi, 1.0))
    hi_kind = jnp.where(hi_is_dep, 1, jnp.where(hi_is_fold, 0, 2))

    t_fin = jnp.where(jnp.isfinite(teq_g), teq_g, jnp.nan)
    s_max = grid[jnp.nanargmax(t_fin)]
    s_min = grid[jnp.nanargmin(t_fin)]

    # ---- one live batched solve: the five points, plus s_star, s_lo, s_hi +- h (central
    # differences in s0, without gradients); then first-order re-attachment: roots by the IFT,
    # folds by the envelope theorem
    h = _FD_STEP
    three = jnp.stack([s_star, s_lo, s_hi])
    up_, dn_ = jnp.minimum(three + h, 1.0), jnp.maximum(three - h, 0.0)
    pts_l = jnp.concatenate([jnp.stack([s_star, s_lo, s_hi, s_max, s_min]), up_, dn_])
    sh_l = _shape("P1", pts_l, w, D, omega)
    t_l, m_l = _teq_margin(three_d, sh_l, a)
    sel = jnp.array([0, 5, 8, 1])  # s_star, s_star +- h (clearance), s_lo (energy)
    x_l, sn_l, cn_l = _upper_profile(jax.tree_util.tree_map(lambda x: x[sel], sh_l), pts_l[sel], w)
    span = up_ - dn_
    dt_sg = sg((t_l[5:8] - t_l[8:11]) / span)
    dm_sg = sg((m_l[5:8] - m_l[8:11]) / span)
    dx_star = sg((x_l[1] - x_l[2]) / span[0])
    s_star_l = _attach(s_star, t_l[0] - th_s_live, dt_sg[0])
    s_lo_l = jnp.where(lo_is_dep, _attach(s_lo, m_l[1], dm_sg[1]), s_lo)
    s_hi_l = jnp.where(hi_is_dep, _attach(s_hi, m_l[2], dm_sg[2]), s_hi)
    t_lo = t_l[1] + dt_sg[1] * (s_lo_l - s_lo)
    t_hi = t_l[2] + dt_sg[2] * (s_hi_l - s_hi)
    y = _young(three_d, jnp.stack([t_lo, t_hi, t_l[3], t_l[4]]), a)
    theta_lo, theta_hi = y[0], y[1]
    m_lo = theta_y - theta_lo
    m_hi = theta_hi - theta_y
    d_star = s_star_l - s_star
    m_star = m_l[0] + dm_sg[0] * d_star
    exists = has_up & (m_star < 0)

    # ---- signed distance where the P1 does not exist
    all_below = jnp.all(jnp.where(jnp.isfinite(v), v < 0, True))  # theta above every theta_eq
    margin_none = jnp.where(has_up, -m_star, jnp.where(all_below, y[2] - theta_y, theta_y - y[3]))
    margin = jnp.where(exists, _softmin(m_lo, m_hi, tau), margin_none)

    # ---- energy barrier (dF/ds0 = cos theta - cos theta_eq: zero at s_star) and clearance
    sel = jnp.array([0, 3])  # rows of the profile: s_star, s_lo
    f = _energy_from_shape(
        jax.tree_util.tree_map(lambda x: x[:2], sh_l),
        pts_l[:2],
        w,
        D,
        th_s_live,
        (sn_l[sel], cn_l[sel]),
    )
    f_lo = f[1] + sg(jnp.cos(ths) - jnp.cos(t_l[1])) * (s_lo_l - s_lo)
    barrier = jnp.where(exists, f_lo - f[0], 0.0)
    clearance = D - (x_l[0] + dx_star * d_star) - 2.0 * a_over_L
    return P1Window(
        theta_lo=theta_lo,
        theta_hi=theta_hi,
        lo_kind=lo_kind,
        hi_kind=hi_kind,
        s_star=s_star_l,
        s_lo=s_lo_l,
        s_hi=s_hi_l,
        exists=exists,
        margin_lo=m_lo,
        margin_hi=m_hi,
        margin=margin,
        barrier=barrier,
        clearance=clearance,
    )


@partial(jax.jit, static_argnames=("three_d", "n_scan"))
def p1_window(
    theta_y, w, D, omega=0.0, a_over_dy=0.0, a_over_L=0.0, *, tau=DEG, three_d=False, n_scan=64
) -> P1Window:
    """The P1 metastability window around ``theta_y`` at the design (w, D, omega) (see
    :class:`P1Window`). Inputs broadcast; every output is differentiable (IFT) in theta_y, w, D,
    omega, a/Dy, a/L. ``tau`` [rad] is the soft-min width of ``margin``. The window is read along
    the P1's own branch of theta_eq(s0): boundaries are exact roots (depinning) or stationary
    points (folds) of the analytic solution, refined from an ``n_scan``-interval scan."""
    return _vectorize(
        lambda *x: _window_scalar(three_d, n_scan, *x),
        theta_y,
        w,
        D,
        omega,
        a_over_dy,
        a_over_L,
        tau,
    )


# ============================================================== forward verification (host)


def _polyline(state, s0, w, D, omega, n=801):
    s = jnp.linspace(0.0, 1.0, n)
    p = HairParams(theta=0.0, w=jnp.asarray(w), D=jnp.asarray(D), omega=jnp.asarray(omega))
    psi = analytic.psi_profile(_tscene(state), p, s0, s)
    x, z = analytic.hair_curve(psi, s)
    return np.asarray(x), np.asarray(z)


def _segment_distance(p, q):
    """Minimum distance between two polylines p, q (arrays (n, 2)), by point-segment distances."""

    def point_seg(pts, a, b):
        ab = b - a
        t = np.clip(
            ((pts[:, None, :] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1
        )
        proj = a + t[..., None] * ab
        return np.sqrt(((pts[:, None, :] - proj) ** 2).sum(-1)).min()

    return min(point_seg(p, q[:-1], q[1:]), point_seg(q, p[:-1], p[1:]))


def _hair_gap(s0, w, D, omega):
    """Minimum distance between hair n and hair n+1 (its copy shifted by D) of the P1 shape, and
    whether the tip lies above the contact point (geometric consistency)."""
    x, z = _polyline("P1", s0, w, D, omega)
    p = np.stack([x, z], 1)
    q = p + np.array([D, 0.0])
    i0 = int(round(float(s0) * (len(x) - 1)))
    return float(_segment_distance(p, q)), bool(z[-1] > z[i0]), float(z.min())


_N_VERIFY_W = 15  # verdict rows (w around the design, the middle one exactly at it)
_N_VERIFY_THETA = 5


def _verdict(three_d, thetas, ws, D, omega, a):
    """Fresh analytic verdict on a (15 w) x (5 theta) grid; shapes fixed so it compiles once."""
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(
        theta=jnp.asarray(thetas, float),
        w=jnp.asarray(ws, float),
        D=jnp.asarray(D, float),
        omega=jnp.asarray(omega, float),
        a_over_dy=jnp.asarray(a, float),
    )
    return sweep.analytic_verdict_grid(sc, p, n_s0=513)


def _stable_pinned(three_d, theta, w, D, omega, a):
    """Stable, pinned equilibria s0 (analytic.equilibria, through equilibrium_sensitivity so the
    compiled scalar call is shared)."""
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(*(jnp.asarray(x, float) for x in (theta, w, D, omega, a)))
    eq = equilibrium_sensitivity(sc, p)
    good = np.asarray(eq.stable & eq.pinned)
    return np.asarray(eq.s0)[good]


_DISCRETE_N = 128  # segments of the verification mesh (O(h^2) errors, see below)
# accepted discretisation shift of the equilibrium, in the shape angle: |d theta_eq/d s0| x
# |s0_discrete - s0_analytic| [rad]. Half the 0.5 deg offset from the cusp at which the cusp
# designs are checked, so the discrete P1 is on the same side of the boundary; measured
# 1e-5 - 1.2e-3 rad at N = 128 (4x less than at N = 64; largest for floppy, strongly tilted
# hairs: 2D w = 3.4, omega = -27 deg: 1.0e-3; 3D w = 12.2, omega = -26.6 deg: 1.2e-3).
_DISCRETE_THETA_TOL = 0.25 * DEG
_DISCRETE_OPTIONS = minimise.SolverOptions(hessian_check="none")  # Hessian checked below


@partial(jax.jit, static_argnums=(0, 1))
def _discrete_solve(scene, mesh, params, s_ref):
    """Start from the analytic shape at s_ref, minimise_point, implicit.solution: one executable
    (one compilation per scene)."""

    def psi_fn(s):
        return analytic.psi_profile(scene, params, s_ref, s)

    y0 = discrete.initial_guess(scene, params, mesh, s_ref, psi_fn=psi_fn)
    return implicit.minimise_differentiable(scene, params, mesh, y0, options=_DISCRETE_OPTIONS)


def _discrete_check(three_d, theta_y, w, D, omega, a, s_ref):
    """Fresh discrete forward solve at a design point: jaxhair.minimise.minimise_point (N = 128,
    started from the analytic shape at ``s_ref``), then the dense Hessian of
    jaxhair.implicit.solution (one jitted call of jaxhair.implicit.minimise_differentiable). The
    check passes when the minimiser converged to an interior P1 with pinned tip, the Hessian is
    positive definite (smallest eigenvalue > 0: a strict local minimum, not just stationary), no
    fold flag is raised, and s0 agrees with the analytic equilibrium ``s_ref`` up to a shift
    of the equilibrium angle |d theta_eq/d s0| |s0 - s_ref| < ``_DISCRETE_THETA_TOL`` (s0 itself
    can differ by a large fraction where the P1 sits at s0 ~ 1e-3, next to the cusp)."""
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(*(jnp.asarray(x, float) for x in (theta_y, w, D, omega, a)))
    mesh = discrete.mesh(_DISCRETE_N)
    s_ref = float(s_ref)
    res, sol = _discrete_solve(sc, mesh, p, jnp.asarray(s_ref, float))
    out = {
        "discrete_N": _DISCRETE_N,
        "discrete_converged": bool(res.converged),
        "discrete_state": minimise.state_name(res.state),
        "discrete_s0": float(res.s0),
        "discrete_s0_error": abs(float(res.s0) - s_ref),
        "discrete_energy": float(res.energy),
        "discrete_pinned": bool(res.pinned),
        "discrete_eig_min": float(sol.eig_min),
        "discrete_dtheta_eq_ds0": float(sol.dtheta_eq_ds0),
        "discrete_near_fold": bool(sol.near_fold),
        "discrete_reason": implicit.implicit_reason(sol.reason),
    }
    out["discrete_theta_shift"] = abs(out["discrete_dtheta_eq_ds0"]) * out["discrete_s0_error"]
    out["discrete_ok"] = bool(
        out["discrete_converged"]
        and out["discrete_state"] == "P1"
        and out["discrete_pinned"]
        and out["discrete_eig_min"] > 0
        and not out["discrete_near_fold"]
        and out["discrete_theta_shift"] < _DISCRETE_THETA_TOL
    )
    return out


def _verify_window(three_d, theta_y, w, D, omega, a, a_over_L, win, delta=0.5 * DEG):
    """Fresh forward solve at a design: the equilibria (root search + stability + pinning) at
    theta_Y, and the sweep verdict just inside / outside both window ends (middle row of a
    15-row w grid spanning w/1.1 .. 1.1 w, i.e. exactly at the design)."""
    s_eq = _stable_pinned(three_d, theta_y, w, D, omega, a)
    s_star = float(win.s_star)
    match = len(s_eq) > 0 and float(np.min(np.abs(s_eq - s_star))) < 1e-6
    lo, hi = float(win.theta_lo), float(win.theta_hi)
    thetas = np.array([lo - delta, lo + delta, float(theta_y), hi - delta, hi + delta])
    expect = np.array([False, True, True, True, False])
    keep = (thetas > 0) & (thetas < math.pi)
    if int(win.hi_kind) == 2:  # the window ends continuously at F: P1 merges with s0 = 1
        keep[-1] = False
    ws = w * np.geomspace(1 / 1.1, 1.1, _N_VERIFY_W)
    verdict = _verdict(three_d, np.where(keep, thetas, theta_y), ws, D, omega, a)
    mid = _N_VERIFY_W // 2
    meta = np.asarray(verdict.partial_metastable)[mid]
    agree = bool(np.all((meta == expect)[keep]))
    gap, consistent, zmin = _hair_gap(s_star, w, D, omega)
    sc = Scene("P1", tilted=True, three_d=three_d)
    p = HairParams(*(jnp.asarray(x, float) for x in (theta_y, w, D, omega, a)))
    f = np.asarray(analytic.free_energy(sc, p, jnp.asarray([float(win.s_lo), s_star])))
    barrier = float(f[0] - f[1])
    return {
        "equilibria_s0_stable_pinned": s_eq.tolist(),
        "barrier_forward": barrier,
        "barrier_agrees": abs(barrier - float(win.barrier)) < 1e-8,
        "equilibrium_matches_design": bool(match),
        "verdict_thetas_deg": np.degrees(thetas).tolist(),
        "verdict_partial_metastable": meta.tolist(),
        "verdict_expected": expect.tolist(),
        "verdict_checked": keep.tolist(),
        "verdict_agrees": agree,
        "verdict_s0_at_theta_y": float(np.asarray(verdict.s0)[mid, 2]),
        "verdict_w_range_metastable_at_theta_y": bool(
            np.asarray(verdict.partial_metastable)[:, 2].all()
        ),
        "min_hair_distance": gap,
        "tip_above_contact": consistent,
        "hairs_clear": consistent and gap > 2.0 * a_over_L,
        "hair_min_z": zmin,
        **_discrete_check(three_d, theta_y, w, D, omega, a, s_star),
    }


def _discrete_cusp_check(three_d, theta_c, w_c, D, omega, a, delta, th_above, s_eq):
    """The discrete solve at the P1 just above the cusp: at the Young angle whose shape angle is
    ``delta`` above the cusp's (= theta_c + delta in 2D). In 3D near theta_Y = 0 the Cassie map
    is flat, and theta_c + delta in theta_Y would sit only ~1e-5 rad above the cusp in the shape
    angle (the analytic P1 then at s0 ~ 1e-6), below the discretisation error of any mesh."""
    if three_d:
        t_shape = float(cassie_angle(jnp.asarray(theta_c), jnp.asarray(a))) + delta
        th = float(young_from_cassie(jnp.asarray(t_shape), jnp.asarray(a)))
        s_eq = _stable_pinned(three_d, th, w_c, D, omega, a)
    else:
        th = th_above
    if not len(s_eq):
        return {"discrete_ok": False, "discrete_theta_y": th}
    # the stable, pinned root nearest s0 = 0 (the P1 born at the cusp)
    out = _discrete_check(three_d, th, w_c, D, omega, a, float(np.min(s_eq)))
    return {"discrete_theta_y": th, "discrete_s0_analytic": float(np.min(s_eq)), **out}


def _verify_cusp(three_d, theta_c, w_c, D, omega, a, a_over_L, delta=0.5 * DEG):
    """Fresh forward solve at a cusp design: a stable pinned P1 just above the cusp at w_cusp
    (equilibria); no metastable P1 just below it on a 15-point w grid w_c/3.3 .. 3.3 w_c (sweep
    verdict); the s0 = 0 point of the depinning curve equals the cusp; hairs clear."""
    th_above = theta_c + delta
    s_eq = _stable_pinned(three_d, th_above, w_c, D, omega, a)
    ws = w_c * np.geomspace(1 / 3.3, 3.3, _N_VERIFY_W)
    thetas = np.array([max(theta_c - delta, 1e-3), th_above, theta_c + 2 * delta])
    thetas = np.concatenate([thetas, theta_c + np.array([4.0, 8.0]) * delta])
    meta = np.asarray(_verdict(three_d, thetas, ws, D, omega, a).partial_metastable)
    dep = boundary_sensitivity(
        Scene("P1", tilted=True, three_d=three_d), "depinning", 0.0, D, omega, a
    )
    dep_ok = bool(np.asarray(dep.valid)[0])
    dep_theta = float(np.asarray(dep.theta)[0]) if dep_ok else float("nan")
    gap, consistent, zmin = _hair_gap(0.0, w_c, D, omega)
    closed = None
    if not three_d and omega == 0.0:
        closed = abs(float(cusp(jnp.asarray(D, float))[0]) - theta_c) < 1e-9
    # a cusp within delta of theta_Y = 0 (3D with strong tilt) leaves no Young angle below it
    below_ok = (not bool(meta[:, 0].any())) if theta_c - delta > 0 else None
    return {
        "p1_above_cusp": len(s_eq) > 0,
        "equilibria_s0_above_cusp": s_eq.tolist(),
        "verdict_w": ws.tolist(),
        "verdict_thetas_deg": np.degrees(thetas).tolist(),
        "verdict_any_metastable_per_theta": meta.any(axis=0).tolist(),
        "no_p1_below_cusp": below_ok,
        "matches_closed_form_cusp": closed,
        "depinning_curve_theta_at_s0_0": dep_theta,
        # compared in the shape angle: next to theta_Y = 0 the inverse Cassie map amplifies
        # root tolerances (theta_C - theta_C(0) ~ theta_Y^2; measured at theta_Y = 1.2e-3 rad:
        # 1.1e-4 rad apart in theta_Y, 2.5e-7 rad in theta_C); in 2D the two are the same
        "matches_depinning_curve": (not dep_ok)
        or abs(float(_shape_angle(three_d, dep_theta, a) - _shape_angle(three_d, theta_c, a)))
        < 1e-6,
        "min_hair_distance": gap,
        "tip_above_contact": consistent,
        "hair_min_z": zmin,
        "hairs_clear": consistent and gap > 2.0 * a_over_L and zmin > -1e-9,
        **_discrete_cusp_check(three_d, theta_c, w_c, D, omega, a, delta, th_above, s_eq),
    }


# ============================================================== robust suspension (optax)


class RobustDesign(NamedTuple):
    """Result of :func:`robust_suspension`.

    Attributes:
        theta_y: the material's Young angle [rad].
        w, D, omega: optimal flexibility, spacing D/L and tilt [rad]. a_over_dy: 3D a/Dy (0 in 2D).
        L, spacing: hair length and spacing [m] for the given elastocapillary length (None if
            none was given): L = w lambda, spacing = D L.
        window: :class:`P1Window` at the optimum.
        objective: final objective (margin + barrier_weight * barrier - penalty) [rad].
        path: dict of numpy arrays per step: ``w, D, omega, objective, margin, barrier, theta_lo,
            theta_hi, clearance`` (step 0 is the initial design).
        verification: dict from a fresh analytic forward solve at the optimum: equilibria at
            theta_Y (:func:`jaxhair.analytic.equilibria`),
            :func:`jaxhair.sweep.analytic_verdict_grid` at theta_lo +- 0.5 deg, theta_Y,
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
    verification: dict
    verified: bool


def _clearance_penalty(clearance, cfg):
    """Soft constraint clearance >= min_clearance: ``penalty * width * softplus((min_clearance -
    clearance) / width)`` [rad]. Its slope is at most ``penalty`` (rad per L), comparable to the
    objectives' own slopes, so Adam's step normalisation is not swamped by it; the optimum sits
    within a few ``width`` of the bound."""
    eps = cfg["constraint_width"]
    return cfg["penalty"] * eps * jax.nn.softplus((cfg["min_clearance"] - clearance) / eps)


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
        pen = _clearance_penalty(win.clearance, cfg)
        obj = win.margin + cfg["barrier_weight"] * win.barrier - pen
        return -obj, win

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
    theta_y = float(theta_y)
    if not 0.0 < theta_y < math.pi:
        raise ValueError(f"theta_y = {theta_y!r} is outside the allowed range (0, pi) rad")
    cfg = {
        "omega_max": jnp.asarray(omega_max, float),
        "tilt": jnp.asarray(1.0 if tilt else 0.0, float),
        "tau": jnp.asarray(tau, float),
        "barrier_weight": jnp.asarray(barrier_weight, float),
        "min_clearance": jnp.asarray(min_clearance, float),
        "penalty": jnp.asarray(penalty, float),
        "constraint_width": jnp.asarray(constraint_width, float),
    }
    a = jnp.asarray(a_over_dy, float)
    aL = jnp.asarray(a_over_L, float)
    u = _from_design(*init, omega_max) if tilt else _from_design(init[0], init[1], 0.0, omega_max)
    sched = optax.cosine_decay_schedule(learning_rate, max(n_steps, 1), alpha=0.05)
    opt = optax.adam(sched)
    state = opt.init(u)
    keys = (
        "w",
        "D",
        "omega",
        "objective",
        "margin",
        "barrier",
        "theta_lo",
        "theta_hi",
        "clearance",
    )
    path = {k: [] for k in keys}
    kw = dict(three_d=three_d, n_scan=n_scan)
    best = None
    for step in range(n_steps + 1):
        val, g, win = _robust_value_and_grad(u, jnp.asarray(theta_y), a, aL, cfg, **kw)
        w, D, om = (float(x) for x in _to_design(u, omega_max, cfg["tilt"]))
        rec = (w, D, om, -float(val), float(win.margin), float(win.barrier))
        rec += (float(win.theta_lo), float(win.theta_hi), float(win.clearance))
        for k, x in zip(keys, rec, strict=True):
            path[k].append(x)
        if np.isfinite(float(val)) and (best is None or -float(val) > best[0]):
            best = (-float(val), u, win)
        if step == n_steps or not np.all(np.isfinite(np.asarray(g))):
            break
        updates, state = opt.update(g, state, u)
        u = optax.apply_updates(u, updates)
    obj, u, win = best
    w, D, om = (float(x) for x in _to_design(u, omega_max, cfg["tilt"]))
    path = {k: np.asarray(v) for k, v in path.items()}
    ver = _verify_window(three_d, theta_y, w, D, om, float(a), float(aL), win) if verify else {}
    verified = bool(ver) and (
        bool(win.exists)
        and ver["equilibrium_matches_design"]
        and ver["verdict_agrees"]
        and ver["barrier_agrees"]
        and ver["hairs_clear"]
        and ver["discrete_ok"]
    )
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
        verification: fresh analytic and discrete forward solves at the optimum (see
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
    verification: dict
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
    deg :func:`jaxhair.sweep.analytic_verdict_grid` finds no metastable P1 for any of 15 w in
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
    cfg = {
        "omega_max": jnp.asarray(omega_max, float),
        "min_clearance": jnp.asarray(min_clearance, float),
        "penalty": jnp.asarray(penalty, float),
        "constraint_width": jnp.asarray(constraint_width, float),
        "tilt": jnp.asarray(1.0 if tilt else 0.0, float),
    }
    kw = dict(three_d=three_d)
    u = jnp.array([math.log(init[0]), math.atanh(init[1] / omega_max) if tilt else 0.0])
    opt = optax.adam(optax.cosine_decay_schedule(learning_rate, max(n_steps, 1), alpha=0.05))
    state = opt.init(u)
    keys = ("D", "omega", "theta_cusp", "w_cusp", "clearance", "objective")
    path = {k: [] for k in keys}
    best = None
    for step in range(n_steps + 1):
        val, g, (cp, D, om) = _cusp_value_and_grad(u, a, aL, cfg, **kw)
        rec = (float(D), float(om), float(cp.theta), float(cp.w), float(cp.clearance), float(val))
        for k, x in zip(keys, rec, strict=True):
            path[k].append(x)
        feasible = float(cp.clearance) >= float(min_clearance) - 3.0 * float(constraint_width)
        if (
            np.isfinite(float(val))
            and bool(cp.valid)
            and (best is None or (feasible, -float(val)) > (best[0], -best[1]))
        ):
            best = (feasible, float(val), u, cp, float(D), float(om))
        if step == n_steps or not np.all(np.isfinite(np.asarray(g))):
            break
        updates, state = opt.update(g, state, u)
        u = optax.apply_updates(u, updates)
    if best is None:
        raise RuntimeError("most_hydrophilic: no valid cusp along the path (check init)")
    _, _, u, cp, D, om = best
    path = {k: np.asarray(v) for k, v in path.items()}
    theta_c, w_c = float(cp.theta), float(cp.w)
    ver = _verify_cusp(three_d, theta_c, w_c, D, om, float(a), float(aL)) if verify else {}
    verified = bool(ver) and all(
        ver[k] is not False
        for k in (
            "p1_above_cusp",
            "no_p1_below_cusp",
            "matches_depinning_curve",
            "matches_closed_form_cusp",
            "hairs_clear",
            "discrete_ok",
        )
    )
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
