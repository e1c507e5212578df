"""Static scene structure and traced physical parameters.

A problem has two kinds of input, kept apart so that ``jit``, ``vmap``, ``grad`` and implicit
differentiation work:

* :class:`Scene` -- the static structure (which state, tilted roots or not, 2D or 3D). It is a
  hashable frozen dataclass, passed as a static argument; changing it recompiles.
* :class:`HairParams` -- the numbers (``theta``, ``w``, ``D``, ``omega``, ``a_over_dy``). It is a
  pytree of arrays; any leaf may carry a batch dimension and be differentiated.

Units: lengths in the hair length L, energies in gamma*L (2D, per unit depth) or gamma*Dy*L (3D),
angles in radians. ``w = sqrt(gamma/K) L`` in 2D and ``sqrt(gamma Dy/K) L`` in 3D (paper Sec. 3D).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair.closed_forms import anti_cassie_angle, cassie_angle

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
    """

    state: State = "P1"
    tilted: bool = False
    three_d: bool = False

    def __post_init__(self):
        if self.state not in STATES:
            raise ValueError(f"state must be one of {STATES}, got {self.state!r}")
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
    """

    theta: jax.Array
    w: jax.Array
    D: jax.Array
    omega: jax.Array = 0.0
    a_over_dy: jax.Array = 0.0


def make_params(theta, w, D, omega=0.0, a_over_dy=0.0, *, scene: Scene | None = None):
    """Build :class:`HairParams` from numbers or arrays, validating them outside ``jit``.

    Raises ``ValueError`` naming the parameter, its offending value and the allowed range.
    Values that are JAX tracers are not checked (validation belongs outside traced code).
    """
    scene = Scene() if scene is None else scene
    _check("theta", theta, 0.0, math.pi, "(0, pi) rad")
    _check("w", w, 0.0, math.inf, "(0, inf)")
    _check("D", D, 0.0, math.inf, "(0, inf)")
    _check("omega", omega, -math.pi / 2, math.pi / 2, "(-pi/2, pi/2) rad")
    if scene.three_d:
        _check("a_over_dy", a_over_dy, 0.0, 0.5, "(0, 0.5]", closed_hi=True)
    return HairParams(
        theta=jnp.asarray(theta),
        w=jnp.asarray(w),
        D=jnp.asarray(D),
        omega=jnp.asarray(omega),
        a_over_dy=jnp.asarray(a_over_dy),
    )


def _check(name, value, lo, hi, allowed, closed_hi=False):
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr) | (arr <= lo) | ((arr > hi) if closed_hi else (arr >= hi))
    if np.any(bad):
        first = float(arr[bad].flat[0])
        raise ValueError(f"{name} = {first!r} is outside the allowed range {allowed}")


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
