"""The apparent contact angle of a large drop on a periodic state of the hairs: the generalised
Cassie-Baxter law (the large-drop limit of a finite drop; PHYSICS.md, "Finite drops").

A 2D drop much wider than the pitch D, resting on a periodic state of energy E per hair (relative
to the fully suspended state F, in gamma L; in 3D gamma Dy L per cell with D = Dx), moves its
edge by dx over the composite surface. The free surface above gains gamma cos(theta*) dx of
length per dx of advance, the composite surface under it costs E dx / D relative to F, whose top
is the free interface itself (zero-width tips): per unit length of surface covered, a liquid-gas
interface of length 1 is removed and the state's energy E / D is added. The balance

    cos(theta*) = -1 - E / D

gives F (E = 0) 180 deg and the collapsed state C (E_C = -D - (D + 2) cos theta_Y) Wenzel's
``cos(theta*) = (1 + 2 / D) cos(theta_Y)`` with roughness (D + 2) / D; P1 and P2 lie between.

Outside [-1, 1] there is no apparent angle: ``cos(theta*) < -1`` (E > 0, the state lies above F)
means a drop rests on F instead (180 deg), ``cos(theta*) > 1`` that the liquid spreads into a
film over that state (0 deg). :func:`apparent_angle` clamps to these and says so in
``in_range``; the derivative is zero on a clamp (the angle does not move there).

Under Laplace pressure the law is the P -> 0 limit of a drop (a large drop's curvature vanishes);
applied to a state's grand potential at P != 0 it is the angle of a drop of that curvature only
to leading order.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["ApparentAngle", "apparent_angle", "apparent_cos", "wenzel_cos"]


class ApparentAngle(NamedTuple):
    """Large-drop apparent angle (broadcast like the inputs).

    Attributes:
        theta_app: the apparent angle theta* [rad], clamped to [0, pi].
        cos_theta_app: -1 - E / D, not clamped (< -1: the drop rests on F; > 1: it spreads).
        in_range: whether -1 <= cos_theta_app <= 1 (a real apparent angle).
    """

    theta_app: jax.Array
    cos_theta_app: jax.Array
    in_range: jax.Array


def apparent_cos(energy, D):
    """cos(theta*) = -1 - E / D (module docstring), not clamped. ``energy``: the state's energy per
    hair relative to F [gamma L]; ``D``: the pitch [L]."""
    return -1.0 - jnp.asarray(energy) / jnp.asarray(D)


def apparent_angle(energy, D) -> ApparentAngle:
    """The large-drop apparent angle of a periodic state of energy ``energy`` per hair relative
    to F [gamma L] and pitch ``D`` [L] (generalised Cassie-Baxter; module docstring). jit, vmap
    and grad compatible; the derivative is that of arccos inside the range, zero on a clamp."""
    c = apparent_cos(energy, D)
    in_range = (c >= -1.0) & (c <= 1.0)
    # arccos' derivative diverges at +-1 (F itself sits at -1): the ends and beyond take the
    # constant branch, and the arccos branch an input that keeps its derivative finite
    inside = jnp.abs(c) < 1.0
    ends = jnp.where(c < 0.0, jnp.pi, 0.0)
    theta = jnp.where(inside, jnp.arccos(jnp.where(inside, c, 0.0)), ends)
    return ApparentAngle(theta, c, in_range)


def wenzel_cos(theta_y, D):
    """Wenzel's cos(theta*) = r cos(theta_Y) with the roughness r = (D + 2) / D of a row of
    vertical hairs of length L at pitch D [L] (both sides of every hair wet): the apparent angle
    of the collapsed state C, an independent check of :func:`apparent_cos` at E = E_C."""
    return (1.0 + 2.0 / jnp.asarray(D)) * jnp.cos(theta_y)
