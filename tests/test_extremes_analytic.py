"""Stiff and extreme inputs to the analytic core: every result is finite or flagged with a
reason, and gradients of flagged-ok results are finite (no NaN or Inf escapes)."""

from __future__ import annotations

import itertools
import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import core_rows

import jaxhair as jh
from jaxhair import analytic as an

WS = (1e-3, 1e-2, 0.1, 1.0, 3.0, 10.0, 18.0, 25.0, 50.0)
DS = (0.05, 0.5, 2.0, 100.0)
OMEGAS = tuple(math.radians(d) for d in (-30.0, 0.0, 30.0))
S0S = (0.0, 1e-9, 0.3, 1 - 1e-9, 1.0)


# Every F / shape / jax.grad(F) evaluation of this file runs through ONE compiled program per
# scene: the rows (s0, w, D, omega, theta) of a test are padded to BATCH rows. Compiling the
# exact core (and its reverse-mode derivative) is what these tests cost, not evaluating it. The
# P1 checks all use the tilted scene; with omega = 0 it is the untilted scene exactly
# (Scene.tilted only decides whether omega enters, jaxhair.params.root_angle).
BATCH = 768
P1T = jh.Scene("P1", tilted=True)


@partial(jax.jit, static_argnums=0)
def _energy_grad_shape(scene, x):
    def energy(xi):
        p = jh.HairParams(theta=xi[4], w=xi[1], D=xi[2], omega=xi[3])
        return jh.free_energy(scene, p, xi[0]), jh.shape_fixed_s0(scene, p, xi[0])

    # reverse mode (jax.grad), as a user differentiating F would: NaN leaks through masked
    # branches show up there first
    (F, sh), g = jax.vmap(jax.value_and_grad(energy, has_aux=True))(x)
    return F, g, sh


def _evaluate(scene, rows):
    """F, jax.grad(F) in (s0, w, D, omega, theta) (shape (n, 5)) and the Shape, at the rows
    (s0, w, D, omega, theta), as numpy; one compiled program per scene (padded to BATCH)."""
    rows = np.atleast_2d(np.asarray(rows, float))
    n = len(rows)
    assert n <= BATCH
    padded = np.concatenate([rows, np.repeat(rows[:1], BATCH - n, axis=0)])
    F, g, sh = _energy_grad_shape(scene, jnp.asarray(padded))
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], (F, g, sh))


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_extreme_grid_is_finite_or_flagged(state):
    pts = np.array(list(itertools.product(WS, DS, OMEGAS, S0S)))
    if state == "P2":
        pts[:, 2] = 0.0
    scene = P1T if state == "P1" else jh.Scene("P2")
    rows = np.stack([pts[:, 3], pts[:, 0], pts[:, 1], pts[:, 2], np.full(len(pts), 1.5)], 1)
    F, grads, sh = _evaluate(scene, rows)
    ok, reason = sh.ok, sh.reason
    assert ok.mean() > 0.7  # most of this deliberately extreme grid is still solved
    assert np.all(np.isfinite(F[ok])) and np.all(np.isnan(F[~ok]))
    assert np.all(np.isfinite(grads[ok])), pts[ok & ~np.all(np.isfinite(grads), 1)][:5]
    assert np.all(reason[~ok] & (an.SHAPE_NO_ROOT | an.SHAPE_SATURATED))
    for code in np.unique(reason[~ok]):
        assert jh.shape_failure_reason(code) not in ("", "ok")
    # Saturation (m within rounding of 1, w (1 - s0) > 18.7 before issue 14) no longer occurs:
    # the shape is solved in z = log(1 - m) + 2u at any w (1 - s0).
    assert not np.any(reason & an.SHAPE_SATURATED)


