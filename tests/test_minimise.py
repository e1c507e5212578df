"""The batched minimiser (jaxhair.minimise) and the extrapolation in N (jaxhair.extrapolate):
convergence to the analytic core at second order, agreement with the independent reference,
end states, failure reporting, loop / vmap / jit agreement and compilation counts.

Compilation, not solving, is the cost of these tests (a few seconds per executable on 2 cores,
milliseconds per solve). The tests therefore share executables: the convergence solves
of all scenes and meshes form one compiled program (module fixture), and most other tests use
the batch shapes of a few cached ``minimise`` executables (P1 and P2 on ``SMALL``, batch 2).
"""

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

try:
    import reference_rod as ref
except ImportError:  # pragma: no cover - run from the repository root
    from tests import reference_rod as ref

DEG = math.pi / 180.0
# Three meshes: the least-squares slope over N = 16, 32, 64 (a factor 4 in h) measures the order
# (2.00 to three digits; a first-order error would give ~1), and N = 128 added ~1/4 of the
# fixture's compile time and its slowest solves (benchmarks/TESTSUITE.md, sixth pass).
NS = (16, 32, 64)
# Interior minima need no second-order test (the convergence solves).
INTERIOR = mm.SolverOptions(hessian_check="none")
# The mesh of the default-run tests other than convergence: with batch 2 and default options,
# one cached executable per state serves end states, failures, compile counts, batch shapes
# and the coarse level of the extrapolation test.
SMALL = dd.mesh(16)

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
CASES = ("P1", "P1-tilt", "P2", "P1-3D", "P2-3D")  # the four and the 3D doublet

# starting contact heights near the stable equilibria (any start in their basin would do);
# also the starts of the Newton solve for the exact equilibria
S0_START = {
    "P1": [0.29, 0.2],
    "P1-tilt": [0.23, 0.36],
    "P2": [0.11, 0.17],
    "P1-3D": [0.22, 0.16],
    "P2-3D": [0.18, 0.05],
}


def _params(scene, pts):
    """Batched HairParams, every leaf of shape (len(pts),)."""
    a = np.array(pts, float)
    p = make_params(a[:, 0] * DEG, a[:, 1], a[:, 2], a[:, 3] * DEG, a[:, 4], scene=scene)
    return jax.tree.map(lambda v: jnp.broadcast_to(v, (len(pts),)), p)


def _order(errors, n_upper):
    return -float(np.polyfit(np.log(n_upper), np.log(np.abs(errors)), 1)[0])


@partial(jax.jit, static_argnums=(0, 1))
def _solve_levels(scenes, ns, params, s0):
    """Discrete minima of every scene on every mesh N in ``ns``: one compiled program.

    The plain vmapped driver (same iterates as the work queue, a smaller program) from
    straight hairs at ``s0``. One program for 16 solves compiled in 35 s against 80 s for 16
    separate executables (measured on this loaded 2-core machine)."""
    out = []
    for scene, p, s in zip(scenes, params, s0, strict=True):
        per_mesh = []
        for n in ns:
            m = dd.mesh(n)
            y0 = jax.vmap(lambda q, t, m=m, sc=scene: dd.initial_guess(sc, q, m, t))(p, s)
            per_mesh.append(mm.minimise_batch(scene, p, m, y0, options=INTERIOR, queue=False))
        out.append(per_mesh)
    return out


def _exact_one(scene, p, s0):
    """Exact stable equilibrium of the analytic core next to ``s0``: Newton on theta_eq(s0) =
    theta (paper eq. young2DHair; the Cassie angle in 3D), then its exact energy
    (free_energy) and shape angles (shape_fixed_s0). Cheaper to compile than a full
    ``equilibria`` scan; the tests check that it converged to a stable root on the branch of
    the discrete minimum."""
    theta, _ = wetting_angles(scene, p)

    def residual(s):
        return an.theta_eq(scene, p, s) - theta

    def newton(_, s):
        val, slope = jax.jvp(residual, (s,), (jnp.ones_like(s),))
        return s - val / slope

    s0 = jax.lax.fori_loop(0, 8, newton, s0)
    val, slope = jax.jvp(residual, (s0,), (jnp.ones_like(s0),))
    sh = an.shape_fixed_s0(scene, p, s0)
    return {
        "s0": s0,
        "energy": an.free_energy(scene, p, s0),
        "alpha": sh.alpha,
        "psi_tip": sh.psi_tip,
        "residual": val,
        "slope": slope,
    }


