"""Physical units: from material and geometry (SI) to the dimensionless flexibility w, and back.

All inputs and outputs are SI: Young's modulus ``E`` [Pa], hair size ``a`` [m] (radius of a round
hair, side of a square one), surface tension ``gamma`` [N/m], hair length ``L`` [m], spacings
``Dx``, ``Dy`` [m], bending stiffness ``K`` [N m^2] (per hair) or [N m] (per unit depth, for
sheets). The functions are pure, broadcast like numpy, and work under ``jax.jit`` / ``jax.grad``
(validation is skipped for traced values). Invalid inputs raise ``ValueError`` naming the
parameter, its value and the allowed range.

Formulas
--------
* Second moment of area: ``I = pi a^4 / 4`` (round, radius a), ``I = a^4 / 12`` (square, side a);
  bending stiffness ``K = E I``. The paper writes ``K = (1/4) pi E a^4`` and ``K = (1/12) E a^4``:
  the same thing.
* 2D (a row of sheets, paper Sec. 2D): ``w = sqrt(gamma / K') L = L / lambda`` with ``K'`` the
  bending stiffness *per unit depth* [N m] and ``lambda = sqrt(K'/gamma)`` the elastocapillary
  length. A row of discrete hairs, one every ``Dy`` along y, has ``K' = K / Dy``; a continuous
  wall of thickness t has ``K' = E t^3 / 12`` (no Poisson factor, as for a beam).
* 3D (paper Sec. "A three dimensional model"): ``w = sqrt(gamma Dy / K) L``, which is the 2D form
  with ``K' = K / Dy``: the two definitions coincide for a row of hairs.
* Critical point (paper eq. criticalPoint): ``w0 = sqrt(L / Dx)``.

The paper's two estimates, recomputed (:func:`ladys_mantle_estimate`, :func:`hema_posts_estimate`,
printed by ``examples/design_units.py``)
-------------------------------------------------------------------------------------------------
(i) Lady's Mantle. The paper sets w ~ w0, i.e. ``sqrt(L/Dx) = sqrt(gamma Dy/K) L``, so
``K = gamma Dx Dy L`` and, with Dx = Dy = D, ``E = 4 gamma D^2 L / (pi a^4)`` (round hairs); it
prints ``E ~ gamma D^2 L / a^4 ~ 100 MPa`` for L = 1 mm, D = 0.5 um, a = 10 um, gamma = 0.07 N/m.
That does **not** follow: with D = 0.5 um the printed formula gives E = 1.75 kPa (2.23 kPa with the
4/pi of K = pi E a^4/4), about 5e4 times smaller than 100 MPa. A spacing of 0.5 um is also
impossible for hairs of radius 10 um (a/Dy = 20; hairs need Dy > 2a). 100 MPa follows from the
printed formula for D = 120 um (106 um with the 4/pi), i.e. D ~ 0.1 mm; D = 0.5 mm would give
E = 1.75 GPa (2.2 GPa). The printed "0.5 um" is most likely a misprint for a spacing of order
0.1 mm.

(ii) HEMA posts of Mock et al. (square side a = 100 um, spacing d = 500 um, L = 500 um,
E = 0.5 MPa, gamma = 0.07 N/m; K = E a^4/12 = 4.17e-12 N m^2). The paper says w ~ 0.5 and
w0 ~ 1. The 3D definition ``sqrt(gamma Dy/K) L`` with Dy = d gives **w = 1.45** (it is also the 2D
definition with K per unit depth K/d). Treating the row as a continuous wall of thickness a
(K' = E a^3/12) gives **w = 0.65**, the only reading near 0.5; the literal ``sqrt(gamma/K) L``
with K in N m^2 is not dimensionless. None of them gives 0.5: the 3D one would need E = 4.2 MPa,
L = 173 um or Dy = 60 um (less than the post side). ``w0 = sqrt(L/d) = 1`` does hold (0.91 if d
is the gap between posts rather than the pitch). So with the paper's own 3D definition the posts
sit above w0 (w/w0 = 1.45), not below it as the printed 0.5 suggests.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

SHAPES = ("round", "square")

__all__ = [
    "SHAPES",
    "PaperEstimate",
    "bending_stiffness",
    "critical_flexibility",
    "elastocapillary_length",
    "elastocapillary_length_3d",
    "flexibility",
    "flexibility_2d",
    "flexibility_sheet",
    "hair_length_for_flexibility",
    "hema_posts_estimate",
    "ladys_mantle_estimate",
    "paper_modulus_estimate",
    "second_moment_of_area",
    "sheet_stiffness",
    "spacing_for_modulus",
    "youngs_modulus_for_flexibility",
]


# ---------------------------------------------------------------- validation


def _positive(name, value, unit):
    """Raise ValueError unless every element of ``value`` is finite and > 0 (tracers pass)."""
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr) | (arr <= 0.0)
    if np.any(bad):
        first = float(arr[bad].flat[0])
        raise ValueError(f"{name} = {first!r} is outside the allowed range (0, inf) {unit}")


def _shape(shape):
    if shape not in SHAPES:
        raise ValueError(f"shape = {shape!r} is not allowed; allowed values are {SHAPES}")


def _f(x):
    return jnp.asarray(x, dtype=jnp.result_type(float))


# ---------------------------------------------------------------- stiffness and lengths


def second_moment_of_area(a, shape="round"):
    """Second moment of area I [m^4] of the hair cross-section about its bending axis.

    Args:
        a: radius [m] for ``shape="round"``, side [m] for ``shape="square"``.
        shape: ``"round"`` (I = pi a^4/4) or ``"square"`` (I = a^4/12).
    """
    _shape(shape)
    _positive("a", a, "m")
    a = _f(a)
    return (math.pi / 4.0) * a**4 if shape == "round" else a**4 / 12.0


def bending_stiffness(E, a, shape="round"):
    """Bending stiffness of one hair, K = E I [N m^2]: ``pi E a^4/4`` (round, radius a) or
    ``E a^4/12`` (square, side a), as the paper's ``K = (1/4) pi E a^4`` and ``(1/12) E a^4``.

    Args:
        E: Young's modulus [Pa]. a: radius or side [m]. shape: ``"round"`` or ``"square"``.
    """
    _positive("E", E, "Pa")
    return _f(E) * second_moment_of_area(a, shape)


def sheet_stiffness(E, thickness):
    """Bending stiffness per unit depth of a continuous wall (sheet) of the given thickness,
    K' = E t^3/12 [N m] (beam form, no Poisson factor)."""
    _positive("E", E, "Pa")
    _positive("thickness", thickness, "m")
    return _f(E) * _f(thickness) ** 3 / 12.0


