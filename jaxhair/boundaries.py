"""Phase boundaries of the partially suspended states, solved from their defining equations.

Each boundary is computed by root solving along a parameter, never by contouring a grid:

* fold (P -> F):   theta = max over s0 of theta_eq(s0; w); interior maxima solve
                   d theta_eq / d s0 = 0, otherwise the maximum is the s0 = 1 end (F itself).
* collapse (P1 -> C by s0 -> 0, and P2 -> U): theta = theta_eq(0+; w), where s0 = 0 is stable.
* depinning (P1 -> C at small w): along each equilibrium s0, the w at which the tip depins,
                   alpha - psi_tip = theta_pin (eq. depin); its s0 = 0 end is the cusp (eq. cusp).
* U -> C:          the bridging interface of U depins, theta_pin = pi/2 - psi_tip(s0 = 0).
* critical point:  where the fold leaves s0 = 1, d theta_eq/d s0 (s0 = 1) = 0; 1/sqrt(D) for
                   vertical 2D hairs (eq. criticalPoint).

All curves return Young angles theta_Y [rad] (the Cassie / anti-Cassie maps are inverted in 3D),
with a ``valid`` mask instead of exceptions.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair.analytic import shape_fixed_s0, shape_theta_eq, theta_eq
from jaxhair.closed_forms import (
    anti_cassie_angle,
    young_from_anti_cassie,
    young_from_cassie,
    young_from_cassie_clamped,
)
from jaxhair.params import HairParams, Scene
from jaxhair.roots import solve_root

__all__ = [
    "Curve",
    "collapse_curve",
    "critical_point",
    "depinning_curve",
    "fold_curve",
    "suspended_limit",
    "unzip_collapse_curve",
    "young_from_pin_angle",
    "young_from_shape_angle",
    "young_from_shape_angle_clamped",
]


class Curve(NamedTuple):
    """A boundary sampled along its parameter: Young angle ``theta`` [rad], flexibility ``w``,
    contact point ``s0`` at the boundary, and ``valid`` (False where it does not exist)."""

    theta: jax.Array
    w: jax.Array
    s0: jax.Array
    valid: jax.Array


def young_from_shape_angle(scene: Scene, theta_shape, a_over_dy):
    """Young angle whose shape angle (Cassie angle in 3D, itself in 2D) is ``theta_shape``."""
    if scene.three_d:
        return young_from_cassie(theta_shape, a_over_dy)
    return theta_shape


def young_from_shape_angle_clamped(scene: Scene, theta_shape, a_over_dy):
    """Like :func:`young_from_shape_angle`, with the package's one clamp of the inverse Cassie
    map in 3D (:func:`jaxhair.closed_forms.young_from_cassie_clamped`): a shape angle below the
    smallest reachable Cassie angle maps to theta_Y = 0 instead of NaN."""
    if not scene.three_d:
        return theta_shape
    return young_from_cassie_clamped(theta_shape, a_over_dy)


def young_from_pin_angle(scene: Scene, theta_pin, a_over_dy):
    """Young angle whose pinning angle (anti-Cassie angle in 3D, itself in 2D) is ``theta_pin``."""
    if scene.three_d:
        return young_from_anti_cassie(theta_pin, a_over_dy)
    return theta_pin


def _omega(scene, omega):
    return omega if scene.tilted else 0.0


def _params(scene, w, D, omega):
    return HairParams(theta=jnp.zeros_like(w), w=w, D=D, omega=_omega(scene, omega))


def _dteq_ds0(scene, p, s0):
    return jax.jvp(lambda x: theta_eq(scene, p, x), (s0,), (jnp.ones_like(s0),))[1]


def _shape_scene(scene: Scene) -> Scene:
    """The 2D scene whose shape equations a (possibly 3D) scene solves: the 3D mapping only
    changes which Young angle a shape angle corresponds to, so curves that apply it after the
    solve share one compiled program between 2D and 3D."""
    return Scene(scene.state, tilted=scene.tilted)


@partial(jax.jit, static_argnums=0, static_argnames=("n_scan",))
def _fold_core(scene: Scene, w, D, omega, n_scan):
    grid = jnp.linspace(0.0, 1.0, n_scan + 1, dtype=w.dtype)[1:]

    def one(w_):
        p = _params(scene, w_, D, omega)
        root = solve_root(lambda x: _dteq_ds0(scene, p, x), grid, n_rounds=12, from_end=True)
        t_int = theta_eq(scene, p, root.x)
        t_end = theta_eq(scene, p, jnp.ones_like(w_))
        interior = root.found & (t_int > t_end)
        return jnp.where(interior, t_int, t_end), jnp.where(interior, root.x, 1.0)

    return jax.vmap(one)(w)


def fold_curve(scene: Scene, w, D, omega=0.0, a_over_dy=0.0, *, n_scan: int = 48) -> Curve:
    """P -> F boundary: ``theta = max_{s0 in (0, 1]} theta_eq(s0)`` at each ``w`` (1D array).

    The interior maximum is the last sign change (from + to -) of d theta_eq/d s0 on a scan of
    s0, refined by root solving; if theta_eq(1) is larger (w < w0), the maximum is the F end.

    Derivatives: take them with :func:`jaxhair.design.boundary_sensitivity` (``"fold"``: the
    envelope theorem, d theta/d q = d theta_eq/d q at the fold's s0). Plain jax.grad / jax.jvp
    through this function is correct but nests three root solves (the fold in s0 around
    d theta_eq/d s0 around the shape solve); XLA:CPU took more than 5 minutes and 8 GB of memory
    to compile even the forward-mode program on 2 cores.
    """
    w = jnp.asarray(w, float)
    t, s0 = _fold_core(_shape_scene(scene), w, D, omega, n_scan=n_scan)
    theta_y = young_from_shape_angle(scene, t, a_over_dy)
    return Curve(theta_y, w, s0, jnp.isfinite(theta_y))


@partial(jax.jit, static_argnums=0)
def _collapse_core(scene: Scene, w, D, omega):
    def one(w_):
        p = _params(scene, w_, D, omega)
        s0 = jnp.zeros_like(w_)
        sh = shape_fixed_s0(scene, p, s0)
        t = shape_theta_eq(sh)
        return t, sh.alpha - sh.psi_tip, sh.ok & (_dteq_ds0(scene, p, s0) > 0)

    return jax.vmap(one)(w)


def collapse_curve(scene: Scene, w, D, omega=0.0, a_over_dy=0.0) -> Curve:
    """P1 -> C (or P2 -> U) through s0 -> 0: ``theta = theta_eq(0+; w)`` at each ``w``; valid
    where the s0 -> 0 equilibrium is stable (d theta_eq/d s0 > 0) and, for P1, pinned."""
    w = jnp.asarray(w, float)
    t, beta, stable = _collapse_core(_shape_scene(scene), w, D, omega)
    theta_y = young_from_shape_angle(scene, t, a_over_dy)
    valid = jnp.isfinite(theta_y) & stable
    if scene.state == "P1":
        valid = valid & (beta < _pin_angle(scene, theta_y, a_over_dy))
    return Curve(theta_y, w, jnp.zeros_like(w), valid)


def _pin_angle(scene, theta_y, a_over_dy):
    if scene.three_d:
        return anti_cassie_angle(theta_y, a_over_dy)
    return theta_y


@partial(jax.jit, static_argnums=0, static_argnames=("n_scan",))
def depinning_curve(
    scene: Scene, s0, D, omega=0.0, a_over_dy=0.0, *, w_min=0.02, w_max=20.0, n_scan=48
) -> Curve:
    """P1 -> C by depinning from the tip, parametrised by the equilibrium contact point ``s0``
    (1D array in [0, 1)): at each s0 the w solving ``alpha - psi_tip = theta_pin(theta_Y)`` with
    theta_Y the Young angle for which s0 is an equilibrium. Valid where that equilibrium is stable.
    Its ``s0 = 0`` point is the cusp.

    3D: where theta_eq(s0) is below the smallest reachable Cassie angle no Young angle makes s0
    an equilibrium; the residual there uses theta_Y = 0 (pinning angle 0, i.e. depinned), which
    keeps it continuous so that a depinning point just inside the reachable range (cusps near
    theta_Y -> 0) is still bracketed. Points whose root falls outside the reachable range, or
    whose shape solve fails, are not ``valid``."""
    s0 = jnp.asarray(s0, float)
    grid = jnp.geomspace(w_min, w_max, n_scan, dtype=s0.dtype)

    def margin(s0_, w_):
        p = _params(scene, w_, D, omega)
        sh = shape_fixed_s0(scene, p, s0_)
        theta_y = young_from_shape_angle_clamped(scene, shape_theta_eq(sh), a_over_dy)
        value = (sh.alpha - sh.psi_tip) - _pin_angle(scene, theta_y, a_over_dy)
        # a failed shape solve leaves finite garbage angles: never let it make a sign change
        return jnp.where(sh.ok, value, jnp.nan)

    def one(s0_):
        root = solve_root(lambda x: margin(s0_, x), grid, n_rounds=12)
        p = _params(scene, root.x, D, omega)
        theta_y = young_from_shape_angle(scene, theta_eq(scene, p, s0_), a_over_dy)
        stable = _dteq_ds0(scene, p, s0_) > 0
        return Curve(theta_y, root.x, s0_, root.found & stable & jnp.isfinite(theta_y))

    return jax.vmap(one)(s0)


def unzip_collapse_curve(scene: Scene, w, a_over_dy=0.0) -> Curve:
    """U -> C: the bridging interface of the unzipped doublet depins from the tips,
    ``theta_pin = pi/2 - psi_tip`` of the doublet shape at s0 = 0 (independent of D)."""
    if scene.state != "P2":
        raise ValueError("unzip_collapse_curve needs a doublet scene (state='P2')")
    w = jnp.asarray(w, float)
    # D drops out of the doublet while hairs do not touch; any D > 0 gives the same shape.
    sh = shape_fixed_s0(_shape_scene(scene), _params(scene, w, 3.0, 0.0), jnp.zeros_like(w))
    theta_y = young_from_pin_angle(scene, 0.5 * jnp.pi - sh.psi_tip, a_over_dy)
    return Curve(theta_y, w, jnp.zeros_like(w), sh.ok & jnp.isfinite(theta_y))


@partial(jax.jit, static_argnums=0)
def _critical_core(scene: Scene, D, omega, w_min, w_max):
    dtype = jnp.result_type(D, float)
    one = jnp.ones((), dtype)

    def slope(w_):
        return _dteq_ds0(scene, _params(scene, w_, D, omega), one)

    root = solve_root(slope, jnp.geomspace(w_min, w_max, 32, dtype=dtype), n_rounds=12)
    return theta_eq(scene, _params(scene, root.x, D, omega), one), root.x, root.found


def critical_point(scene: Scene, D, omega=0.0, a_over_dy=0.0, *, w_min=0.01, w_max=20.0):
    """Where the P -> F fold leaves the F end: the w with d theta_eq/d s0 (s0 = 1) = 0, and the
    Young angle there (theta_eq(1) = pi/2 + Omega). Returns ``(theta_y, w, valid)``; not valid
    where the straight hair is depinned there (3D: no critical point, paper Sec. 3D)."""
    t, w_c, found = _critical_core(_shape_scene(scene), D, omega, w_min, w_max)
    theta_y = young_from_shape_angle(scene, t, a_over_dy)
    # The straight hair (alpha - psi_tip = pi/2 - Omega) must also be pinned there; in 2D it is
    # marginally so (the depinning curve ends here), in 3D the anti-Cassie test can fail.
    pinned = 0.5 * jnp.pi - _omega(scene, omega) <= _pin_angle(scene, theta_y, a_over_dy) + 1e-9
    return theta_y, w_c, found & jnp.isfinite(theta_y) & pinned


def suspended_limit(scene: Scene, omega=0.0, a_over_dy=0.0):
    """Young angle below which F is unstable (to the P1 of this scene): theta_eq(s0 = 1) =
    pi/2 + Omega; in 3D the Cassie angle is compared, so this is mapped back to theta_Y."""
    t = 0.5 * jnp.pi + (jnp.asarray(omega, float) if scene.tilted else 0.0)
    return young_from_shape_angle(scene, t, a_over_dy)