def test_critical_point_itself_is_regular(p1_equilibria):
    """At (90 deg, w0) the equilibrium sits at the F end; the analytic core stays finite.
    (F, theta_eq and d theta_eq/d s0 by forward mode from tests/helpers.py's core_rows, the
    program tests/test_analytic.py compiles for the untilted P1 scene.)"""
    scene = jh.Scene("P1")
    w0 = float(jh.critical_w(CRITICAL_D))
    s0 = np.array([0.9, 0.99, 0.999999, 1.0])
    values, d_ds0 = core_rows(scene, [(x, w0, CRITICAL_D, 0.0, math.pi / 2) for x in s0])
    assert np.all(np.isfinite(values[:, 0]))
    slope = d_ds0[:, 1]
    assert np.all(np.isfinite(slope))
    assert abs(float(slope[-1])) < 1e-8  # d theta_eq/d s0 = 1/D - w0^2 = 0 there
    eq = p1_equilibria["critical"]
    # At the critical point the P1 branch merges with F: any equilibrium reported is the F end
    # itself to rounding (s0 -> 1, F -> 0), never a separate P1 state.
    s0_eq = np.asarray(eq.s0)[np.asarray(eq.valid)]
    assert np.all(s0_eq > 1 - 1e-6)
    assert np.all(np.abs(np.asarray(eq.energy)[np.asarray(eq.valid)]) < 1e-12)


THETAS = tuple(math.radians(d) for d in (1.0, 60.0, 90.0, 120.0, 179.0))
# (theta, w, D, omega) of the theta-extremes test
THETA_PTS = np.array(
    list(
        itertools.product(
            THETAS, (1e-3, 0.3, 3.0, 25.0), (0.05, 2.0, 100.0), (-OMEGAS[2], 0.0, OMEGAS[2])
        )
    )
)
CRITICAL_D = 2.0


@pytest.fixture(scope="module")
def p1_equilibria():
    """The P1 equilibria of this file's tests from ONE jh.equilibria call (one compiled
    program): the theta-extremes grid, the critical point (90 deg, w0, D = 2) and the float64
    side of the float32 comparison (bench_extremes' 100 equilibrium points)."""
    w0 = float(jh.critical_w(CRITICAL_D))
    f32 = _bench_extremes().f32_rounded_inputs()
    m = len(f32["eq_theta"])
    f32_rows = np.stack([f32["eq_theta"], f32["eq_w"], np.full(m, 2.0), np.zeros(m)], 1)
    rows = np.concatenate([THETA_PTS, [[math.pi / 2, w0, CRITICAL_D, 0.0]], f32_rows])
    eq = jh.equilibria(P1T, jh.HairParams(*(jnp.asarray(rows[:, i]) for i in range(4))))
    eq = jax.tree_util.tree_map(np.asarray, eq)
    n = len(THETA_PTS)
    return {
        "theta_grid": jax.tree_util.tree_map(lambda a: a[:n], eq),
        "critical": jax.tree_util.tree_map(lambda a: a[n], eq),
        "f32_sample": jax.tree_util.tree_map(lambda a: a[n + 1 :], eq),
    }


def test_theta_extremes_energy_equilibria_and_theta_gradient(p1_equilibria):
    """theta from 1 to 179 deg on a stiff-to-floppy grid: F(s0) and dF/dtheta are finite
    wherever the shape is ok (dF/dtheta = (1 - s0) sin theta exactly, since the shape does not
    depend on theta); every valid equilibrium slot is finite and every invalid one NaN."""
    pts = THETA_PTS
    scene = P1T
    _, g, sh = _evaluate(scene, np.stack([np.full(len(pts), 0.4), *pts[:, [1, 2, 3, 0]].T], 1))
    ok, dth = sh.ok, g[:, 4]
    assert ok.mean() > 0.6
    # exact up to rounding of O(1) terms: 1e-12
    np.testing.assert_allclose(dth[ok], 0.6 * np.sin(pts[ok, 0]), atol=1e-12)
    assert np.all(dth[~ok] == 0.0)  # jnp.where(ok, F, nan): the NaN branch has zero gradient
    eq = p1_equilibria["theta_grid"]
    valid = np.asarray(eq.valid)
    assert valid.any()
    for f in ("s0", "energy", "alpha", "psi0", "psi_tip", "dtheta_ds0"):
        v = np.asarray(getattr(eq, f))
        assert np.all(np.isfinite(v[valid])) and np.all(np.isnan(v[~valid])), f
    # the energies at the equilibria equal free_energy there (same core, independent call)
    i, j = np.nonzero(valid)
    F, _, _ = _evaluate(
        scene, np.stack([eq.s0[i, j], pts[i, 1], pts[i, 2], pts[i, 3], pts[i, 0]], 1)
    )
    np.testing.assert_allclose(F, np.asarray(eq.energy)[i, j], atol=1e-12)