def elastocapillary_length(K_per_depth, gamma):
    """2D elastocapillary length lambda = sqrt(K'/gamma) [m] from the bending stiffness per unit
    depth K' [N m] (for a row of hairs K' = K/Dy) and the surface tension gamma [N/m]."""
    _positive("K_per_depth", K_per_depth, "N m")
    _positive("gamma", gamma, "N/m")
    return jnp.sqrt(_f(K_per_depth) / _f(gamma))


def elastocapillary_length_3d(K, gamma, Dy):
    """3D elastocapillary length lambda = sqrt(K/(gamma Dy)) [m] of a hair of stiffness K [N m^2]
    in an array with spacing Dy [m] across the bending plane; w = L/lambda."""
    _positive("K", K, "N m^2")
    _positive("gamma", gamma, "N/m")
    _positive("Dy", Dy, "m")
    return jnp.sqrt(_f(K) / (_f(gamma) * _f(Dy)))


# ---------------------------------------------------------------- flexibility w and inverses


def flexibility(E, a, gamma, L, Dy, shape="round"):
    """Dimensionless flexibility of a hair array, ``w = sqrt(gamma Dy / K) L`` with K = E I
    (paper Sec. 3D; equal to the 2D ``sqrt(gamma/K') L`` with K' = K/Dy per unit depth).

    Args:
        E: Young's modulus [Pa]. a: radius (round) or side (square) [m]. gamma: surface tension
            [N/m]. L: hair length [m]. Dy: spacing across the bending plane [m].
        shape: ``"round"`` or ``"square"``.
    """
    _positive("gamma", gamma, "N/m")
    _positive("L", L, "m")
    _positive("Dy", Dy, "m")
    K = bending_stiffness(E, a, shape)
    return jnp.sqrt(_f(gamma) * _f(Dy) / K) * _f(L)


def flexibility_2d(K_per_depth, gamma, L):
    """2D flexibility ``w = sqrt(gamma/K') L`` [-] from the stiffness per unit depth K' [N m]."""
    _positive("L", L, "m")
    return _f(L) / elastocapillary_length(K_per_depth, gamma)


def flexibility_sheet(E, thickness, gamma, L):
    """2D flexibility of a row of continuous walls of the given thickness: K' = E t^3/12,
    ``w = sqrt(12 gamma / (E t^3)) L``."""
    return flexibility_2d(sheet_stiffness(E, thickness), gamma, L)


