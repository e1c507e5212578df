"""Derivatives of solutions (IFT) against central finite differences, the fold flag, and the
optax design problems with their fresh forward verification.

Compile times dominate here, so every jitted function is called with one fixed set of shapes
(finite-difference neighbours reuse the compiled base call) and points are batched.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import rel_abs_error

import jaxhair as jh
from jaxhair import boundaries as bd
from jaxhair import design as ds

# Nearly all of the cost is compilation: the design runs, 3D and the other boundaries each add
# programs (the heaviest module of the suite, benchmarks/TESTSUITE.md).

DEG = math.pi / 180.0
SC = jh.Scene("P1", tilted=True)
D0, OM0 = 2.0, -0.05
W_FOLD = jnp.array([1.2, 1.8, 2.5])
H = 1e-5


def _fd(f, x, h=H):
    return (f(x + h) - f(x - h)) / (2.0 * h)


@pytest.fixture(scope="module")
def fold():
    return ds.boundary_sensitivity(SC, "fold", W_FOLD, D0, OM0)


def test_fold_derivatives_match_finite_differences(fold):
    """theta_fold(w; D, omega) and its s0: IFT/envelope derivatives vs central differences of the
    boundaries.fold_curve values (same compiled call)."""
    assert bool(np.all(fold.valid)) and not bool(np.any(fold.singular))

    def th(at=W_FOLD, D=D0, om=OM0):
        return np.asarray(ds.boundary_sensitivity(SC, "fold", at, D, om).theta)

    def s0(at):
        return np.asarray(ds.boundary_sensitivity(SC, "fold", at, D0, OM0).s0)

    checks = [
        (fold.dtheta.at, _fd(lambda x: th(at=x), W_FOLD)),
        (fold.dtheta.D, _fd(lambda x: th(D=x), D0)),
        (fold.dtheta.omega, _fd(lambda x: th(om=x), OM0)),
        (fold.dsolved.at, _fd(s0, W_FOLD, 1e-4)),
    ]
    for i, (ift, fd) in enumerate(checks):
        tol = 1e-7 if i < 3 else 1e-4  # s0 at the fold is a root of a difference quotient
        assert np.all(rel_abs_error(ift, fd, floor=1e-2) < tol), (i, ift, fd)
    assert np.all(np.asarray(fold.dtheta.a_over_dy) == 0.0)  # 2D


def test_depinning_and_cusp_derivatives():
    """Depinning point at given s0 (w solved): IFT vs central differences. Its s0 = 0 point is the
    cusp: equal to eq. cusp at omega = 0 (whose plain jax.grad, custom_root through
    closed_forms.cusp, agrees with the IFT derivative) and to design.cusp_point."""

    def dep(at, D=D0, om=OM0):
        return ds.boundary_sensitivity(SC, "depinning", jnp.array([at]), D, om)

    base = dep(0.3)
    assert bool(base.valid[0]) and not bool(base.singular[0])
    for ift, f, x in [
        (base.dtheta.at, lambda x: dep(x).theta, 0.3),
        (base.dtheta.D, lambda x: dep(0.3, D=x).theta, D0),
        (base.dtheta.omega, lambda x: dep(0.3, om=x).theta, OM0),
        (base.dsolved.D, lambda x: dep(0.3, D=x).w, D0),
    ]:
        assert float(rel_abs_error(ift, _fd(f, x))[0]) < 1e-7
    c = dep(0.0)
    for ift, f, x in [
        (c.dtheta.D, lambda x: dep(0.0, D=x).theta, D0),
        (c.dtheta.omega, lambda x: dep(0.0, om=x).theta, OM0),
        (c.dsolved.omega, lambda x: dep(0.0, om=x).w, OM0),
    ]:
        assert float(rel_abs_error(ift, _fd(f, x))[0]) < 1e-7
    vertical = dep(0.0, om=0.0)
    th_c, w_c = jh.cusp(D0)
    assert float(rel_abs_error(vertical.theta, th_c)[0]) < 1e-10
    assert float(rel_abs_error(vertical.w, w_c)[0]) < 1e-8
    g = jax.grad(lambda d: jh.cusp(d)[0])(D0)
    assert float(rel_abs_error(vertical.dtheta.D, g)[0]) < 1e-8


def _w_with_fold_at(fold_fn, s_target=0.625):
    """Newton on w so that the fold sits exactly at s0 = s_target (a node of the equilibria scan),
    using the fold's own IFT derivative ds0/dw (the fold's s0 passes 40/64 near w = 1.5)."""
    w = 1.4
    for _ in range(8):
        r = fold_fn(jnp.array([w, w, w]))
        s, ds_dw = float(r.s0[0]), float(r.dsolved.at[0])
        w -= (s - s_target) / ds_dw
    r = fold_fn(jnp.array([w, w, w]))
    assert abs(float(r.s0[0]) - s_target) < 1e-11
    return w, float(r.theta[0])


def _eq_sens(rows, fold_tol=ds.DEFAULT_FOLD_TOL):
    """equilibrium_sensitivity point by point (scalar calls share one compiled function with the
    designs' forward verification), stacked."""
    out = []
    for th, w, D, om in rows:
        p = jh.HairParams(*(jnp.asarray(x, float) for x in (th, w, D, om, 0.0)))
        out.append(ds.equilibrium_sensitivity(SC, p, fold_tol))
    return jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]), *out)