@partial(jax.jit, static_argnums=0)
def _exact_all(scenes, params, s0):
    """:func:`_exact_one` for every scene, one compiled program (~2.5x cheaper than four)."""
    return [_exact_one(sc, p, s) for sc, p, s in zip(scenes, params, s0, strict=True)]


def _convergence_run(names):
    """{name: (levels coarse to fine, exact values)} for the named CONVERGENCE_CASES."""
    scenes = tuple(CONVERGENCE_CASES[n][0] for n in names)
    params = [_params(*CONVERGENCE_CASES[n]) for n in names]
    s0 = [jnp.asarray(S0_START[n]) for n in names]
    levels = _solve_levels(scenes, NS, params, s0)
    exact = _exact_all(scenes, params, s0)
    return {
        n: (levels[i], {k: np.asarray(v) for k, v in exact[i].items()}) for i, n in enumerate(names)
    }


@pytest.fixture(scope="module")
def convergence():
    """The convergence solves and exact values of every scene (one compiled program for the
    solves, one for the exact values; computed once per module)."""
    return _convergence_run(CASES)


def _check_convergence(name, results, exact):
    """Energy, s0, alpha and psi_tip of the discrete minimum converge to the exact solution
    of the analytic core at observed order 2 +- 0.3: the least-squares slope of log|error|
    against log(1/n_upper) over all of N = 16, 32, 64 (n_upper = N - 1; measured 2.00 to
    three digits, so 0.3 leaves room only for a different order, not for noise). The solver
    tolerance (|g| < 1e-9, i.e. ~1e-8 in y) is far below the N = 64 errors (~1e-5)."""
    scene, pts = CONVERGENCE_CASES[name]
    interior = mm.STATE_P1 if scene.state == "P1" else mm.STATE_P2
    for r in results:
        assert np.all(np.asarray(r.converged)), mm.summary(r)
        assert np.all(np.asarray(r.state) == interior), mm.summary(r)
    # the exact root: converged (theta_eq within rounding of theta), stable (eq.
    # stabilityYoung: d theta_eq/d s0 > 0) and on the branch the minimiser found
    assert np.all(np.abs(exact["residual"]) < 1e-12), exact["residual"]
    assert np.all(exact["slope"] > 0), exact["slope"]
    assert np.all(np.abs(exact["s0"] - np.asarray(results[-1].s0)) < 1e-3)
    n_upper = np.array(NS) - 1
    for f in ("energy", "s0", "alpha", "psi_tip"):
        e = np.array([np.asarray(getattr(r, f)) for r in results]) - exact[f]  # (levels, pts)
        if f == "alpha" and scene.state == "P2":  # alpha = pi/2 for the doublet (both codes)
            assert np.max(np.abs(e)) < 1e-14
            continue
        for j in range(e.shape[1]):
            order = _order(e[:, j], n_upper)
            assert abs(order - 2.0) < 0.3, (name, f, pts[j], order, e[:, j])
        # and small in absolute terms at N = 64 (measured <= 6.9e-5, s0 of the 3D scenes, the
        # largest; orders 1.997 to 2.004; the same bound held with 7x margin at N = 128)
        assert np.max(np.abs(e[-1])) < 1e-4, (name, f, e[-1])


@pytest.mark.parametrize("name", CASES)
def test_second_order_convergence_to_analytic_core(name, convergence):
    """P1, P1 with tilt (P1+ and P1-), P2 and the 3D mapping for the singlet and the doublet
    (see :func:`_check_convergence`)."""
    _check_convergence(name, *convergence[name])


def test_loop_vmap_jit_and_queue_agree():
    """The same points through (a) a Python loop of the jitted single-point solver, (b) its
    vmap under jit, (c) the work-queue batch driver (2 slots, so points are refilled) give
    the same minimisers: identical iterates up to rounding-order differences in fusion
    (energies to 1e-12, s0 to 1e-8 ~ |g| / curvature), the same evaluation counts for (a)
    and (b), and the same state labels."""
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
        assert bool(looped[i].converged), mm.summary(looped[i])
        for res in (vmapped, queued):
            assert int(res.state[i]) == int(looped[i].state)
            assert abs(float(res.energy[i]) - float(looped[i].energy)) < 1e-12
            assert abs(float(res.s0[i]) - float(looped[i].s0)) < 1e-8
        assert int(vmapped.evaluations[i]) == int(looped[i].evaluations)
    assert np.all(np.asarray(queued.grad_norm) <= 1e-9)
    # the loop covers interior and end states alike
    assert {mm.state_name(int(s)) for s in queued.state} >= {"P1", "F"}