def _near_one_rows(gaps=(1e-10, 1e-12, 1e-14)):
    rows = []
    for w, gap in itertools.product((16.0, 20.0, 50.0), gaps):
        u = math.log(4.0 / math.sqrt(gap))
        rows.append((w, 1.0 - u / w))
    return np.asarray([r[0] for r in rows]), np.asarray([r[1] for r in rows])


def _untilted_rows(s0, w):
    """Rows (s0, w, D = 2, omega = 0, theta = 1.5) for _evaluate."""
    n = len(s0)
    return np.stack([s0, w, np.full(n, 2.0), np.zeros(n), np.full(n, 1.5)], 1)


def test_elliptic_parameter_within_1e_12_of_one():
    """s0 chosen so that 1 - m is ~1e-10, 1e-12, 1e-14 (u = w (1 - s0) close to K(m) ~
    ln(4/sqrt(1 - m))): the shape is either ok -- then F and its s0-gradient are finite -- or
    flagged (saturated / no root) with F = NaN and a readable reason."""
    w, s0 = _near_one_rows()
    F, grads, sh = _evaluate(P1T, _untilted_rows(s0, w))
    g = grads[:, 0]
    ok, reason = sh.ok, sh.reason
    m = sh.k**2
    assert ok.any() and np.all(1.0 - m[ok] < 1e-11)  # these really are next to m = 1
    assert np.all(np.isfinite(F[ok])) and np.all(np.isfinite(g[ok]))
    assert np.all(np.isnan(F[~ok])) and np.all(g[~ok] == 0.0)
    assert np.all(reason[~ok] & (an.SHAPE_SATURATED | an.SHAPE_NO_ROOT))
    assert all("ok" != jh.shape_failure_reason(c) for c in reason[~ok])


def test_energy_next_to_m_one_is_smooth_or_flagged_imprecise():
    """Next to m = 1 the representable m is quantised, so F(s0) steps (by ~1e-6 gamma L at
    1 - m ~ 1e-12): every ok shape with 1 - m < sqrt(eps) carries SHAPE_IMPRECISE, and where
    the shape is ok and not flagged, F(s0 +- 1e-6) agrees with the linear prediction from
    dF/ds0 to 1e-9 gamma L (curvature terms are ~1e-12 at this step). Rows at 1 - m ~ 1e-6
    (clean) and 1e-10 .. 1e-14 (flagged where ok)."""
    w, s0 = _near_one_rows(gaps=(1e-2, 1e-10, 1e-12, 1e-14))
    # base points and their +-1e-6 neighbours in one batched call
    n = len(s0)
    F_all, grads, sh_all = _evaluate(
        P1T, _untilted_rows(np.concatenate([s0, s0 + 1e-6, s0 - 1e-6]), np.tile(w, 3))
    )
    F, Fp, Fm = F_all[:n], F_all[n : 2 * n], F_all[2 * n :]
    g = grads[:n, 0]
    clean = sh_all.ok[:n] & ((sh_all.reason[:n] & an.SHAPE_IMPRECISE) == 0)
    # Since issue 14, 1 - m is resolved to full relative accuracy (jaxhair.elastica): every row
    # is ok and clean, and F is smooth to 1e-9 also where 1 - m ~ 1e-14 (F once stepped there).
    # (w = 16 with 1 - m ~ 1e-14 asks for s0 < 0: outside the hair, excluded.)
    inside = np.asarray(s0) >= 0
    assert np.all(clean[inside])
    both = clean & np.isfinite(Fp) & np.isfinite(Fm)
    assert both[inside].all()
    dev = np.maximum(np.abs(Fp - F - 1e-6 * g), np.abs(Fm - F + 1e-6 * g))
    assert np.all(dev[both] < 1e-9), dev[both]


def _old_style_depinning_misses(scene, s0, D, a):
    """The unclamped residual of the depinning condition (as before the fix): NaN wherever
    theta_eq(s0) is below the smallest reachable Cassie angle."""
    from jaxhair import boundaries as bd

    grid = np.geomspace(0.02, 20.0, 48)
    n = grid.size
    _, _, sh = _evaluate(
        P1T, np.stack([np.full(n, s0), grid, np.full(n, D), np.zeros(n), np.zeros(n)], 1)
    )
    ty = bd.young_from_shape_angle(scene, jnp.pi - sh.alpha + sh.psi0, a)
    return np.asarray(sh.alpha - sh.psi_tip - jh.anti_cassie_angle(ty, a))