def critical_flexibility(L, Dx):
    """Critical point of the P1 <-> F transition, ``w0 = sqrt(L/Dx)`` (paper eq. criticalPoint)."""
    _positive("L", L, "m")
    _positive("Dx", Dx, "m")
    return jnp.sqrt(_f(L) / _f(Dx))


def youngs_modulus_for_flexibility(w, a, gamma, L, Dy, shape="round"):
    """Young's modulus E [Pa] that gives flexibility ``w``: ``E = gamma Dy L^2 / (w^2 I)``
    (inverse of :func:`flexibility` in E)."""
    _positive("w", w, "(dimensionless)")
    _positive("gamma", gamma, "N/m")
    _positive("L", L, "m")
    _positive("Dy", Dy, "m")
    return _f(gamma) * _f(Dy) * _f(L) ** 2 / (_f(w) ** 2 * second_moment_of_area(a, shape))


def hair_length_for_flexibility(w, E, a, gamma, Dy, shape="round"):
    """Hair length L [m] that gives flexibility ``w``: ``L = w lambda``, lambda =
    sqrt(K/(gamma Dy)) (inverse of :func:`flexibility` in L)."""
    _positive("w", w, "(dimensionless)")
    K = bending_stiffness(E, a, shape)
    return _f(w) * elastocapillary_length_3d(K, gamma, Dy)


def paper_modulus_estimate(gamma, D, L, a):
    """The paper's order-of-magnitude form ``E ~ gamma D^2 L / a^4`` [Pa] (Lady's Mantle; from
    w = w0 with Dx = Dy = D, dropping the 4/pi of K = pi E a^4/4)."""
    for name, v, u in (("gamma", gamma, "N/m"), ("D", D, "m"), ("L", L, "m"), ("a", a, "m")):
        _positive(name, v, u)
    return _f(gamma) * _f(D) ** 2 * _f(L) / _f(a) ** 4


def spacing_for_modulus(E, gamma, L, a, *, exact=True):
    """Spacing D = Dx = Dy [m] at which hairs of modulus E sit at the critical point w = w0.

    ``exact=True`` uses K = pi E a^4/4 (round hairs): ``D = sqrt(pi E a^4 / (4 gamma L))``;
    ``exact=False`` inverts the paper's printed form ``E = gamma D^2 L / a^4``."""
    for name, v, u in (("E", E, "Pa"), ("gamma", gamma, "N/m"), ("L", L, "m"), ("a", a, "m")):
        _positive(name, v, u)
    factor = math.pi / 4.0 if exact else 1.0
    return jnp.sqrt(factor * _f(E) * _f(a) ** 4 / (_f(gamma) * _f(L)))


# ---------------------------------------------------------------- the paper's two estimates


class PaperEstimate(NamedTuple):
    """One of the paper's physical estimates, recomputed. ``values`` holds the computed numbers
    (SI; dimensionless for w), ``printed`` the paper's printed numbers, ``verdict`` plain text."""

    name: str
    inputs: dict
    values: dict
    printed: dict
    verdict: str


