"""The free energy of a periodic chain of M hairs in which every contact moves on its own and
every gap can flood: the one energy behind :mod:`jaxhair.dynamics` (the flow), its minimiser
check and its Hessian test (old import path :mod:`jaxhair.chain_energy`).

Model (2D; lengths in L, energies in gamma L for the whole chain, angles in rad; PHYSICS.md
conventions). Hair n = 0 .. M-1 is rooted at (n D, 0) and clamped at psi_n(0) = Omega; the chain
is periodic (hair M is hair 0 shifted by M D). Gap n lies between hair n and hair n + 1. While
it is *dry* it holds a straight interface from arc length a_n on hair n (its right side) to arc
length b_n on hair n + 1 (its left side); 0 <= a_n, b_n <= 1, s = 1 is the tip. Once it has
*flooded* the liquid fills it down to the substrate: no interface, both hair sides wet over
their whole length and the substrate between them wet. Relative to the fully suspended state F,

    E = sum_n (1/(2 w^2)) int_0^1 psi_n'^2 ds                                   (bending)
      + sum_{n dry} [ |Lambda_n| - D - cos(theta) ((1 - a_n) + (1 - b_n)) ]    (paper eq.
      + sum_{n flooded} [ -D (1 + cos(theta)) - 2 cos(theta) ]                   freeEnergyZeroP)
    Lambda_n = r_{n+1}(b_n) + D e_x - r_n(a_n),

so F (straight, a = b = 1) has E = 0 and C (all flooded, straight) has E / M = -D - cos(theta)
(D + 2), PHYSICS.md's F_C. A uniform P1+ chain (a_n = 1, b_n = s0) has M times the single-hair
P1 energy; a P1- chain is its mirror (b_n = 1, a_n = s0).

Discretisation. Unlike :mod:`jaxhair.chain` (whose contacts are mesh nodes of a static type)
each hair has a FIXED uniform mesh of N segments, h = 1/N, so that both contacts on a hair can
move anywhere in [0, 1], reach the tip or the root, and switch between pinned and free without
changing the program. psi is piecewise linear between nodes; the variables of hair n are its
scaled curvatures q_{n,i} = (psi_{i+1} - psi_i)/sqrt(h) (PHYSICS.md; the bending energy is
sum q^2/(2 w^2), Hessian I/w^2 for any N). Positions integrate (sin psi, cos psi) exactly for
the linear psi of each segment (the ``"exact"`` rule of :mod:`jaxhair.discrete`), and a contact
at c inside segment i sits at r_i + int_{s_i}^c (sin psi, cos psi) ds, also exact, so
d r(c)/dc = (sin psi(c), cos psi(c)) is continuous in c: the energy is C^1 in the contacts
(its second derivative jumps where a contact crosses a node). At a contact on a node, with the
same N, the energy equals :func:`jaxhair.discrete.energy` with ``rule="exact"`` and that node as
s0 (tests/test_dynamics.py). Convergence in N is O(h) to O(h^2) in s0 (a contact inside a
segment is a point force the linear psi cannot follow exactly).

Not modelled: hairs touching each other or crossing an interface (:func:`diagnostics` reports
the shortest interface and whether facing tips meet), Laplace pressure, 3D.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair.params import HairParams

__all__ = [
    "ChainState",
    "Geometry",
    "contact_points",
    "energy",
    "energy_terms",
    "flat_state",
    "geometry",
    "sinc",
    "straight_state",
    "unflatten",
]


class ChainState(NamedTuple):
    """Variables of a chain of M hairs with N segments each (a pytree; leading batch axes allowed
    under vmap).

    Attributes:
        q: (M, N) scaled curvatures q_{n,i} = (psi_{n,i+1} - psi_{n,i}) / sqrt(h), h = 1/N
            [rad / sqrt(L)].
        a: (M,) contact of gap n on hair n (its right side), arc length [L] in [0, 1].
        b: (M,) contact of gap n on hair n + 1 (its left side), arc length [L] in [0, 1].
    """

    q: jax.Array
    a: jax.Array
    b: jax.Array


class Geometry(NamedTuple):
    """Node angles ``psi`` (M, N + 1) and positions ``x``, ``z`` (M, N + 1) relative to each
    hair's own root [rad, L]."""

    psi: jax.Array
    x: jax.Array
    z: jax.Array


def straight_state(n_hairs: int, n_segments: int, dtype=None) -> ChainState:
    """The fully suspended state F: straight hairs (q = 0) and every contact at its tip."""
    dtype = jnp.result_type(float) if dtype is None else dtype
    ones = jnp.ones((n_hairs,), dtype)
    return ChainState(jnp.zeros((n_hairs, n_segments), dtype), ones, ones)


