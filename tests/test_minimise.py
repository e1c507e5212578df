"""The batched minimiser (jaxhair.minimise) and the extrapolation in N (jaxhair.extrapolate):
convergence to the analytic core at second order, agreement with the independent reference,
end states, failure reporting, loop / vmap / jit agreement and compilation counts."""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic as an
from jaxhair import discrete as dd
from jaxhair import extrapolate as ex
from jaxhair import minimise as mm
from jaxhair.params import HairParams, Scene, make_params, wetting_angles

# Heavy (minutes on 2 cores): run with `pytest -m slow`; kept out of the default CI run.
pytestmark = pytest.mark.slow

try:
    import reference_rod as ref
except ImportError:  # pragma: no cover - run from the repository root
    from tests import reference_rod as ref

DEG = math.pi / 180.0
NS = (16, 32, 64, 128)
# Interior minima need no second-order test; tests that share (scene, mesh, options, batch
# size) reuse one compiled executable, which keeps the suite's compile time down.
INTERIOR = mm.SolverOptions(hessian_check="none")

# scene -> points (theta [deg], w, D, omega [deg], a/Dy), each with one stable interior
# equilibrium of the analytic core (P1+ and P1- for the tilted scene; Cassie map in 3D)
CONVERGENCE_CASES = {
    "P1": (Scene("P1"), [(95.0, 1.5, 2.0, 0.0, 0.0), (80.0, 1.2, 2.0, 0.0, 0.0)]),
    "P1-tilt": (
        Scene("P1", tilted=True),
        [(95.0, 1.5, 2.0, 5.0, 0.0), (95.0, 1.5, 2.0, -5.0, 0.0)],
    ),
    "P2": (Scene("P2"), [(100.0, 1.5, 2.0, 0.0, 0.0), (110.0, 2.0, 2.0, 0.0, 0.0)]),
    "P1-3D": (
        Scene("P1", three_d=True),
        [(70.0, 2.0, 2.0, 0.0, 0.25), (80.0, 3.0, 2.0, 0.0, 0.25)],
    ),
    "P2-3D": (
        Scene("P2", three_d=True),
        [(80.0, 2.0, 2.0, 0.0, 0.25), (70.0, 3.0, 2.0, 0.0, 0.25)],
    ),
}


# starting contact heights near the stable equilibria (any start in their basin would do)
S0_START = {
    "P1": [0.29, 0.2],
    "P1-tilt": [0.23, 0.36],
    "P2": [0.11, 0.17],
    "P1-3D": [0.22, 0.16],
    "P2-3D": [0.18, 0.05],
}


def _params(scene, pts):
    a = np.array(pts, float)
    return make_params(a[:, 0] * DEG, a[:, 1], a[:, 2], a[:, 3] * DEG, a[:, 4], scene=scene)


def _order(errors, n_upper):
    return -float(np.polyfit(np.log(n_upper), np.log(np.abs(errors)), 1)[0])


@partial(jax.jit, static_argnums=0)
def _newton_step(scene, p, s0):
    """One Newton step on theta_eq(s0) = theta (paper eq. young2DHair; the Cassie angle in
    3D) of the analytic core; returns the new s0, the residual and the slope at the old one."""
    theta, _ = wetting_angles(scene, p)
    val, slope = jax.jvp(lambda s: an.theta_eq(scene, p, s) - theta, (s0,), (jnp.ones_like(s0),))
    return s0 - val / slope, val, slope


@partial(jax.jit, static_argnums=0)
def _exact_values(scene, p, s0):
    sh = an.shape_fixed_s0(scene, p, s0)
    return {"s0": s0, "energy": an.free_energy(scene, p, s0), "alpha": sh.alpha,
            "psi_tip": sh.psi_tip}  # fmt: skip


def _exact(scene, p, s0_guess):
    """Exact stable equilibrium of the analytic core next to ``s0_guess`` (Newton on the
    equilibrium condition from the guess; cheaper to compile than a full ``equilibria``
    scan), with its exact energy (free_energy) and shape angles (shape_fixed_s0)."""
    s0 = jnp.asarray(s0_guess)
    for _ in range(6):
        s0, resid, slope = _newton_step(scene, p, s0)
    assert np.all(np.abs(np.asarray(resid)) < 1e-12), resid
    assert np.all(np.asarray(slope) > 0), "a stable equilibrium (eq. stabilityYoung)"
    assert np.all(np.abs(np.asarray(s0) - s0_guess) < 1e-3), "the branch of the guess"
    return {k: np.asarray(v) for k, v in _exact_values(scene, p, s0).items()}


