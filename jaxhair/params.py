"""Static scene structure and traced physical parameters.

A problem has two kinds of input, kept apart so that ``jit``, ``vmap``, ``grad`` and implicit
differentiation work:

* :class:`Scene` -- the static structure (which state, tilted roots or not, 2D or 3D). It is a
  hashable frozen dataclass, passed as a static argument; changing it recompiles.
* :class:`HairParams` -- the numbers (``theta``, ``w``, ``D``, ``omega``, ``a_over_dy``). It is a
  pytree of arrays; any leaf may carry a batch dimension and be differentiated.

Units: lengths in the hair length L, energies in gamma*L (2D, per unit depth) or gamma*Dy*L (3D),
angles in radians. ``w = sqrt(gamma/K) L`` in 2D and ``sqrt(gamma Dy/K) L`` in 3D (paper Sec. 3D).

Input validation (host side, never inside ``jit``; JAX tracers pass unchecked so batched and
differentiated code is not slowed down): :func:`make_params` and :func:`validate_params` for the
physical numbers, :func:`check_s0`, :func:`check_segments` (mesh sizes), :func:`check_grid`
(sweep grids) and :func:`check_state` (state names); the check of overlapping doublet hairs
needs the exact shape and lives in :func:`jaxhair.analytic.check_doublet_clearance`. Every check
raises ``ValueError`` with the text
``"<name> = <value> is outside the allowed range <range>"`` (or ``"... is not allowed; allowed
values are ..."`` for names), so the offending parameter, its value and what is allowed are
always in the message.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "MAX_GRID",
    "MAX_SEGMENTS",
    "STATES",
    "HairParams",
    "Scene",
    "State",
    "anti_cassie_angle",
    "cassie_angle",
    "check_grid",
    "check_s0",
    "check_segments",
    "check_state",
    "make_params",
    "root_angle",
    "validate_params",
    "wetting_angles",
]

STATES = ("P1", "P2")
State = Literal["P1", "P2"]


@dataclasses.dataclass(frozen=True)
class Scene:
    """Static structure of a problem.

    Attributes:
        state: ``"P1"`` (singlet, period D) or ``"P2"`` (doublet, period 2D). For P1 a signed
            ``omega`` covers P1+ (omega > 0, root tilted toward the hair the interface runs to)
            and P1- (omega < 0).
        tilted: whether the root inclination ``omega`` enters the energy. With ``False`` the
            compiled energy has no tilt term and ``params.omega`` is ignored.
        three_d: use the 3D array mapping (paper eqs. hairCassie, hairantiCassie): the Young
            angle is replaced by the Cassie angle in the shape and equilibrium and by the
            anti-Cassie angle in the pinning test. Needs ``params.a_over_dy``.
        pressure: Laplace pressure terms (module :mod:`jaxhair.pressure`): interfaces are arcs
            of radius 1/P and the energy has ``-P x (liquid area)``. With ``False`` (default)
            none of these terms is compiled and ``params.pressure`` is ignored. For the doublet
            (P2) both interfaces of the period are arcs: the one joining the facing tips and
            the one joining the contact points s0 (:func:`jaxhair.discrete.pressure_interface`).
    """

    state: State = "P1"
    tilted: bool = False
    three_d: bool = False
    pressure: bool = False

    def __post_init__(self):
        check_state(self.state)
        if self.state == "P2" and self.tilted:
            raise ValueError(
                "state 'P2' with tilted=True is not supported: the doublet's mirror symmetry "
                "(alpha = pi/2) needs vertical roots"
            )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class HairParams:
    """Traced physical parameters (each a scalar or an array; shapes broadcast).

    Attributes:
        theta: Young angle theta_Y of the hair material [rad], in (0, pi).
        w: flexibility w = L / lambda = sqrt(gamma/K) L (dimensionless), > 0.
        D: hair spacing D/L (Dx/L in 3D), > 0.
        omega: signed root inclination Omega from +z toward +x [rad], |omega| < pi/2.
        a_over_dy: hair radius over the y-spacing, a/Dy, in (0, 0.5] (3D only).
        pressure: Laplace pressure P = p L / gamma = L / R (liquid minus gas, in gamma/L), with
            |P| D / 2 < 1 (an arc of radius 1/|P| must span the spacing). P > 0: interfaces sag
            into the gas and push the tips down (finite drop, diving insect); P < 0: they bulge
            into the liquid and pull the tips up. Used only by ``Scene(pressure=True)``.
            Default ``None``: no pressure, and no leaf in the pytree, so code that builds
            ``HairParams`` from the first five fields and vmaps over it is unchanged
            (:func:`pressure_value` reads it as 0).
    """

    theta: jax.Array
    w: jax.Array
    D: jax.Array
    omega: jax.Array = 0.0
    a_over_dy: jax.Array = 0.0
    pressure: jax.Array | None = None


def pressure_value(params: HairParams):
    """The Laplace pressure of ``params`` [gamma/L]: ``params.pressure``, or 0 where it is
    ``None`` (the default)."""
    if params.pressure is None:
        return jnp.zeros_like(jnp.asarray(params.w))
    return params.pressure


def make_params(
    theta, w, D, omega=0.0, a_over_dy=0.0, *, scene: Scene | None = None, pressure=None
):
    """Build :class:`HairParams` from numbers or arrays, validating them outside ``jit``.

    Raises ``ValueError`` naming the parameter, its offending value and the allowed range
    (non-finite, non-real, negative or out-of-range values; a non-zero ``omega`` in a doublet
    scene, whose mirror symmetry needs vertical roots). Values that are JAX tracers are not
    checked (validation belongs outside traced code).
    """
    scene = Scene() if scene is None else scene
    _check_numbers(scene, theta, w, D, omega, a_over_dy, pressure)
    return HairParams(
        theta=jnp.asarray(theta),
        w=jnp.asarray(w),
        D=jnp.asarray(D),
        omega=jnp.asarray(omega),
        a_over_dy=jnp.asarray(a_over_dy),
        pressure=None if pressure is None else jnp.asarray(pressure),
    )


def validate_params(scene: Scene, params: HairParams) -> HairParams:
    """Check an existing :class:`HairParams` (e.g. built directly, not by :func:`make_params`)
    against ``scene`` with the same rules as :func:`make_params`; returns ``params`` unchanged.
    Host side: call it at the entry of a public function, outside ``jit`` (tracers pass)."""
    _check_numbers(
        scene, params.theta, params.w, params.D, params.omega, params.a_over_dy, params.pressure
    )
    return params


def _check_numbers(scene, theta, w, D, omega, a_over_dy, pressure=None):
    _check("theta", theta, 0.0, math.pi, "(0, pi) rad")
    _check("w", w, 0.0, math.inf, "(0, inf)")
    _check("D", D, 0.0, math.inf, "(0, inf)")
    _check("omega", omega, -math.pi / 2, math.pi / 2, "(-pi/2, pi/2) rad")
    if scene.state == "P2":
        # Scene forbids tilted doublets; an untilted one would silently ignore omega.
        _check(
            "omega",
            omega,
            0.0,
            0.0,
            "{0} for state 'P2' (the doublet needs vertical roots)",
            closed_lo=True,
            closed_hi=True,
        )
    if scene.three_d:
        _check("a_over_dy", a_over_dy, 0.0, 0.5, "(0, 0.5]", closed_hi=True)
    if pressure is not None:
        check_pressure(pressure, D)


def check_pressure(pressure, D, name: str = "pressure"):
    """Laplace pressure must be finite with ``|P| D / 2 < 1`` (no arc of radius 1/|P| spans D
    otherwise). ValueError naming the parameter and the allowed range ``(-2/D, 2/D)``."""
    if isinstance(pressure, jax.core.Tracer) or isinstance(D, jax.core.Tracer):
        return pressure
    arr = _as_real_array(name, pressure)
    d = np.broadcast_to(_as_real_array("D", D), np.broadcast_shapes(arr.shape, np.shape(D)))
    arr = np.broadcast_to(arr, d.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        bad = ~np.isfinite(arr) | ~(np.abs(arr) * d < 2.0)
    if np.any(bad):
        i = np.flatnonzero(bad.ravel())[0]
        lim = 2.0 / float(d.ravel()[i])
        raise ValueError(
            f"{name} = {float(arr.ravel()[i])!r} is outside the allowed range "
            f"({-lim:.6g}, {lim:.6g}) (|P| D / 2 < 1 at D = {float(d.ravel()[i])!r})"
        )
    return pressure


def _as_real_array(name, value):
    """``value`` as a float numpy array; ValueError naming ``name`` if it is not real numbers."""
    try:
        arr = np.asarray(value)
    except Exception as err:  # ragged lists and the like
        raise ValueError(f"{name} = {value!r} is not an array of real numbers") from err
    if arr.dtype == object or arr.dtype.kind not in "biuf":
        raise ValueError(f"{name} = {value!r} is not an array of real numbers")
    return arr.astype(float)


def _check(name, value, lo, hi, allowed, closed_lo=False, closed_hi=False):
    if isinstance(value, jax.core.Tracer):
        return
    arr = _as_real_array(name, value)
    below = (arr < lo) if closed_lo else (arr <= lo)
    above = (arr > hi) if closed_hi else (arr >= hi)
    bad = ~np.isfinite(arr) | below | above
    if np.any(bad):
        first = float(arr[bad].flat[0])
        raise ValueError(f"{name} = {first!r} is outside the allowed range {allowed}")


def check_s0(s0, name: str = "s0"):
    """Contact heights must be finite and in [0, 1] (units of L). Returns ``s0`` unchanged."""
    _check(name, s0, 0.0, 1.0, "[0, 1]", closed_lo=True, closed_hi=True)
    return s0


def check_state(state, name: str = "state"):
    """A state name must be one of :data:`STATES`. Returns it unchanged."""
    if not isinstance(state, str) or state not in STATES:
        raise ValueError(f"{name} = {state!r} is not allowed: {name} must be one of {STATES}")
    return state


# Largest mesh accepted: far past any useful resolution (the O(h^2) error at N = 1024 is already
# ~1e-8 gamma L), and it keeps an accidental huge N from allocating (B, N) arrays of gigabytes.
MAX_SEGMENTS = 1 << 16
# Largest sweep grid side, as on the command line (2001 x 2001 is 4e6 points).
MAX_GRID = 2001


def _check_int(name, n, lo, hi):
    if isinstance(n, jax.core.Tracer):
        raise ValueError(f"{name} must be a static Python integer, got a traced value")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        if isinstance(n, (float, np.floating)) and float(n).is_integer():
            n = int(n)
        else:
            raise ValueError(f"{name} = {n!r} is not an integer; allowed range [{lo}, {hi}]")
    if not lo <= int(n) <= hi:
        raise ValueError(f"{name} = {int(n)} is outside the allowed range [{lo}, {hi}]")
    return int(n)


def check_segments(n_segments, n_lower: int = 1):
    """Validate a mesh size: ``n_segments`` segments per hair in total, ``n_lower`` of them on
    [0, s0]; both integers with ``1 <= n_lower < n_segments <= MAX_SEGMENTS`` (each of the two
    segment groups needs at least one segment). Returns ``(n_segments, n_lower)`` as ints."""
    n_segments = _check_int("n_segments", n_segments, 2, MAX_SEGMENTS)
    n_lower = _check_int("n_lower", n_lower, 1, n_segments - 1)
    return n_segments, n_lower


def check_grid(n_theta, n_w):
    """Validate sweep grid sizes: integers in [2, MAX_GRID] each. Returns them as ints."""
    return _check_int("n_theta", n_theta, 2, MAX_GRID), _check_int("n_w", n_w, 2, MAX_GRID)


def cassie_angle(theta_y, a_over_dy):
    """Cassie angle of the wetted part of a 3D hair row (paper eq. hairCassie) [rad]:
    ``cos theta_C = -1 + 2 (a/Dy) [sin theta_Y + (pi - theta_Y) cos theta_Y]``.
    (Its home is here because :func:`wetting_angles` needs it; the inverse maps are in
    :mod:`jaxhair.closed_forms`, which re-exports this one.)"""
    c = -1.0 + 2.0 * a_over_dy * (jnp.sin(theta_y) + (jnp.pi - theta_y) * jnp.cos(theta_y))
    return jnp.arccos(jnp.clip(c, -1.0, 1.0))


def anti_cassie_angle(theta_y, a_over_dy):
    """Anti-Cassie angle used in the 3D pinning test (paper eq. hairantiCassie) [rad]:
    ``cos theta_bar_C = 1 - 2 (a/Dy) [sin theta_Y - theta_Y cos theta_Y]``."""
    c = 1.0 - 2.0 * a_over_dy * (jnp.sin(theta_y) - theta_y * jnp.cos(theta_y))
    return jnp.arccos(jnp.clip(c, -1.0, 1.0))


def wetting_angles(scene: Scene, params: HairParams):
    """Return ``(theta_shape, theta_pin)``: the angle used in the shape/equilibrium and in the
    Gibbs pinning test. 2D: both are theta_Y. 3D: Cassie and anti-Cassie angles (paper eqs.
    hairCassie and hairantiCassie)."""
    if not scene.three_d:
        return params.theta, params.theta
    return (
        cassie_angle(params.theta, params.a_over_dy),
        anti_cassie_angle(params.theta, params.a_over_dy),
    )


def root_angle(scene: Scene, params: HairParams):
    """Root inclination Omega entering the energy: exactly zero for untilted scenes."""
    return params.omega if scene.tilted else jnp.zeros_like(params.w)


def __getattr__(name):
    # Old import path of a name that moved up the layers (this module imports nothing from
    # jaxhair, so the name is resolved from the package, which has imported it by then).
    if name == "check_doublet_clearance":
        return sys.modules["jaxhair.analytic"].check_doublet_clearance
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
