"""The free surface of a 2D drop: a circular arc on its chord, parametrised by its half-angle.

Units: lengths in L, areas in L^2, the curvature ``kappa`` = 1/R = P (the Laplace pressure in
gamma/L). A cap on a chord of length ``c`` with half-angle ``phi`` in (0, pi) (the angle between
the chord and the arc at either end; phi > pi/2 is a cap larger than a half circle) has

    R = c / (2 sin phi),  length = 2 R phi,  area above the chord = R^2 (phi - sin phi cos phi).

Unlike :mod:`jaxhair.pressure`, whose arcs are parametrised by P (a minor arc, |P| c / 2 < 1),
the cap needs phi: P alone does not tell the cap (phi) from its complement (pi - phi), and a drop's
cap is often the major arc (apparent angle above 90 deg). ``length / area`` derivatives obey
d length = kappa d area at fixed chord (the arc is the stationary curve of length - kappa x area),
which is why one Lagrange multiplier, the pressure, sets every arc of the drop.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["PHI_MIN", "cap_area", "cap_curvature", "cap_length", "gap_arc"]

PHI_MIN = 1e-3
"""Smallest half-angle [rad] the drop's cap is solved for (0.06 deg): the closed forms below
lose ~eps / phi^2 relative accuracy to cancellation, 2e-10 there."""


def cap_length(c, phi):
    """Arc length [L] of the cap of half-angle ``phi`` on a chord ``c``: c phi / sin(phi)."""
    return c * phi / jnp.sin(phi)


def cap_area(c, phi):
    """Area between the chord ``c`` and the cap of half-angle ``phi`` [L^2]:
    (c^2 / 4) (phi - sin phi cos phi) / sin^2 phi (c^2 phi / 6 for small phi)."""
    s = jnp.sin(phi)
    return 0.25 * c * c * (phi - s * jnp.cos(phi)) / (s * s)


def cap_curvature(c, phi):
    """Curvature 1/R = 2 sin(phi) / c [1/L] of the cap: the drop's Laplace pressure P."""
    return 2.0 * jnp.sin(phi) / c


_SMALL_ARC = 1e-3  # below this half-angle the gap arc's length and area use their series


def gap_arc(c, kappa):
    """(length [L], area between chord and arc [L^2]) of the minor arc of curvature ``kappa``
    on a chord ``c`` (a gap under the drop, sagging into it): the cap's formulas at the arc's
    half-angle alpha = arcsin(kappa c / 2), by their series 1 + alpha^2/6 and
    c^2 alpha / 6 (1 + 2 alpha^2 / 15) below alpha = 1e-3 (remainders ~1e-13 relative there;
    c = 0, a masked gap, gives 0, 0). The same numbers as :func:`jaxhair.pressure.arc_length`
    and :func:`jaxhair.pressure.segment_area`, in a form whose Hessian compiles ~3x faster
    (measured: 2.1 s against 7.0 s for a row of 12 hairs)."""
    a = jnp.arcsin(0.5 * c * kappa)
    small = a < _SMALL_ARC
    a_s = jnp.where(small, 1.0, a)
    s = jnp.sin(a_s)
    length = jnp.where(small, c * (1.0 + a * a / 6.0), c * a_s / s)
    series = c * c * a / 6.0 * (1.0 + 2.0 * a * a / 15.0)
    return length, jnp.where(small, series, 0.25 * c * c * (a_s - s * jnp.cos(a_s)) / (s * s))
