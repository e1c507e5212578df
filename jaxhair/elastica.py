"""The upper (elastica) segment of the exact hair shape, accurate for every modulus up to m -> 1.

The shape equations of :mod:`jaxhair.analytic` need, at u = w (1 - s0) and parameter m = k^2,
the quantities cd(u|m), k' sd(u|m), the join angle arccos(k cd(u)) and E(m) - E(chi0|m) with
chi0 = am(K - u). For floppy hairs (w (1 - s0) of tens to thousands) the elastica is a boundary
layer of width ~1/w next to the contact point and 1 - m ~ 16 exp(-2 (u + v)) with v = K(m) - u
underflows; m itself is 1 to rounding long before (u ~ 18.7 in float64). This module never forms
m as the primary variable. Its unknown is

    z = log(1 - m) + 2 u,

for which v = K - u is ~ ln 4 - z/2 (no cancellation at any u), and everything is written
through the reflection v = K - u, which is exact (DLMF 22.4.iii):

    cd(u) = sn(v),   k' sd(u) = cn(v),   arccos(k cd(u)) = atan2(dn(v), k sn(v)),
    E(m) - E(chi0|m) = E(m) - Eps(v),    Eps(t) = E(am t|m) = (1-m) t + (m(1-m)/3) sn^3
                                                  RD(cn^2, 1, dn^2) + m sn cn / dn,

or, from u directly (the addition theorem of Eps with u + v = K),

    cd(u) = cn(u)/dn(u),  k' sd(u) = k' sn/dn,  arccos(k cd(u)) = atan2(k', k cn(u)),
    E(m) - E(chi0|m) = (1-m) u + (m(1-m)/3) sn(u)^3 RD(cn(u)^2, 1, dn(u)^2)

(no cancellation). The smaller of u and v (<= K/2) is the argument: sn, cn, dn there come from
descending Landen transformations started from k' = sqrt(1 - m) = exp(z/2 - u) itself
(:func:`jaxhair.elliptic.landen_chain`, :func:`jaxhair.elliptic.landen_sncndn`), so they keep
full relative accuracy for 1 - m >= (eps/8)^2 (7.7e-34 in float64); the same chain gives
K = (pi/2) prod(1 + k_n) (DLMF 19.8.12; within 7e-16 of scipy's ``ellipkm1`` for
1 - m in [1e-34, 1], tests/test_elliptic.py). Below that the m = 1 limits sn = tanh, cn = dn = sech
are used with K = ln(4/k'): their error is O((1 - m) e^{2 min(u, v)}) <= O(4 k') < eps/2, and the
O(1 - m) terms of E and K are below eps. So the shape is accurate to rounding for any w (1 - s0),
with derivatives by automatic differentiation (smooth operations only, no rounding of m).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair.elliptic import _carlson3, landen_chain, landen_sncndn

__all__ = ["Upper", "upper_segment", "z_range"]

# Landen levels for k' down to (eps/8) = 2.8e-17 (see sncndn_complementary).
_N_LEVELS = 10
_LN4 = math.log(4.0)


class Upper(NamedTuple):
    """Upper-segment quantities at (z, u). Angles in radians.

    Attributes:
        k, kp: modulus and complementary modulus (k' = sqrt(1 - m) = exp(z/2 - u), may underflow).
        v: K(m) - u; the physical branch (one elastica lobe above s0) is v > 0.
        cd: cd(u|m) = sn(v|m).
        kpsd: k' sd(u|m) = cn(v|m).
        join: arccos(k cd(u|m)), half of alpha - psi0.
        tip: arccos(k) = atan2(k', k), half of alpha - psi_tip.
        ediff: E(m) - E(chi0|m), chi0 = am(v|m).
    """

    k: jax.Array
    kp: jax.Array
    v: jax.Array
    cd: jax.Array
    kpsd: jax.Array
    join: jax.Array
    tip: jax.Array
    ediff: jax.Array


def _tiny_log(dtype):
    """log(1 - m) below which the m = 1 limits are exact to rounding: 2 log(eps/8)."""
    return 2.0 * math.log(float(jnp.finfo(dtype).eps) / 8.0)


def z_range(u, v_max=40.0):
    """Bracket [z_lo, z_hi] of the unknown z covering v in (about -1, v_max] and 1 - m <= 1.

    v = K - u ~ ln 4 - z/2 for small 1 - m; the upper end z = 2u is m = 0 (K = pi/2, the hair
    without any lobe), or ln 4 + 1 past v = 0 for large u, where the physical branch ends."""
    z_hi = jnp.minimum(2.0 * u, 2.0 * _LN4 + 2.0)
    return 2.0 * _LN4 - 2.0 * v_max, z_hi


@jax.jit  # traced once, reused by every caller (see jaxhair.analytic._angles)
def upper_segment(z, u) -> Upper:
    """Upper-segment quantities for the unknown ``z = log(1 - m) + 2u`` at ``u = w (1 - s0)``.

    Valid for any real z and u >= 0 (v <= 0 is the unphysical side: finite values, to be masked
    by the caller). See the module docstring for the formulas."""
    dtype = jnp.result_type(z, u, float)
    y = z - 2.0 * u  # log(1 - m)
    tiny = y < _tiny_log(dtype)
    ys = jnp.where(tiny, _tiny_log(dtype), jnp.minimum(y, 0.0))  # safe stand-in (double where)
    p = jnp.exp(ys)  # 1 - m
    kp_reg = jnp.exp(0.5 * ys)
    m = 1.0 - p
    k_reg = jnp.sqrt(m)
    kp = jnp.where(tiny, jnp.exp(0.5 * y), kp_reg)  # exp underflows harmlessly to 0
    k = jnp.where(tiny, 1.0, k_reg)
    one = jnp.ones_like(p)
    # K = (pi/2) prod(1 + k_n) from the same descending Landen chain that gives sn, cn, dn
    # below (one chain instead of a Carlson RF duplication loop as well: the shape residual's
    # cost is ~halved, and v = K - u uses the K that the chain itself reaches, sn(K) = 1)
    chain = landen_chain(k_reg, kp_reg, _N_LEVELS)
    v = jnp.where(tiny, _LN4 - 0.5 * z, 0.5 * math.pi * chain[1] - u)
    use_u = u <= v
    t = jnp.where(use_u, u, v)
    # Landen (regular) or the m = 1 limit (tiny); t <= K/2 on the physical branch.
    ts = jnp.where(tiny, 0.0, t)
    sn_r, cn_r, dn_r = landen_sncndn(ts, chain)
    th = jnp.tanh(t)
    sech = 1.0 / jnp.cosh(jnp.where(tiny, t, 0.0))
    sn = jnp.where(tiny, th, sn_r)
    cn = jnp.where(tiny, sech, cn_r)
    dn = jnp.where(tiny, sech, dn_r)
    # from u: cd = cn/dn, k' sd = k' sn/dn; from v: cd = sn, k' sd = cn
    cd = jnp.where(use_u, cn / dn, sn)
    kpsd = jnp.where(use_u, kp * sn / dn, cn)
    join = jnp.where(use_u, jnp.arctan2(kp, k * cn), jnp.arctan2(dn, k * sn))
    tip = jnp.arctan2(kp, k)
    # E - E(chi0) = (1-m) u + (m(1-m)/3) sn(u)^3 RD(cn(u)^2, 1, dn(u)^2), a sum of positive
    # terms; from v, sn(u) = cd(v), cn(u) = k' sd(v), dn(u) = k' nd(v).
    sn_u = jnp.where(use_u, sn_r, cn_r / dn_r)
    cn_u = jnp.where(use_u, cn_r, kp_reg * sn_r / dn_r)
    dn_u = jnp.where(use_u, dn_r, kp_reg / dn_r)
    _, _, rd_u = _carlson3(cn_u * cn_u, dn_u * dn_u, one)  # RD(x, z, y) of (x, y, z) = (.., .., 1)
    ediff_reg = p * u + m * p / 3.0 * sn_u**3 * rd_u
    # m = 1 limits: from u it is O(k') (0 to rounding), from v it is 1 - tanh v = 2/(1 + e^{2v})
    e2v = jnp.exp(2.0 * jnp.where(tiny & ~use_u, t, 0.0))
    ediff_tiny = jnp.where(use_u, 0.0, 2.0 / (1.0 + e2v))
    ediff = jnp.where(tiny, ediff_tiny, ediff_reg)
    return Upper(k, kp, v, cd, kpsd, join, tip, ediff)