def test_compiles_once_per_scene_mesh_and_batch_size():
    """New parameter values of the same batch size reuse the compiled executable (trace
    counter in the jitted core); a new batch size compiles once more, and only once."""
    scene = Scene("P1")
    p = lambda th: make_params(np.array(th) * DEG, 1.5, 2.0)  # noqa: E731
    mm.minimise(scene, p([95.0, 100.0]), SMALL)
    n0 = mm.TRACE_COUNT["minimise"]
    r = mm.minimise(scene, p([85.0, 120.0]), SMALL, s0=0.3)
    assert mm.TRACE_COUNT["minimise"] == n0 and float(r.compile_time) == 0.0
    r = mm.minimise(scene, p([85.0, 90.0, 120.0]), SMALL)
    assert mm.TRACE_COUNT["minimise"] == n0 + 1 and float(r.compile_time) > 0.0
    r = mm.minimise(scene, p([70.0, 90.0, 100.0]), SMALL, s0=np.array([0.2, 0.5, 0.8]))
    assert mm.TRACE_COUNT["minimise"] == n0 + 1 and float(r.compile_time) == 0.0
    assert np.all(np.asarray(r.converged))


# state -> (points (theta [deg], w, starting s0), expected end states); D = 2
END_CASES = {
    # hydrophobic and stiff: back to F; hydrophilic and floppy: s0 -> 0 (collapse)
    "P1": ([(110.0, 1.0, 0.9), (62.0, 2.4, 0.5)], [mm.STATE_F, mm.STATE_C]),
    # the doublet unzips below 90 deg; hydrophobic and stiff: F
    "P2": ([(80.0, 1.5, 0.5), (115.0, 0.5, 0.9)], [mm.STATE_U, mm.STATE_F]),
}


def _batch2(theta_deg, w, D=2.0):
    """HairParams with every leaf of shape (2,) (the shared executables' batch)."""
    p = make_params(np.asarray(theta_deg) * DEG, w, D)
    return jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, float), (2,)), p)


@partial(jax.jit, static_argnums=(0, 1))
def _second_order_tests(scene, mesh, params, y):
    """(exact Schur-complement test, Cholesky of the full Hessian) at every point: the two
    second-order tests of ``SolverOptions.hessian_check`` ("ends" and "all")."""

    def one(p, yy):
        return (
            mm._second_order(scene, p, mesh, yy, "ends")[1],
            mm._second_order(scene, p, mesh, yy, "all")[1],
        )

    return jax.vmap(one)(params, y)


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_end_states_are_detected(state):
    """s0 = 1 is reported as F, s0 = 0 as C (P1) or U (P2): reached at finite zeta in few
    iterations (not iterated towards forever), exactly at the end (s0 within 1e-12), and
    certified as minima by the exact Schur-complement test, which agrees with Cholesky of the
    full Hessian there."""
    scene = Scene(state)
    pts, expect = END_CASES[state]
    a = np.array(pts)
    p = _batch2(a[:, 0], a[:, 1])
    r = mm.minimise(scene, p, SMALL, s0=a[:, 2])
    assert list(np.asarray(r.state)) == expect, mm.summary(r)
    assert np.all(np.asarray(r.converged)) and np.all(np.asarray(r.stable))
    s0 = np.asarray(r.s0)
    assert np.all(np.minimum(s0, 1.0 - s0) < 1e-12), s0
    assert np.all(np.asarray(r.iterations) < 80)
    schur, chol = _second_order_tests(scene, SMALL, p, r.y)
    assert np.all(np.asarray(schur)) and np.all(np.asarray(chol))


def test_unstable_end_is_not_reported_as_equilibrium():
    """Starting exactly at F (always stationary) with theta < 90 deg, where F is unstable: the
    gradient vanishes, but the second-order test fails, so no state is reported (and F at
    theta > 90 deg is). The Cholesky test of the full Hessian gives the same verdicts."""
    scene = Scene("P1")
    p = _batch2([80.0, 100.0], 1.0)
    r = mm.minimise(scene, p, SMALL, s0=1.0)
    assert list(np.asarray(r.failure)) == [mm.NOT_MINIMUM, mm.OK]
    assert list(np.asarray(r.state)) == [mm.STATE_NONE, mm.STATE_F]
    assert list(np.asarray(r.converged)) == [False, True]
    assert float(r.grad_norm[0]) <= 1e-9  # stationary: only the second-order test rejects it
    schur, chol = _second_order_tests(scene, SMALL, p, r.y)
    assert list(np.asarray(schur)) == list(np.asarray(chol)) == [False, True]


