"""Tests for jaxhair.elliptic against scipy.special and mpmath (run with -s to see errors).

Reference policy for the accuracy sweeps (tolerance ``TOL`` = 1e-13 relative, or 1e-15
absolute where ``|reference| < FLOOR`` = 1e-2, see :func:`rel_abs_error`):

* every grid point is compared with scipy.special;
* wherever we disagree with scipy by more than the tolerance, mpmath at 30 digits is the
  reference instead. This happens only where scipy itself is less accurate (the sweeps
  print how many points needed mpmath and how far off scipy was there):
  ``ellipkinc`` for ``1 - m <= 1e-8`` with ``phi`` next to an odd multiple of ``pi/2``
  (scipy off by up to ~1e-11); ``ellipj`` for ``1 - m <= 1e-10``, where scipy's
  ``m -> 1`` approximation is wrong by O(1) once ``|u|`` is large, and next to the zeros of
  sn/cn and the minima of dn at large ``|u|`` (scipy off by up to ~5e-14 absolute);
* in addition the points closest to the tolerance, a random sample of points with
  ``1 - m < 1e-6`` and a random sample of the whole sweep are checked against mpmath.
"""

from __future__ import annotations

import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import scipy.special as sc
from helpers import rel_abs_error
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxhair import elliptic as el

TOL = 1e-13
FLOOR = 1e-2
NEAR_ONE = 1e-6  # 1 - m below this: always sample against mpmath
MP_DPS = 30


def _worst(err):
    i = int(np.nanargmax(err)) if np.any(np.isfinite(err)) else 0
    return float(np.max(err)), i


# --------------------------------------------------------------------------------------
# mpmath references
# --------------------------------------------------------------------------------------
def _mp_f(phi, m):
    with mpmath.workdps(MP_DPS):
        return float(mpmath.ellipf(mpmath.mpf(phi), mpmath.mpf(m)))


def _mp_einc(phi, m):
    with mpmath.workdps(MP_DPS):
        return float(mpmath.ellipe(mpmath.mpf(phi), mpmath.mpf(m)))


def _mp_am(u, m, sn, cn):
    """Continuous amplitude from atan2(sn, cn), unwrapped around pi u / (2K)."""
    k = mpmath.ellipk(m)
    ph = mpmath.atan2(sn, cn)
    return ph + 2 * mpmath.pi * mpmath.nint((mpmath.pi * u / (2 * k) - ph) / (2 * mpmath.pi))


def _mp_j(u, m):
    with mpmath.workdps(MP_DPS):
        u, m = mpmath.mpf(u), mpmath.mpf(m)
        sn, cn, dn = (mpmath.ellipfun(kind, u, m=m) for kind in ("sn", "cn", "dn"))
        return [float(sn), float(cn), float(dn), float(_mp_am(u, m, sn, cn))]


def _m_grid(rng):
    """Parameters dense near 1 (1 - 10^-j, j <= 12) and near 0, plus uniform points."""
    return np.unique(
        np.concatenate(
            [
                [0.0, 1 - 1e-12],
                1 - 10.0 ** -np.arange(1, 13),
                10.0 ** -np.arange(1, 17),
                np.linspace(0, 1, 41)[1:-1],
                rng.uniform(0, 1, 40),
                10 ** rng.uniform(-16, 0, 10),
                1 - 10 ** rng.uniform(-12, 0, 10),
            ]
        )
    )