def test_equilibrium_sensitivity_and_fold_flag(fold):
    """d s0/d(theta, w, D, omega) of equilibria vs central differences of the equilibria
    themselves, and the fold flag: next to a fold d s0/d theta diverges, the result is NaN with
    near_fold set."""
    base = [  # (theta, w): stable s0 ~ 0.003, 0.1, a hydrophobic P1, and both roots near a fold
        (1.2, 1.8),
        (1.5, 1.8),
        (float(fold.theta[2]) - 0.3, 2.5),
        (float(fold.theta[1]) - 1e-3, 1.8),
    ]
    w_star, th_star = _w_with_fold_at(lambda w: ds.boundary_sensitivity(SC, "fold", w, D0, OM0))
    h = 1e-6
    rows = []
    for th, w in base:
        rows.append((th, w, D0, OM0))
        for k in range(4):
            for sgn in (1.0, -1.0):
                q = [th, w, D0, OM0]
                q[k] += sgn * h
                rows.append(tuple(q))
    rows.append((th_star - 1e-9, w_star, D0, OM0))  # 1e-9 rad below a fold at s0 = 0.625
    es = _eq_sens(rows)
    s0 = es.s0
    names = ("ds0_dtheta", "ds0_dw", "ds0_dD", "ds0_domega")
    for b in range(len(base)):
        i0 = 9 * b
        valid = es.valid[i0]
        assert valid.any() and not es.near_fold[i0].any()
        for k, name in enumerate(names):
            fd = (s0[i0 + 1 + 2 * k] - s0[i0 + 2 + 2 * k]) / (2 * h)
            ift = getattr(es, name)[i0]
            err = rel_abs_error(ift[valid], fd[valid], floor=1e-2)
            assert np.all(err < 2e-5), (b, name, ift, fd)
    # near the fold at s0 = 0.625: both equilibria found, |slope| ~ 1e-4 < 1e-3, NaN (not ~1e4)
    last = len(rows) - 1
    valid = es.valid[last]
    assert valid.sum() == 2 and np.allclose(s0[last][valid], 0.625, atol=1e-4)
    assert np.all(es.near_fold[last][valid])
    assert np.all(np.abs(es.dtheta_eq_ds0[last][valid]) < 1e-3)
    for name in names:
        assert np.all(np.isnan(getattr(es, name)[last]))
    # a looser threshold flags the (theta_fold - 1e-3) point too (slopes ~ 0.09), nothing else
    picks = [0, 9, 18, 27, last]
    loose = _eq_sens([rows[i] for i in picks], fold_tol=0.1)
    assert loose.near_fold.any(axis=1).tolist() == [False, False, False, True, True]
    assert np.all(np.isnan(loose.ds0_dtheta[3]))


# ----------------------------------------------------------------- 3D, other boundaries


@pytest.mark.parametrize(
    "kind,at",
    [("fold", [2.5, 4.0]), ("depinning", [0.1, 0.3]), ("collapse", [3.0, 5.0]), ("cusp", [0.0])],
)
def test_three_d_boundary_derivatives(kind, at):
    sc3 = jh.Scene("P1", tilted=True, three_d=True)
    a0 = 0.25
    at = jnp.asarray(at)

    def th(D=D0, om=OM0, a=a0, x=at):
        return np.asarray(ds.boundary_sensitivity(sc3, kind, x, D, om, a).theta)

    r = ds.boundary_sensitivity(sc3, kind, at, D0, OM0, a0)
    assert bool(np.all(r.valid))
    h = 1e-6
    pairs = [
        (r.dtheta.a_over_dy, _fd(lambda x: th(a=x), a0, h)),
        (r.dtheta.D, _fd(lambda x: th(D=x), D0, h)),
        (r.dtheta.omega, _fd(lambda x: th(om=x), OM0, h)),
    ]
    if kind != "cusp":
        pairs.append((r.dtheta.at, _fd(lambda x: th(x=x), at, h)))
    for ift, fd in pairs:
        assert np.all(rel_abs_error(ift, fd) < 1e-5), (ift, fd)


def test_unzip_and_collapse_derivatives():
    scu = jh.Scene("P2")
    w = jnp.array([1.0, 2.0])
    r = ds.boundary_sensitivity(scu, "unzip", w, 2.0)
    fd = _fd(lambda x: np.asarray(bd.unzip_collapse_curve(scu, x).theta), w)
    assert np.all(rel_abs_error(r.dtheta.at, fd) < 1e-6)
    wc = jnp.array([2.0, 2.5])
    c = ds.boundary_sensitivity(SC, "collapse", wc, D0, OM0)
    for ift, f, x in [
        (c.dtheta.D, lambda x: ds.boundary_sensitivity(SC, "collapse", wc, x, OM0).theta, D0),
        (c.dtheta.omega, lambda x: ds.boundary_sensitivity(SC, "collapse", wc, D0, x).theta, OM0),
        (c.dtheta.at, lambda x: ds.boundary_sensitivity(SC, "collapse", x, D0, OM0).theta, wc),
    ]:
        assert np.all(rel_abs_error(ift, np.asarray(_fd(f, x))) < 1e-6)


def test_plain_jax_autodiff_through_boundaries_agrees():
    """Plain JAX autodiff through boundaries.depinning_curve (lax.custom_root in w around the
    shape solve's own custom_root) equals the explicit IFT derivative of
    design.boundary_sensitivity. Forward mode (jax.jvp): the input is a scalar, so one tangent is
    the whole derivative. fold_curve is left to boundary_sensitivity's envelope formula (its
    docstring says why: plain autodiff nests three root solves, and XLA:CPU took > 5 min and
    8.5 GB to compile even the forward-mode program)."""
    dep = ds.boundary_sensitivity(SC, "depinning", jnp.array([0.3]), D0, OM0)
    g = jax.jvp(
        lambda o: bd.depinning_curve(SC, jnp.array([0.3]), D0, o).theta[0],
        (jnp.asarray(OM0, float),),
        (jnp.ones((), float),),
    )[1]
    assert float(rel_abs_error(g, dep.dtheta.omega[0])) < 1e-8