def test_failures_are_flagged_not_raised():
    """A non-finite start, an exhausted iteration budget and overlapping doublet tips give
    failure codes (no exception inside jit), converged = False and no state, next to a
    healthy point of the same batch; every code has a readable reason. Non-finite parameters
    are refused on the host (ValueError naming them) before anything is traced."""
    scene = Scene("P1")
    p = _batch2([95.0, 95.0], 1.5)
    bad = HairParams(p.theta.at[0].set(jnp.nan), p.w, p.D, p.omega, p.a_over_dy)
    with pytest.raises(ValueError, match="theta = nan is outside the allowed range"):
        mm.minimise(scene, bad, SMALL)
    _, _, y0 = mm._batch_inputs(scene, p, SMALL, None, 0.5)
    r = mm.minimise(scene, p, SMALL, y0=y0.at[0, 1].set(jnp.nan))
    assert list(np.asarray(r.failure)) == [mm.NONFINITE, mm.OK]
    assert list(np.asarray(r.state)) == [mm.STATE_NONE, mm.STATE_P1]
    r = mm.minimise(scene, p, SMALL, options=mm.SolverOptions(max_iter=3))
    assert int(r.failure[1]) == mm.MAX_ITER
    assert not bool(r.converged[1]) and int(r.state[1]) == mm.STATE_NONE
    # D = 1: x_tip = 0.67 > D/2, the doublet tips overlap; D = 2: a valid doublet
    p2 = _batch2([100.0, 100.0], 2.0, np.array([1.0, 2.0]))
    r = mm.minimise(Scene("P2"), p2, SMALL, s0=0.3)
    assert list(np.asarray(r.failure)) == [mm.HAIRS_TOUCH, mm.OK]
    assert int(r.state[0]) == mm.STATE_NONE and bool(r.converged[1])
    for code in mm.FAILURES:  # the minimiser's codes (jaxhair.results: distinct bits)
        assert mm.failure_reason(code) and "unknown" not in mm.failure_reason(code)
    assert "unknown" in mm.failure_reason(99)
    assert [mm.state_name(c) for c in range(6)] == ["none", "P1", "P2", "F", "C", "U"]


def test_batch_shape_and_summary():
    """Batch shapes are kept in every field; summary counts states on the host."""
    scene = Scene("P1")
    th = np.array([[95.0], [110.0]]) * DEG  # batch shape (2, 1)
    r = mm.minimise(scene, make_params(th, 1.5, 2.0), SMALL)
    assert r.energy.shape == (2, 1) and r.psi.shape == (2, 1, 17) and r.y.shape == (2, 1, 17)
    assert np.all(np.asarray(r.converged))
    assert mm.summary(r) == "2 points: 1 P1, 1 F"
    assert float(r.wall_time) > 0.0


def test_richardson_is_exact_for_even_polynomials():
    """Neville extrapolation in h^2 reproduces a + b h^2 + c h^4 exactly from three levels and
    a + b h^2 from two, for non-nested mesh ratios."""
    h = np.array([1 / 15, 1 / 31, 1 / 63])
    vals = 0.3 + 2.0 * h**2 - 5.0 * h**4
    assert float(ex.richardson(vals, h)) == pytest.approx(0.3, abs=1e-15)
    assert float(ex.richardson(0.3 + 2.0 * h[1:] ** 2, h[1:])) == pytest.approx(0.3, abs=1e-15)


