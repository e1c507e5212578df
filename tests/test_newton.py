"""The structured Hessian (jaxhair.hessian) and the Newton minimiser (jaxhair.newton).

References: ``jax.hessian`` of :func:`jaxhair.discrete.energy` (dense, independent of the
structure), ``numpy.linalg`` solves and eigenvalues of that dense matrix, and the L-BFGS
minimiser of :mod:`jaxhair.minimise` (a different algorithm on the same energy).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import discrete as dd
from jaxhair import hessian as hs
from jaxhair import minimise as mm
from jaxhair import newton as nw
from jaxhair.params import HairParams, Scene, make_params

DEG = math.pi / 180.0

SCENES = {
    "P1": Scene("P1"),
    "P2": Scene("P2"),
    "P1 tilted": Scene("P1", tilted=True),
    "P1 3D": Scene("P1", three_d=True),
}


def _params(theta_deg, w, D=2.0, omega_deg=5.0, a_over_dy=0.1):
    return HairParams(
        theta=jnp.float64(theta_deg * DEG),
        w=jnp.float64(w),
        D=jnp.float64(D),
        omega=jnp.float64(omega_deg * DEG),
        a_over_dy=jnp.float64(a_over_dy),
    )


def _random_ys(mesh, n, seed):
    """Configurations with zeta inside [0, pi/2] and outside it (negative sin or cos: the signed
    square roots of the segment lengths) and curvatures of either sign."""
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(n, mesh.n_vars)) * 0.4
    y[:, 0] = rng.choice([0.7, -0.3, 1.9, 0.05], size=n)
    return jnp.asarray(y)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_structured_hessian_equals_jax_hessian(name):
    """Rules and one or three lower segments: the assembled structured Hessian equals the
    dense autodiff Hessian to rounding (measured <= 5e-15 relative; tolerance 1e-12), and
    solve_shifted equals a dense solve of the shifted, scaled matrix (measured <= 2e-15;
    tolerance 1e-10 relative: the solve's conditioning is ~N^2 in the node-angle variables)."""
    scene = SCENES[name]
    p = _params(100.0, 1.3)
    # every rule and both lower-mesh cases for P1; the other scenes change only traced numbers
    # (Omega, the Cassie angle) or the interface term (P2), so two rules suffice there
    rules = dd.RULES if name == "P1" else ("trapezoid", "exact")
    for rule in rules:
        for n1 in (1, 3) if name == "P1" else (3,):
            mesh = dd.Mesh(n_lower=n1, n_upper=7, rule=rule)

            @jax.jit
            def both(y, r, mesh=mesh):
                Hd = jax.hessian(lambda v: dd.energy(scene, p, mesh, v))(y)
                H = hs.structured_hessian(scene, p, mesh, y)
                x, _ = hs.solve_shifted(H, r, 0.3, mesh.n_lower, zeta_scale=p.w)
                return Hd, hs.dense(H), x

            ys = _random_ys(mesh, 4, seed=n1)
            rs = np.random.default_rng(7).normal(size=ys.shape)
            for y, r in zip(ys, rs, strict=True):
                Hd, Hs, x = (np.asarray(a) for a in both(y, jnp.asarray(r)))
                scale = np.max(np.abs(Hd))
                assert np.max(np.abs(Hs - Hd)) <= 1e-12 * scale, (rule, n1)
                dm = np.diag(np.r_[1.0 / float(p.w), np.ones(mesh.n_vars - 1)])
                xe = np.linalg.solve(dm @ Hd @ dm + 0.3 * np.eye(mesh.n_vars), r)
                assert np.max(np.abs(x - xe)) <= 1e-10 * np.max(np.abs(xe)), (rule, n1)


def test_structured_hessian_refuses_pressure():
    scene = Scene("P1", pressure=True)
    with pytest.raises(ValueError, match="scene.pressure"):
        hs.structured_hessian(scene, _params(100.0, 1.0), dd.mesh(8), jnp.zeros(9))
    with pytest.raises(ValueError, match="scene.pressure"):
        nw.minimise_newton(scene, make_params(100.0 * DEG, 1.0, 2.0, pressure=0.1), dd.mesh(8))


def test_inertia_matches_dense_eigenvalues():
    """inertia_ok (Sylvester on the tridiagonal congruent matrix, Haynsworth for the rank-two
    term, zeta's Schur complement) agrees with the sign of the smallest dense eigenvalue, on a
    mix of definite and indefinite configurations (both kinds must occur), every rule."""
    scene = Scene("P1")
    p = _params(100.0, 1.3)
    seen = set()
    for rule in dd.RULES:
        mesh = dd.Mesh(n_lower=2, n_upper=10, rule=rule)

        @jax.jit
        def verdicts(y, mesh=mesh):
            Hd = jax.hessian(lambda v: dd.energy(scene, p, mesh, v))(y)
            return jnp.linalg.eigvalsh(Hd)[0], nw.inertia_ok(
                hs.structured_hessian(scene, p, mesh, y), mesh.n_lower
            )

        ys = _random_ys(mesh, 24, seed=3) * jnp.r_[1.0, 0.2 * jnp.ones(mesh.n_vars - 1)]
        for y in ys:
            lam, ok = verdicts(y)
            if abs(float(lam)) < 1e-9:
                continue  # too close to singular for either verdict to mean anything
            assert bool(ok) == (float(lam) > 0), (rule, float(lam))
            seen.add(bool(ok))
    assert seen == {True, False}


@pytest.fixture(scope="module")
def p1_points():
    rng = np.random.default_rng(11)
    n = 24
    theta = rng.uniform(60.0, 120.0, n) * DEG
    w = rng.uniform(0.3, 3.0, n)
    p = make_params(theta, w, 2.0)
    return jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, float), (n,)), p)


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_newton_and_lbfgs_find_the_same_minima(state, p1_points):
    """Same energy, points, starts (straight hair at s0 = 0.5) and gradient tolerance 1e-9:
    where both solvers end in the same state, energies agree to 1e-12 and s0 to 1e-7 (both
    stop at |g| <= 1e-9; measured 3e-9 at N = 64). Where the states differ, both are minima
    of a multistable point (Newton's first step leaves the basin L-BFGS stays in): at most a
    quarter of the points, each converged with its second-order test passed. Newton's
    gradients reach 1e-9 in fewer evaluations on average (quadratic convergence)."""
    scene = Scene(state)
    mesh = dd.mesh(16)
    a = mm.minimise(scene, p1_points, mesh)
    b = nw.minimise_newton(scene, p1_points, mesh)
    assert np.all(np.asarray(a.converged)) and np.all(np.asarray(b.converged)), (
        mm.summary(a),
        mm.summary(b),
    )
    same = np.asarray(a.state) == np.asarray(b.state)
    assert np.mean(same) >= 0.75
    np.testing.assert_allclose(np.asarray(b.energy)[same], np.asarray(a.energy)[same], atol=1e-12)
    np.testing.assert_allclose(np.asarray(b.s0)[same], np.asarray(a.s0)[same], atol=1e-7)
    assert np.all(np.asarray(b.grad_norm) <= 1e-9) and np.all(np.asarray(b.stable))
    assert np.mean(np.asarray(b.evaluations)) < np.mean(np.asarray(a.evaluations))