@pytest.mark.parametrize(
    "name",
    [n if n != "P2-3D" else pytest.param(n, marks=pytest.mark.slow) for n in CONVERGENCE_CASES],
)
def test_second_order_convergence_to_analytic_core(name):
    """Energy, s0, alpha and psi_tip of the discrete minimum converge to the exact solution
    (jaxhair.analytic.equilibria) at observed order 2 +- 0.3 over N = 16..128 (least-squares
    slope against h ~ 1/n_upper; measured 2.00 to three digits). The solver tolerance (|g| <
    1e-9, i.e. ~1e-8 in y) is far below the N = 128 errors (~1e-6). The 3D doublet runs with
    the slow tests (the 3D mapping is covered by the singlet in the default run)."""
    scene, pts = CONVERGENCE_CASES[name]
    p = _params(scene, pts)
    pb = jax.tree.map(lambda a: jnp.broadcast_to(a, (len(pts),)), p)
    results = []
    for n in NS:
        m = dd.mesh(n)
        # the plain vmapped solver: same minimiser, cheaper to compile than the work queue
        solve = jax.jit(
            jax.vmap(lambda q, s, m=m: mm.minimise_point(scene, q, m, s0=s, options=INTERIOR))
        )
        r = solve(pb, jnp.asarray(S0_START[name]))
        assert np.all(np.asarray(r.converged)), mm.summary(r)
        assert np.all(np.asarray(r.state) == (mm.STATE_P1 if scene.state == "P1" else mm.STATE_P2))
        results.append(r)
    exact = _exact(scene, p, np.asarray(results[-1].s0))
    errs = {f: [np.asarray(getattr(r, f)) - exact[f] for r in results] for f in exact}
    n_upper = np.array(NS) - 1
    for f, e in errs.items():
        e = np.array(e)  # (levels, points)
        if f == "alpha" and scene.state == "P2":  # alpha = pi/2 for the doublet (both codes)
            assert np.max(np.abs(e)) < 1e-14
            continue
        for j in range(e.shape[1]):
            order = _order(e[:, j], n_upper)
            assert abs(order - 2.0) < 0.3, (name, f, pts[j], order, e[:, j])
        assert np.max(np.abs(e[-1])) < 1e-4  # and the N = 128 error is small in absolute terms


def test_loop_vmap_jit_and_queue_agree():
    """The same points through (a) a Python loop of the jitted single-point solver, (b) its
    vmap under jit, (c) the work-queue batch driver (2 slots, so points are refilled) give
    the same minimisers: identical iterates up to rounding-order differences in fusion."""
    scene = Scene("P1")
    m = dd.mesh(24)
    th = np.array([95.0, 80.0, 110.0, 65.0, 100.0]) * DEG
    w = np.array([1.5, 1.2, 0.7, 2.5, 2.9])
    p = make_params(th, w, 2.0)
    pb = HairParams(p.theta, p.w, jnp.full(5, 2.0), jnp.zeros(5), jnp.zeros(5))
    one = jax.jit(lambda q: mm.minimise_point(scene, q, m))
    looped = [one(jax.tree.map(lambda a, i=i: a[i], pb)) for i in range(5)]
    vmapped = jax.jit(jax.vmap(lambda q: mm.minimise_point(scene, q, m)))(pb)
    queued = mm.minimise(scene, p, m, options=mm.SolverOptions(slots=2, chunk=3))
    for i in range(5):
        for res in (vmapped, queued):
            assert int(res.state[i]) == int(looped[i].state)
            assert abs(float(res.energy[i]) - float(looped[i].energy)) < 1e-12
            assert abs(float(res.s0[i]) - float(looped[i].s0)) < 1e-8
        assert int(vmapped.evaluations[i]) == int(looped[i].evaluations)
    assert np.all(np.asarray(queued.grad_norm) <= 1e-9)


def test_compiles_once_per_scene_mesh_and_batch_size():
    """New parameter values of the same batch size reuse the compiled executable (trace
    counter in the jitted core); a new batch size or scene compiles once more."""
    scene = Scene("P1")
    m = dd.mesh(16)
    p = lambda th: make_params(np.array(th) * DEG, 1.5, 2.0)  # noqa: E731
    mm.minimise(scene, p([95.0, 100.0]), m)
    n0 = mm.TRACE_COUNT["minimise"]
    r = mm.minimise(scene, p([85.0, 120.0]), m, s0=0.3)
    assert mm.TRACE_COUNT["minimise"] == n0 and float(r.compile_time) == 0.0
    r = mm.minimise(scene, p([85.0, 90.0, 120.0]), m)
    assert mm.TRACE_COUNT["minimise"] == n0 + 1 and float(r.compile_time) > 0.0
    mm.minimise(scene, p([70.0, 90.0, 100.0]), m)
    assert mm.TRACE_COUNT["minimise"] == n0 + 1