def test_extrapolation_gains_accuracy_and_estimates_error(convergence):
    """Two levels (N = 16, 32) cut the energy error against the exact solution (the analytic
    core, from the convergence fixture) by more than 100x (measured 1000-3000x). The error
    estimate of the unextrapolated value, |R_2 - R_1|, is within 1% of its true error (it
    misses only the O(h^4) remainder; measured 0.03-0.1%); that of the extrapolated value is
    an upper bound, for the energy, s0 and psi_tip (measured 10^3-10^5 x the true error:
    conservative, as the extrapolate module says). Each result carries its run time, its
    compile time and the result of every level."""
    scene, pts = CONVERGENCE_CASES["P1"]
    p = _params(scene, pts)
    exact = convergence["P1"][1]
    kw = dict(s0=np.array(S0_START["P1"]))  # default options: level N = 16 shares SMALL's
    plain = ex.solve(scene, p, 32, levels=2, extrapolate=False, **kw)
    two = ex.solve(scene, p, 32, levels=2, **kw)
    e_plain = np.abs(np.asarray(plain.energy) - exact["energy"])
    e_two = np.abs(np.asarray(two.energy) - exact["energy"])
    assert np.all(e_two < e_plain / 100)
    np.testing.assert_allclose(np.asarray(plain.energy_error), e_plain, rtol=0.01)
    assert np.all(np.asarray(two.energy_error) >= e_two)
    for f in ("s0", "psi_tip"):
        e_f = np.abs(np.asarray(getattr(two, f)) - exact[f])
        assert np.all(np.asarray(getattr(two, f + "_error")) >= e_f), f
    assert two.n_segments == (16, 32) and len(two.levels) == 2
    assert np.all(np.asarray(two.converged)) and np.all(np.asarray(two.state) == mm.STATE_P1)
    assert two.wall_time > 0.0 and two.compile_time >= 0.0
    assert all(float(lv.wall_time) > 0.0 for lv in two.levels)


# ---------------------------------------------------------------- cross-checks


def test_three_level_extrapolation(convergence):
    """Three levels (N = 8, 16, 32) are more accurate than two, and their error estimate
    still bounds the true error."""
    scene, pts = CONVERGENCE_CASES["P1"]
    p = _params(scene, pts)
    exact = convergence["P1"][1]
    kw = dict(s0=np.array(S0_START["P1"]))
    two = ex.solve(scene, p, 32, levels=2, **kw)
    three = ex.solve(scene, p, 32, levels=3, **kw)
    e_two = np.abs(np.asarray(two.energy) - exact["energy"])
    e_three = np.abs(np.asarray(three.energy) - exact["energy"])
    assert np.all(e_three < e_two)
    assert np.all(np.asarray(three.energy_error) >= e_three)
    assert three.n_segments == (8, 16, 32)


def test_hessian_check_all_option():
    """``hessian_check="all"`` (Cholesky inside the solver) gives the verdicts of the default
    "ends" test: end states certified, the unstable F at theta < 90 deg rejected. P1 only
    (one more executable): its end cases reach both ends and the rejected F; the option's code
    path does not depend on the scene, and the two tests' agreement on the P2 end states is
    checked by test_end_states_are_detected[P2] (Cholesky of the full Hessian there)."""
    scene = Scene("P1")
    pts, expect = END_CASES["P1"]
    a = np.array(pts)
    opts = mm.SolverOptions(hessian_check="all")
    r = mm.minimise(scene, _batch2(a[:, 0], a[:, 1]), SMALL, s0=a[:, 2], options=opts)
    assert list(np.asarray(r.state)) == expect and np.all(np.asarray(r.stable))
    r = mm.minimise(scene, _batch2([80.0, 100.0], 1.0), SMALL, s0=1.0, options=opts)
    assert list(np.asarray(r.failure)) == [mm.NOT_MINIMUM, mm.OK]