def _check_sweep(name, actual, scipy_ref, mp_ref, m, seed, n_sample=150, n_top=100):
    """Assert the accuracy policy of the module docstring for one output of a sweep.

    ``actual`` and ``scipy_ref`` are flat arrays over the sweep points, ``m`` their
    parameters and ``mp_ref(i)`` the mpmath value at point ``i``. mpmath checks: every
    point off scipy by more than TOL, the ``n_top`` points closest to that limit, and
    ``n_sample`` random points each from ``1 - m < NEAR_ONE`` and from the whole sweep
    (an unbiased look at our own error, which scipy's error would otherwise hide).
    """
    rng = np.random.default_rng(seed)
    err_sp = rel_abs_error(actual, scipy_ref)
    disagree = ~(err_sp <= TOL)
    near = np.flatnonzero((1 - m) < NEAR_ONE)
    ok_sp = np.flatnonzero(~disagree)
    top = ok_sp[np.argsort(err_sp[ok_sp])[-n_top:]]
    idx = np.unique(
        np.concatenate(
            [
                np.flatnonzero(disagree),
                top,
                rng.choice(near, min(n_sample, near.size), replace=False),
                rng.choice(actual.size, n_sample, replace=False),
            ]
        )
    )
    ref = np.array([mp_ref(i) for i in idx])
    err_mp = rel_abs_error(actual[idx], ref)
    sp_vs_mp = rel_abs_error(scipy_ref[idx], ref)
    w_sp = float(np.max(err_sp[ok_sp], initial=0.0))
    w_mp, i_mp = _worst(err_mp)
    print(
        f"\n  {name:10s} {actual.size:6d} pts: worst vs scipy {w_sp:.1e} where within {TOL:g}; "
        f"{int(disagree.sum())} pts off scipy by more -> mpmath; worst vs mpmath {w_mp:.2e} "
        f"on {idx.size} pts (those, the {n_top} worst vs scipy, {n_sample} near m=1, "
        f"{n_sample} random; scipy vs mpmath there up to {float(np.max(sp_vs_mp)):.1e})"
    )
    assert np.all(err_mp <= TOL), (name, idx[i_mp], w_mp)
    return w_mp