@pytest.mark.parametrize(
    "a_over_dy",
    [0.17, 0.175, 0.18, 0.19],
)
def test_3d_depinning_finds_cusps_near_zero_young_angle(a_over_dy):
    """3D cusps at theta_Y of 0.2 to 11 deg (a/Dy = 0.17 .. 0.19, D = 2): the depinning curve's
    s0 = 0 point exists and equals design.cusp_point (an independent solve of the same condition
    with the Cassie inverse clamped) to 1e-5 rad -- the inverse Cassie map is ill-conditioned
    next to theta_Y = 0 (d theta_C/d theta_Y -> 0), so a 1e-9 error in the shape angle can move
    theta_Y by ~1e-5 there. Before the fix the unclamped residual was NaN on the w grid up to
    the sign change, so the root was lost (checked here on the residual itself)."""
    from jaxhair import boundaries as bd
    from jaxhair import design

    scene = jh.Scene("P1", tilted=True, three_d=True)
    curve = bd.depinning_curve(scene, jnp.array([0.0]), 2.0, 0.0, a_over_dy)
    ref = design.cusp_point(scene, 2.0, 0.0, a_over_dy)
    assert bool(curve.valid[0]) and bool(ref.valid)
    assert abs(float(curve.theta[0]) - float(ref.theta)) < 1e-5
    assert abs(float(curve.w[0]) - float(ref.w)) < 1e-5 * float(ref.w)
    assert 0.0 < float(curve.theta[0]) < math.radians(12.0)
    # the condition holds at the reported point: alpha - psi_tip = anti-Cassie(theta_Y)
    _, _, sh = _evaluate(P1T, [(0.0, float(curve.w[0]), 2.0, 0.0, 0.0)])
    resid = float(sh.alpha[0] - sh.psi_tip[0] - jh.anti_cassie_angle(curve.theta[0], a_over_dy))
    assert abs(resid) < 1e-7
    old = _old_style_depinning_misses(scene, 0.0, 2.0, a_over_dy)
    fin = np.isfinite(old)
    first = np.argmax(fin)
    if a_over_dy < 0.195:  # measured: the old residual was already negative where it starts
        assert not fin[0] and old[first] < 0.0


def test_clamped_young_angle_is_continuous_and_marks_unreachable():
    from jaxhair import boundaries as bd

    scene = jh.Scene("P1", three_d=True)
    a = 0.1
    t_min = float(jh.cassie_angle(0.0, a))
    t = jnp.array([t_min - 0.1, t_min - 1e-9, t_min + 1e-6, t_min + 0.3])
    ty = np.asarray(bd.young_from_shape_angle_clamped(scene, t, a))
    assert ty[0] == 0.0 and ty[1] == 0.0 and np.all(ty[2:] > 0)
    np.testing.assert_allclose(np.asarray(jh.cassie_angle(ty[2:], a)), t[2:], atol=1e-9)
    assert np.all(np.isnan(np.asarray(bd.young_from_shape_angle(scene, t[:2], a))))
    d = jax.grad(lambda x: bd.young_from_shape_angle_clamped(scene, x, a))
    assert float(d(t[0])) == 0.0 and np.isfinite(float(d(t[3])))
    two_d = jh.Scene("P1")
    assert float(bd.young_from_shape_angle_clamped(two_d, 0.3, a)) == 0.3