REF_CASES = [("P1", 95.0, 1.5, 5.0), ("P2", 100.0, 1.5, 0.0)]
REF_N = 16
REF_MESH = dd.Mesh(REF_N // 2, REF_N // 2, "trapezoid")
# The lower-segment test: its n_lower = 1 solve is the convergence fixture's P1-tilt level
# N = 32 (dd.mesh(32) is Mesh(1, 31): same scene, options and straight starts), so only the
# n_lower = 4 mesh is solved here.
LOWER_NAME = "P1-tilt"
LOWER_MESH = dd.Mesh(4, 31)
assert dd.mesh(32) == dd.Mesh(1, 31) and 32 in NS


@jax.jit
def _reference_and_lower_solves(ref_params, lower_params, lower_s0):
    """The solves of the two tests below in one compiled program (compilation dominates; see
    _solve_levels): each reference case on REF_MESH from the straight hair at s0 = 0.3 with the
    default options (what ``minimise(..., s0=0.3)`` runs), and the P1-tilt convergence points on
    LOWER_MESH (INTERIOR options, the convergence fixture's straight starts)."""
    ref_out = []
    for (state, _, _, om), p in zip(REF_CASES, ref_params, strict=True):
        scene = Scene(state, tilted=om != 0.0)
        y0 = dd.initial_guess(scene, jax.tree.map(lambda a: a[0], p), REF_MESH, 0.3)[None]
        ref_out.append(mm.minimise_batch(scene, p, REF_MESH, y0))
    scene = CONVERGENCE_CASES[LOWER_NAME][0]
    m = LOWER_MESH
    y0 = jax.vmap(lambda q, t: dd.initial_guess(scene, q, m, t))(lower_params, lower_s0)
    return ref_out, mm.minimise_batch(scene, lower_params, m, y0, options=INTERIOR)


@pytest.fixture(scope="module")
def reference_and_lower():
    ref_params = []
    for state, th, w, om in REF_CASES:
        scene = Scene(state, tilted=om != 0.0)
        p = make_params(th * DEG, w, 2.0, om * DEG, scene=scene)
        ref_params.append(jax.tree.map(lambda a: jnp.reshape(jnp.asarray(a, float), (1,)), p))
    lower = _params(*CONVERGENCE_CASES[LOWER_NAME])
    return _reference_and_lower_solves(ref_params, lower, jnp.asarray(S0_START[LOWER_NAME]))


def test_matches_reference_free_s0_minimisation(reference_and_lower):
    """Against the independent numpy/scipy reference on the same discretisation (n/2 segments
    each side of s0, trapezoid rule), minimising over s0 too: energies agree to 1e-11 and s0 to
    1e-7 (the reference brackets dE/ds0 = 0 to xtol 1e-13; our s0 error is ~|g|/curvature)."""
    for (state, th, w, om), ours in zip(REF_CASES, reference_and_lower[0], strict=True):
        rsol = ref.minimise_free_s0(state, w, 2.0, th * DEG, om * DEG, n=REF_N, s0_init=0.3)
        assert bool(ours.converged[0])
        assert abs(float(ours.energy[0]) - rsol["energy"]) < 1e-11, (state, om)
        assert abs(float(ours.s0[0]) - rsol["s0"]) < 1e-7, (state, om)
        assert abs(float(ours.psi_tip[0]) - rsol["psi_tip"]) < 1e-7


def test_lower_segments_are_exact(reference_and_lower, convergence):
    """The lower segments only enter the bending term, so the minimum does not depend on how
    many there are: n_lower = 1 and n_lower = 4 (31 upper segments each) give the same energy,
    s0 and tip angle, at a P1+ and a P1- point of the tilted scene."""
    a = convergence[LOWER_NAME][0][NS.index(32)]
    b = reference_and_lower[1]
    assert a.psi.shape[-1] == 33 and b.psi.shape[-1] == 36  # n_lower = 1 and 4, n_upper = 31
    assert np.all(np.asarray(a.converged)) and np.all(np.asarray(b.converged))
    np.testing.assert_allclose(a.energy, b.energy, atol=1e-13)
    np.testing.assert_allclose(a.s0, b.s0, atol=1e-8)
    np.testing.assert_allclose(a.psi_tip, b.psi_tip, atol=1e-8)
    lower = np.asarray(b.psi)[:, :5]  # linear in s below s0
    np.testing.assert_allclose(np.diff(lower, 2, axis=1), 0.0, atol=1e-9)


@partial(jax.jit, static_argnums=0)
def _profile_starts(scene, params, s0):
    """Starts from the exact fixed-s0 profile (analytic.psi_profile) at every point of the batch:
    one compiled call (eagerly, the elliptic profile dispatched op by op, ~10 s per point)."""

    def one(p, s):
        return dd.initial_guess(scene, p, SMALL, s, partial(an.psi_profile, scene, p, s))

    return jax.vmap(one)(params, s0)


def test_warm_start_from_analytic_profile():
    """A start from the exact fixed-s0 profile (analytic.psi_profile at the s0 of the minimum)
    converges to the same minimum as the straight start, with fewer evaluations."""
    scene = Scene("P1")
    # two points on SMALL: the batch-2 executable that the other tests compiled serves both solves
    pb = _batch2([95.0, 80.0], [1.5, 1.2])
    cold = mm.minimise(scene, pb, SMALL)
    y0 = _profile_starts(scene, pb, cold.s0)
    warm = mm.minimise(scene, pb, SMALL, y0)
    assert np.all(np.asarray(warm.converged)) and np.all(np.asarray(cold.converged))
    assert np.all(np.asarray(cold.state) == mm.STATE_P1)
    np.testing.assert_allclose(warm.energy, cold.energy, rtol=0, atol=1e-12)
    assert np.all(np.asarray(warm.evaluations) < np.asarray(cold.evaluations))
