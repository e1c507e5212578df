"""Implicit derivatives of discrete minimisers (jaxhair.implicit): against central finite
differences of re-solved minima, against the analytic core's derivatives as N grows, under jit,
vmap and reverse mode, and the fold flag next to the (discrete and analytic) fold.

Compile time dominates: every default test works on one scene (tilted P1), one mesh and one batch
size of 9 points, so the minimiser and the jitted implicit solution compile once for the module.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import observed_order, rel_abs_error

from jaxhair import analytic as an
from jaxhair import discrete as dd
from jaxhair import implicit as im
from jaxhair import minimise as mm
from jaxhair.params import HairParams, Scene

DEG = math.pi / 180.0
SC = Scene("P1", tilted=True)
MESH = dd.mesh(32)
B = 9  # 1 base point + 2 x 4 finite-difference neighbours: one compiled minimiser batch
# gtol 1e-11 (instead of 1e-9) so that re-solved minima are accurate enough for central
# differences with step 1e-5: error ~ gtol / (lambda h) ~ 1e-11 / (0.2 * 1e-5) = 5e-6 absolute
OPT = mm.SolverOptions(gtol=1e-11, hessian_check="none")
H = 1e-5
FIELDS = ("theta", "w", "D", "omega", "a_over_dy")
OUTS = ("s0", "psi_tip", "energy", "eig_min")


def _params(rows):
    a = np.asarray(rows, float)
    return HairParams(*(jnp.asarray(a[:, i]) for i in range(5)))


def _fd_rows(p0, keys):
    """Base point and its +-H neighbours in each of ``keys`` (indices into FIELDS)."""
    rows = [np.asarray(p0, float)]
    for k in keys:
        for sgn in (1.0, -1.0):
            q = rows[0].copy()
            q[k] += sgn * H
            rows.append(q)
    return np.array(rows)


def _obs_fn(scene, mesh):
    """OUTS of the implicit solution at parameter vector pv (FIELDS order) from y_star."""

    def f(pv, y):
        s = im.solution(scene, HairParams(*(pv[i] for i in range(5))), mesh, y)
        return jnp.stack([getattr(s, k) for k in OUTS])

    return f


@functools.cache
def _observables(scene, mesh):
    """Jitted (values, jacobian in p) of OUTS for one point (one pair per scene and mesh: a
    second call returns the same, already compiled, functions)."""
    f = _obs_fn(scene, mesh)
    return jax.jit(f), jax.jit(jax.jacfwd(f))


OBS, JAC = _observables(SC, MESH)
SOLVE_ONE = jax.jit(lambda p, y: im.solution(SC, p, MESH, y))


def _one(p0):
    return HairParams(*(jnp.asarray(x, float) for x in p0))


@functools.cache
def _hess_eig(scene, mesh):
    return jax.jit(
        jax.vmap(lambda p, y: jnp.linalg.eigvalsh(im.energy_hessian(scene, p, mesh, y))[0])
    )


def _check_fd(scene, mesh, p0, keys, s0_start, jac, tol, eig=None):
    """Implicit derivatives of OUTS vs central differences of independently re-solved minima
    (jaxhair.minimise from a straight start, no warm start from the base solution)."""
    rows = _fd_rows(p0, keys)
    res = mm.minimise(scene, _params(rows), mesh, s0=s0_start, options=OPT)
    assert bool(np.all(res.converged)) and bool(
        np.all(res.state == mm.STATE_P1 + (scene.state == "P2"))
    )
    eig = _hess_eig(scene, mesh) if eig is None else eig
    vals = np.stack(
        [
            np.asarray(res.s0),
            np.asarray(res.psi_tip),
            np.asarray(res.energy),
            np.asarray(eig(_params(rows), res.y)),
        ],
        1,
    )
    J = np.asarray(jac(jnp.asarray(rows[0]), res.y[0]))
    for j, k in enumerate(keys):
        fd = (vals[1 + 2 * j] - vals[2 + 2 * j]) / (2 * H)
        err = rel_abs_error(J[:, k], fd, floor=1e-2)
        assert np.all(err < tol), (FIELDS[k], J[:, k], fd, err)
    return res, J


P_TILT = (95 * DEG, 1.5, 2.0, 5 * DEG, 0.0)


@pytest.fixture(scope="module")
def tilted():
    return _check_fd(SC, MESH, P_TILT, (0, 1, 2, 3), 0.23, JAC, 1e-6)


def test_tilted_p1_matches_finite_differences(tilted):
    """d(s0, psi_tip, E, lambda_min)/d(theta, w, D, omega) of the tilted P1 (theta = 95 deg,
    w = 1.5, D = 2, omega = 5 deg, N = 32) agree with central differences (h = 1e-5) of minima
    re-solved from scratch. Tolerance 1e-6 (relative, or absolute/1e-2 below 1e-2): the
    difference quotient has truncation error ~h^2 |y'''| ~ 1e-10 and noise ~gtol/(lambda h)
    ~ 5e-6 absolute at worst (lambda_min ~ 0.2); measured errors are ~1e-8."""
    res, J = tilted
    assert np.all(np.isfinite(J))
    s = SOLVE_ONE(_one(P_TILT), res.y[0])
    assert int(s.reason) == im.IMPLICIT_OK and bool(s.stable) and not bool(s.near_fold)


def test_jit_vmap_and_reverse_mode_agree(tilted):
    """Reverse mode under vmap and jit, jax.jit(jax.vmap(jax.grad(c . outputs))) over the batch,
    equals the forward-mode jacobian of each point (jax.jacfwd under jit, one point at a time).
    Tolerance 1e-10: the same linear algebra transposed and batched, measured ~1e-14."""
    res, _ = tilted
    rows = _fd_rows(P_TILT, (0, 1, 2, 3))
    pv = jnp.asarray(rows)
    c = np.array([1.0, 0.3, -0.2, 0.5])  # weights of (s0, psi_tip, E, lambda_min)
    f = _obs_fn(SC, MESH)
    grads = jax.jit(jax.vmap(jax.grad(lambda p, y: f(p, y) @ jnp.asarray(c))))(pv, res.y)
    loop = np.stack([c @ np.asarray(JAC(pv[i], res.y[i])) for i in range(B)])
    assert np.all(rel_abs_error(np.asarray(grads), loop, floor=1e-2) < 1e-10), (grads, loop)


def _teq(s0, w, D, om):
    return an.theta_eq(SC, HairParams(0.0, w, D, om, 0.0), s0)


# theta_eq (analytic core) and its partials in (s0, w, D, omega): one compiled function
TEQ_JAC = jax.jit(jax.jacfwd(lambda *x: (_teq(*x), _teq(*x)), argnums=(0, 1, 2, 3), has_aux=True))


def _analytic_sensitivity(p0, s_guess):
    """Analytic equilibrium and its IFT derivatives from jaxhair.analytic.theta_eq directly:
    Newton on theta_eq(s0) = theta, then ds0/dq = -(d theta_eq/dq)/(d theta_eq/ds0) with
    forward-mode partials (independent of the discrete code)."""
    th, w, D, om, _ = p0
    s = s_guess
    for _ in range(30):
        g, val = TEQ_JAC(s, w, D, om)
        r = float(val) - th
        s = s - r / float(g[0])
        if abs(r) < 1e-14:
            break
    g = [float(x) for x in TEQ_JAC(s, w, D, om)[0]]
    return s, g[0], np.array([1.0, -g[1], -g[2], -g[3]]) / g[0]


def test_discrete_derivatives_approach_analytic(tilted):
    """At N = 32 the discrete ds0/d(theta, w, D, omega) and d theta_eq/d s0 (Schur complement)
    agree with the analytic IFT derivatives to 1e-3 relative: the discretisation error is
    O(h^2) = O(1/N^2) with a relative constant measured at 0.05-0.32 for these quantities (the
    test ``test_convergence_order_to_analytic`` checks the order and the constant < 0.4), so
    the error at N = 32 is below 0.4/32^2 = 4e-4."""
    res, J = tilted
    s_an, slope_an, ds0_an = _analytic_sensitivity(P_TILT, float(res.s0[0]))
    s = SOLVE_ONE(_one(P_TILT), res.y[0])
    assert abs(float(res.s0[0]) - s_an) < 1e-3
    assert float(rel_abs_error(s.dtheta_eq_ds0, slope_an)) < 1e-3
    assert np.all(rel_abs_error(J[0, :4], ds0_an) < 1e-3), (J[0, :4], ds0_an)


# ----------------------------------------------------------------- the fold flag

W_F, D_F, OM_F = 1.8, 2.0, -0.05


def _analytic_fold():
    """Analytic P1 -> F fold at (w, D, omega) = (1.8, 2, -0.05): the maximum of theta_eq(s0), by
    secant iterations on d theta_eq/d s0 = 0; returns (theta_f, s_f, theta_eq''(s_f))."""

    def slope(s):
        g, val = TEQ_JAC(s, W_F, D_F, OM_F)
        return float(g[0]), float(val)

    a, b = 0.55, 0.65
    fa, fb = slope(a)[0], slope(b)[0]
    for _ in range(30):
        if fb == fa:
            break
        a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
        fb = slope(b)[0]
    h = 1e-4
    d2 = (slope(b + h)[0] - slope(b - h)[0]) / (2 * h)
    return slope(b)[1], b, d2


def _run_branch(thetas, y0):
    rows = np.array([[t, W_F, D_F, OM_F, 0.0] for t in thetas])
    P = _params(rows)
    r = mm.minimise(SC, P, MESH, y0=y0, options=OPT)
    sols = [SOLVE_ONE(_one(row), r.y[k]) for k, row in enumerate(rows)]  # compiled once
    return r, jax.tree.map(lambda *x: np.stack([np.asarray(v) for v in x]), *sols)


def _fold_estimate(r, s, thetas):
    """Discrete fold from the two stable-branch points nearest to it: the slope
    m = d theta/d s0 is linear in s0 there (theta quadratic), so s_fold is its zero and
    theta_fold = theta_c + m_c (s_fold - s_c) / 2 (exact for a quadratic)."""
    ok = np.asarray((r.state == mm.STATE_P1) & r.converged)
    idx = np.flatnonzero(ok)
    i, j = idx[-1], idx[-2]  # thetas increase: the last P1s are nearest the fold
    si, sj = float(r.s0[i]), float(r.s0[j])
    mi, mj = float(s.dtheta_eq_ds0[i]), float(s.dtheta_eq_ds0[j])
    s_f = si - mi * (si - sj) / (mi - mj)
    return thetas[i] + 0.5 * mi * (s_f - si), (mi - mj) / (si - sj), i


def test_fold_flag_near_the_fold():
    """Along the stable P1 branch towards the P1 -> F fold (w = 1.8, D = 2, omega = -0.05):
    the discrete fold lies within 3e-4 rad of the analytic one (O(h^2) at N = 32, measured
    5e-5); the discrete slope d theta_eq/d s0 agrees with the analytic one at equal
    distance from the fold; the flag is set (s0 derivative NaN, not huge; energy derivative
    still finite) within 1e-8 rad of the discrete fold, where |slope| ~ 2 sqrt(|theta''|/2 *
    1e-8) ~ 2e-4 < FOLD_TOL, and not at 1e-6 rad (slope ~ 2e-3) nor farther."""
    th_f, s_f, d2 = _analytic_fold()
    p0 = HairParams(0.0, W_F, D_F, OM_F, 0.0)
    # the exact fixed-s0 start, jitted (eagerly, the elliptic profile dispatches op by op)
    y0 = jax.jit(
        lambda s_: dd.initial_guess(SC, p0, MESH, s_, lambda s: an.psi_profile(SC, p0, s_, s))
    )(s_f)
    d1 = np.array([3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 2e-4, 1.5e-4, 1.2e-4, 1e-4])
    th1 = th_f - d1
    r, s = _run_branch(th1, y0)
    th_d, dm, i = _fold_estimate(r, s, th1)
    assert abs(th_d - th_f) < 3e-4
    assert float(rel_abs_error(dm, d2, floor=1.0)) < 0.05  # d slope/d s0 = theta'' (O(h^2) + fit)
    # far from the fold the discrete slope matches the analytic 2 sqrt(|theta''| delta / 2)
    # law at equal distance to its own fold (to 5 %: the quadratic law's own error at 3e-2)
    far = 2.0 * np.sqrt(0.5 * abs(d2) * (th_d - th1[:3]))
    assert np.all(rel_abs_error(np.asarray(s.dtheta_eq_ds0[:3]), far) < 0.05)
    # refine the estimate from points much nearer to it (warm start: nearest branch point)
    d2s = np.array([3e-5, 1e-5, 5e-6, 3e-6, 2e-6, 1.5e-6, 1.2e-6, 1e-6, 8e-7])
    th2 = th_d - d2s
    r2, s2 = _run_branch(th2, r.y[i])
    assert bool(np.all(r2.state == mm.STATE_P1))
    th_d2, _, i2 = _fold_estimate(r2, s2, th2)
    assert abs(th_d2 - th_d) < 1e-6
    d3 = np.array([1e-2, 1e-4, 1e-6, 3e-7, 1e-8, 3e-9, 1e-9, 1e-8, 1e-6])
    th3 = th_d2 - d3
    r3, s3 = _run_branch(th3, r2.y[i2])
    assert bool(np.all(r3.state == mm.STATE_P1) & np.all(r3.converged))
    near = np.asarray(s3.near_fold)
    slope = np.asarray(s3.dtheta_eq_ds0)
    expect = d3 <= 1e-8
    assert near.tolist() == expect.tolist(), (d3, slope, near)
    assert np.all(np.abs(slope[expect]) < im.FOLD_TOL)
    # derivatives: NaN where flagged (s0, psi_tip, lambda_min), energy's finite everywhere
    jac = np.stack(
        [np.asarray(JAC(jnp.asarray([t, W_F, D_F, OM_F, 0.0]), r3.y[k])) for k, t in enumerate(th3)]
    )
    assert np.all(np.isnan(jac[expect][:, [0, 1, 3]]))
    assert np.all(np.isfinite(jac[~expect]))
    assert np.all(np.isfinite(jac[:, 2]))
    # the energy's theta-derivative is the envelope value -(1 - s0) * (-sin theta) * ... :
    # dE/dtheta = (1 - s0) sin theta exactly (only the wetting term holds theta)
    de = jac[:, 2, 0]
    assert np.all(rel_abs_error(de, (1 - np.asarray(r3.s0)) * np.sin(th3)) < 1e-12)


# ----------------------------------------------------------------- ends


def test_end_state_derivatives_are_those_of_the_end():
    """At the F end (s0 = 1, theta = 110 deg) and the C end (s0 = 0, theta = 40 deg) the state
    stays at the end: d s0 = 0 exactly and the reduced solve is regular; E_F = 0 for all p, and
    at C the energy derivative equals that of the discrete C energy (envelope theorem)."""
    rows = np.array(
        [[110 * DEG, 1.5, 2.0, 5 * DEG, 0.0]] * 4 + [[40 * DEG, 2.5, 2.0, 0.0, 0.0]] * 5
    )
    s0 = np.array([0.999] * 4 + [1e-3] * 5)
    r = mm.minimise(SC, _params(rows), MESH, s0=s0, options=OPT)
    assert [mm.state_name(c) for c in np.asarray(r.state)] == ["F"] * 4 + ["C"] * 5
    for k in (0, 4):
        J = np.asarray(JAC(jnp.asarray(rows[k]), r.y[k]))
        s = SOLVE_ONE(_one(rows[k]), r.y[k])
        assert int(s.end) == (1 if k == 0 else -1) and bool(s.stable)
        assert np.all(np.isfinite(J)) and np.all(J[0] == 0.0)  # d s0 = 0
        if k == 0:  # E_F = 0 identically; rounding: cos(pi/2)^2 ~ 4e-33, q^2 with q ~ 1e-13
            assert np.all(np.abs(J[2]) < 1e-20)
        else:
            # C: -cos(theta) - (|Lambda| - D) terms; dE/dtheta = sin(theta) (1 - s0 = 1)
            assert float(rel_abs_error(J[2, 0], math.sin(rows[k][0]))) < 1e-12


# ----------------------------------------------------------------- more scenes, order


@pytest.mark.parametrize(
    "scene,p0,s0_start,keys",
    [
        (Scene("P1"), (80 * DEG, 1.2, 2.0, 0.0, 0.0), 0.2, (0, 1, 2)),
        (Scene("P2"), (100 * DEG, 1.5, 2.0, 0.0, 0.0), 0.11, (0, 1, 2)),
        (Scene("P1", three_d=True), (70 * DEG, 2.0, 2.0, 0.0, 0.25), 0.22, (0, 1, 2, 4)),
        (Scene("P1", tilted=True), (95 * DEG, 1.5, 2.0, -5 * DEG, 0.0), 0.36, (0, 1, 2, 3)),
    ],
    ids=["P1-vertical", "P2", "P1-3D", "P1-minus"],
)
def test_other_scenes_match_finite_differences(scene, p0, s0_start, keys):
    """As the tilted test, for vertical P1, the P2 doublet, 3D P1 (a/Dy = 0.25, Cassie map) and
    P1- (omega < 0). Same tolerance and reasoning (1e-6)."""
    _, jac = _observables(scene, MESH)  # P1-minus: the tilted scene's compiled functions
    _check_fd(scene, MESH, p0, keys, s0_start, jac, 1e-6)


def test_convergence_order_to_analytic(tilted):
    """Discrete ds0/d(theta, w, D, omega) and d theta_eq/d s0 against the analytic IFT
    derivatives of theta_eq (:func:`_analytic_sensitivity`; jaxhair.design's
    equilibrium_sensitivity, the same quantities, is checked in tests/test_design.py) for
    N = 16, 32, 64 (tilted P1, theta = 95 deg): the errors fall at the observed order 2 +- 0.3
    (O(h^2) discretisation, PHYSICS.md). Each mesh solves the module's batch of B points (the
    base point repeated), so N = 32 reuses the compiled minimiser, jacobian and solution."""
    res32, _ = tilted
    s_an, slope_an, ds0_an = _analytic_sensitivity(P_TILT, float(res32.s0[0]))
    assert slope_an > 0  # the stable root (eq. stabilityYoung)
    ref = np.r_[ds0_an, slope_an]
    p0 = HairParams(*(jnp.asarray(x) for x in P_TILT))
    errs = []
    ns = (16, 32, 64)
    for n in ns:
        mesh = dd.mesh(n)
        _, jac = _observables(SC, mesh)
        solve = SOLVE_ONE
        if mesh != MESH:
            solve = jax.jit(lambda p, y, m=mesh: im.solution(SC, p, m, y))
        r = mm.minimise(SC, _params([P_TILT] * B), mesh, s0=0.23, options=OPT)
        s = solve(p0, r.y[0])
        J = np.asarray(jac(jnp.asarray(P_TILT), r.y[0]))
        errs.append(np.abs(np.r_[J[0, :4], float(s.dtheta_eq_ds0)] - ref))
    errs = np.array(errs)
    for q in range(errs.shape[1]):
        assert 1.7 < observed_order(errs[:, q], ns) < 2.3, (q, errs[:, q])
    # the constant quoted by test_discrete_derivatives_approach_analytic
    assert np.all(errs[1] / np.maximum(np.abs(ref), 1e-2) * 32**2 < 0.4)
