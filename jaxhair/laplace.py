"""Exact fully suspended state under a Laplace pressure (paper Sec. "The effect of Laplace
Pressure", eq. fullySuspendedLaplace) and the phase lines it predicts.

Units: lengths in L, pressure ``P = p L / gamma = L / R`` (R the interface radius), energies in
gamma L per hair, angles in rad; ``w = sqrt(gamma/K) L`` as everywhere in jaxhair.

Model (PHYSICS.md, "Laplace pressure"). In F every hair bends alike, so the tips stay a
distance D apart and the two circular arcs (radius 1/P) meeting at a tip are mirror images:
each leaves the tip at ``beta`` below the horizontal, ``sin(beta) = P D / 2`` (paper eq. beta),
and the tip carries the vertical dead load ``2 sin(beta) = P D`` (downward for P > 0). The hair
is dry, so nothing else loads it. With the root clamped at ``psi(0) = Omega`` and a free tip
(``psi'(1) = 0``) the elastica is ``psi'' = -lam^2 sin(psi)``, ``lam = w sqrt(P D)``, i.e.

    sin(psi(s)/2) = k sn(lam s + K(k) - lam | k^2),   k = sin(psi_tip/2),
    sin(Omega/2) = k cd(lam | k^2)                    (eq. fullySuspendedLaplace).

For Omega = 0 this has the straight solution for every lam and a buckled one (K(k) = lam) for
``lam > pi/2``, i.e. above Euler's ``w_B = pi / (2 sqrt(P D)) = pi / sqrt(8 sin beta)``.
:func:`psi_tip` returns the fundamental (most bent, stable) solution: the root with the
largest k, hence 0 below w_B and the buckled angle above it. Negative P (gas pressure above the
liquid's) pulls the tips up: the hair is in tension and stays straight for Omega = 0
(``w_B = inf``); for Omega != 0 the root is found on the tension branch (see :func:`psi_tip`).

Gibbs at the tip (paper eq. depin with the arc's angle): the arc leaving a tip towards +x
points at ``pi/2 + beta`` from +z, so a tip with angle psi_tip is pinned on its right face iff
``pi/2 + beta - psi_tip < theta`` and on its left face iff ``psi_tip + pi/2 + beta < theta``.
Hence (for psi_tip >= 0): F -> C at ``theta = 90 deg + beta`` for straight vertical hairs
(below w_B), F -> P by tip depinning at ``theta = psi_tip + 90 deg + beta`` and the critical
point at ``90 deg + beta + Omega``.

Everything here is pure JAX: jit-, vmap- and grad-able in every traced argument (the root in k
is differentiated by the implicit function theorem, :func:`jaxhair.roots.solve_root`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import elliptic, roots

__all__ = [
    "FSolution",
    "beta",
    "buckling_w",
    "critical_theta",
    "depinning_theta",
    "f_collapse_theta",
    "f_floods",
    "f_sag",
    "f_solution",
    "load_parameter",
    "psi_profile",
    "psi_tip",
    "sag_pressure",
]

# Fundamental root in psi_tip: the residual is scanned on this many points of (|Omega|, pi) and
# the bracket refined by multisection (roots.solve_root); 63^9 ~ 1e16 shrinks the bracket to
# rounding in float64.
_N_GRID = 64
_N_ROUNDS = 9
# psi_tip = pi (k = 1, m = 1) is the limit of infinite load; stop the scan just below it.
_PSI_MAX_FRACTION = 1.0 - 1e-12


def beta(P, D):
    """Angle of an F arc below the horizontal at a tip, ``arcsin(P D / 2)`` [rad] (paper eq.
    beta; signed: negative for P < 0). NaN where ``|P| D / 2 > 1`` (no arc of radius 1/P spans
    D)."""
    P, D = jnp.asarray(P), jnp.asarray(D)
    return jnp.arcsin(0.5 * P * D)


def load_parameter(w, P, D):
    """``lam = w sqrt(P D)``: the dimensionless tip load of F (``P D = 2 sin(beta)``), zero for
    P <= 0 (no compression)."""
    return w * jnp.sqrt(jnp.maximum(P * D, 0.0))


def buckling_w(P, D):
    """Euler's buckling flexibility of vertical F hairs, ``w_B = pi / (2 sqrt(P D)) =
    pi / sqrt(8 sin(beta))`` (paper, after eq. fullySuspendedLaplace); ``inf`` for P <= 0."""
    P, D = jnp.asarray(P), jnp.asarray(D)
    load = P * D
    safe = jnp.where(load > 0, load, 1.0)
    return jnp.where(load > 0, 0.5 * math.pi / jnp.sqrt(safe), jnp.inf)


def _residual(psi, lam, omega_abs):
    """k cd(lam | k^2) - sin(|Omega|/2) with k = sin(psi/2) (eq. fullySuspendedLaplace)."""
    k = jnp.sin(0.5 * psi)
    sn, cn, dn, _ = elliptic.ellipj(lam, k * k)
    return k * cn / dn - jnp.sin(0.5 * omega_abs)


def _psi_tip_compression(lam, omega_abs):
    """Fundamental root in psi of :func:`_residual` for lam > 0 (compressive tip load), psi in
    [|Omega|, pi). Zero-load and no-root cases handled by the caller."""
    grid = jnp.linspace(0.0, 1.0, _N_GRID, dtype=lam.dtype)
    lo = jax.lax.stop_gradient(omega_abs)
    hi = math.pi * _PSI_MAX_FRACTION
    # scan in t in [0, 1], psi = lo + (hi - lo) t: the grid stays fixed, the map is traced
    root = roots.solve_root(
        lambda t: _residual(lo + (hi - lo) * t, lam, omega_abs),
        grid,
        n_rounds=_N_ROUNDS,
        from_end=True,
    )
    return lo + (hi - lo) * root.x, root.found


def _psi_tip_tension(w, P, D, omega_abs):
    """Tip angle for a tensile tip load (P < 0, |Omega| > 0): psi'' = +mu^2 sin(psi),
    mu = w sqrt(-P D), psi(0) = Omega, psi'(1) = 0; the hair straightens, 0 < psi_tip < Omega.
    With chi = pi - psi this is the compressive problem chi'' = -mu^2 sin(chi) with root angle
    chi(0) = pi - |Omega|, solved by the same residual (tip angle chi_tip in (pi - |Omega|, pi))."""
    mu = w * jnp.sqrt(-P * D)
    grid = jnp.linspace(0.0, 1.0, _N_GRID, dtype=mu.dtype)
    lo = jax.lax.stop_gradient(math.pi - omega_abs)
    hi = math.pi * _PSI_MAX_FRACTION
    chi0 = math.pi - omega_abs
    root = roots.solve_root(
        lambda t: _residual(lo + (hi - lo) * t, mu, chi0),
        grid,
        n_rounds=_N_ROUNDS,
        from_end=True,
    )
    chi_tip = lo + (hi - lo) * root.x
    return math.pi - chi_tip, root.found


def psi_tip(w, P, D, omega=0.0):
    """Tip angle psi(1) of the F state under pressure [rad] (eq. fullySuspendedLaplace).

    ``w`` flexibility, ``P`` pressure in gamma/L, ``D`` spacing in L, ``omega`` signed root
    angle [rad]. Returns the fundamental (stable) solution, odd in omega: for omega = 0 it is 0
    below :func:`buckling_w` and the buckled angle (toward +x by convention) above it. For
    P < 0 (tensile tip load, hair pulled upright) |psi_tip| <= |omega|. P = 0 gives omega.
    NaN where ``|P| D / 2 >= 1`` or the root search finds no root.
    """
    w, P, D, omega = jnp.broadcast_arrays(*(jnp.asarray(x, float) for x in (w, P, D, omega)))
    return _psi_tip_scalar_vmapped(w, P, D, omega)


def _psi_tip_one(w, P, D, omega):
    om = jnp.abs(omega)
    sign = jnp.where(omega < 0, -1.0, 1.0)
    lam = load_parameter(w, P, D)
    # Each branch gets inputs where its root exists even when its value is not used (the
    # "double where"): an unused branch must not feed NaN/inf into the derivatives.
    straight = (om == 0) & (lam <= 0.5 * math.pi)  # Omega = 0 below Euler: only psi = 0
    lam_c = jnp.where((P > 0) & ~straight, lam, 2.0)
    comp, _ = _psi_tip_compression(lam_c, om)
    tension = (P < 0) & (om > 0)
    P_t = jnp.where(tension, P, -1.0)
    om_t = jnp.where(tension, om, 0.1)
    tens, _ = _psi_tip_tension(w, P_t, D, om_t)
    comp = jnp.where(straight, 0.0, comp)
    tens = jnp.where(om == 0, 0.0, tens)
    out = jnp.where(P > 0, comp, jnp.where(P < 0, tens, om))
    ok = jnp.abs(0.5 * P * D) < 1.0
    return jnp.where(ok, sign * out, jnp.nan)


def _psi_tip_scalar_vmapped(w, P, D, omega):
    if w.ndim == 0:
        return _psi_tip_one(w, P, D, omega)
    flat = [x.reshape(-1) for x in (w, P, D, omega)]
    return jax.vmap(_psi_tip_one)(*flat).reshape(w.shape)


class FSolution(NamedTuple):
    """Exact F state under pressure (one point or broadcast arrays).

    Attributes:
        psi_tip: psi(1) [rad].
        lam: load parameter w sqrt(P D) (0 for P <= 0).
        x_tip, z_tip: tip position relative to the root [L].
        energy: free energy relative to straight F hairs at the same P [gamma L]:
            bending + P D (z_tip - cos Omega) (the arcs keep their shape, the liquid area
            grows by D times the tip's descent).
    """

    psi_tip: jax.Array
    lam: jax.Array
    x_tip: jax.Array
    z_tip: jax.Array
    energy: jax.Array


def _compressed_shape(lam, k, sign):
    """Tip position and bending integral int psi'^2 ds of the compressed elastica with
    sin(psi/2) = k sn(lam s + c), c = K - lam (see the module docstring)."""
    m = k * k
    K = elliptic.ellipk(m)
    E = elliptic.ellipe(m)
    c = K - lam
    _, cn_c, _, ph_c = elliptic.ellipj(c, m)
    E_c = elliptic.ellipeinc(ph_c, m)
    x_tip = sign * 2.0 * k * cn_c / lam  # int 2 k sn dn du / lam, cn(K) = 0
    z_tip = -1.0 + 2.0 * (E - E_c) / lam  # int (1 - 2 m sn^2) du / lam
    bend_int = 4.0 * lam * (E - E_c - (1.0 - m) * lam)  # 4 m lam int cn^2 du
    return x_tip, z_tip, bend_int


def f_solution(w, P, D, omega=0.0) -> FSolution:
    """Tip angle, tip position and energy of the exact F state (compressive or zero load;
    for P < 0 only psi_tip is given, the other fields are NaN). Broadcasts; vmap/grad-able."""
    w, P, D, omega = jnp.broadcast_arrays(*(jnp.asarray(x, float) for x in (w, P, D, omega)))
    psi_l = psi_tip(w, P, D, omega)
    lam = load_parameter(w, P, D)
    safe_lam = jnp.where(lam > 0, lam, 1.0)
    k = jnp.sin(0.5 * jnp.abs(psi_l))
    sign = jnp.where(psi_l < 0, -1.0, 1.0)
    x_c, z_c, bend = _compressed_shape(safe_lam, k, sign)
    # zero load: the straight tilted hair
    x_tip = jnp.where(lam > 0, x_c, jnp.sin(omega))
    z_tip = jnp.where(lam > 0, z_c, jnp.cos(omega))
    bend = jnp.where(lam > 0, bend, 0.0)
    energy = 0.5 * bend / w**2 + P * D * (z_tip - jnp.cos(omega))
    nan = jnp.full_like(w, jnp.nan)
    tens = P < 0
    return FSolution(
        psi_tip=psi_l,
        lam=lam,
        x_tip=jnp.where(tens, nan, x_tip),
        z_tip=jnp.where(tens, nan, z_tip),
        energy=jnp.where(tens, nan, energy),
    )


def psi_profile(s, w, P, D, omega=0.0):
    """psi(s) of the exact compressed F hair (P > 0) [rad] at arc lengths ``s`` in [0, 1]:
    ``2 sign arcsin(k sn(lam s + K - lam | k^2))``. Scalar parameters, array ``s``."""
    psi_l = psi_tip(w, P, D, omega)
    lam = load_parameter(w, P, D)
    k = jnp.sin(0.5 * jnp.abs(psi_l))
    m = k * k
    sign = jnp.where(psi_l < 0, -1.0, 1.0)
    sn, _, _, _ = elliptic.ellipj(lam * jnp.asarray(s) + elliptic.ellipk(m) - lam, m)
    return sign * 2.0 * jnp.arcsin(jnp.clip(k * sn, -1.0, 1.0))


def f_collapse_theta(P, D):
    """Young angle of the F -> C line for straight vertical hairs (w below w_B): the tip
    depins where ``theta = pi/2 + beta`` [rad]."""
    return 0.5 * math.pi + beta(P, D)


def critical_theta(P, D, omega=0.0):
    """Young angle of the critical point under pressure, ``pi/2 + beta + Omega`` [rad]
    (paper Sec. Laplace pressure). Exact for vertical hairs below w_B and at P = 0; for tilted
    hairs under pressure the F hair is bent at the critical w (|psi_tip| > |Omega|) and the
    critical point is at ``pi/2 + beta + psi_tip(w_c)`` (signed), a little higher for
    Omega > 0 (0.26 deg at P = 0.1, D = 2, Omega = 5 deg), lower for Omega < 0. The critical w
    is not predicted by the paper: :func:`jaxhair.chain.pressure_critical_point` computes
    both."""
    return 0.5 * math.pi + beta(P, D) + jnp.asarray(omega)


def depinning_theta(w, P, D, omega=0.0):
    """F -> P line: the bent F tip depins on the face it leans away from for
    ``theta < |psi_tip| + pi/2 + beta`` [rad] (paper, last paragraph of the Laplace section)."""
    return jnp.abs(psi_tip(w, P, D, omega)) + 0.5 * math.pi + beta(P, D)


def f_sag(P, D):
    """Depth of the F arc's lowest point below the tips [L]: the arc of radius 1/P on the
    chord D between tips at equal height sags by ``(1/P)(1 - cos beta)`` at its middle
    (P > 0); 0 for P <= 0 (it bulges up, its lowest points are the tips)."""
    P = jnp.asarray(P, float)
    u = 0.5 * D * jnp.maximum(P, 0.0)
    # R (1 - cos beta) = (D/2) u / (1 + sqrt(1 - u^2)), free of cancellation at small P
    return 0.5 * D * u / (1.0 + jnp.sqrt(jnp.maximum(1.0 - u * u, 0.0)))


def f_floods(w, P, D, omega=0.0):
    """Whether the F arc reaches the substrate (the sag transition, F -> C): its sag
    (:func:`f_sag`) exceeds the tip height ``z_tip`` of the exact F hair (:func:`f_solution`;
    bent for Omega != 0 or above w_B, so flooding can start at a w above which the tips sink).
    Broadcasts; False for P <= 0."""
    z_tip = f_solution(w, P, D, omega).z_tip
    return (jnp.asarray(P) > 0) & (f_sag(P, D) > z_tip)


def sag_pressure(D, omega=0.0):
    """Pressure above which the arc between straight hairs at Omega reaches the substrate:
    ``sag = cos(Omega)`` gives ``P_sag = 8 cos(Omega) / (4 cos^2(Omega) + D^2)`` [gamma/L]
    (8 / (4 + D^2) for vertical hairs). A fitting (minor) arc sags by at most D/2 (at
    P = 2/D), so this needs ``cos(Omega) <= D/2`` and then lies inside |P| D / 2 <= 1 (D = 2,
    vertical: at the bound P = 1, where the arc is a half circle); for taller tips
    (``cos(Omega) > D/2``) no arc reaches the substrate and the result is ``inf``. Exact for
    vertical hairs below w_B (they stay straight); for tilted or buckled F hairs use
    :func:`f_floods`."""
    c = jnp.cos(jnp.asarray(omega, float))
    D = jnp.asarray(D, float)
    return jnp.where(c <= 0.5 * D, 8.0 * c / (4.0 * c * c + D**2), jnp.inf)