def sinc(x):
    """sin(x)/x as its Maclaurin polynomial through x^18 (Horner in x^2): relative error below
    2e-16 for |x| <= pi/2 (a segment turning by less than pi), with accurate derivatives of every
    order. Autodiff of sin(x)/x (and of jnp.sinc) cancels catastrophically near 0: its second
    derivative is off by ~eps/x^2, which for the nearly straight hairs of F gave Hessian
    eigenvalues of -4.6 instead of +1.04 (measured)."""
    x2 = x * x
    acc = jnp.ones_like(x)
    for k in range(9, 0, -1):  # 1 - x^2/(2*3) (1 - x^2/(4*5) (1 - ...))
        acc = 1.0 - acc * x2 / ((2 * k) * (2 * k + 1))
    return acc


def geometry(q, omega) -> Geometry:
    """Node angles and positions of every hair from its scaled curvatures ``q`` (M, N)."""
    n = q.shape[-1]
    h = 1.0 / n
    dpsi = q * jnp.sqrt(h)
    zero = jnp.zeros(q.shape[:-1] + (1,), q.dtype)
    psi = omega + jnp.concatenate([zero, jnp.cumsum(dpsi, axis=-1)], axis=-1)
    mid = 0.5 * (psi[..., 1:] + psi[..., :-1])
    # exact integral of (sin, cos) over a segment of linear psi: h (sin, cos)(mid) sinc(dpsi/2)
    wgt = h * sinc(0.5 * dpsi)
    x = jnp.concatenate([zero, jnp.cumsum(wgt * jnp.sin(mid), axis=-1)], axis=-1)
    z = jnp.concatenate([zero, jnp.cumsum(wgt * jnp.cos(mid), axis=-1)], axis=-1)
    return Geometry(psi, x, z)


def contact_points(geo: Geometry, c):
    """Positions (x, z) of the points at arc length ``c`` (M,) on each hair, integrated exactly
    from the node below: C^1 in c (the segment index is piecewise constant, its derivative
    zero)."""
    n = geo.psi.shape[-1] - 1
    h = 1.0 / n
    i = jnp.clip(jnp.floor(jax.lax.stop_gradient(c) * n).astype(jnp.int32), 0, n - 1)
    tau = c - i * h
    take = lambda arr, k: jnp.take_along_axis(arr, k[:, None], axis=-1)[:, 0]  # noqa: E731
    psi_i = take(geo.psi, i)
    k = (take(geo.psi, i + 1) - psi_i) / h
    half = 0.5 * k * tau
    wgt = tau * sinc(half)
    x = take(geo.x, i) + wgt * jnp.sin(psi_i + half)
    return x, take(geo.z, i) + wgt * jnp.cos(psi_i + half)


def _clip_contact(c):
    """c clipped to [0, 1] in value, with derivative 1 (a contact the flow pushed a rounding
    step past its bound still feels the force at the bound; jnp.clip would give 0 or 1/2)."""
    return c + jax.lax.stop_gradient(jnp.clip(c, 0.0, 1.0) - c)


def energy_terms(state: ChainState, flooded, params: HairParams):
    """Per-hair bending energy (M,) and per-gap energy (M,) [gamma L] (module docstring);
    ``flooded`` (M,) bool marks the flooded gaps. Contact values are clipped to [0, 1]
    (derivative 1)."""
    cos_t = jnp.cos(params.theta)
    D = params.D
    a, b = _clip_contact(state.a), _clip_contact(state.b)
    geo = geometry(state.q, params.omega)
    xa, za = contact_points(geo, a)
    xb, zb = contact_points(geo, jnp.roll(b, 1))  # b_{n-1} lies on hair n
    xb, zb = jnp.roll(xb, -1), jnp.roll(zb, -1)  # back to gap order: b_n on hair n + 1
    dx, dz = xb - xa, zb - za
    lam = jnp.sqrt((D + dx) ** 2 + dz**2)
    # |Lambda| - D without the cancellation of sqrt(.) - D near F
    dry = (2.0 * D * dx + dx * dx + dz * dz) / (lam + D) - cos_t * ((1.0 - a) + (1.0 - b))
    wet = -D * (1.0 + cos_t) - 2.0 * cos_t
    bending = 0.5 * jnp.sum(state.q**2, axis=-1) / params.w**2
    return bending, jnp.where(flooded, wet, dry)


def energy(state: ChainState, flooded, params: HairParams):
    """Energy of the chain relative to F [gamma L, whole chain of M hairs] (module docstring)."""
    bending, gaps = energy_terms(state, flooded, params)
    return jnp.sum(bending) + jnp.sum(gaps)


def flat_state(state: ChainState):
    """One flat vector (q row by row, then a, then b)."""
    return jnp.concatenate([state.q.reshape(-1), state.a, state.b])


def unflatten(v, n_hairs: int, n_segments: int) -> ChainState:
    """Inverse of :func:`flat_state`."""
    k = n_hairs * n_segments
    return ChainState(
        v[:k].reshape(n_hairs, n_segments), v[k : k + n_hairs], v[k + n_hairs : k + 2 * n_hairs]
    )
