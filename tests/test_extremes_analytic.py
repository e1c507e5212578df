"""Stiff and extreme inputs to the analytic core: every result is finite or flagged with a
reason, and gradients of flagged-ok results are finite (no NaN or Inf escapes)."""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxhair as jh
from jaxhair import analytic as an

WS = (1e-3, 1e-2, 0.1, 1.0, 3.0, 10.0, 18.0, 25.0, 50.0)
DS = (0.05, 0.5, 2.0, 100.0)
OMEGAS = tuple(math.radians(d) for d in (-30.0, 0.0, 30.0))
S0S = (0.0, 1e-9, 0.3, 1 - 1e-9, 1.0)


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_extreme_grid_is_finite_or_flagged(state):
    pts = np.array(list(itertools.product(WS, DS, OMEGAS, S0S)))
    if state == "P2":
        pts[:, 2] = 0.0
    scene = jh.Scene(state, tilted=state == "P1")
    s0, w, D, om = (jnp.asarray(pts[:, i]) for i in (3, 0, 1, 2))

    def energy(s0_, w_, D_, om_):
        return jh.free_energy(scene, jh.HairParams(1.5, w_, D_, om_), s0_)

    p = jh.HairParams(theta=jnp.full(len(pts), 1.5), w=w, D=D, omega=om)
    sh = jh.shape_fixed_s0(scene, p, s0)
    F = np.asarray(energy(s0, w, D, om))
    grads = jax.vmap(jax.grad(energy, argnums=(0, 1, 2, 3)))(s0, w, D, om)
    grads = np.stack([np.asarray(g) for g in grads], axis=1)
    ok, reason = np.asarray(sh.ok), np.asarray(sh.reason)
    assert ok.mean() > 0.7  # most of this deliberately extreme grid is still solved
    assert np.all(np.isfinite(F[ok])) and np.all(np.isnan(F[~ok]))
    assert np.all(np.isfinite(grads[ok])), pts[ok & ~np.all(np.isfinite(grads), 1)][:5]
    assert np.all(reason[~ok] & (an.SHAPE_NO_ROOT | an.SHAPE_SATURATED))
    for code in np.unique(reason[~ok]):
        assert jh.shape_failure_reason(code) not in ("", "ok")
    # Saturation (m within rounding of 1, w (1 - s0) > 18.7 before issue 14) no longer occurs:
    # the shape is solved in z = log(1 - m) + 2u at any w (1 - s0).
    assert not np.any(reason & an.SHAPE_SATURATED)


def test_critical_point_itself_is_regular():
    """At (90 deg, w0) the equilibrium sits at the F end; the analytic core stays finite."""
    scene = jh.Scene("P1")
    w0 = float(jh.critical_w(2.0))
    p = jh.HairParams(theta=math.pi / 2, w=w0, D=2.0)
    s0 = jnp.array([0.9, 0.99, 0.999999, 1.0])
    assert np.all(np.isfinite(np.asarray(jh.free_energy(scene, p, s0))))
    slope = jax.vmap(jax.grad(lambda x: jh.theta_eq(scene, p, x)))(s0)
    assert np.all(np.isfinite(np.asarray(slope)))
    assert abs(float(slope[-1])) < 1e-8  # d theta_eq/d s0 = 1/D - w0^2 = 0 there
    eq = jh.equilibria(scene, p)
    # At the critical point the P1 branch merges with F: any equilibrium reported is the F end
    # itself to rounding (s0 -> 1, F -> 0), never a separate P1 state.
    s0_eq = np.asarray(eq.s0)[np.asarray(eq.valid)]
    assert np.all(s0_eq > 1 - 1e-6)
    assert np.all(np.abs(np.asarray(eq.energy)[np.asarray(eq.valid)]) < 1e-12)


THETAS = tuple(math.radians(d) for d in (1.0, 60.0, 90.0, 120.0, 179.0))


def test_theta_extremes_energy_equilibria_and_theta_gradient():
    """theta from 1 to 179 deg on a stiff-to-floppy grid: F(s0) and dF/dtheta are finite
    wherever the shape is ok (dF/dtheta = (1 - s0) sin theta exactly, since the shape does not
    depend on theta); every valid equilibrium slot is finite and every invalid one NaN."""
    ws, Ds, oms = (1e-3, 0.3, 3.0, 25.0), (0.05, 2.0, 100.0), (-OMEGAS[2], 0.0, OMEGAS[2])
    pts = np.array(list(itertools.product(THETAS, ws, Ds, oms)))
    scene = jh.Scene("P1", tilted=True)
    th, w, D, om = (jnp.asarray(pts[:, i]) for i in range(4))
    s0 = jnp.full(len(pts), 0.4)

    def energy(th_, w_, D_, om_):
        return jh.free_energy(scene, jh.HairParams(th_, w_, D_, om_), 0.4)

    ok = np.asarray(jh.shape_fixed_s0(scene, jh.HairParams(th, w, D, om), s0).ok)
    dth = np.asarray(jax.vmap(jax.grad(energy))(th, w, D, om))
    assert ok.mean() > 0.6
    # exact up to rounding of O(1) terms: 1e-12
    np.testing.assert_allclose(dth[ok], 0.6 * np.sin(pts[ok, 0]), atol=1e-12)
    assert np.all(dth[~ok] == 0.0)  # jnp.where(ok, F, nan): the NaN branch has zero gradient
    eq = jh.equilibria(scene, jh.HairParams(th, w, D, om))
    valid = np.asarray(eq.valid)
    assert valid.any()
    for f in ("s0", "energy", "alpha", "psi0", "psi_tip", "dtheta_ds0"):
        v = np.asarray(getattr(eq, f))
        assert np.all(np.isfinite(v[valid])) and np.all(np.isnan(v[~valid])), f
    # the energies at the equilibria equal free_energy there (same core, independent call)
    i, j = np.nonzero(valid)
    F = jh.free_energy(scene, jh.HairParams(th[i], w[i], D[i], om[i]), jnp.asarray(eq.s0)[i, j])
    np.testing.assert_allclose(np.asarray(F), np.asarray(eq.energy)[i, j], atol=1e-12)