def test_newton_loop_batch_and_no_recompile(p1_points):
    """Points solved one at a time (a batch of one, one compiled program) equal the same
    points in a batch; new values of the same batch size reuse the executable."""
    scene = Scene("P1")
    mesh = dd.mesh(16)
    sub = jax.tree.map(lambda a: a[:4], p1_points)
    batch = nw.minimise_newton(scene, sub, mesh)
    for i in range(4):
        one = nw.minimise_newton(scene, jax.tree.map(lambda a, i=i: a[i : i + 1], sub), mesh)
        assert int(one.state[0]) == int(batch.state[i])
        assert abs(float(one.energy[0]) - float(batch.energy[i])) < 1e-13
        assert int(one.evaluations[0]) == int(batch.evaluations[i])
    n0 = nw.TRACE_COUNT["newton"]
    again = nw.minimise_newton(scene, jax.tree.map(lambda a: a[4:8], p1_points), mesh)
    assert nw.TRACE_COUNT["newton"] == n0 and float(again.compile_time) == 0.0


def test_structured_check_rejects_an_indefinite_interior_point():
    """The result wiring: a point reported as converged (gradient norm set to 0) at an interior
    configuration whose dense Hessian has a negative eigenvalue is labelled NOT_MINIMUM with no
    state, and the same configuration with the check off keeps its P1 label."""
    scene = Scene("P1")
    mesh = dd.Mesh(n_lower=2, n_upper=10)
    p = _params(100.0, 1.3, omega_deg=0.0, a_over_dy=0.0)
    ys = _random_ys(mesh, 12, seed=3) * jnp.r_[1.0, 0.2 * jnp.ones(mesh.n_vars - 1)]
    hess = jax.jit(jax.vmap(jax.hessian(lambda v: dd.energy(scene, p, mesh, v))))
    lam = np.linalg.eigvalsh(np.asarray(hess(ys)))[:, 0]
    s0 = np.sin(np.asarray(ys[:, 0])) ** 2
    pick = np.flatnonzero((lam < -1e-6) & (s0 > 0.05) & (s0 < 0.95))
    assert pick.size, "no indefinite interior configuration among the samples"
    y = ys[pick[0]]
    raw = mm.RawSolution(y, dd.energy(scene, p, mesh, y), jnp.float64(0.0), 1, 1, 0)

    @jax.jit
    def finish(raw):
        return (
            nw._finish(scene, mesh, nw.NewtonOptions(), p, raw),
            nw._finish(scene, mesh, nw.NewtonOptions(hessian_check="none"), p, raw),
        )

    res, off = finish(raw)
    assert int(res.failure) == mm.NOT_MINIMUM and int(res.state) == mm.STATE_NONE
    assert not bool(res.stable)
    assert int(off.state) == mm.STATE_P1