# --------------------------------------------------------------------------------------
# accuracy sweeps
# --------------------------------------------------------------------------------------
def test_carlson_against_mpmath():
    rng = np.random.default_rng(7)
    n = 400
    x = 10.0 ** rng.uniform(-150, 150, (n, 3))
    x[: n // 4, 0] = 0.0
    x[n // 4 : n // 2] = rng.uniform(0, 1, (n // 4, 3))
    x[n // 2 : 3 * n // 4, :2] = 10.0 ** rng.uniform(-40, 0, (n // 4, 2))
    x[n // 2 : 3 * n // 4, 2] = 1.0
    rf = np.asarray(el.carlson_rf(x[:, 0], x[:, 1], x[:, 2]))
    rd = np.asarray(el.carlson_rd(x[:, 0], x[:, 1], x[:, 2]))
    with mpmath.workdps(MP_DPS):
        ref_f = np.array([float(mpmath.elliprf(*map(mpmath.mpf, r))) for r in x])
        ref_d = np.array([float(mpmath.elliprd(*map(mpmath.mpf, r))) for r in x])
    ef, ed = rel_abs_error(rf, ref_f, floor=0), rel_abs_error(rd, ref_d, floor=0)
    print(f"\n  carlson_rf worst rel err {ef.max():.2e}, carlson_rd {ed.max():.2e}")
    assert ef.max() < 2e-15 and ed.max() < 2e-15

    # closed forms and special values
    assert np.isclose(el.carlson_rf(0.0, 1.0, 1.0), np.pi / 2, rtol=1e-15, atol=0)
    assert np.isclose(el.carlson_rf(4.0, 4.0, 4.0), 0.5, rtol=1e-15, atol=0)
    assert np.isclose(el.carlson_rd(4.0, 4.0, 4.0), 0.125, rtol=1e-15, atol=0)
    assert np.isclose(el.carlson_rd(0.0, 1.0, 1.0), 3 * np.pi / 4, rtol=1e-15, atol=0)
    assert np.isinf(el.carlson_rf(0.0, 0.0, 1.0)) and np.isinf(el.carlson_rd(1.0, 1.0, 0.0))
    assert np.isinf(el.carlson_rd(0.0, 0.0, 1.0))
    assert el.carlson_rf(1.0, 2.0, np.inf) == 0 and el.carlson_rd(1.0, 2.0, np.inf) == 0
    for bad in (-1.0, np.nan):
        assert np.isnan(el.carlson_rf(bad, 1.0, 2.0)) and np.isnan(el.carlson_rd(1.0, bad, 2.0))


def test_landen_chain_gives_k_against_mpmath():
    """K(m) = (pi/2) prod(1 + k_n) from the descending Landen chain (the K of the exact core's
    elastica) against mpmath, for k' = sqrt(1 - m) from 1e-17 (1 - m = 1e-34, where the core
    switches to its m = 1 limits) to 1: relative error below 2e-15 (measured 7e-16 against
    scipy's ellipkm1; the chain's 10 rounded factors)."""
    kp = np.concatenate([np.logspace(-17, 0, 120), np.linspace(0.05, 0.95, 19)])
    k = np.sqrt(1.0 - kp**2)
    _, scale = el.landen_chain(jnp.asarray(k), jnp.asarray(kp), 10)
    got = 0.5 * np.pi * np.asarray(scale)
    with mpmath.workdps(60):  # 1 - m down to 1e-34 must survive the subtraction
        ref = np.array([float(mpmath.ellipk(1 - mpmath.mpf(float(x)) ** 2)) for x in kp])
    err = rel_abs_error(got, ref, floor=0)
    print(f"\n  landen K worst rel err {err.max():.2e}")
    assert err.max() < 2e-15
    # the chain's sn, cn, dn are those of sncndn_complementary (one algorithm, two entry points)
    t = 0.3 * got
    s1 = el.landen_sncndn(jnp.asarray(t), el.landen_chain(jnp.asarray(k), jnp.asarray(kp), 10))
    s2 = el.sncndn_complementary(jnp.asarray(t), jnp.asarray(k), jnp.asarray(kp), 10)
    for a, b in zip(s1, s2, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_complete_sweep():
    rng = np.random.default_rng(0)
    m = _m_grid(rng)
    k, e = np.asarray(el.ellipk(m)), np.asarray(el.ellipe(m))
    with mpmath.workdps(MP_DPS):
        kmp = np.array([float(mpmath.ellipk(mpmath.mpf(v))) for v in m])
        emp = np.array([float(mpmath.ellipe(mpmath.mpf(v))) for v in m])
    for name, ours, ref, ref_sp in (
        ("ellipk", k, kmp, sc.ellipk(m)),
        ("ellipe", e, emp, sc.ellipe(m)),
    ):
        e_sp, e_mp = rel_abs_error(ours, ref_sp), rel_abs_error(ours, ref)
        print(
            f"\n  {name:10s} {m.size} pts: worst vs scipy {e_sp.max():.2e}, "
            f"vs mpmath {e_mp.max():.2e}"
        )
        assert e_sp.max() <= TOL and e_mp.max() <= TOL


def test_incomplete_sweep():
    rng = np.random.default_rng(1)
    m = _m_grid(rng)
    phi = np.concatenate(
        [
            np.linspace(-10, 10, 201),
            (np.arange(-3, 3) + 0.5) * np.pi,
            np.nextafter((np.arange(-3, 3) + 0.5) * np.pi, 0),
            rng.uniform(-10, 10, 100),
        ]
    )
    pp, mm = (a.ravel() for a in np.meshgrid(phi, m))
    t0 = time.perf_counter()
    f = np.asarray(el.ellipkinc(pp, mm))
    e = np.asarray(el.ellipeinc(pp, mm))
    print(f"\n  ellipkinc+ellipeinc on {pp.size} pts: {time.perf_counter() - t0:.2f} s (incl. jit)")
    _check_sweep("ellipkinc", f, sc.ellipkinc(pp, mm), lambda i: _mp_f(pp[i], mm[i]), mm, 11)
    _check_sweep("ellipeinc", e, sc.ellipeinc(pp, mm), lambda i: _mp_einc(pp[i], mm[i]), mm, 12)


def _ellipj_points(rng):
    m = _m_grid(rng)
    u = np.concatenate([np.linspace(-30, 30, 241), rng.uniform(-30, 30, 80)])
    uu, mm = (a.ravel() for a in np.meshgrid(u, m))
    # points at and next to the zeros / extrema of sn and cn, u = jK + delta
    mz = rng.choice(m, 16, replace=False)
    mz = np.concatenate([mz, [0.0, 0.5, 1 - 1e-12]])
    with mpmath.workdps(MP_DPS):
        kz = [float(mpmath.ellipk(mpmath.mpf(v))) for v in mz]
    uz, mzz = [], []
    for mv, kv in zip(mz, kz, strict=True):
        for j in range(-int(30 // kv), int(30 // kv) + 1):
            for d in (0.0, 1e-12, -1e-6, 1e-2):
                uz.append(j * kv + d)
                mzz.append(mv)
    return np.concatenate([uu, uz]), np.concatenate([mm, mzz])


def test_ellipj_sweep():
    rng = np.random.default_rng(2)
    u, m = _ellipj_points(rng)
    t0 = time.perf_counter()
    ours = [np.asarray(a) for a in el.ellipj(u, m)]
    print(f"\n  ellipj on {u.size} pts: {time.perf_counter() - t0:.2f} s (incl. jit)")
    ref_sp = sc.ellipj(u, m)
    cache = {}

    def mp_ref(q):
        def ref(i):
            if i not in cache:
                cache[i] = _mp_j(u[i], m[i])
            return cache[i][q]

        return ref

    for q, name in enumerate(("sn", "cn", "dn", "ph")):
        # same seed for the four outputs: their random samples share mpmath evaluations
        _check_sweep(f"ellipj.{name}", ours[q], ref_sp[q], mp_ref(q), m, 13)


# --------------------------------------------------------------------------------------
# derivatives
# --------------------------------------------------------------------------------------
_FD_H = mpmath.mpf("1e-30")  # << 1 - m >= 2.2e-16 at every test point


def _mp_diff(f, x):
    """Central difference at 50 digits with a tiny step (the functions are analytic)."""
    with mpmath.workdps(50):
        return float(mpmath.re(mpmath.diff(f, mpmath.mpf(x), h=_FD_H)))


def _mp_sn_cn_dn_am(u, m, q):
    # m < 0 (from the difference step at m = 0) makes mpmath return mpc with zero imag part
    sn = mpmath.re(mpmath.ellipfun("sn", u, m=m))
    cn = mpmath.re(mpmath.ellipfun("cn", u, m=m))
    if q == 0:
        return sn
    if q == 1:
        return cn
    if q == 2:
        return mpmath.re(mpmath.ellipfun("dn", u, m=m))
    return _mp_am(u, m, sn, cn)


# m = 0 and small m, m -> 1 down to 1 - 2^-52, and m = 1 itself (finiteness / closed forms)
DERIV_M = [0.0, 1e-300, 1e-8, 0.3, 0.9, 1 - 1e-6, 1 - 1e-10, 1 - 1e-12, 1 - 2**-52, 1.0]
DERIV_TOL = 1e-12


def _record(worst, key, val, ref, context):
    err = float(rel_abs_error(val, ref))
    assert err <= DERIV_TOL, (key, context, float(val), ref)
    worst[key] = max(worst.get(key, 0.0), err)


def _assert_finite_below_one(grads, m):
    """Finite for m < 1; at m = 1 infinities are allowed but never NaN."""
    for g in grads:
        g = np.asarray(g)
        assert np.all(np.isfinite(g[m < 1])), "non-finite gradient for m < 1"
        assert not np.any(np.isnan(g)), "NaN gradient"


def test_complete_derivatives():
    m = np.array(DERIV_M + [1.5])
    dk = np.asarray(jax.jit(jax.vmap(jax.grad(el.ellipk)))(m))
    de = np.asarray(jax.jit(jax.vmap(jax.grad(el.ellipe)))(m))
    worst = {}
    for i, v in enumerate(m[:-2]):
        _record(worst, "dK/dm", dk[i], _mp_diff(mpmath.ellipk, v), v)
        _record(worst, "dE/dm", de[i], _mp_diff(mpmath.ellipe, v), v)
    print("\n  " + ", ".join(f"{k} worst {v:.2e}" for k, v in worst.items()))
    _assert_finite_below_one([dk[:-1], de[:-1]], m[:-1])
    assert dk[-2] == np.inf and de[-2] == -np.inf  # m = 1
    assert np.isnan(dk[-1]) and np.isnan(de[-1])  # outside the domain, like the values


def test_incomplete_derivatives():
    """jax.grad vs mpmath differences: phi beyond pi/2 and negative, m from 0 to 1 - 2^-52."""
    phis = [0.0, 0.3, -1.2, 1.5, 1.5707963267948966, 2.5, -4.0, 9.7]
    pp, mm = (a.ravel() for a in np.meshgrid(phis, DERIV_M))
    worst = {}
    for name, fn, mpf in (("F", el.ellipkinc, mpmath.ellipf), ("E", el.ellipeinc, mpmath.ellipe)):
        grad = jax.jit(jax.vmap(jax.grad(fn, argnums=(0, 1))))
        g_phi, g_m = (np.asarray(a) for a in grad(pp, mm))
        _assert_finite_below_one([g_phi, g_m], mm)
        for i, (p, m) in enumerate(zip(pp, mm, strict=True)):
            if m == 1.0:
                continue
            ref_p = _mp_diff(lambda x, m=m, mpf=mpf: mpf(x, m), p)
            ref_m = _mp_diff(lambda x, p=p, mpf=mpf: mpf(p, x), m)
            _record(worst, f"d{name}/dphi", g_phi[i], ref_p, (p, m))
            _record(worst, f"d{name}/dm", g_m[i], ref_m, (p, m))
        # m = 1, |phi| < pi/2: dF/dphi = 1/cos phi, dE/dphi = cos phi
        at1 = (mm == 1.0) & (np.abs(pp) < 1.5)
        expect = 1 / np.cos(pp[at1]) if name == "F" else np.cos(pp[at1])
        np.testing.assert_allclose(g_phi[at1], expect, rtol=1e-14)
    print("\n  " + ", ".join(f"{k} worst {v:.2e}" for k, v in worst.items()))


def _stacked_ellipj(u, m):
    return jnp.stack(el.ellipj(u, m))


def test_ellipj_derivatives():
    """jacfwd and jacrev vs mpmath differences, incl. negative/large u and m -> 0, 1."""
    us = [0.0, 0.3, -2.0, 7.5, -25.0, 29.9, -100.0]
    uu, mm = (a.ravel() for a in np.meshgrid(us, DERIV_M))
    jac_f = jax.jit(jax.vmap(jax.jacfwd(_stacked_ellipj, argnums=(0, 1))))
    jac_r = jax.jit(jax.vmap(jax.jacrev(_stacked_ellipj, argnums=(0, 1))))
    du, dm = (np.asarray(a) for a in jac_f(uu, mm))
    du_r, dm_r = (np.asarray(a) for a in jac_r(uu, mm))
    np.testing.assert_allclose(du_r, du, rtol=1e-14, atol=0)
    np.testing.assert_allclose(dm_r, dm, rtol=1e-14, atol=0)
    _assert_finite_below_one([du, dm], mm)
    worst = {}
    names = ("sn", "cn", "dn", "ph")
    for i, (u, m) in enumerate(zip(uu, mm, strict=True)):
        if m == 1.0 or abs(u) > 50:
            continue  # closed forms below; |u| = 100 only for finiteness
        for q in range(4):
            ref_u = _mp_diff(lambda x, m=m, q=q: _mp_sn_cn_dn_am(x, m, q), u)
            ref_m = _mp_diff(lambda x, u=u, q=q: _mp_sn_cn_dn_am(u, x, q), m)
            _record(worst, f"d{names[q]}/du", du[i, q], ref_u, (u, m))
            _record(worst, f"d{names[q]}/dm", dm[i, q], ref_m, (u, m))
    # m = 1: d/du from sn = tanh, cn = dn = sech; d/dm from A&S 16.15 (first order in 1-m)
    one = mm == 1.0
    u = uu[one]
    sech, tanh = 1 / np.cosh(u), np.tanh(u)
    expect_u = np.stack([sech**2, -tanh * sech, -tanh * sech, sech], 1)
    np.testing.assert_allclose(du[one], expect_u, rtol=1e-14)
    w = np.sinh(u) - u * sech
    expect_m = np.stack(
        [-(tanh - u * sech**2) / 4, w * tanh / 4, -(np.sinh(u) + u * sech) * tanh / 4, -w / 4], 1
    )
    np.testing.assert_allclose(dm[one], expect_m, rtol=1e-13)
    # and against mpmath for moderate u (mpmath's theta series is slow for large u at m=1)
    for i in np.flatnonzero(one & (np.abs(uu) < 10)):
        for q in range(3):
            ref_m = _mp_diff(lambda x, u=uu[i], q=q: _mp_sn_cn_dn_am(u, x, q), 1.0)
            _record(worst, "d(sn,cn,dn)/dm at m=1", dm[i, q], ref_m, (uu[i], q))
    print("\n  " + ", ".join(f"{k} worst {v:.2e}" for k, v in worst.items()))


def test_second_derivatives_finite():
    # second derivatives differentiate the custom-JVP rules, i.e. go through the Carlson
    # iterations (made safe for zero arguments)
    h = jax.jit(jax.hessian(el.ellipkinc, argnums=(0, 1)))(2.0, 0.5)
    assert np.all(np.isfinite(np.asarray(h)))
    # K = pi/2 (1 + m/4 + 9 m^2 / 64 + ...)
    assert np.isclose(jax.jit(jax.hessian(el.ellipk))(0.0), 9 * np.pi / 64, rtol=1e-13)


# --------------------------------------------------------------------------------------
# transformations, broadcasting, dtypes
# --------------------------------------------------------------------------------------
def _all_funcs(x, m):
    """Every public function on (x, m), as one tuple (x is phi or u)."""
    return (
        el.ellipk(m),
        el.ellipe(m),
        el.ellipkinc(x, m),
        el.ellipeinc(x, m),
        *el.ellipj(x, m),
        el.carlson_rf(x * x, 1 - m, 1.0),
        el.carlson_rd(x * x, 1 - m, 1.0),
    )


def test_jit_vmap_loop_agree():
    x = np.array([-27.3, -7.3, -1.0, 0.0, 0.4, 2.2, 12.0, 29.0])
    m = np.array([0.0, 1e-9, 0.2, 0.5, 0.9, 0.999, 1 - 1e-9, 1.0])
    direct = [np.asarray(a) for a in _all_funcs(x, m)]
    jitted_vmapped = jax.jit(jax.vmap(_all_funcs))(x, m)
    looped = [_all_funcs(float(a), float(b)) for a, b in zip(x, m, strict=True)]
    looped = [np.stack([np.asarray(r[i]) for r in looped]) for i in range(len(direct))]
    with jax.disable_jit():
        eager = _all_funcs(x, m)
    for other in (jitted_vmapped, looped, eager):
        for i, (a, b) in enumerate(zip(other, direct, strict=True)):
            # not bit-identical: XLA fuses differently (e.g. FMA contraction) per program
            assert rel_abs_error(a, b, floor=1e-300).max() <= 1e-14, i


def test_broadcasting():
    a = np.linspace(0.1, 3.0, 3).reshape(3, 1)
    m = np.linspace(0.0, 0.9, 4)
    f = el.ellipkinc(a, m)
    assert f.shape == (3, 4)
    np.testing.assert_allclose(f, sc.ellipkinc(a, m), rtol=1e-14)
    sn = el.ellipj(a, m)[0]
    np.testing.assert_allclose(sn, sc.ellipj(a, m)[0], rtol=1e-14)

    # shapes only (eval_shape traces without compiling)
    def shape(fn, *args):
        return jax.tree_util.tree_map(lambda o: o.shape, jax.eval_shape(fn, *args))

    assert shape(el.ellipeinc, 1.0, m) == (4,)
    assert shape(el.ellipkinc, a, 0.3) == (3, 1)
    assert shape(el.ellipk, m.reshape(2, 2)) == (2, 2)
    assert shape(el.ellipe, 0.5) == ()
    assert shape(el.ellipj, a, m) == ((3, 4),) * 4
    assert shape(el.ellipj, 2.0, m.reshape(2, 2, 1)) == ((2, 2, 1),) * 4
    assert shape(el.carlson_rf, a, m, 1.0) == (3, 4)
    assert shape(el.carlson_rd, 1.0, m, a) == (3, 4)
    # the gradient of a broadcast scalar sums over the broadcast
    g = jax.grad(lambda p: el.ellipkinc(p, m).sum())(1.0)
    np.testing.assert_allclose(g, np.sum(1 / np.sqrt(1 - m * np.sin(1.0) ** 2)), rtol=1e-14)


def test_dtypes_follow_inputs():
    f32 = np.float32
    rng = np.random.default_rng(3)
    m = np.concatenate([rng.uniform(0, 1, 300), 1 - 10 ** rng.uniform(-5, 0, 100)]).astype(f32)
    phi = rng.uniform(-10, 10, m.size).astype(f32)
    u = rng.uniform(-30, 30, m.size).astype(f32)
    ours = _all_funcs(phi, m)
    assert all(o.dtype == jnp.float32 for o in ours)
    md, pd, ud = m.astype(float), phi.astype(float), u.astype(float)
    worst = max(
        rel_abs_error(ours[0], sc.ellipk(md)).max(),
        rel_abs_error(ours[1], sc.ellipe(md)).max(),
        rel_abs_error(ours[2], sc.ellipkinc(pd, md)).max(),
        rel_abs_error(ours[3], sc.ellipeinc(pd, md)).max(),
        *(
            rel_abs_error(a, b).max()
            for a, b in zip(el.ellipj(u, m), sc.ellipj(ud, md), strict=True)
        ),
    )
    print(f"\n  float32 inputs: worst rel/abs error vs float64 scipy {worst:.2e}")
    assert worst < 2e-5
    assert jax.grad(el.ellipkinc, argnums=1)(f32(1.0), f32(0.5)).dtype == jnp.float32
    assert el.ellipk(0.5).dtype == jnp.float64  # x64 is on in the test suite
    assert el.ellipkinc(1, 0).dtype == jnp.float64  # integers promote to float


def test_library_does_not_enable_x64():
    code = (
        "import jax, numpy as np, scipy.special as sc\n"
        "from jaxhair import elliptic as el\n"
        "assert not jax.config.jax_enable_x64\n"
        "k = el.ellipk(0.5); sn = el.ellipj(2.0, 0.5)[0]\n"
        "assert k.dtype == np.float32 and sn.dtype == np.float32\n"
        "assert abs(float(k) - sc.ellipk(0.5)) < 1e-6\n"
        "assert abs(float(sn) - sc.ellipj(2.0, 0.5)[0]) < 1e-6\n"
    )
    env = {"JAX_PLATFORMS": "cpu", "PYTHONPATH": ":".join(sys.path)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


# --------------------------------------------------------------------------------------
# special values and identities
# --------------------------------------------------------------------------------------
X = np.linspace(-40, 40, 161)


def test_m_zero():
    k, e, f, ei, sn, cn, dn, ph, *_ = _all_funcs(X, np.zeros_like(X))
    np.testing.assert_allclose([k, e], np.pi / 2, rtol=1e-15)
    np.testing.assert_allclose(f, X, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(ei, X, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(sn, np.sin(X), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(cn, np.cos(X), rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(dn, np.ones_like(X))
    np.testing.assert_allclose(ph, X, rtol=1e-15, atol=1e-15)


def test_m_one():
    k, e, f, ei, sn, cn, dn, ph, *_ = _all_funcs(X, np.ones_like(X))
    assert np.all(np.isinf(k)) and np.all(e == 1.0)
    sech = 1 / np.cosh(X)
    np.testing.assert_allclose(sn, np.tanh(X), rtol=1e-15)
    np.testing.assert_allclose(cn, sech, rtol=1e-14)
    np.testing.assert_allclose(dn, sech, rtol=1e-14)
    np.testing.assert_allclose(ph, np.arctan(np.sinh(X)), rtol=1e-14)
    # F(phi|1) = atanh(sin phi) inside (-pi/2, pi/2), +-inf beyond;
    # E(phi_r + n pi | 1) = sin(phi_r) + 2n
    inside = np.abs(X) < np.pi / 2
    np.testing.assert_allclose(f[inside], np.arctanh(np.sin(X[inside])), rtol=1e-14)
    assert np.all(f[~inside] == np.sign(X[~inside]) * np.inf)
    n = np.round(X / np.pi)
    np.testing.assert_allclose(ei, np.sin(X - n * np.pi) + 2 * n, rtol=1e-14, atol=1e-15)
    # continuity of the m -> 1 limit (for |u| well below K(1 - 1e-15) = 18.7)
    near = np.abs(X) < 8
    sn_near = el.ellipj(X, np.full_like(X, 1 - 1e-15))[0]
    np.testing.assert_allclose(sn_near[near], np.tanh(X[near]), rtol=1e-12, atol=1e-12)


def test_outside_domain_is_nan():
    m = np.array([-0.1, -1e-300, 1 + 1e-15, 2.0, np.nan, np.inf, -np.inf, 0.5])
    x = np.array([0.5, 3.0, -1.0, 2.0, 0.1, 1.0, 1.0, np.nan])
    outs = _all_funcs(x, m)
    for o in outs[:8]:
        assert np.all(np.isnan(o[:-1]))
    assert all(np.isnan(o[-1]) for o in outs[2:8])  # NaN phi / u
    assert not np.isnan(outs[0][-1])
    # and inside jit, without raising; gradients are NaN too
    assert np.isnan(jax.jit(jax.grad(lambda m: el.ellipj(2.0, m)[1]))(-3.0))
    # phi = +-inf: F and E are unbounded
    assert list(el.ellipkinc(np.array([np.inf, -np.inf]), 0.5)) == [np.inf, -np.inf]
    assert list(el.ellipeinc(np.array([np.inf, -np.inf]), 0.5)) == [np.inf, -np.inf]


def test_periodicity():
    m = np.array([0.0, 0.1, 0.5, 0.9, 0.999, 1 - 1e-9])
    k, e = np.asarray(el.ellipk(m)), np.asarray(el.ellipe(m))
    phi = 0.37 + np.array([-3, -1, 0, 1, 2])[:, None] * np.pi
    n = np.round(phi / np.pi)
    f, ei = el.ellipkinc(phi, m), el.ellipeinc(phi, m)
    np.testing.assert_allclose(f, f[2] + 2 * n * k, rtol=1e-14)
    np.testing.assert_allclose(ei, ei[2] + 2 * n * e, rtol=1e-14)
    np.testing.assert_allclose(el.ellipkinc(-phi, m), -f, rtol=1e-15)
    # (np.pi/2 is 6e-17 short of pi/2, which matters where dF/dphi = 1/sqrt(1-m) is large)
    np.testing.assert_allclose(el.ellipkinc(np.pi / 2, m)[:-1], k[:-1], rtol=1e-15)
    np.testing.assert_allclose(el.ellipeinc(np.pi / 2, m), e, rtol=1e-15)
    # sn(u + K) = cd u, dn(u + K) = k' nd u; sn, cn change sign over 2K, period 4K;
    # am(u + 2K) = am(u) + pi; am(K) = pi/2, sn(K) = 1
    u = np.stack([0.61 + 0 * k, 0.61 + k, 0.61 + 2 * k, 0.61 - 4 * k, k])
    sn, cn, dn, ph = (np.asarray(a) for a in el.ellipj(u, m))
    kp = np.sqrt(1 - m)
    np.testing.assert_allclose(sn[1], cn[0] / dn[0], rtol=1e-13)
    np.testing.assert_allclose(dn[1], kp / dn[0], rtol=1e-13)
    np.testing.assert_allclose(cn[1], -kp * sn[0] / dn[0], rtol=1e-13)
    np.testing.assert_allclose(sn[2], -sn[0], rtol=1e-13)
    np.testing.assert_allclose(cn[2], -cn[0], rtol=1e-13)
    np.testing.assert_allclose(dn[2], dn[0], rtol=1e-13)
    np.testing.assert_allclose(ph[2], ph[0] + np.pi, rtol=1e-14)
    np.testing.assert_allclose(sn[3], sn[0], rtol=1e-13)
    np.testing.assert_allclose(cn[3], cn[0], rtol=1e-13)
    np.testing.assert_allclose(ph[3], ph[0] - 2 * np.pi, rtol=1e-14)
    np.testing.assert_allclose(sn[4], 1.0, rtol=1e-15)
    np.testing.assert_allclose(dn[4], kp, rtol=1e-9)  # K itself is rounded
    np.testing.assert_allclose(ph[4], np.pi / 2, rtol=1e-15)


# --------------------------------------------------------------------------------------
# property tests
# --------------------------------------------------------------------------------------
_u = st.floats(-60, 60, allow_nan=False)
_m = st.one_of(
    st.floats(0, 1),
    st.floats(-12, 0).map(lambda e: 1 - 10.0**e),
    st.floats(-20, 0).map(lambda e: 10.0**e),
)
# derandomize: the same examples every run (no flaky CI); no example database on disk
_settings = settings(max_examples=50, deadline=None, derandomize=True, database=None)


@_settings
@given(u=_u, m=_m)
def test_pythagorean_identities(u, m):
    sn, cn, dn, ph = (float(a) for a in el.ellipj(u, m))
    # each of sn, cn, dn is accurate to a few ulp; the sums add their own rounding
    assert abs(sn * sn + cn * cn - 1) <= 4e-15
    assert abs(dn * dn + m * sn * sn - 1) <= 4e-15
    # am is continuous and consistent with sn, cn (its ulp grows with |am|)
    tol = 2e-15 * max(1.0, abs(ph))
    assert abs(np.sin(ph) - sn) <= tol and abs(np.cos(ph) - cn) <= tol


@_settings
@given(u=st.floats(-30, 30, allow_nan=False), m=st.floats(0, 0.999))
def test_ellipkinc_inverts_am(u, m):
    """F(am(u|m)|m) = u (m <= 0.999 keeps dF/dphi = 1/dn <= 32 moderate)."""
    ph = el.ellipj(u, m)[3]
    back = float(el.ellipkinc(ph, m))
    assert abs(back - u) <= 1e-13 * max(1.0, abs(u))


@_settings
@given(u=_u, v=_u, m=st.floats(0, 0.99))
def test_addition_theorem(u, v, m):
    """sn(u+v) = (sn u cn v dn v + sn v cn u dn u) / (1 - m sn^2 u sn^2 v)."""
    su, cu, du, _ = (float(a) for a in el.ellipj(u, m))
    sv, cv, dv, _ = (float(a) for a in el.ellipj(v, m))
    s = float(el.ellipj(u + v, m)[0])
    den = 1 - m * su * su * sv * sv
    rhs = (su * cv * dv + sv * cu * du) / den
    # errors of a few ulp in the inputs of the right side are amplified by 1/den (<= 100
    # here); u + v is rounded, and its ulp times |d sn/du| <= 1 bounds that extra error
    assert abs(s - rhs) <= 1e-14 / den + 2 * np.spacing(abs(u + v))
