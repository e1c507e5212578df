"""Hessians of the chain energy and their Bloch blocks, and the stability verdict of a periodic
state against perturbations of every wavelength (:mod:`jaxhair.chain`)."""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair.chain.cell import (
    ChainSpec,
    _cell_energy,
    energy,
)
from jaxhair.chain.pinning import (
    gap_arcs_clear,
    gap_floods,
    pinning,
)
from jaxhair.params import HairParams

__all__ = [
    "contacts_ok",
    "Stability",
    "bloch_hessian",
    "bloch_spectrum",
    "cell_blocks",
    "chain_hessian",
    "chain_wavenumbers",
    "edge_spectra",
    "stability",
    "verdict",
    "wavenumbers",
]


# ---------------------------------------------------------------- Hessians and Bloch spectra


def cell_blocks(x_cell, spec: ChainSpec, params: HairParams):
    """``(A, C, Z)``: the Hessian of the cell energy f(X, Y) at X = Y = ``x_cell``, split into
    d2f/dX2, d2f/dXdY and d2f/dY2 (each n_vars x n_vars)."""
    n = spec.n_vars
    f = lambda v: _cell_energy(v[:n], v[n:], spec, params)  # noqa: E731
    h = jax.hessian(f)(jnp.concatenate([x_cell, x_cell]))
    return h[:n, :n], h[:n, n:], h[n:, n:]


def bloch_hessian(x_cell, spec: ChainSpec, params: HairParams, k):
    """Complex Hermitian H(k) = A + Z + C e^{ik} + C^T e^{-ik} for cell wavenumbers ``k`` (any
    shape; the result has trailing axes (n_vars, n_vars))."""
    a, c, z = cell_blocks(x_cell, spec, params)
    ph = jnp.exp(1j * jnp.asarray(k))[..., None, None]
    return (a + z) + c * ph + c.T * jnp.conj(ph)


def bloch_spectrum(x_cell, spec: ChainSpec, params: HairParams, k):
    """Eigenvalues of H(k), ascending: shape ``k.shape + (n_vars,)``."""
    return jnp.linalg.eigvalsh(bloch_hessian(x_cell, spec, params, k))


def edge_spectra(x_cell, spec: ChainSpec, params: HairParams):
    """Eigenvalues (2, n_vars) of the real blocks H(0) (periodic) and H(pi) (neighbouring
    cells in antiphase), ascending: a cheap real path for the two ends of the Bloch band."""
    a, c, z = cell_blocks(x_cell, spec, params)
    s = c + c.T
    return jnp.linalg.eigvalsh(jnp.stack([a + z + s, a + z - s]))


def chain_hessian(x, spec: ChainSpec, params: HairParams):
    """Dense Hessian of the chain energy at chain variables ``x`` (K, n_vars), flattened cell
    by cell: the brute-force counterpart of the Bloch blocks."""
    shape = jnp.shape(x)
    return jax.hessian(lambda v: energy(v.reshape(shape), spec, params))(jnp.reshape(x, (-1,)))


def wavenumbers(n_k: int = 17):
    """Cell wavenumbers pi j / (n_k - 1), j = 0 .. n_k - 1: k = 0 first, pi last."""
    return jnp.linspace(0.0, math.pi, n_k)


def chain_wavenumbers(copies: int):
    """The K wavenumbers 2 pi j / K whose Bloch spectra make up a chain of K cells, folded into
    [0, pi] by k -> -k (with multiplicity)."""
    k = 2.0 * math.pi * np.arange(copies) / copies
    return jnp.asarray(np.where(k > math.pi, 2.0 * math.pi - k, k))


# ---------------------------------------------------------------- verdicts


