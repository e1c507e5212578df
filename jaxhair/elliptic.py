"""Elliptic integrals and Jacobi elliptic functions in pure JAX, compatible with scipy.special.

``jax.scipy.special`` has no elliptic functions; this module provides

* :func:`ellipk`, :func:`ellipe` -- complete integrals of the first and second kind,
* :func:`ellipkinc`, :func:`ellipeinc` -- incomplete integrals F(phi|m), E(phi|m),
* :func:`ellipj` -- Jacobi elliptic functions sn, cn, dn and the amplitude am,
* :func:`carlson_rf`, :func:`carlson_rd` -- Carlson's symmetric integrals RF and RD.

Conventions
-----------
Everything uses the *parameter* ``m = k**2`` (``k`` is the modulus), exactly like
``scipy.special``::

    K(m)      = int_0^{pi/2} dtheta / sqrt(1 - m sin^2 theta)
    E(m)      = int_0^{pi/2} sqrt(1 - m sin^2 theta) dtheta
    F(phi|m)  = int_0^phi    dtheta / sqrt(1 - m sin^2 theta)
    E(phi|m)  = int_0^phi    sqrt(1 - m sin^2 theta) dtheta
    u = F(am(u|m)|m),  sn = sin(am), cn = cos(am), dn = sqrt(1 - m sn^2).

Angles are in radians. The domain is ``0 <= m <= 1``; any ``m`` outside it (or NaN) gives
NaN, without raising, so the functions can be used inside jitted code. At ``m = 1``:
``K = inf``, ``E = 1``, ``F(phi|1) = atanh(sin phi)`` for ``|phi| < pi/2`` (``+-inf``
beyond), ``E(phi|1) = sin(phi_r) + 2n`` (see the reduction below), ``sn = tanh``,
``cn = dn = sech`` and ``am`` is the Gudermannian function.

Identities used (``s = sin phi``, ``c = cos phi``, ``Delta^2 = 1 - m s^2`` computed as
``c^2 + (1 - m) s^2``, valid for ``|phi| <= pi/2``; DLMF 19.25)::

    F(phi|m) = s RF(c^2, Delta^2, 1)
    E(phi|m) = (1-m) [F + (m/3) s^3 RD(c^2, 1, Delta^2)] + m s c / Delta
    K(m)     = RF(0, 1-m, 1)
    E(m)     = ((1-m)/3) [RD(0, 1-m, 1) + RD(0, 1, 1-m)]

The two forms for E are sums of non-negative terms, so they do not cancel as ``m -> 1``.
For any real phi, ``phi = phi_r + n pi`` with ``|phi_r| <= pi/2`` and
``F(phi|m) = F(phi_r|m) + 2nK``, ``E(phi|m) = E(phi_r|m) + 2nE``.

Derivatives are exact (``jax.custom_jvp``) and use, for ``|phi| <= pi/2``::

    dF/dphi = 1/Delta,       dF/dm = (s^3/6) RD(c^2, 1, Delta^2)
    dE/dphi = Delta,         dE/dm = -(s^3/6) RD(c^2, Delta^2, 1)
    dK/dm   = RD(0, 1, 1-m)/6,  dE(m)/dm = -RD(0, 1-m, 1)/6

(equivalent to the textbook ``dF/dm = [F - s^3 RD(c^2,Delta^2,1)/3 - sc/Delta]/(2(1-m))``,
``dK/dm = [K - RD(0,1-m,1)/3]/(2(1-m))`` etc., but free of both the division by ``m`` and
of cancellation), plus ``2n`` times the complete-integral derivatives beyond ``pi/2``.
The m-derivatives are finite for ``0 <= m < 1`` and may be infinite at ``m = 1`` (never
NaN there). Second derivatives differentiate these rules, i.e. go through the Carlson
iterations; at exactly ``m = 1`` the m-derivatives of ``ellipj`` are closed forms in ``u``
only, so second m-derivatives there are not meaningful.

Algorithms: RF and RD by a fixed number of duplication steps (jit/vmap friendly, no
data-dependent loops); one shared duplication loop yields every Carlson integral a function
needs. ``ellipj`` reduces ``u`` modulo the quarter period with K carried to twice the working
precision (double-double AGM), then uses descending Landen transformations; see
:func:`ellipj`.

Precision: dtypes follow the inputs (``jnp.result_type(..., float)``); integer inputs
become the default float. The module never enables ``jax_enable_x64``; with it on, the
results are within a few ulp in float64 (at most ~2e-15 relative, or absolute near zeros,
against mpmath over ``0 <= m <= 1 - 1e-12``, ``|phi| <= 10``, ``|u| <= 30`` and beyond;
see ``tests/test_elliptic.py``), and within ~1e-6 relative in float32.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = [
    "carlson_rd",
    "carlson_rf",
    "ellipe",
    "ellipeinc",
    "ellipj",
    "ellipk",
    "ellipkinc",
    "sncndn_complementary",
]

# Carlson duplication steps. Each step shrinks the relative spread of the arguments by 4
# once they are comparable, and square-roots their ratio before that; the degree-7 series
# below then has a truncation error ~ spread^8. 14 steps bring the worst case allowed in
# float64 (ratios up to ~1e600, e.g. RF(0, 5e-324, 1)) below 1e-17 relative.
_N_DUP = 14
# Double-double AGM steps: enough for |a - b| / a < 2^-106 down to 1 - m = 2^-53.
_N_AGM = 12
# Descending Landen levels for sn/cn/dn: after 8 levels m_N < 1e-25 even for
# 1 - m = 2^-53, so sin/cos are exact to working precision at the bottom.
_N_LANDEN = 8
# pi = _PI_HI + _PI_LO to about 107 bits
_PI_HI = 3.141592653589793
_PI_LO = 1.2246467991473532e-16


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------
def _as_float(*args):
    """Convert to a common floating dtype (following the inputs) and broadcast."""
    dtype = jnp.result_type(*args, float)
    if not jnp.issubdtype(dtype, jnp.floating):
        raise TypeError(f"elliptic functions need real floating inputs, got {dtype}")
    return jnp.broadcast_arrays(*(jnp.asarray(a, dtype) for a in args))


def _pi_parts(dtype):
    """pi as an unevaluated sum hi + lo of two numbers of ``dtype`` (Python floats)."""
    t = np.dtype(dtype).type
    hi = float(t(_PI_HI))
    lo = float(t((_PI_HI - hi) + _PI_LO))
    return hi, lo


def _in_domain(m):
    # written so that NaN is out of the domain
    return (m >= 0) & (m <= 1)


def _parity_sign(n):
    """(-1)^n for integer-valued floats n."""
    return 1 - 2 * jnp.mod(n, 2)


def _reduce_half_period(phi, cphi):
    """n with phi = phi_r + n pi, |phi_r| <= pi/2, chosen consistently with sign(cos phi).

    round(phi/pi) alone can be off by one within rounding of (n + 1/2) pi; the integrals
    are steep there when m -> 1, so the parity is fixed from the (accurately computed)
    sign of cos(phi) instead, which is what decides the branch.
    """
    ratio = phi / math.pi
    n = jnp.round(ratio)
    wrong = _parity_sign(n) * cphi < 0
    n = jnp.where(wrong, n + jnp.where(ratio > n, 1, -1), n)
    return n


# --------------------------------------------------------------------------------------
# Carlson symmetric integrals
# --------------------------------------------------------------------------------------
def _int_type(dtype):
    return {2: jnp.int16, 4: jnp.int32, 8: jnp.int64}[jnp.dtype(dtype).itemsize]


def _exponent(x):
    """floor(log2(x)) for positive normal x, read off the bits (cheaper than frexp)."""
    info = jnp.finfo(x.dtype)
    bits = lax.bitcast_convert_type(x, _int_type(x.dtype))
    return ((bits >> info.nmant) & ((1 << info.nexp) - 1)) - (info.maxexp - 1)


def _pow2(k, dtype):
    """2^k, exactly, for integer arrays k in the normal exponent range."""
    info = jnp.finfo(dtype)
    itype = _int_type(dtype)
    return lax.bitcast_convert_type((k + (info.maxexp - 1)).astype(itype) << info.nmant, dtype)


def _normalise(x, y, z, centre):
    """Scale by an exact power of 4; duplication is scale invariant.

    The scaling only keeps intermediates clear of overflow and underflow (XLA flushes
    subnormals to zero on CPU). ``centre=True`` centres the arguments' range on 1, which
    suits RF (a value ~ scale^-1/2); ``centre=False`` scales the largest argument to ~1,
    which keeps every term of RD's sum (~ scale^-3/2) at least O(1). Returns the scaled
    arguments and 2^-k such that RF(x, y, z) = 2^-k RF(scaled), RD = 2^-3k RD(scaled).
    """
    e = _exponent(jnp.maximum(jnp.maximum(x, y), z))
    if centre:
        big = jnp.finfo(x.dtype).max
        mn = jnp.minimum(
            jnp.minimum(jnp.where(x > 0, x, big), jnp.where(y > 0, y, big)),
            jnp.where(z > 0, z, big),
        )
        e = (e + _exponent(mn)) // 2
    # two factors of 2^-k rather than one 4^-k, which could overflow
    half = lax.stop_gradient(_pow2(-(e // 2), x.dtype))
    return x * half * half, y * half * half, z * half * half, half


@jax.custom_jvp
def _safe_sqrt(x):
    return jnp.sqrt(x)


@_safe_sqrt.defjvp
def _safe_sqrt_jvp(primals, tangents):
    # A zero argument (as in RF(0, y, z)) is a constant in every use here, but autodiff
    # through the fixed iteration still carries an (instantiated) zero tangent for it, and
    # sqrt'(0) = inf would turn that into 0 * inf = NaN. Treating the slope at exactly 0 as
    # 0 keeps those tangents finite; at x = 0 the derivative of RF/RD is infinite anyway.
    (x,), (t,) = primals, tangents
    r = _safe_sqrt(x)  # not jnp.sqrt: this rule itself is differentiated for 2nd order
    slope = jnp.where(x > 0, 0.5 / jnp.where(x > 0, r, 1), 0)
    return r, slope * t


def _duplicate(x, y, z, n_rd):
    """Fixed-count duplication of (x, y, z), accumulating the RD sums.

    ``n_rd = 0``: plain RF iteration; 1: also the sum for RD(x, y, z) (z special);
    2: also the sum for RD(x, z, y) (y special). The same duplication sequence serves RF
    and both RD, since it is symmetric in its three arguments.
    """

    def step(_, state):
        x, y, z, fac, *acc = state
        sx, sy, sz = _safe_sqrt(x), _safe_sqrt(y), _safe_sqrt(z)
        lam = sx * sy + sy * sz + sz * sx
        specials = ((sz, z), (sy, y))[:n_rd]
        acc = [a + fac / (sv * (v + lam)) for a, (sv, v) in zip(acc, specials, strict=True)]
        return (0.25 * (x + lam), 0.25 * (y + lam), 0.25 * (z + lam), 0.25 * fac, *acc)

    init = (x, y, z, jnp.ones_like(x), *([jnp.zeros_like(x)] * n_rd))
    # the first step is peeled off the loop: it is the only one that can meet a zero
    # argument, and forward-over-reverse autodiff of a loop would otherwise see its
    # 0 * inf tangents (second derivatives would be NaN)
    return lax.fori_loop(1, _N_DUP, step, step(0, init))


def _rf_series(x, y, z):
    """RF of nearly equal arguments: DLMF 19.36.1 through degree 7."""
    a = (x + y + z) / 3
    dx = 1 - x / a
    dy = 1 - y / a
    dz = -(dx + dy)
    e2 = dx * dy - dz * dz
    e3 = dx * dy * dz
    poly = (
        1
        - e2 / 10
        + e3 / 14
        + e2 * e2 / 24
        - 3 * e2 * e3 / 44
        - 5 * e2**3 / 208
        + 3 * e3 * e3 / 104
        + e2 * e2 * e3 / 16
    )
    return poly / jnp.sqrt(a)


def _rd_series(x, y, z):
    """RD of nearly equal arguments: DLMF 19.36.2 through degree 7."""
    a = (x + y + 3 * z) / 5
    dx = 1 - x / a
    dy = 1 - y / a
    dz = -(dx + dy) / 3
    xy = dx * dy
    z2 = dz * dz
    e2 = xy - 6 * z2
    e3 = (3 * xy - 8 * z2) * dz
    e4 = 3 * (xy - z2) * z2
    e5 = xy * z2 * dz
    poly = (
        1
        - 3 * e2 / 14
        + e3 / 6
        + 9 * e2 * e2 / 88
        - 3 * e4 / 22
        - 9 * e2 * e3 / 52
        + 3 * e5 / 26
        - e2**3 / 16
        + 3 * e3 * e3 / 40
        + 3 * e2 * e4 / 20
        + 45 * e2 * e2 * e3 / 272
        - 9 * (e3 * e4 + e2 * e5) / 68
    )
    return poly / (a * jnp.sqrt(a))


def _rf_unchecked(x, y, z):
    x, y, z, _ = _duplicate(x, y, z, 0)
    return _rf_series(x, y, z)


def _rd_unchecked(x, y, z):
    x, y, z, fac, acc = _duplicate(x, y, z, 1)
    return 3 * acc + fac * _rd_series(x, y, z)


def _carlson3(x, y, z):
    """RF(x, y, z), RD(x, y, z), RD(x, z, y) from a single duplication loop.

    Internal fast path, for 0 <= x, y <= z = 1 (no scaling needed) and y = 0 only together
    with x = 0, which is the pole of all three (inf is returned there).
    """
    pole = (x == 0) & (y == 0)
    x, y = jnp.where(pole, 1, x), jnp.where(pole, 1, y)
    x, y, z, fac, acc_z, acc_y = _duplicate(x, y, z, 2)
    rf = _rf_series(x, y, z)
    rd_z = 3 * acc_z + fac * _rd_series(x, y, z)
    rd_y = 3 * acc_y + fac * _rd_series(x, z, y)
    return tuple(jnp.where(pole, jnp.inf, r) for r in (rf, rd_z, rd_y))


def _rf(x, y, z):
    bad = ~((x >= 0) & (y >= 0) & (z >= 0))
    big = jnp.isinf(x) | jnp.isinf(y) | jnp.isinf(z)
    nzero = (x == 0).astype(jnp.int32) + (y == 0).astype(jnp.int32) + (z == 0)
    pole = nzero >= 2
    special = bad | big | pole
    # double where: the special lanes are computed on harmless values
    x, y, z = (jnp.where(special, 1, v) for v in (x, y, z))
    x, y, z, half = _normalise(x, y, z, centre=True)
    r = half * _rf_unchecked(x, y, z)
    r = jnp.where(pole, jnp.inf, r)
    r = jnp.where(big, 0, r)
    return jnp.where(bad, jnp.nan, r)


def _rd(x, y, z):
    bad = ~((x >= 0) & (y >= 0) & (z >= 0))
    big = jnp.isinf(x) | jnp.isinf(y) | jnp.isinf(z)
    pole = (z == 0) | ((x == 0) & (y == 0))
    special = bad | big | pole
    x, y, z = (jnp.where(special, 1, v) for v in (x, y, z))
    x, y, z, half = _normalise(x, y, z, centre=False)
    r = _rd_unchecked(x, y, z) * half * half * half
    r = jnp.where(pole, jnp.inf, r)
    r = jnp.where(big, 0, r)
    return jnp.where(bad, jnp.nan, r)


@jax.jit
def carlson_rf(x, y, z):
    """Carlson's symmetric elliptic integral of the first kind.

    ``RF(x, y, z) = (1/2) int_0^inf dt / sqrt((t+x)(t+y)(t+z))`` for ``x, y, z >= 0`` with
    at most one of them zero (two or more zeros give ``inf``, any ``inf`` argument gives
    0, a negative or NaN argument gives NaN). Arguments broadcast; dtype follows them.

    Computed by a fixed number (``_N_DUP``) of duplication steps
    ``RF(x,y,z) = RF((x+l)/4, (y+l)/4, (z+l)/4)``, ``l = sqrt(xy) + sqrt(yz) + sqrt(zx)``,
    followed by the degree-7 Taylor series of DLMF 19.36.1, so it is jit/vmap friendly
    (no data-dependent loops). Relative error below ~1e-16 (plus rounding) in float64.
    Derivatives come from automatic differentiation through the fixed iteration.
    """
    return _rf(*_as_float(x, y, z))


@jax.jit
def carlson_rd(x, y, z):
    """Carlson's degenerate symmetric elliptic integral of the second kind.

    ``RD(x, y, z) = (3/2) int_0^inf dt / ((t+z) sqrt((t+x)(t+y)(t+z)))`` for
    ``x, y >= 0`` (at most one zero) and ``z > 0``; ``z = 0`` or ``x = y = 0`` give ``inf``,
    any ``inf`` argument gives 0, negative or NaN arguments give NaN. Arguments broadcast.

    Fixed number of duplication steps
    ``RD(x,y,z) = RD((x+l)/4, (y+l)/4, (z+l)/4)/4 + 3 / (sqrt(z) (z + l))`` followed by the
    degree-7 series of DLMF 19.36.2; derivatives by autodiff through the iteration.
    Arguments are scaled so that the largest is ~1; arguments more than ~1e300 times smaller
    than the largest are flushed to zero by XLA on CPU, so such extreme ratios lose accuracy.
    """
    return _rd(*_as_float(x, y, z))


# --------------------------------------------------------------------------------------
# complete integrals
# --------------------------------------------------------------------------------------
def _valid(m):
    """Domain mask and a safe stand-in for m (double where: out-of-domain lanes compute on
    m = 0 and are replaced by NaN afterwards)."""
    ok = _in_domain(m)
    return ok, jnp.where(ok, m, 0)


def _nan_unless(ok, *values):
    return tuple(jnp.where(ok, v, jnp.nan) for v in values)


def _complete(m):
    """K, E, dK/dm, dE/dm for m in [0, 1], from RF(0, 1-m, 1), RD(0, 1-m, 1), RD(0, 1, 1-m)."""
    omm = 1 - m
    rf, rd_z, rd_y = _carlson3(jnp.zeros_like(m), omm, jnp.ones_like(m))
    # at m = 1 the E formula is 0 * inf; E(1) = 1 (rf, rd_z, rd_y are inf there)
    e = jnp.where(m == 1, 1, omm / 3 * (rd_z + rd_y))
    return rf, e, rd_y / 6, -rd_z / 6


def _complete_integral(index):
    """K (index 0) or E (index 1) of :func:`_complete` with its m-derivative as custom JVP."""

    @jax.custom_jvp
    def integral(m):
        ok, ms = _valid(m)
        return _nan_unless(ok, _complete(ms)[index])[0]

    @integral.defjvp
    def integral_jvp(primals, tangents):
        (m,), (dm,) = primals, tangents
        ok, ms = _valid(m)
        values = _complete(ms)
        value, slope = _nan_unless(ok, values[index], values[index + 2])
        return value, slope * dm

    return integral


_ellipk = _complete_integral(0)
_ellipe = _complete_integral(1)


@jax.jit
def ellipk(m):
    """Complete elliptic integral of the first kind, ``K(m)``, parameter ``m = k**2``.

    ``K(m) = int_0^{pi/2} dtheta / sqrt(1 - m sin^2 theta) = RF(0, 1-m, 1)``, as
    ``scipy.special.ellipk``. Domain ``0 <= m <= 1``: ``K(0) = pi/2``, ``K(1) = inf``;
    NaN outside or for NaN. Derivative ``dK/dm = RD(0, 1, 1-m)/6`` (custom JVP; finite on
    ``[0, 1)``, ``inf`` at ``m = 1``).
    """
    (m,) = _as_float(m)
    return _ellipk(m)


@jax.jit
def ellipe(m):
    """Complete elliptic integral of the second kind, ``E(m)``, parameter ``m = k**2``.

    ``E(m) = int_0^{pi/2} sqrt(1 - m sin^2 theta) dtheta
    = ((1-m)/3) [RD(0, 1-m, 1) + RD(0, 1, 1-m)]`` (no cancellation near ``m = 1``), as
    ``scipy.special.ellipe``. Domain ``0 <= m <= 1``: ``E(0) = pi/2``, ``E(1) = 1``; NaN
    outside or for NaN. Derivative ``dE/dm = -RD(0, 1-m, 1)/6`` (``-inf`` at ``m = 1``).
    """
    (m,) = _as_float(m)
    return _ellipe(m)


# --------------------------------------------------------------------------------------
# incomplete integrals
# --------------------------------------------------------------------------------------
def _amplitude_parts(phi, m):
    """Reduced-amplitude quantities for phi = phi_r + n pi, |phi_r| <= pi/2.

    sin/cos are taken of phi itself (the library cos is accurate relative to its result
    even next to odd multiples of pi/2), never of a computed phi_r, so c = cos(phi_r) keeps
    full relative accuracy where the integrals are steepest.
    """
    sphi, cphi = jnp.sin(phi), jnp.cos(phi)
    n = _reduce_half_period(phi, cphi)
    sgn = _parity_sign(n)
    s, c = sgn * sphi, jnp.abs(cphi)
    c2, s2 = c * c, s * s
    d2 = c2 + (1 - m) * s2  # = 1 - m s^2 without cancellation as m -> 1
    return n, s, c, c2, s2, d2


def _with_periods(reduced, n, complete):
    # 2 n K with K = inf (m = 1) must give 0 for n = 0 and +-inf otherwise, not NaN
    return reduced + 2 * n * jnp.where(n == 0, 0, complete)


def _incomplete(phi, m):
    """F, E and their partial derivatives in phi and m, for m in [0, 1].

    A single duplication loop on the stacked triples (c^2, Delta^2, 1) and (0, 1-m, 1)
    gives every Carlson integral needed: RF(c^2, Delta^2, 1), RD(c^2, Delta^2, 1),
    RD(c^2, 1, Delta^2) and K, RD(0, 1-m, 1), RD(0, 1, 1-m).
    """
    n, s, c, c2, _, d2 = _amplitude_parts(phi, m)
    zero, one = jnp.zeros_like(phi), jnp.ones_like(phi)
    omm = 1 - m
    rf, rd_z, rd_y = _carlson3(jnp.stack([c2, zero]), jnp.stack([d2, omm]), jnp.stack([one, one]))
    k, e_c = rf[1], jnp.where(m == 1, 1, omm / 3 * (rd_z[1] + rd_y[1]))
    dk, de_c = rd_y[1] / 6, -rd_z[1] / 6
    delta = jnp.sqrt(d2)
    f_r = s * rf[0]
    # all three terms have the sign of s: no cancellation for any m in [0, 1]
    e_r = omm * (f_r + m / 3 * s**3 * rd_y[0]) + m * s * c / delta
    f = _with_periods(f_r, n, k)
    e = _with_periods(e_r, n, e_c)
    # F and E are unbounded: +-inf for phi = +-inf (sin/cos would give NaN)
    f, e = (jnp.where(jnp.isinf(phi), phi, v) for v in (f, e))
    df_dm = _with_periods(s**3 / 6 * rd_y[0], n, dk)
    de_dm = _with_periods(-(s**3) / 6 * rd_z[0], n, de_c)
    return f, e, 1 / delta, df_dm, delta, de_dm


@jax.custom_jvp
def _ellipkinc(phi, m):
    ok, ms = _valid(m)
    return _nan_unless(ok, _incomplete(phi, ms)[0])[0]


@_ellipkinc.defjvp
def _ellipkinc_jvp(primals, tangents):
    (phi, m), (dphi, dm) = primals, tangents
    ok, ms = _valid(m)
    f, _, f_phi, f_m, _, _ = _incomplete(phi, ms)
    f, f_phi, f_m = _nan_unless(ok, f, f_phi, f_m)
    return f, f_phi * dphi + f_m * dm


@jax.custom_jvp
def _ellipeinc(phi, m):
    ok, ms = _valid(m)
    return _nan_unless(ok, _incomplete(phi, ms)[1])[0]


@_ellipeinc.defjvp
def _ellipeinc_jvp(primals, tangents):
    (phi, m), (dphi, dm) = primals, tangents
    ok, ms = _valid(m)
    _, e, _, _, e_phi, e_m = _incomplete(phi, ms)
    e, e_phi, e_m = _nan_unless(ok, e, e_phi, e_m)
    return e, e_phi * dphi + e_m * dm


@jax.jit
def ellipkinc(phi, m):
    """Incomplete elliptic integral of the first kind ``F(phi|m)``, parameter ``m = k**2``.

    ``F(phi|m) = int_0^phi dtheta / sqrt(1 - m sin^2 theta)``, as ``scipy.special.ellipkinc``
    (phi in radians, any real value; arguments broadcast).

    For ``phi = phi_r + n pi`` with ``|phi_r| <= pi/2``:
    ``F = sin(phi_r) RF(cos^2 phi_r, 1 - m sin^2 phi_r, 1) + 2 n K(m)``.
    Domain ``0 <= m <= 1``: ``F(phi|0) = phi``; ``F(phi|1) = atanh(sin phi)`` for
    ``|phi| < pi/2`` and ``+-inf`` beyond; ``F(+-inf|m) = +-inf``; NaN for m outside
    ``[0, 1]`` or NaN input.

    Custom JVP: ``dF/dphi = 1/sqrt(1 - m sin^2 phi)``,
    ``dF/dm = (s^3/6) RD(c^2, 1, Delta^2) + 2n dK/dm`` (s, c of phi_r).
    """
    phi, m = _as_float(phi, m)
    return _ellipkinc(phi, m)


@jax.jit
def ellipeinc(phi, m):
    """Incomplete elliptic integral of the second kind ``E(phi|m)``, parameter ``m = k**2``.

    ``E(phi|m) = int_0^phi sqrt(1 - m sin^2 theta) dtheta``, as ``scipy.special.ellipeinc``
    (phi in radians, any real value; arguments broadcast).

    For ``phi = phi_r + n pi`` (``|phi_r| <= pi/2``, ``s, c`` its sine and cosine,
    ``Delta^2 = c^2 + (1-m) s^2``):
    ``E = (1-m) [s RF(c^2, Delta^2, 1) + (m/3) s^3 RD(c^2, 1, Delta^2)] + m s c / Delta
    + 2 n E(m)``, a sum of same-signed terms. Domain ``0 <= m <= 1``: ``E(phi|0) = phi``,
    ``E(phi|1) = sin(phi_r) + 2n``; ``E(+-inf|m) = +-inf``; NaN for m outside ``[0, 1]``.

    Custom JVP: ``dE/dphi = Delta``, ``dE/dm = -(s^3/6) RD(c^2, Delta^2, 1) + 2n dE(m)/dm``.
    """
    phi, m = _as_float(phi, m)
    return _ellipeinc(phi, m)


# --------------------------------------------------------------------------------------
# Jacobi elliptic functions
# --------------------------------------------------------------------------------------
# Error-free transformations for the double-length quarter period. Two compiler behaviours
# matter. XLA contracts a*b + c into a fused multiply-add, which silently breaks the textbook
# Dekker/Veltkamp product (t = C a; t - (t - a) becomes an FMA), so products are only ever
# formed from operands split by *bit masking* into halves whose products are exact
# (contracting an exact product with an addition does not change the result). And XLA's
# simplifier reassociates sums with literal constants, so constants entering the
# transformations are hidden behind an optimization barrier (see _ellipk_dd). Sums of
# non-constant values are not reassociated, so TwoSum itself is safe.
def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _fast_two_sum(a, b):
    # requires |a| >= |b| (or a = 0)
    s = a + b
    return s, b - (s - a)


def _split(a):
    """a = hi + lo exactly, hi keeping the leading ~half of the significand bits."""
    info = jnp.finfo(a.dtype)
    itype = _int_type(a.dtype)
    drop = (info.nmant + 2) // 2  # 27 of 52 stored bits for float64, 12 of 23 for float32
    mask = ~((1 << drop) - 1)
    bits = lax.bitcast_convert_type(a, itype)
    hi = lax.bitcast_convert_type(bits & jnp.asarray(mask, itype), a.dtype)
    return hi, a - hi


def _two_prod(a, b):
    """p + e = a * b to about twice the working precision (exact up to the al*bl term)."""
    ah, al = _split(a)
    bh, bl = _split(b)
    p, e1 = _two_sum(ah * bh, ah * bl)
    p, e2 = _two_sum(p, al * bh)
    return _fast_two_sum(p, (e1 + e2) + al * bl)


def _dd_add(ah, al, bh, bl):
    s, e = _two_sum(ah, bh)
    return _fast_two_sum(s, e + (al + bl))


def _dd_mul(ah, al, bh, bl):
    p, e = _two_prod(ah, bh)
    return _fast_two_sum(p, e + (ah * bl + al * bh))


def _dd_sqrt(ah, al):
    # one Newton step on the working-precision root; requires ah > 0
    s = jnp.sqrt(ah)
    p, e = _two_prod(s, s)
    return _fast_two_sum(s, ((ah - p) - e + al) / (2 * s))


def _dd_div(ah, al, bh, bl):
    q = ah / bh
    p, e = _two_prod(q, bh)
    r = ((ah - p) - e + al) - q * bl
    return _fast_two_sum(q, r / bh)


def _ellipk_dd(m):
    """K(m) = pi / (2 AGM(1, sqrt(1-m))) as hi + lo (about 2x working precision).

    Needs 0 <= m < 1. The extra precision is what lets sn/cn keep their accuracy next to
    their zeros for large |u|: reducing u modulo K with a K correct to 1 ulp would leave an
    absolute error ~ |u| eps there.
    """
    # XLA's simplifier reassociates sums with literal constants ((x + 1) - 1 -> x), which
    # would void the error-free transformations; the barrier hides that these are constants.
    pi_h, pi_l = _pi_parts(m.dtype)
    one, zero, pi_h, pi_l = lax.optimization_barrier(
        (jnp.ones_like(m), jnp.zeros_like(m), pi_h * jnp.ones_like(m), pi_l * jnp.ones_like(m))
    )
    omm_h, omm_l = _two_sum(one, -m)  # 1 - m exactly
    b = _dd_sqrt(omm_h, omm_l)
    a = (one, zero)

    def step(_, state):
        ah, al, bh, bl = state
        sh, sl = _dd_add(ah, al, bh, bl)
        ph, pl = _dd_mul(ah, al, bh, bl)
        bh, bl = _dd_sqrt(ph, pl)
        return 0.5 * sh, 0.5 * sl, bh, bl

    ah, al, _, _ = lax.fori_loop(0, _N_AGM, step, (*a, *b))
    return _dd_div(pi_h, pi_l, 2 * ah, 2 * al)


def _sncndn_core(t, m):
    """sn, cn, dn of t for |t| <~ K/2 by descending Landen transformations (DLMF 22.7.i).

    With k_{n+1} = (1 - k'_n)/(1 + k'_n) the transformation maps (t|m) to
    (t/(1+k_{n+1}) | k_{n+1}^2); after ``_N_LANDEN`` levels the parameter is negligible and
    sn, cn, dn are sin, cos, 1 of t / prod(1 + k_n). Going back up,
        sn = (1+k) sn1 / (1 + k sn1^2),   cn = cn1 dn1 / (1 + k sn1^2),
        dn = ((1-k) + k cn1^2) / (1 + k sn1^2),
    products and sums of positive terms (see the dn line), so sn, cn and dn each keep full
    *relative* accuracy (|t| <= K/2 keeps cn and dn >= sqrt(k'/(1+k')) away from zero).

    The moduli: k'_{n+1} = 2 sqrt(k'_n)/(1+k'_n) and 1 - k_{n+1} = 2 k'_n/(1+k'_n) have no
    cancellation; k_{n+1} itself is taken as 1 - (1 - k_{n+1}) while that is >= 1/2, so
    that k and 1 - k agree to the last bit where dn depends on both, and as
    (k_n/(1+k'_n))^2 for the small ones (whose relative error would double per level if
    that recursion were used throughout). The argument is scaled by the product of the same
    rounded (1 + k_n), which keeps the chain self-consistent.
    """
    return sncndn_complementary(t, jnp.sqrt(m), jnp.sqrt(1 - m), _N_LANDEN)


def landen_chain(k, kp, n_levels: int = _N_LANDEN):
    """The descending Landen moduli of ``(k, kp)`` (see :func:`_sncndn_core`) and their
    product ``scale = prod(1 + k_n)``: ``K(m) = (pi/2) scale`` once the bottom modulus is below
    eps (DLMF 19.8.12), with the same rounded factors that :func:`landen_sncndn` divides by, so
    that sn(K) = 1 in this arithmetic. Only ``kp`` enters the chain (``k`` where k' > 1/3)."""
    levels = []
    scale = jnp.ones_like(kp)
    tiny_k = 16.0 * math.sqrt(float(jnp.finfo(jnp.result_type(kp)).tiny))
    for _ in range(n_levels):
        omk = 2 * kp / (1 + kp)
        k = jnp.where(omk <= 0.5, 1 - omk, (k / (1 + kp)) ** 2)
        # k squares at every level: flush it to 0 before it reaches the subnormal range, where
        # CPU arithmetic is ~100x slower (a k this small no longer changes sn, cn, dn)
        k = jnp.where(k < tiny_k, 0.0, k)
        kp = 2 * jnp.sqrt(kp) / (1 + kp)
        levels.append((k, omk))
        scale = scale * (1 + k)
    return tuple(levels), scale


def landen_sncndn(t, chain):
    """sn, cn, dn of ``t`` (|t| <~ K/2) from a :func:`landen_chain`, by the ascending
    transformations of :func:`_sncndn_core`."""
    levels, scale = chain
    v = t / scale
    s, c, d = jnp.sin(v), jnp.cos(v), jnp.ones_like(v)
    for k, omk in reversed(levels):
        ks2 = k * s * s
        den = 1 + ks2
        # dn = (1 - k sn1^2)/(1 + k sn1^2), as 1 - 2 k sn1^2 / den while that cannot cancel
        # much (k sn1^2 < 1/2; exact for sn1 = 0 or k = 0) and as ((1-k) + k cn1^2) / den
        # otherwise
        d_new = jnp.where(ks2 < 0.5, 1 - 2 * ks2 / den, (omk + k * c * c) / den)
        s, c, d = (1 + k) * s / den, c * d / den, d_new
    return s, c, d


def sncndn_complementary(t, k, kp, n_levels: int = _N_LANDEN):
    """sn, cn, dn of t for |t| <~ K/2 from the modulus ``k`` and the complementary modulus
    ``kp = sqrt(1 - m)`` given separately (see :func:`_sncndn_core` for the algorithm).

    Only ``kp`` enters the descending chain (``k`` is used where ``k' > 1/3``), so a ``kp``
    known to full relative accuracy -- even where ``m = 1 - kp^2`` rounds to 1 -- gives sn, cn,
    dn to full relative accuracy. ``n_levels`` must bring the bottom parameter below eps:
    8 levels suffice down to ``kp = 1e-8``, 10 down to ``kp = 1e-17`` (float64).
    Differentiable by automatic differentiation (plain arithmetic, fixed loop).
    """
    t = jnp.asarray(t)
    k, kp = (jnp.broadcast_to(a, jnp.broadcast_shapes(jnp.shape(t), jnp.shape(a))) for a in (k, kp))
    return landen_sncndn(t, landen_chain(k, kp, n_levels))


def _ellipj_general(u, m):
    """sn, cn, dn, am for 0 <= m < 1 and any finite u."""
    kh, kl = _ellipk_dd(m)
    # u = j K + t, |t| <= K/2, with t computed from the double-length K: j K_hi is
    # represented exactly as p + e and u - p is exact (Sterbenz).
    j = jnp.round(u / kh)
    p, e = _two_prod(j, kh)
    t = (u - p) - (e + j * kl)
    s, c, d = _sncndn_core(t, m)
    kp = jnp.sqrt(1 - m)
    # quarter-period shifts: sn(t+K) = cd t, cn(t+K) = -k' sd t, dn(t+K) = k' nd t
    r = jnp.mod(j, 4)
    odd = (r == 1) | (r == 3)
    cd, sd = c / d, kp * s / d
    sn = jnp.where(odd, cd, s) * jnp.where(r >= 2, -1, 1)
    cn = jnp.where(odd, sd, c) * jnp.where((r == 1) | (r == 2), -1, 1)
    dn = jnp.where(odd, kp / d, d)
    # am(jK + t) = j pi/2 + atan(sc t) (j even) or j pi/2 + atan(k' sc t) (j odd)
    half_pi = 0.5 * _pi_parts(u.dtype)[0]
    ph = j * half_pi + jnp.arctan2(jnp.where(odd, kp * s, s), c)
    return sn, cn, dn, ph


def _ellipj_m1(u):
    sn = jnp.tanh(u)
    sech = 1 / jnp.cosh(u)
    ph = 2 * jnp.arctan(jnp.tanh(0.5 * u))  # Gudermannian, no overflow
    return sn, sech, sech, ph


@jax.custom_jvp
def _ellipj(u, m):
    ok = _in_domain(m)
    one = m == 1
    ms = jnp.where(ok & ~one, m, 0.5)
    general = _ellipj_general(u, ms)
    limit = _ellipj_m1(u)
    return tuple(
        jnp.where(ok, jnp.where(one, b, a), jnp.nan) for a, b in zip(general, limit, strict=True)
    )


def _sinh_minus_x(x):
    """sinh(x) - x without cancellation for small |x|."""
    big = jnp.abs(x) > 1
    xt = jnp.where(big, 0, x)
    x2 = xt * xt
    # Taylor series x^3/3! + x^5/5! + ..., to x^19 (enough for |x| <= 1)
    term = acc = xt * x2 / 6
    for n in range(2, 10):
        term = term * x2 / ((2 * n) * (2 * n + 1))
        acc = acc + term
    xs = jnp.where(big, x, 1)
    return jnp.where(big, jnp.sinh(xs) - xs, acc)


def _ellipj_dm_m1(u):
    """m-derivatives of (sn, cn, dn, am) at m = 1 (from A&S 16.15, first order in 1-m)."""
    sech = 1 / jnp.cosh(u)
    tanh = jnp.tanh(u)
    small = jnp.abs(u) < 1
    # |u| < 1: w = (sinh u cosh u - u) / 4 = (sinh 2u - 2u) / 8 without cancellation;
    # |u| >= 1: forms that avoid inf * 0 once cosh(u) overflows (the results may be +-inf)
    w = _sinh_minus_x(2 * jnp.where(small, u, 0)) / 8
    uc = jnp.where(small, 1, u)
    c_ph = -jnp.where(small, w * sech, 0.25 * (jnp.sinh(uc) - uc / jnp.cosh(uc)))
    c_sn = -jnp.where(small, w * sech * sech, 0.25 * (jnp.tanh(uc) - uc / jnp.cosh(uc) ** 2))
    c_cn = -c_ph * tanh
    c_dn = -0.25 * (jnp.sinh(u) + u * sech) * tanh
    return c_sn, c_cn, c_dn, c_ph


@_ellipj.defjvp
def _ellipj_jvp(primals, tangents):
    u, m = primals
    du, dm = tangents
    sn, cn, dn, ph = _ellipj(u, m)
    ok = _in_domain(m)
    one = m == 1
    gen = ok & ~one
    ms = jnp.where(gen, m, 0.5)
    # double where: the general m-derivative formulas only ever see m < 1 values
    safe = (0.6, 0.8, 0.9, 0.6)
    sng, cng, dng, phg = (jnp.where(gen, a, b) for a, b in zip((sn, cn, dn, ph), safe, strict=True))
    # Z = -dF/dm at the amplitude, ph = ph_r + n pi:
    #   Z = -[(s_r^3/6) RD(cn^2, 1, dn^2) + 2n RD(0, 1, 1-m)/6],  s_r = (-1)^n sn
    n = _reduce_half_period(phg, cng)
    one_ = jnp.ones_like(u)
    # RD(cn^2, 1, dn^2) and RD(0, 1, 1-m): the y-special outputs for both triples
    _, _, rd = _carlson3(
        jnp.stack([cng * cng, jnp.zeros_like(u)]),
        jnp.stack([dng * dng, 1 - ms]),
        jnp.stack([one_, one_]),
    )
    z = -(_parity_sign(n) * sng**3 * rd[0] + 2 * n * rd[1]) / 6
    c_sn = cng * dng * z
    c_cn = -sng * dng * z
    c_dn = -(sng * sng) / (2 * dng) - ms * sng * cng * z
    c_ph = dng * z
    lim = _ellipj_dm_m1(jnp.where(one, u, 0.5))
    coefs_m = [
        jnp.where(ok, jnp.where(one, b, a), jnp.nan)
        for a, b in zip((c_sn, c_cn, c_dn, c_ph), lim, strict=True)
    ]
    mm = jnp.where(ok, m, jnp.nan)
    coefs_u = (cn * dn, -sn * dn, -mm * sn * cn, dn)
    out_t = tuple(cu * du + cm * dm for cu, cm in zip(coefs_u, coefs_m, strict=True))
    return (sn, cn, dn, ph), out_t


@jax.jit
def ellipj(u, m):
    """Jacobi elliptic functions ``sn, cn, dn, ph = ellipj(u, m)`` as ``scipy.special.ellipj``.

    Parameter ``m = k**2``, ``0 <= m <= 1``; ``u`` any real number (arguments broadcast).
    ``ph = am(u|m)`` is the amplitude, ``u = F(ph|m)``, continuous in ``u`` with
    ``ph(u + 2K) = ph(u) + pi``; ``sn = sin ph``, ``cn = cos ph``, ``dn = sqrt(1 - m sn^2)``.

    Algorithm: ``u = jK + t`` with ``|t| <= K/2``, where ``t`` is computed with K held to
    twice the working precision (double-double AGM), so the reduction adds no error even
    for large ``|u|``; then sn/cn/dn of ``t`` from descending Landen transformations
    (relative accuracy for each of the three, also for m -> 1 where ``dn(K) = sqrt(1-m)``
    is tiny), and the quarter-period shifts ``sn(t + K) = cd(t)``,
    ``cn(t + K) = -k' sd(t)``, ``dn(t + K) = k' nd(t)``.

    ``m = 1``: ``sn = tanh u``, ``cn = dn = sech u``, ``ph = gd(u)``. ``m`` outside
    ``[0, 1]`` or NaN input gives NaN.

    Custom JVP: ``d/du (sn, cn, dn, ph) = (cn dn, -sn dn, -m sn cn, dn)`` and, at fixed u,
    ``d/dm (sn, cn, dn, ph) = (cn dn Z, -sn dn Z, -sn^2/(2 dn) - m sn cn Z, dn Z)`` with
    ``Z = -dF/dm(ph|m)`` (includes the secular ``2n dK/dm`` term for ``ph`` beyond
    ``pi/2``). At ``m = 1`` the m-derivatives are the closed forms from A&S 16.15.
    """
    u, m = _as_float(u, m)
    return _ellipj(u, m)