def test_float32_verdict_warning_is_shown_once():
    """precision.warn_float32_verdict: a dedicated warning class, once per process, only for
    low-precision inputs; the reliability helpers apply the measured bands."""
    import warnings

    from jaxhair import precision

    precision._reset_warning_state()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        assert not precision.warn_float32_verdict(np.zeros(3))  # float64: silent
        assert precision.warn_float32_verdict(np.zeros(3, np.float32), what="P1 stability")
        assert precision.warn_float32_verdict(np.float32(1.0))  # still low precision, no repeat
    hits = [r for r in rec if issubclass(r.category, precision.Float32VerdictWarning)]
    assert len(hits) == 1 and "P1 stability" in str(hits[0].message)
    assert "float64" in str(hits[0].message)
    precision._reset_warning_state()
    eps32 = precision.EPS32
    rel = precision.hessian_verdict_reliable(
        np.array([1.0, 1e-6, -1e-6, 1e-3]), np.array([1.0, 1.0, 1.0, 1.0]), np.float32
    )
    assert 1e-6 < precision.HESSIAN_BAND * eps32 < 1e-3  # the band sits between the values
    assert list(rel) == [True, False, False, True]
    assert list(precision.slope_verdict_reliable(np.array([1e-4, 1e-6]), np.float32)) == [
        True,
        False,
    ]
    assert precision.slope_verdict_reliable(np.array([1e-6]), np.float64).all()


def _bench_extremes():
    """benchmarks/bench_extremes.py as a module (its float32 inputs, Hessian helper, child)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_extremes.py"
    spec = importlib.util.spec_from_file_location("_bench_extremes_for_tests", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_float32_core_accuracy_in_subprocess(p1_equilibria):
    """The float32 comparison of benchmarks/bench_extremes.py --float32 (its child process with
    JAX_ENABLE_X64=0, on its inputs) reproduces the accuracy stated in EXTREMES.md: theta_eq to
    2e-6 rad, F to 5e-6 gamma L, equilibria s0 to 5e-6 (twice the measured maxima), no
    stability verdict flipped away from folds, the float32 minimiser with loose options
    converges on all 100 points with energy within 1e-6 of float64, and the smallest Hessian
    eigenvalue at the float64 minima agrees within the HESSIAN_BAND of 16 eps32 max|H|.

    Only the float32 side runs in a child process (``bench_extremes.py --float32-child``, as
    ``--float32`` runs it); the float64 side is computed here as ``section_float32`` computes
    it, with this file's compiled programs for theta_eq / F (the shape, in _evaluate) and the
    equilibria (the p1_equilibria fixture, whose rows include these), so that only the float32
    programs, the float64 minimiser and its Hessians are compiled for this test."""

    from jaxhair import discrete as dd

    bench = _bench_extremes()
    inp = bench.f32_rounded_inputs()
    o, r64, conv = bench.run_float32_child(inp)  # inp gains the Hessian inputs h_*
    scene = jh.Scene("P1")
    mesh = dd.mesh(bench.F32_N)
    assert str(o["dtype"]) == "float32"
    # theta_eq and F in float64 at the same (rounded) points: theta_eq = pi - alpha + psi0
    # where the shape is ok (jaxhair.analytic.theta_eq), from the shape of _evaluate
    n = len(inp["s0"])
    F, _, sh = _evaluate(
        P1T, np.stack([inp["s0"], inp["w"], np.full(n, 2.0), np.zeros(n), inp["theta"]], 1)
    )
    teq = np.where(sh.ok, np.pi - sh.alpha + sh.psi0, np.nan)
    assert np.nanmax(np.abs(o["teq"] - teq)) < 2e-6
    assert np.nanmax(np.abs(o["F"] - F)) < 5e-6
    eq = p1_equilibria["f32_sample"]
    both = np.asarray(eq.valid) & o["eq_valid"]
    assert both.any()
    assert np.max(np.abs(o["eq_s0"][both] - np.asarray(eq.s0)[both])) < 5e-6
    assert np.sum(o["eq_stable"][both] != np.asarray(eq.stable)[both]) == 0
    fc = o["min_loose_failure"]
    ok32 = (fc == 0) & conv
    assert int(np.sum(fc == 0)) == 100 and ok32.any()
    e64 = np.asarray(r64.energy)
    assert np.max(np.abs(o["min_loose_energy"][ok32] - e64[ok32])) < 1e-6
    # Hessian smallest eigenvalue at the float64 minima: float32 against float64
    pY = jh.HairParams(jnp.asarray(inp["h_theta"]), jnp.asarray(inp["h_w"]), 2.0)
    e64h, m64h = bench._hessians(scene, mesh, pY, jnp.asarray(inp["h_y"]))
    band = np.abs(o["h_eig"] - e64h) / (float(np.finfo(np.float32).eps) * m64h)
    assert np.max(band) < 16.0  # precision.HESSIAN_BAND