def test_matches_reference_free_s0_minimisation():
    """Against the independent numpy/scipy reference on the same discretisation (n/2 segments
    each side of s0, trapezoid rule), minimising over s0 too: energies agree to 1e-11 and s0 to
    1e-7 (the reference brackets dE/ds0 = 0 to xtol 1e-13; our s0 error is ~|g|/curvature)."""
    cases = [("P1", 95.0, 1.5, 5.0), ("P2", 100.0, 1.5, 0.0)]
    n = 16
    m = dd.Mesh(n // 2, n // 2, "trapezoid")
    for state, th, w, om in cases:
        scene = Scene(state, tilted=om != 0.0)
        rsol = ref.minimise_free_s0(state, w, 2.0, th * DEG, om * DEG, n=n, s0_init=0.3)
        ours = mm.minimise(scene, make_params(th * DEG, w, 2.0, om * DEG, scene=scene), m, s0=0.3)
        assert bool(ours.converged)
        assert abs(float(ours.energy) - rsol["energy"]) < 1e-11, (state, om)
        assert abs(float(ours.s0) - rsol["s0"]) < 1e-7, (state, om)
        assert abs(float(ours.psi_tip) - rsol["psi_tip"]) < 1e-7


def test_lower_segments_are_exact():
    """The lower segments only enter the bending term, so the minimum does not depend on how
    many there are: n_lower = 1 and n_lower = 4 give the same energy, s0 and tip angle."""
    scene = Scene("P1", tilted=True)
    p = make_params(np.array([95.0, 85.0]) * DEG, 1.5, 2.0, 5 * DEG, scene=scene)
    a = mm.minimise(scene, p, dd.Mesh(1, 31), options=INTERIOR)
    b = mm.minimise(scene, p, dd.Mesh(4, 31), options=INTERIOR)
    np.testing.assert_allclose(a.energy, b.energy, atol=1e-13)
    np.testing.assert_allclose(a.s0, b.s0, atol=1e-8)
    np.testing.assert_allclose(a.psi_tip, b.psi_tip, atol=1e-8)
    lower = np.asarray(b.psi)[:, :5]  # linear in s below s0
    np.testing.assert_allclose(np.diff(lower, 2, axis=1), 0.0, atol=1e-9)


@pytest.mark.parametrize(
    "state, theta, w, s0, expect",
    [
        ("P1", 110.0, 1.0, 0.9, mm.STATE_F),  # hydrophobic, stiff: back to F
        ("P1", 62.0, 2.4, 0.5, mm.STATE_C),  # hydrophilic, floppy: s0 -> 0
        ("P2", 80.0, 1.5, 0.5, mm.STATE_U),  # doublet below 90 deg unzips
        ("P2", 115.0, 0.5, 0.9, mm.STATE_F),
    ],
)
def test_end_states_are_detected(state, theta, w, s0, expect):
    """s0 = 1 is reported as F, s0 = 0 as C (P1) or U (P2): reached at finite zeta in few
    iterations (not iterated towards forever), exactly at the end (s0 within 1e-12), and
    certified as minima by the exact Schur-complement test, which agrees with Cholesky of the
    full Hessian."""
    scene = Scene(state)
    p = make_params(theta * DEG, w, 2.0)
    r = mm.minimise(scene, p, dd.mesh(32), s0=s0)
    assert int(r.state) == expect, mm.summary(r)
    assert bool(r.converged) and bool(r.stable)
    assert min(float(r.s0), 1.0 - float(r.s0)) < 1e-12
    assert int(r.iterations) < 80
    full = mm.minimise(scene, p, dd.mesh(32), s0=s0, options=mm.SolverOptions(hessian_check="all"))
    assert int(full.state) == expect and bool(full.stable)


def test_unstable_end_is_not_reported_as_equilibrium():
    """Starting exactly at F (always stationary) with theta < 90 deg, where F is unstable: the
    gradient vanishes, but the second-order test fails, so no state is reported."""
    scene = Scene("P1")
    for check in ("ends", "all"):
        r = mm.minimise(
            scene,
            make_params(np.array([80.0, 100.0]) * DEG, 1.0, 2.0),
            dd.mesh(16),
            s0=1.0,
            options=mm.SolverOptions(hessian_check=check),
        )
        assert list(np.asarray(r.failure)) == [mm.NOT_MINIMUM, mm.OK]
        assert list(np.asarray(r.state)) == [mm.STATE_NONE, mm.STATE_F]
        assert list(np.asarray(r.converged)) == [False, True]


def test_failures_are_flagged_not_raised():
    """Non-finite parameters, an exhausted iteration budget and overlapping doublet tips give
    failure codes (no exception inside jit), converged = False and no state; every code has a
    readable reason."""
    scene = Scene("P1")
    p = make_params(np.array([95.0, 95.0]) * DEG, 1.5, 2.0)
    p = HairParams(p.theta.at[0].set(jnp.nan), p.w, p.D, p.omega, p.a_over_dy)
    r = mm.minimise(scene, p, dd.mesh(16))
    assert int(r.failure[0]) == mm.NONFINITE and int(r.failure[1]) == mm.OK
    r = mm.minimise(scene, p, dd.mesh(16), options=mm.SolverOptions(max_iter=3))
    assert int(r.failure[1]) == mm.MAX_ITER
    assert not bool(r.converged[1]) and int(r.state[1]) == mm.STATE_NONE
    p2 = make_params(100 * DEG, 2.0, 1.0)  # x_tip = 0.67 > D/2: the doublet tips overlap
    r = mm.minimise(Scene("P2"), p2, dd.mesh(16), s0=0.3)
    assert int(r.failure) == mm.HAIRS_TOUCH and int(r.state) == mm.STATE_NONE
    for code in range(8):
        assert mm.failure_reason(code) and "unknown" not in mm.failure_reason(code)
    assert "unknown" in mm.failure_reason(99)
    assert [mm.state_name(c) for c in range(6)] == ["none", "P1", "P2", "F", "C", "U"]


def test_batch_shape_and_summary():
    """Arbitrary batch shapes are kept in every field; summary counts states on the host."""
    scene = Scene("P1")
    th = np.array([[95.0, 110.0, 62.0], [80.0, 100.0, 90.0]]) * DEG
    r = mm.minimise(scene, make_params(th, 1.5, 2.0), dd.mesh(16))
    assert r.energy.shape == (2, 3) and r.psi.shape == (2, 3, 17) and r.y.shape == (2, 3, 17)
    assert np.all(np.asarray(r.converged))
    assert mm.summary(r).startswith("6 points:")
    assert float(r.wall_time) > 0.0


def test_warm_start_from_analytic_profile():
    """A start from the exact fixed-s0 profile (analytic.psi_profile at the s0 of the minimum)
    converges to the same minimum as the straight start, with fewer evaluations."""
    scene = Scene("P1")
    p = make_params(95 * DEG, 1.5, 2.0)
    m = dd.mesh(32)
    cold = mm.minimise(scene, p, m)
    s0 = float(cold.s0)
    y0 = dd.initial_guess(scene, p, m, s0, lambda s: an.psi_profile(scene, p, s0, s))
    warm = mm.minimise(scene, p, m, y0)
    assert bool(warm.converged) and bool(cold.converged)
    assert abs(float(warm.energy) - float(cold.energy)) < 1e-12
    assert int(warm.evaluations) < int(cold.evaluations)


def test_richardson_is_exact_for_even_polynomials():
    """Neville extrapolation in h^2 reproduces a + b h^2 + c h^4 exactly from three levels and
    a + b h^2 from two, for non-nested mesh ratios."""
    h = np.array([1 / 15, 1 / 31, 1 / 63])
    vals = 0.3 + 2.0 * h**2 - 5.0 * h**4
    assert float(ex.richardson(vals, h)) == pytest.approx(0.3, abs=1e-15)
    assert float(ex.richardson(0.3 + 2.0 * h[1:] ** 2, h[1:])) == pytest.approx(0.3, abs=1e-15)


def test_extrapolation_gains_accuracy_and_estimates_error():
    """Two levels (N = 16, 32) cut the energy error against the exact solution by more than
    100x; three levels by more still. The error estimate of the unextrapolated value is within
    20% of its true error; that of an extrapolated value is an upper bound. Each result
    carries its run time."""
    scene, pts = CONVERGENCE_CASES["P1"]
    p = _params(scene, pts)
    kw = dict(s0=np.array(S0_START["P1"]), options=INTERIOR)
    plain = ex.solve(scene, p, 32, levels=2, extrapolate=False, **kw)
    two = ex.solve(scene, p, 32, levels=2, **kw)
    three = ex.solve(scene, p, 32, levels=3, **kw)
    exact = _exact(scene, p, np.asarray(three.s0))
    e_plain = np.abs(np.asarray(plain.energy) - exact["energy"])
    e_two = np.abs(np.asarray(two.energy) - exact["energy"])
    e_three = np.abs(np.asarray(three.energy) - exact["energy"])
    assert np.all(e_two < e_plain / 100) and np.all(e_three < e_two)
    np.testing.assert_allclose(np.asarray(plain.energy_error), e_plain, rtol=0.2)
    assert np.all(np.asarray(two.energy_error) >= e_two)
    assert np.all(np.asarray(three.energy_error) >= e_three)
    for f in ("s0", "psi_tip"):
        e_f = np.abs(np.asarray(getattr(two, f)) - exact[f])
        assert np.all(np.asarray(getattr(two, f + "_error")) >= e_f)
    assert two.n_segments == (16, 32) and three.n_segments == (8, 16, 32)
    assert np.all(np.asarray(two.converged)) and two.wall_time > 0.0
