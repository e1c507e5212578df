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


U0 = ds._from_design(1.5, 2.0, -3 * DEG, 30 * DEG)


def _cfg(**kw):
    cfg = dict(
        omega_max=30 * DEG,
        tilt=1.0,
        tau=DEG,
        barrier_weight=5.0,
        min_clearance=0.02,
        penalty=5.0,
        constraint_width=0.002,
    )
    cfg.update(kw)
    return {k: jnp.asarray(v, float) for k, v in cfg.items()}  # as robust_suspension builds it


def test_robust_objective_gradient_matches_finite_differences():
    """The design objective (soft-min margin + barrier, from the P1 window) and its gradient in
    the unconstrained design variables (log w, log D, atanh(omega/omega_max))."""

    def vg(u):
        zero = jnp.asarray(0.0, float)
        th = jnp.asarray(70 * DEG)
        return ds._robust_value_and_grad(u, th, zero, zero, _cfg(), three_d=False, n_scan=64)

    val, g, win = vg(U0)
    assert bool(win.exists) and int(win.lo_kind) == 1 and int(win.hi_kind) == 0  # depinning
    h = 1e-5
    fd = [
        (float(vg(U0.at[k].add(h))[0]) - float(vg(U0.at[k].add(-h))[0])) / (2 * h) for k in range(3)
    ]
    assert np.all(rel_abs_error(np.asarray(g), np.asarray(fd), floor=1e-2) < 1e-5), (g, fd)


def test_cusp_objective_gradient_matches_finite_differences():
    """The most-hydrophilic objective (cusp Young angle + clearance penalty) and its gradient in
    (log D, atanh(omega/omega_max)); the cusp equals the s0 = 0 depinning point."""
    cfg = {
        k: jnp.asarray(v, float)
        for k, v in dict(
            omega_max=30 * DEG, min_clearance=0.02, penalty=5.0, constraint_width=0.002, tilt=1.0
        ).items()
    }
    zero = jnp.asarray(0.0, float)

    def vg(u):
        return ds._cusp_value_and_grad(u, zero, zero, cfg, three_d=False)

    u0 = jnp.array([math.log(D0), math.atanh(OM0 / (30 * DEG))])
    val, g, (cp, D, om) = vg(u0)
    dep = ds.boundary_sensitivity(SC, "depinning", jnp.array([0.0]), D0, OM0)
    assert float(rel_abs_error(cp.theta, dep.theta[0])) < 1e-10
    assert float(rel_abs_error(cp.w, dep.w[0])) < 1e-8
    h = 1e-5
    fd = [
        (float(vg(u0.at[k].add(h))[0]) - float(vg(u0.at[k].add(-h))[0])) / (2 * h) for k in (0, 1)
    ]
    assert np.all(rel_abs_error(np.asarray(g), np.asarray(fd), floor=1e-2) < 1e-6), (g, fd)


def test_short_optax_run_improves_and_verifies():
    """A few Adam steps lower the cusp (most hydrophilic design), and the fresh forward solves at
    the result agree (analytic: equilibria above the cusp, sweep verdicts below it for 15 w, the
    s0 = 0 depinning point, hairs clear; discrete: minimiser + Hessian find the same P1)."""
    mh = ds.most_hydrophilic(tilt=True, n_steps=6, learning_rate=0.05)
    assert mh.path["objective"][-1] < mh.path["objective"][0] - 5 * DEG
    assert mh.theta_cusp < mh.path["theta_cusp"][0]
    assert mh.verified, mh.verification
    assert mh.verification["no_p1_below_cusp"] and mh.verification["p1_above_cusp"]
    # the discrete forward solve (minimise, N = 128, + Hessian): the same P1, a strict minimum,
    # its equilibrium angle within 0.25 deg of the analytic one (measured ~2e-5 rad here)
    v = mh.verification
    assert v["discrete_ok"] and v["discrete_state"] == "P1" and v["discrete_eig_min"] > 0
    assert v["discrete_theta_shift"] < 0.25 * DEG


def test_short_robust_run_improves_and_verifies():
    """The same for the robust-suspension design (margin to the nearest P1 boundary at
    theta_Y = 70 deg), with physical units from the elastocapillary length."""
    rs = ds.robust_suspension(70 * DEG, 1e-3, n_steps=5, learning_rate=0.05)
    assert rs.path["objective"][-1] > rs.path["objective"][0] + 2 * DEG
    assert rs.verified, rs.verification
    assert rs.verification["discrete_ok"] and rs.verification["discrete_theta_shift"] < 0.25 * DEG
    assert rs.L == pytest.approx(rs.w * 1e-3) and rs.spacing == pytest.approx(rs.D * rs.w * 1e-3)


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


def test_plain_jax_grad_through_boundaries_agrees(fold):
    """jax.grad through boundaries.fold_curve / depinning_curve (custom_root, nested) equals the
    explicit IFT / envelope derivatives."""
    g = jax.grad(lambda d: bd.fold_curve(SC, W_FOLD, d, OM0).theta.sum())(D0)
    assert float(rel_abs_error(g, np.sum(fold.dtheta.D))) < 1e-8
    dep = ds.boundary_sensitivity(SC, "depinning", jnp.array([0.3]), D0, OM0)
    g = jax.grad(lambda o: bd.depinning_curve(SC, jnp.array([0.3]), D0, o).theta[0])(OM0)
    assert float(rel_abs_error(g, dep.dtheta.omega[0])) < 1e-8


def test_most_hydrophilic_results():
    """Converged designs: 2D vertical (eq. cusp) with the clearance bound, 2D tilted lower still,
    3D (a/Dy = 1/4, a = L/32) with tilt approaching theta_Y = 0."""
    vert = ds.most_hydrophilic(tilt=False, n_steps=120)
    assert vert.verified and abs(vert.clearance - 0.02) < 0.01
    assert 26 * DEG < vert.theta_cusp < 31 * DEG
    tilt = ds.most_hydrophilic(tilt=True, n_steps=120)
    assert tilt.verified and tilt.theta_cusp < vert.theta_cusp - 10 * DEG and tilt.omega < 0
    three = ds.most_hydrophilic(three_d=True, n_steps=120)
    assert three.verified and three.theta_cusp < 5 * DEG
