"""Exact solutions of the paper in JAX: the fixed-s0 shape, theta_eq(s0), F(s0), and equilibria.

Conventions (PHYSICS.md): lengths in L, energies in gamma L per hair (gamma Dy L in 3D), angles in
radians; psi is the tangent angle from +z toward +x, alpha the direction of the interface force on
the tip, Omega the root inclination.

The shape at fixed contact point s0 (paper eqs. selfConsistencyBase/Join/Angle) reduces to one
scalar root in the elliptic modulus k (PHYSICS.md, "Exact solution"). With u = w (1 - s0),
cd = cn/dn, sd = sn/dn (parameter m = k^2) and k' = sqrt(1 - m):

    alpha - psi0  = 2 arccos(k cd(u|m))            (join of the two segments)
    psi0 - Omega  = 2 s0 w k k' sd(u|m)            (curvature continuity)
    cos(alpha)    = -(psi0 - Omega)/(w^2 D s0) = -2 k k' sd / (w D)   (P1),   alpha = pi/2 (P2)
    alpha - psi_tip = 2 arccos(k)

The physical branch has a contact angle in (0, pi), i.e. cd(u) > 0, i.e. u < K(m) (one lobe of the
elastica above s0), and for P1 alpha in [pi/2, pi]. On that domain the root is searched in
z = log(1 - m) + 2u, i.e. in v = K(m) - u ~ ln 4 - z/2, with the elastica written through the
reflection v = K - u (:mod:`jaxhair.elastica`): this stays exact as m -> 1, where floppy hairs
(w (1 - s0) of tens to thousands) put the elastica into a boundary layer of width ~1/w and
1 - m underflows. The root closest to m = 1 (largest v) is the physical one (checked against
discrete minimisation, see tests). The P1 condition is written with arccos (not cos) so that it
has no periodic spurious roots.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import results
from jaxhair.batching import vectorize
from jaxhair.elastica import Upper, upper_segment, z_range
from jaxhair.params import (
    HairParams,
    Scene,
    check_s0,
    root_angle,
    validate_params,
    wetting_angles,
)
from jaxhair.results import RESULTS
from jaxhair.roots import solve_root

__all__ = [
    "EQ_COMPLETE",
    "EQ_ROOT_FAILED",
    "EQ_SHAPE_FAILED",
    "EQ_TOO_MANY_ROOTS",
    "SHAPE_CLEARANCE",
    "SHAPE_IMPRECISE",
    "SHAPE_NOT_FINITE",
    "SHAPE_NO_ROOT",
    "SHAPE_OK",
    "SHAPE_SATURATED",
    "Equilibria",
    "Geometry",
    "Shape",
    "check_doublet_clearance",
    "collapsed_energy",
    "equilibria",
    "equilibria_failure_reason",
    "free_energy",
    "hair_curve",
    "hair_geometry",
    "psi_profile",
    "shape_energy",
    "shape_failure_reason",
    "shape_fixed_s0",
    "shape_theta_eq",
    "shape_x_extent",
    "suspended_energy",
    "theta_eq",
    "unzipped_energy",
]

# Reasons a shape solve can fail (bit flags, combined with |): aliases of the one table,
# jaxhair.results.RESULTS (same values as before).
SHAPE_OK = RESULTS.successful
# no root on the physical branch (e.g. hairs would overlap, D too small)
SHAPE_NO_ROOT = RESULTS.shape_no_root
# No longer raised (kept for compatibility): the shape is solved in z = log(1 - m) + 2u
# (jaxhair.elastica), which stays accurate for any w (1 - s0); it used to mean m within rounding
# of 1.
SHAPE_SATURATED = RESULTS.shape_saturated
SHAPE_NOT_FINITE = RESULTS.nonfinite
# Not a failure: the root is usable, but the shape equations hold only to ``Shape.residual``.
SHAPE_IMPRECISE = RESULTS.shape_imprecise
# P1 only: the tip does not stay short of the next hair, D - int_{s0}^1 sin(psi) ds <= 0 (the P1
# condition fixes only D cos(alpha), so a root can put the tip at or beyond the contact point's
# vertical: the interface would have to run backwards or through the neighbour).
SHAPE_CLEARANCE = RESULTS.shape_clearance

_SHAPE_CODES = (SHAPE_NO_ROOT, SHAPE_SATURATED, SHAPE_NOT_FINITE, SHAPE_IMPRECISE, SHAPE_CLEARANCE)
_SHAPE_REASONS = {c: results.message(c) for c in _SHAPE_CODES}

# z = log(1 - m) + 2u is scanned on this many points over v = K - u in (-1, _V_MAX], then
# refined by multisection rounds (15^13 = 2e15: the bracket ends ~4e-14 wide before regula falsi).
_N_GRID = 16
_N_ROUNDS = 13
_V_MAX = 40.0


shape_failure_reason = results.decoder(
    _SHAPE_CODES, ok="ok", unknown="unknown shape code", combined=True
)
shape_failure_reason.__doc__ = "Readable text for a shape ``reason`` code (host side)."


class Shape(NamedTuple):
    """Exact P1/P2 hair shape at fixed s0. Angles in radians.

    Attributes:
        k: elliptic modulus ``cos((alpha - psi_tip)/2)`` of the upper segment.
        alpha: direction of the interface force on the tip, from +z.
        psi0: tangent angle at the contact point s0.
        psi_tip: tangent angle at the tip, psi(L).
        ok: whether a physical solution was found (it may still carry SHAPE_IMPRECISE).
        reason: 0 if clean, else bit flags (see :func:`shape_failure_reason`).
        residual: the residual of the shape equations at the root [rad].
    """

    k: jax.Array
    alpha: jax.Array
    psi0: jax.Array
    psi_tip: jax.Array
    ok: jax.Array
    reason: jax.Array
    residual: jax.Array
    log_m1: jax.Array = None


class _Solution(NamedTuple):
    shape: Shape
    up: Upper


# The shape functions are jitted although they only ever run inside other jitted code: a jitted
# function is traced once per signature and its jaxpr is reused (and batched / differentiated
# from the cache) at every call site, which halves the tracing of the exact core's programs.
@partial(jax.jit, static_argnums=0)
def _angles(state, z, s0, w, D, omega):
    """Shape quantities at the unknown z = log(1 - m) + 2 w (1 - s0) (see
    :mod:`jaxhair.elastica`), and the residual of the third shape equation."""
    up = upper_segment(z, w * (1.0 - s0))
    curv = 2.0 * up.k * up.kpsd  # = (psi0 - Omega) / (s0 w): lower-segment curvature over w
    psi0 = omega + s0 * w * curv
    alpha = psi0 + 2.0 * up.join
    psi_tip = alpha - 2.0 * up.tip
    if state == "P1":
        pull = -curv / (w * D)  # cos(alpha) required by the interface direction
        # arccos clipped to [-1, 1], written so that its derivative is 0 (not 0 x inf = NaN)
        # outside: the Newton path (jaxhair.fast_equilibria) follows the branch past pull = -1
        inside = jnp.abs(pull) < 1.0
        target = jnp.where(
            inside,
            jnp.arccos(jnp.where(inside, pull, 0.0)),
            jnp.where(pull > 0, 0.0, jnp.pi),
        )
        # alpha = pi would point the interface straight down: past it, no P1 geometry exists.
        in_range = pull > -1.0
    else:
        target = 0.5 * jnp.pi
        in_range = jnp.ones_like(curv, dtype=bool)
    # Past the elastica's inflection (v = K - u <= 0, cd(u) <= 0) the contact angle would leave
    # (0, pi): that side is unphysical and counts as positive, where the physical residual ends.
    residual = jnp.where(up.v > 0, alpha - target, 1.0)
    return residual, (up, alpha, psi0, psi_tip, in_range)


@partial(jax.jit, static_argnums=0)
def _solve_shape(state, s0, w, D, omega) -> _Solution:
    dtype = jnp.result_type(s0, w, D, omega, float)
    z_lo, z_hi = z_range(w * (1.0 - s0), _V_MAX)
    t = jnp.linspace(0.0, 1.0, _N_GRID, dtype=dtype)
    grid = z_lo + (z_hi - z_lo) * t  # the root nearest m = 1 (largest v) is physical
    root = solve_root(lambda z: _angles(state, z, s0, w, D, omega)[0], grid, n_rounds=_N_ROUNDS)
    return _finish_shape(state, root.x, root.found, root.residual, s0, w, D, omega)


def _finish_shape(state, z, found, residual, s0, w, D, omega) -> _Solution:
    """Shape, flags and reason at a root z of the shape equations (shared by the bracketed
    solve and the Newton fast path)."""
    _, (up, alpha, psi0, psi_tip, in_range) = _angles(state, z, s0, w, D, omega)
    log_m1 = z - 2.0 * w * (1.0 - s0)  # log(1 - m), kept so that m next to 1 stays resolved
    # A converged root has a small residual; a jump onto the unphysical side leaves one of
    # O(0.1 - 1).
    found = found & (residual < 1e-3) & in_range
    finite = jnp.isfinite(alpha) & jnp.isfinite(psi0) & jnp.isfinite(psi_tip)
    reason = jnp.where(found, 0, SHAPE_NO_ROOT) | jnp.where(finite, 0, SHAPE_NOT_FINITE)
    if state == "P1":
        # horizontal clearance Lambda_x = D - (x(1) - x(s0)), closed form as in _geometry
        sol = _Solution(Shape(up.k, alpha, psi0, psi_tip, True, 0, 0.0, log_m1), up)
        clear = D - _upper_dx(sol, s0, w)
        # not a physical root either: the NO_ROOT bit too ("hairs overlap"), CLEARANCE says why
        blocked = SHAPE_NO_ROOT | SHAPE_CLEARANCE
        reason = reason | jnp.where(found & ~(clear > 0), blocked, 0)
    ok = reason == 0
    reason = reason | jnp.where(ok & (residual > 1e-8), SHAPE_IMPRECISE, 0)
    shape = Shape(up.k, alpha, psi0, psi_tip, ok, reason, residual, log_m1)
    return _Solution(shape, up)


def _energy(sol: _Solution, s0, w, D, theta_shape):
    """Corrected eq. freeEnergyExplicit from a shape solution. alpha - psi_tip = 2 arccos(k) and
    alpha - psi0 are taken from the half-angles directly (cos(2x) = 1 - 2 sin^2 x), and
    E(k) - E(chi0|k) from :mod:`jaxhair.elastica` (no cancellation as m -> 1)."""
    sh, up = sol.shape, sol.up
    return (
        1.0
        - 2.0 * jnp.sin(up.tip) ** 2
        - s0 * jnp.cos(2.0 * up.join)
        - (1.0 - s0) * (jnp.cos(theta_shape) + 2.0)
        + (4.0 / w) * up.ediff
        - D * (1.0 - jnp.sin(sh.alpha))
    )


def _from_shape(shape: Shape, s0, w) -> _Solution:
    """The upper-segment functions of a (possibly batched) shape at u = w (1 - s0), from its
    ``log_m1`` (accurate as m -> 1), or from m = k^2 where the shape does not carry it or
    failed."""
    u = w * (1.0 - s0)
    from_k = jnp.log1p(-jnp.minimum(shape.k**2, 1.0))
    log_m1 = from_k if shape.log_m1 is None else jnp.where(shape.ok, shape.log_m1, from_k)
    return _Solution(shape, upper_segment(log_m1 + 2.0 * u, u))


def shape_energy(shape: Shape, s0, w, D, theta_shape):
    """F(s0) [gamma L] of a shape (corrected paper eq. freeEnergyExplicit, PHYSICS.md), with
    m = k^2. The formula has one home, ``_energy``, which :func:`free_energy` and
    :func:`equilibria` call with the solver's own m and this function (for
    :mod:`jaxhair.design`) with m = k^2. Elementwise on batched shapes; no masking."""
    return _energy(_from_shape(shape, s0, w), s0, w, D, theta_shape)


def shape_x_extent(shape: Shape, s0, w):
    """x(1) - x(s0) = int_{s0}^1 sin psi ds [L], the horizontal extent of the hair above the
    contact point, in closed form (the one home of this formula; the P1 clearance test of the
    shape solve and :mod:`jaxhair.design` use it). Elementwise on batched shapes."""
    return _upper_dx(_from_shape(shape, s0, w), s0, w)


def _broadcast_inputs(scene, params, s0):
    theta_shape, theta_pin = wetting_angles(scene, params)
    arrays = jnp.broadcast_arrays(
        *(jnp.asarray(x, float) for x in (s0, params.w, params.D, theta_shape, theta_pin)),
        jnp.asarray(root_angle(scene, params), float),
    )
    return arrays


@partial(jax.jit, static_argnums=0)
def shape_fixed_s0(scene: Scene, params: HairParams, s0) -> Shape:
    """Exact equilibrium shape of the hair for a fixed contact point ``s0`` in [0, 1].

    Independent of theta (theta only selects which s0 is an equilibrium, see :func:`theta_eq`).
    Differentiable in s0, w, D and omega by the implicit function theorem.
    """
    s0, w, D, _, _, omega = _broadcast_inputs(scene, params, s0)
    return _map(lambda *a: _solve_shape(scene.state, *a).shape, s0, w, D, omega)


def shape_theta_eq(shape: Shape):
    """The contact angle that makes a shape an equilibrium, ``theta_eq = pi - alpha + psi0``
    [rad] (paper eq. young2DHair; the shape angle, Cassie angle in 3D). The one home of this
    formula; no masking (callers decide what a failed shape gives)."""
    return jnp.pi - shape.alpha + shape.psi0


@partial(jax.jit, static_argnums=0)
def theta_eq(scene: Scene, params: HairParams, s0):
    """Contact angle that makes ``s0`` an equilibrium, ``theta_eq = pi - alpha + psi0``
    (paper eq. young2DHair) [rad]. In 3D it is to be compared with the Cassie angle.
    NaN where the shape solve fails."""
    sh = shape_fixed_s0(scene, params, s0)
    return jnp.where(sh.ok, shape_theta_eq(sh), jnp.nan)


@partial(jax.jit, static_argnums=0)
def free_energy(scene: Scene, params: HairParams, s0):
    """Reduced free energy F(s0) per hair relative to F, in gamma L (paper eq.
    freeEnergyExplicit, corrected as in PHYSICS.md):

        F = cos(alpha - psi_tip) - s0 cos(alpha - psi0) - (1 - s0)(cos theta + 2)
            + (4/w) [E(k) - E(chi0|k)] - D (1 - sin alpha),

    with chi0 = am(K - u), sin chi0 = cd(u). theta is the Young angle (Cassie angle in 3D).
    NaN where the shape solve fails (see :func:`shape_fixed_s0` for the reason).
    """
    s0, w, D, theta_shape, _, omega = _broadcast_inputs(scene, params, s0)

    def one(s0_, w_, D_, th_, om_):
        sol = _solve_shape(scene.state, s0_, w_, D_, om_)
        return jnp.where(sol.shape.ok, _energy(sol, s0_, w_, D_, th_), jnp.nan)

    return _map(one, s0, w, D, theta_shape, omega)


class Geometry(NamedTuple):
    """Positions on the exact fixed-s0 hair (root at the origin, lengths in L).

    Attributes:
        x_s0, z_s0: the contact point r(s0).
        x_tip, z_tip: the tip r(1).
    """

    x_s0: jax.Array
    z_s0: jax.Array
    x_tip: jax.Array
    z_tip: jax.Array


def _upper_dx(sol: _Solution, s0, w):
    """x(1) - x(s0) = int_{s0}^1 sin psi ds of the upper elastica (closed form of _geometry)."""
    sh, up = sol.shape, sol.up
    c_int = (1.0 - s0) - (2.0 / w) * up.ediff
    s_int = 2.0 * up.k * up.kpsd / w
    return jnp.sin(sh.alpha) * c_int - jnp.cos(sh.alpha) * s_int


def _geometry(sol: _Solution, s0, w, omega):
    """Closed-form positions. Lower segment (linear psi): x = s0 (cos Omega - cos psi0)/dpsi,
    z = s0 (sin psi0 - sin Omega)/dpsi. Upper segment, from the first integral: int cos(alpha -
    psi) ds = (1 - s0) - (2/w)[E(k) - E(chi0|k)] and int sin(alpha - psi) ds = 2 k k' sd(u) / w
    (paper eq. selfConsistencyAngleNoInt), rotated by alpha."""
    sh = sol.shape
    dpsi = sh.psi0 - omega
    small = jnp.abs(dpsi) < 1e-8
    safe = jnp.where(small, 1.0, dpsi)
    mid = omega + 0.5 * dpsi  # sinc-type limits for a nearly straight lower segment
    x_s0 = jnp.where(small, s0 * jnp.sin(mid), s0 * (jnp.cos(omega) - jnp.cos(sh.psi0)) / safe)
    z_s0 = jnp.where(small, s0 * jnp.cos(mid), s0 * (jnp.sin(sh.psi0) - jnp.sin(omega)) / safe)
    c_int = (1.0 - s0) - (2.0 / w) * sol.up.ediff
    s_int = 2.0 * sol.up.k * sol.up.kpsd / w
    ca, sa = jnp.cos(sh.alpha), jnp.sin(sh.alpha)
    return Geometry(x_s0, z_s0, x_s0 + sa * c_int - ca * s_int, z_s0 + ca * c_int + sa * s_int)


@partial(jax.jit, static_argnums=0)
def hair_geometry(scene: Scene, params: HairParams, s0) -> Geometry:
    """Exact positions of the contact point and the tip of the fixed-s0 hair (closed form)."""
    s0, w, D, _, _, omega = _broadcast_inputs(scene, params, s0)

    def one(s0_, w_, D_, om_):
        return _geometry(_solve_shape(scene.state, s0_, w_, D_, om_), s0_, w_, om_)

    return _map(one, s0, w, D, omega)


def check_doublet_clearance(scene: Scene, params: HairParams, s0):
    """Raise ``ValueError`` if the facing hairs of a doublet overlap at contact point(s) ``s0``.

    In P2 neighbours bend toward each other; the model holds only while the facing tips stay
    apart, ``2 x_tip < D`` (x_tip from the exact shape, :func:`hair_geometry`).
    The message names D, its value and the allowed range ``(2 x_tip, inf)`` at that point.
    Host side (evaluates the analytic shape once); does nothing for P1 scenes or traced input.
    """
    if scene.state != "P2":
        return
    leaves = (params.theta, params.w, params.D, params.omega, params.a_over_dy, s0)
    if any(isinstance(x, jax.core.Tracer) for x in leaves):
        return
    check_s0(s0)
    validate_params(scene, params)
    geo = hair_geometry(scene, params, s0)
    x_tip = np.asarray(geo.x_tip, float)
    D = np.broadcast_to(np.asarray(params.D, float), x_tip.shape)
    w = np.broadcast_to(np.asarray(params.w, float), x_tip.shape)
    s = np.broadcast_to(np.asarray(s0, float), x_tip.shape)
    bad = np.isfinite(x_tip) & (2.0 * x_tip >= D)
    if np.any(bad):
        i = np.flatnonzero(bad.ravel())[0]
        lim = 2.0 * x_tip.ravel()[i]
        raise ValueError(
            f"D = {float(D.ravel()[i])!r} is outside the allowed range ({lim:.6g}, inf) for the "
            f"P2 doublet at w = {float(w.ravel()[i])!r}, s0 = {float(s.ravel()[i])!r}: the "
            "facing tips overlap "
            f"(2 x_tip = {lim:.6g} >= D)"
        )


def psi_profile(scene: Scene, params: HairParams, s0, s):
    """Exact tangent angle psi(s) [rad] of the fixed-s0 shape at arc lengths ``s`` (last axis
    of ``s`` is the profile; the other inputs must be scalars or broadcast with ``s[..., 0]``).

    Lower segment: psi = Omega + (psi0 - Omega) s/s0 (constant curvature). Upper segment:
    cos((alpha - psi(s))/2) = k cd(w (1 - s) | k^2) (paper eq. rodform), evaluated with the
    shape's log(1 - m) by :mod:`jaxhair.elastica`, so floppy hairs (m next to 1) are drawn
    accurately too.
    """
    sh = shape_fixed_s0(scene, params, s0)
    omega = root_angle(scene, params)
    s = jnp.asarray(s, float)
    ex = lambda a: jnp.asarray(a)[..., None]  # noqa: E731 - broadcast against the profile axis
    alpha, psi0, log_m1 = ex(sh.alpha), ex(sh.psi0), ex(sh.log_m1)
    s0_, w_, om_ = ex(s0), ex(params.w), ex(omega)
    u_s = w_ * jnp.clip(1.0 - s, 0.0, None)  # the upper formula is used only for s > s0
    upper = alpha - 2.0 * upper_segment(log_m1 + 2.0 * u_s, u_s).join
    lower = om_ + (psi0 - om_) * s / jnp.where(s0_ > 0, s0_, 1.0)
    return jnp.where(s <= s0_, lower, upper)


def hair_curve(psi, s):
    """Positions (x, z) of a hair from its tangent angles ``psi`` at arc lengths ``s`` (last axis),
    rooted at the origin, by the trapezoid rule. Used for drawing and for interface geometry."""
    ds = jnp.diff(s, axis=-1)
    dx = 0.5 * (jnp.sin(psi[..., 1:]) + jnp.sin(psi[..., :-1])) * ds
    dz = 0.5 * (jnp.cos(psi[..., 1:]) + jnp.cos(psi[..., :-1])) * ds
    zero = jnp.zeros_like(s[..., :1])
    return (
        jnp.concatenate([zero, jnp.cumsum(dx, -1)], -1),
        jnp.concatenate([zero, jnp.cumsum(dz, -1)], -1),
    )


# ---------------------------------------------------------------- energies of the other states


def suspended_energy(params: HairParams):
    """Free energy of the fully suspended state F: zero by definition (the reference)."""
    return jnp.zeros_like(jnp.asarray(params.w, float))


def collapsed_energy(scene: Scene, params: HairParams):
    """Free energy of the collapsed state C per hair relative to F.

    2D: ``F_C = -D - cos(theta)(D + 2)`` (paper, Sec. 2D model), in gamma L.
    3D: per unit cell in gamma Dy L, the flat interface (Dx Dy) disappears, the substrate (Dx Dy,
    the hair footprint pi a^2 neglected) and the whole hair surface (2 pi a L) are wetted:
    ``-D - cos(theta_Y)(D + 2 pi a/Dy)``.
    """
    theta = params.theta
    if scene.three_d:
        return -params.D - jnp.cos(theta) * (params.D + 2.0 * jnp.pi * params.a_over_dy)
    return -params.D - jnp.cos(theta) * (params.D + 2.0)


def unzipped_energy(scene: Scene, params: HairParams):
    """Free energy of the unzipped state U per hair relative to F, in gamma L.

    U is the doublet with s0 -> 0 whose lower gaps (length D per pair) are wetted down to the
    substrate: per hair the interface D/2 is removed and D/2 of substrate wetted, so
    ``F_U = F_P2(s0 = 0) - (D/2)(1 + cos theta)``.
    """
    if scene.state != "P2":
        raise ValueError("unzipped_energy needs a doublet scene (state='P2')")
    theta_shape, _ = wetting_angles(scene, params)
    return free_energy(scene, params, 0.0) - 0.5 * params.D * (1.0 + jnp.cos(theta_shape))


# ---------------------------------------------------------------- equilibria at given theta


class Equilibria(NamedTuple):
    """Interior equilibria s0 in (0, 1) of F(s0) at given parameters (trailing root axis).

    Attributes:
        s0: contact points, sorted increasing; NaN where ``valid`` is False.
        energy: F(s0) [gamma L].
        alpha, psi0, psi_tip: shape angles [rad].
        dtheta_ds0: d theta_eq / d s0; an equilibrium is stable iff it is > 0 (eq. stabilityYoung).
        stable: ``dtheta_ds0 > 0``.
        pinned: Gibbs pinning at the tip, ``alpha - psi_tip < theta_pin`` (eq. depin; the
            anti-Cassie angle in 3D).
        valid: whether this slot holds an equilibrium.
        suspended_metastable: the F end (s0 = 1) is a one-sided minimum, theta > theta_eq(1).
        touching: the hairs overlap, outside the model (P2: the facing tips meet, 2 x_tip >= D;
            P1: the tip reaches the next hair, x_tip >= D). Such slots are not ``valid``.
        complete: whether the list is known to hold every equilibrium the scan can see (False
            where more roots were found than slots, or a root or scan point could not be
            computed; see ``reason``).
        reason: 0 if complete, else bit flags (see :func:`equilibria_failure_reason`).
    """

    s0: jax.Array
    energy: jax.Array
    alpha: jax.Array
    psi0: jax.Array
    psi_tip: jax.Array
    dtheta_ds0: jax.Array
    stable: jax.Array
    pinned: jax.Array
    valid: jax.Array
    suspended_metastable: jax.Array
    touching: jax.Array
    complete: jax.Array
    reason: jax.Array


# Why an equilibria list may be incomplete (bit flags, combined with |).
# Completeness of the equilibria (bit flags, combined with |): aliases of jaxhair.results.
EQ_COMPLETE = RESULTS.successful
EQ_TOO_MANY_ROOTS = RESULTS.eq_too_many_roots  # more sign changes of theta_eq - theta than slots
EQ_SHAPE_FAILED = RESULTS.eq_shape_failed  # shape failed at a scan point, non-geometric reason
EQ_ROOT_FAILED = RESULTS.eq_root_failed  # a sign change whose refined root has no shape

equilibria_failure_reason = results.decoder(
    (EQ_TOO_MANY_ROOTS, EQ_SHAPE_FAILED, EQ_ROOT_FAILED),
    ok="complete",
    unknown="unknown equilibria code",
    combined=True,
)
equilibria_failure_reason.__doc__ = "Readable text for an ``Equilibria.reason`` code (host side)."


@partial(jax.jit, static_argnums=0, static_argnames=("n_scan", "max_roots"))
def equilibria(scene: Scene, params: HairParams, *, n_scan: int = 64, max_roots: int = 4):
    """All interior equilibria of the reduced free energy at the given parameters.

    ``theta_eq(s0) - theta`` is sampled on ``n_scan`` intervals of [0, 1] and every sign change
    (up to ``max_roots``, the lowest s0 first) is refined by multisection. Batched over the
    broadcast shape of the parameters; the root axis is last.
    """
    _, w, D, theta_shape, theta_pin, omega = _broadcast_inputs(scene, params, 0.0)
    dtype = w.dtype
    grid = jnp.linspace(0.0, 1.0, n_scan + 1, dtype=dtype)
    state = scene.state

    def one(th, th_pin, w_, D_, om):
        def teq_reason(s0):
            sh = _solve_shape(state, s0, w_, D_, om).shape
            return jnp.where(sh.ok, jnp.pi - sh.alpha + sh.psi0, jnp.nan), sh.reason

        def teq(s0):
            return teq_reason(s0)[0]

        values, node_reason = jax.vmap(teq_reason)(grid)
        values = values - th
        # A zero counts as positive, so a root on a grid node is found once, not twice.
        change = ((values[1:] < 0) != (values[:-1] < 0)) & jnp.isfinite(values[1:] + values[:-1])
        order = jnp.argsort(~change, stable=True)[:max_roots]

        def refine(i):
            sub = jnp.linspace(grid[i], grid[i + 1], 8, dtype=dtype)
            return solve_root(lambda x: teq(x) - th, sub, n_rounds=13).x

        s0 = jax.vmap(refine)(order)

        def observables(x):
            sol = _solve_shape(state, x, w_, D_, om)
            sh = sol.shape
            t = jnp.pi - sh.alpha + sh.psi0
            return t, (_energy(sol, x, w_, D_, th), sh, _geometry(sol, x, w_, om).x_tip)

        def with_slope(x):
            (_, aux), (slope, _) = jax.jvp(observables, (x,), (jnp.ones_like(x),))
            return aux, slope

        (energy, sh, x_tip), dteq = jax.vmap(with_slope)(s0)
        touching = (2.0 * x_tip >= D_) if state == "P2" else (x_tip >= D_)
        # s0 = 1 is the F state and s0 = 0 the C/U limit, reported separately, not as P states.
        interior = change[order] & (s0 > 1e-9) & (s0 < 1.0 - 1e-9)
        valid = interior & sh.ok
        touching = valid & touching
        valid = valid & ~touching
        # Completeness: NO_ROOT / CLEARANCE are geometry (no P state there), anything else at a
        # scan point or a bracketed root means an equilibrium may be missing.
        geometric = SHAPE_NO_ROOT | SHAPE_CLEARANCE | SHAPE_IMPRECISE
        reason = (
            jnp.where(jnp.sum(change) > max_roots, EQ_TOO_MANY_ROOTS, 0)
            | jnp.where(jnp.any((node_reason & ~geometric) != 0), EQ_SHAPE_FAILED, 0)
            | jnp.where(
                jnp.any(interior & ~sh.ok & ((sh.reason & SHAPE_CLEARANCE) == 0)),
                EQ_ROOT_FAILED,
                0,
            )
        )
        nan = jnp.nan
        return Equilibria(
            s0=jnp.where(valid, s0, nan),
            energy=jnp.where(valid, energy, nan),
            alpha=jnp.where(valid, sh.alpha, nan),
            psi0=jnp.where(valid, sh.psi0, nan),
            psi_tip=jnp.where(valid, sh.psi_tip, nan),
            dtheta_ds0=jnp.where(valid, dteq, nan),
            stable=valid & (dteq > 0),
            pinned=valid & (sh.alpha - sh.psi_tip < th_pin),
            valid=valid,
            # theta_eq(1) = pi/2 + Omega exactly (straight hair, alpha = pi/2).
            suspended_metastable=th > 0.5 * jnp.pi + om,
            touching=touching,
            complete=reason == EQ_COMPLETE,
            reason=reason,
        )

    return _map(one, theta_shape, theta_pin, w, D, omega)


_map = vectorize  # the one vectorising helper (jaxhair.batching)