def ladys_mantle_estimate(L=1e-3, D=0.5e-6, a=10e-6, gamma=0.07, E_printed=100e6):
    """Recompute the paper's Lady's Mantle estimate (round hairs, Dx = Dy = D, w ~ w0).

    Returns a :class:`PaperEstimate` with: the printed formula ``gamma D^2 L/a^4`` at the printed
    spacing, the exact ``E`` for w = w0 (with 4/pi), the spacing that gives ``E_printed`` by either
    form, E at D = 0.5 mm, w and w0 at the printed spacing with ``E_printed``, and a/Dy."""
    E_formula = paper_modulus_estimate(gamma, D, L, a)
    w0 = critical_flexibility(L, D)
    E_exact = youngs_modulus_for_flexibility(w0, a, gamma, L, D, "round")
    D_formula = spacing_for_modulus(E_printed, gamma, L, a, exact=False)
    D_exact = spacing_for_modulus(E_printed, gamma, L, a, exact=True)
    values = {
        "E_printed_formula_at_printed_D": float(E_formula),
        "E_exact_at_printed_D": float(E_exact),
        "D_for_E_printed_formula": float(D_formula),
        "D_for_E_printed_exact": float(D_exact),
        "E_formula_at_D_0.5mm": float(paper_modulus_estimate(gamma, 0.5e-3, L, a)),
        "E_exact_at_D_0.5mm": float(
            youngs_modulus_for_flexibility(critical_flexibility(L, 0.5e-3), a, gamma, L, 0.5e-3)
        ),
        "w_at_printed_D_and_E": float(flexibility(E_printed, a, gamma, L, D, "round")),
        "w0_at_printed_D": float(w0),
        "a_over_Dy_at_printed_D": float(a / D),
        "w0_at_D_for_E_printed_exact": float(critical_flexibility(L, D_exact)),
    }
    ratio = E_printed / values["E_printed_formula_at_printed_D"]
    verdict = (
        f"E ~ gamma D^2 L / a^4 with D = {D * 1e6:g} um gives "
        f"{values['E_printed_formula_at_printed_D'] / 1e3:.3g} kPa "
        f"({values['E_exact_at_printed_D'] / 1e3:.3g} kPa with K = pi E a^4/4), not "
        f"{E_printed / 1e6:g} MPa (a factor {ratio:.2g} smaller). The printed spacing is also "
        f"geometrically impossible: a/Dy = {values['a_over_Dy_at_printed_D']:g} > 1/2. "
        f"{E_printed / 1e6:g} MPa follows for D = {D_formula * 1e6:.0f} um (printed form) or "
        f"{D_exact * 1e6:.0f} um (with 4/pi), i.e. D ~ 0.1 mm; D = 0.5 mm would give "
        f"{values['E_formula_at_D_0.5mm'] / 1e9:.3g} GPa. The printed 0.5 um is a misprint."
    )
    return PaperEstimate(
        "Lady's Mantle",
        {"L": L, "Dx": D, "Dy": D, "a": a, "gamma": gamma, "shape": "round"},
        values,
        {"E": E_printed, "Dx=Dy": D},
        verdict,
    )


def hema_posts_estimate(a=100e-6, d=500e-6, L=500e-6, E=0.5e6, gamma=0.07, w_printed=0.5):
    """Recompute the paper's HEMA-posts estimate (Mock et al.; square posts of side a, spacing d).

    Returns a :class:`PaperEstimate` with w by the 3D definition (Dy = d, also the 2D one with K
    per unit depth K/d), by a continuous wall of thickness a, the literal sqrt(gamma/K) L in SI
    (not dimensionless), w0 = sqrt(L/d) (and with d read as the gap, pitch d + a), and the E, L,
    Dy that would give the printed w."""
    K = bending_stiffness(E, a, "square")
    w3d = flexibility(E, a, gamma, L, d, "square")
    w_sheet = flexibility_sheet(E, a, gamma, L)
    values = {
        "K": float(K),
        "w_3d": float(w3d),
        "w_2d_K_per_depth_K_over_d": float(flexibility_2d(K / d, gamma, L)),
        "w_2d_wall_thickness_a": float(w_sheet),
        "w_literal_sqrt_gamma_over_K_times_L_SI": float(jnp.sqrt(gamma / K) * L),
        "w0": float(critical_flexibility(L, d)),
        "w0_if_d_is_gap": float(critical_flexibility(L, d + a)),
        "E_for_w_printed_3d": float(
            youngs_modulus_for_flexibility(w_printed, a, gamma, L, d, "square")
        ),
        "L_for_w_printed_3d": float(
            hair_length_for_flexibility(w_printed, E, a, gamma, d, "square")
        ),
        "Dy_for_w_printed_3d": float(w_printed**2 * K / (gamma * L**2)),
    }
    verdict = (
        f"The paper's 3D definition w = sqrt(gamma Dy/K) L with Dy = d gives w = "
        f"{values['w_3d']:.3g} (the 2D form with K per unit depth K/d is identical), not "
        f"{w_printed:g}. Only a continuous wall of thickness a (K' = E a^3/12) comes near: w = "
        f"{values['w_2d_wall_thickness_a']:.3g}. w0 = sqrt(L/d) = {values['w0']:.3g} holds "
        f"({values['w0_if_d_is_gap']:.3g} if d is the gap). w = {w_printed:g} by the 3D "
        f"definition would need E = {values['E_for_w_printed_3d'] / 1e6:.2g} MPa, or L = "
        f"{values['L_for_w_printed_3d'] * 1e6:.0f} um, or Dy = "
        f"{values['Dy_for_w_printed_3d'] * 1e6:.0f} um (< a, impossible). So the posts have "
        f"w/w0 = {values['w_3d'] / values['w0']:.2f}: comparable to w0, as the paper says, but "
        f"above it, not below."
    )
    return PaperEstimate(
        "HEMA posts (Mock et al.)",
        {"a": a, "d": d, "L": L, "E": E, "gamma": gamma, "shape": "square"},
        values,
        {"w": w_printed, "w0": 1.0},
        verdict,
    )