def _near_one_rows(gaps=(1e-10, 1e-12, 1e-14)):
    rows = []
    for w, gap in itertools.product((16.0, 20.0, 50.0), gaps):
        u = math.log(4.0 / math.sqrt(gap))
        rows.append((w, 1.0 - u / w))
    return jnp.asarray([r[0] for r in rows]), jnp.asarray([r[1] for r in rows])


def test_elliptic_parameter_within_1e_12_of_one():
    """s0 chosen so that 1 - m is ~1e-10, 1e-12, 1e-14 (u = w (1 - s0) close to K(m) ~
    ln(4/sqrt(1 - m))): the shape is either ok -- then F and its s0-gradient are finite -- or
    flagged (saturated / no root) with F = NaN and a readable reason."""
    scene = jh.Scene("P1")
    w, s0 = _near_one_rows()
    p = jh.HairParams(1.5, w, 2.0)
    sh = jh.shape_fixed_s0(scene, p, s0)
    ok, reason = np.asarray(sh.ok), np.asarray(sh.reason)
    m = np.asarray(sh.k) ** 2
    assert ok.any() and np.all(1.0 - m[ok] < 1e-11)  # these really are next to m = 1
    F = np.asarray(jh.free_energy(scene, p, s0))
    g = np.asarray(
        jax.vmap(jax.grad(lambda x, w_: jh.free_energy(scene, jh.HairParams(1.5, w_, 2.0), x)))(
            s0, w
        )
    )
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
    scene = jh.Scene("P1")
    w, s0 = _near_one_rows(gaps=(1e-2, 1e-10, 1e-12, 1e-14))
    p = jh.HairParams(1.5, w, 2.0)
    sh = jh.shape_fixed_s0(scene, p, s0)
    clean = np.asarray(sh.ok) & ((np.asarray(sh.reason) & an.SHAPE_IMPRECISE) == 0)
    F = np.asarray(jh.free_energy(scene, p, s0))
    Fp = np.asarray(jh.free_energy(scene, p, s0 + 1e-6))
    Fm = np.asarray(jh.free_energy(scene, p, s0 - 1e-6))
    g = np.asarray(
        jax.vmap(jax.grad(lambda x, w_: jh.free_energy(scene, jh.HairParams(1.5, w_, 2.0), x)))(
            s0, w
        )
    )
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

    grid = jnp.geomspace(0.02, 20.0, 48)
    p = jh.HairParams(jnp.zeros_like(grid), grid, D)
    sh = jh.shape_fixed_s0(jh.Scene("P1", tilted=True), p, jnp.full_like(grid, s0))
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
    sh = jh.shape_fixed_s0(jh.Scene("P1", tilted=True), jh.HairParams(0.0, curve.w[0], 2.0), 0.0)
    resid = float(sh.alpha - sh.psi_tip - jh.anti_cassie_angle(curve.theta[0], a_over_dy))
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


def test_float32_core_accuracy_in_subprocess():
    """The float32 comparison of benchmarks/bench_extremes.py --float32 (child process with
    JAX_ENABLE_X64=0) reproduces the accuracy stated in EXTREMES.md: theta_eq to 2e-6 rad, F to
    5e-6 gamma L, equilibria s0 to 5e-6 (twice the measured maxima), no stability verdict
    flipped away from folds, and the float32 minimiser with loose options converges with energy
    within 1e-6 of float64."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = root / "benchmarks" / "_test_f32"
    subprocess.run(
        [sys.executable, str(root / "benchmarks" / "bench_extremes.py"), "--float32",
         "--out", str(out)], check=True, capture_output=True,
    )  # fmt: skip
    res = json.loads((out / "extremes_float32.json").read_text())["float32"]
    (out / "extremes_float32.json").unlink()
    out.rmdir()
    assert res["child_dtype"] == "float32"
    assert res["theta_eq_max_abs_err_rad"] < 2e-6 and res["F_max_abs_err"] < 5e-6
    assert res["eq_s0_max_abs_err"] < 5e-6 and res["eq_stable_disagree"] == 0
    assert res["min_loose_converged"] == 100 and res["min_loose_energy_max_abs_err"] < 1e-6
    assert res["hess_minima_band_max"] < 16.0  # precision.HESSIAN_BAND