class Stability(NamedTuple):
    """Stability of a periodic state against perturbations of every sampled wavelength.

    Attributes:
        lam_min: smallest Hessian eigenvalue over the sampled cell wavenumbers.
        k_min: the wavenumber where it occurs [rad per cell].
        lam_k0: smallest eigenvalue of the k = 0 block (periodicity enforced; for P1 the
            single-hair stability, sign of d theta_eq/d s0).
        lam_k: smallest eigenvalue at each sampled wavenumber.
        pin_margin: smallest Gibbs margin theta_pin - beta of the pinned contacts [rad] (+inf if
            none); > 0: every bound is active with the right multiplier sign.
        contacts_ok: free contacts strictly inside (0, 1), in their static order.
        arcs_clear: every interface stays inside its gap (:func:`gap_arcs_clear`; True without
            pressure).
        floods: some interface arc reaches the substrate (:func:`gap_floods`): that gap floods
            (the sag transition), so the state is not kept.
        grad_norm: gradient norm of the periodic energy at the state (wrt all variables).
        converged: ``grad_norm < tol``.
        periodic_stable: an isolated minimum when periodicity is enforced (k = 0 only).
        stable: a minimum against every sampled wavenumber.
    """

    lam_min: jax.Array
    k_min: jax.Array
    lam_k0: jax.Array
    lam_k: jax.Array
    pin_margin: jax.Array
    contacts_ok: jax.Array
    arcs_clear: jax.Array
    floods: jax.Array
    grad_norm: jax.Array
    converged: jax.Array
    periodic_stable: jax.Array
    stable: jax.Array


def _contacts_ok(x_cell, spec: ChainSpec):
    """Whether every free contact of the cell lies strictly inside its interval (0 < lower <
    upper < 1 on each hair): the domain on which the moving-node mesh is defined."""
    ok = jnp.ones((), bool)
    for lay in spec.layouts:
        vals = [x_cell[lay.offset + i] for i in range(len(lay.free))]
        for lo, hi in zip([0.0, *vals], [*vals, 1.0], strict=True):
            ok = ok & (hi > lo)
    return ok


def stability(x_cell, spec: ChainSpec, params: HairParams, k=None, *, tol=1e-8) -> Stability:
    """Verdict for the periodic state ``x_cell`` (an equilibrium at ``params``, e.g. from
    :func:`polish`, or from :func:`polish_at_contacts` with theta set to the returned angle).
    ``k``: cell wavenumbers to test, k = 0 first (default :func:`wavenumbers`)."""
    k = wavenumbers() if k is None else jnp.asarray(k)
    lam = bloch_spectrum(x_cell, spec, params, k)[:, 0]
    i = jnp.argmin(lam)
    pin = pinning(x_cell, spec, params)
    pin_margin = jnp.min(jnp.where(jnp.isnan(pin), jnp.inf, pin))
    g = jnp.linalg.norm(jax.grad(lambda v: energy(v, spec, params))(x_cell))
    inside = _contacts_ok(x_cell, spec)
    clear = gap_arcs_clear(x_cell, spec, params)
    floods = jnp.any(gap_floods(x_cell, spec, params))
    ok = inside & clear & ~floods & (g < tol) & (pin_margin > 0)
    return Stability(
        lam_min=lam[i],
        k_min=k[i],
        lam_k0=lam[0],
        lam_k=lam,
        pin_margin=pin_margin,
        contacts_ok=inside,
        arcs_clear=clear,
        floods=floods,
        grad_norm=g,
        converged=g < tol,
        periodic_stable=ok & (lam[0] > 0),
        stable=ok & (lam[i] > 0),
    )


def verdict(st: Stability) -> str:
    """Readable verdict for one (unbatched) :class:`Stability` (host side)."""
    if not bool(st.converged):
        return f"not an equilibrium (|grad| = {float(st.grad_norm):.1e})"
    if not bool(st.contacts_ok):
        return "a free contact left its interval (outside this static spec)"
    if not bool(st.arcs_clear):
        return "an interface arc leaves its gap (through a hair, or from its dry side)"
    if bool(st.floods):
        return "an interface arc reaches the substrate: the gap floods (sag transition)"
    if not float(st.pin_margin) > 0:
        return f"depinned: Gibbs margin {math.degrees(float(st.pin_margin)):+.3f} deg"
    if not float(st.lam_k0) > 0:
        return f"unstable with periodicity enforced (k = 0, lambda = {float(st.lam_k0):+.3e})"
    if not float(st.lam_min) > 0:
        return (
            f"periodic-stable but unstable at k = {float(st.k_min):.4f} rad/cell "
            f"(lambda = {float(st.lam_min):+.3e}, k = 0: {float(st.lam_k0):+.3e})"
        )
    return f"stable at every sampled k (smallest lambda {float(st.lam_min):+.3e})"


# The public name, for jaxhair.chain_newton, which keeps its Newton steps inside the contacts'
# intervals.
contacts_ok = _contacts_ok
