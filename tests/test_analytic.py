"""The analytic core against an independent discretisation, the paper's statements, and itself
under jit / vmap / grad."""

from __future__ import annotations

import math
from itertools import product as itertools_product

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import (
    assert_close,
    assert_loop_vmap_jit_agree,
    core_rows,
    observed_order,
    p1_tilted_equilibria,
)

import jaxhair as jh
from jaxhair import analytic as an

try:
    import reference_rod as ref
except ImportError:  # pragma: no cover - run from the repository root
    from tests import reference_rod as ref

DEG = math.pi / 180.0

# (state, s0, w, D, omega) points covering P1, P1 with tilt (both signs), P2, stiff and floppy.
# The cases of a scene share one compiled shape solve (scalar inputs); each costs a scipy
# reference minimisation (~1 s).
REFERENCE_CASES = [
    ("P1", 0.6, 1.5, 2.0, 0.0),
    ("P1", 0.2, 0.8, 2.0, 0.0),
    ("P1", 0.5, 1.0, 2.0, 5 * DEG),
    ("P1", 0.5, 1.0, 2.0, -5 * DEG),
    ("P1", 0.3, 3.0, 3.0, 0.0),
    ("P1", 0.8, 0.3, 1.0, 0.0),
    ("P2", 0.4, 2.0, 2.0, 0.0),
    ("P2", 0.1, 1.0, 2.0, 0.0),
    ("P2", 0.7, 2.5, 4.0, 0.0),
]


def _scene(state, omega):
    return jh.Scene(state, tilted=omega != 0.0)


@pytest.mark.parametrize("state,s0,w,D,omega", REFERENCE_CASES)
def test_free_energy_matches_independent_discretisation(state, s0, w, D, omega):
    """F(s0), alpha and psi_tip agree with a scipy-minimised fine discretisation (O(h^2), so
    Richardson-extrapolated from n = 128, 256). The extrapolated reference is accurate to about
    1e-10 here (its own convergence study, tests/test_reference_rod.py); 1e-8 leaves room."""
    theta = 100 * DEG
    coarse = ref.minimise_fixed_s0(state, s0, w, D, theta, omega=omega, n=128)
    fine = ref.minimise_fixed_s0(state, s0, w, D, theta, omega=omega, n=256)
    scene = _scene(state, omega)
    # w and s0 as arrays of shape (3,) (the point three times): the same compiled shape solve
    # and free energy as test_suspended_end_has_zero_energy's (a scalar call compiles its own)
    # (numpy-built: jnp.full of a Python float is weakly typed, another program)
    three = lambda x: jnp.asarray(np.full(3, x))  # noqa: E731
    p = jh.HairParams(theta=theta, w=three(w), D=D, omega=omega)
    sh = jh.shape_fixed_s0(scene, p, three(s0))
    assert np.all(np.asarray(sh.ok))
    F = np.asarray(jh.free_energy(scene, p, three(s0)))
    assert np.all(F == F[0]) and np.all(np.asarray(sh.alpha) == np.asarray(sh.alpha)[0])
    for name, exact in [
        ("energy", F[0]),
        ("alpha", sh.alpha[0]),
        ("psi_tip", sh.psi_tip[0]),
        ("psi0", sh.psi0[0]),
    ]:
        extrapolated = ref.richardson(coarse[name], fine[name])
        assert_close(exact, extrapolated, atol=1e-8, what=f"{name} at {state, s0, w, D, omega}")
        # and the unextrapolated error is the size of the discretisation error, not smaller
        assert abs(float(exact) - fine[name]) < 4 * abs(fine[name] - coarse[name]) + 1e-12


@pytest.mark.parametrize(
    "state,omega",
    [("P1", 0.0), ("P1", 5 * DEG), ("P2", 0.0)],
)
def test_suspended_end_has_zero_energy(state, omega):
    """At s0 = 1 the hair is straight, alpha = pi/2 and F = 0 (PHYSICS.md check). (s0 is passed
    as an array of the shape of w: the shape solve then compiles to the same program as in
    test_closed_form_geometry_matches_integrated_profile, which shares it.)"""
    scene = _scene(state, omega)
    p = jh.HairParams(theta=80 * DEG, w=jnp.array([0.2, 1.0, 3.0]), D=2.0, omega=omega)
    s0 = jnp.ones(3)
    sh = jh.shape_fixed_s0(scene, p, s0)
    assert_close(jh.free_energy(scene, p, s0), 0.0, atol=1e-14, what="F(1)")
    assert_close(sh.alpha, math.pi / 2, atol=1e-14, what="alpha(1)")
    assert_close(sh.psi_tip, omega, atol=1e-14, what="psi_tip(1)")
    assert_close(sh.k, math.cos((math.pi / 2 - omega) / 2), atol=1e-14, what="k(1)")


@pytest.mark.parametrize("state,omega", [("P1", 0.0), ("P1", 5 * DEG), ("P2", 0.0)])
def test_energy_derivative_is_young_force(state, omega):
    """dF/ds0 = cos(theta) - cos(theta_eq(s0)) (PHYSICS.md identity), by autodiff through the
    implicit root, at several s0: checks F, theta_eq and the implicit derivative together.
    (Forward mode, through tests/helpers.py's core_rows: all 14 points in one compiled program
    per scene, the one the finite-difference and critical-point tests use as well.)"""
    scene = _scene(state, omega)
    theta = 100 * DEG
    ws = (0.7, 1.6)
    s0 = np.linspace(0.05, 0.95, 7)
    rows = [(x, w, 2.0, omega, theta) for w in ws for x in s0]
    values, d_ds0 = core_rows(scene, rows)
    dF = d_ds0[:, 0].reshape(len(ws), s0.size)
    expected = (np.cos(theta) - np.cos(values[:, 1])).reshape(len(ws), s0.size)
    assert np.all(np.isfinite(expected))
    for i, w in enumerate(ws):
        assert_close(dF[i], expected[i], atol=1e-11, what=f"dF/ds0 at w={w}")


def test_gradients_match_finite_differences():
    """Jacobian of (F, theta_eq) in every numeric input (s0, w, D, omega, theta) agrees with
    central differences (h = 1e-6: truncation ~1e-12, rounding ~1e-10 in the quotient).
    The 10 neighbours x0 +- h e_i come from one batched call of tests/helpers.py's core_rows
    (the program test_energy_derivative_is_young_force compiles for this scene)."""
    scene = jh.Scene("P1", tilted=True)
    x0 = jnp.array([0.45, 1.3, 2.2, 0.07, 1.9])  # s0, w, D, omega, theta

    def outputs(x):
        p = jh.HairParams(theta=x[4], w=x[1], D=x[2], omega=x[3])
        return jnp.stack([jh.free_energy(scene, p, x[0]), jh.theta_eq(scene, p, x[0])])

    jac = jax.jacfwd(outputs)(x0)
    h = 1e-6
    steps = h * np.eye(5)
    values, _ = core_rows(scene, np.concatenate([np.asarray(x0) + steps, np.asarray(x0) - steps]))
    plus, minus = values[:5], values[5:]
    fd = ((plus - minus) / (2 * h)).T
    assert_close(jac, fd, rtol=1e-6, atol=1e-8, what="d(F, theta_eq)/d(s0, w, D, omega, theta)")
    assert abs(float(jac[1, 4])) == 0.0  # theta_eq does not depend on theta


def test_loop_vmap_jit_agree():
    scene = jh.Scene("P1", tilted=True)
    rng = np.random.default_rng(0)
    s0 = jnp.asarray(rng.uniform(0.05, 0.95, 6))
    w = jnp.asarray(rng.uniform(0.3, 3.0, 6))
    omega = jnp.asarray(rng.uniform(-0.1, 0.1, 6))

    def fun(s0_, w_, om_):
        p = jh.HairParams(theta=1.7, w=w_, D=2.0, omega=om_)
        sh = jh.shape_fixed_s0(scene, p, s0_)
        return sh.alpha, sh.psi_tip, jh.free_energy(scene, p, s0_)

    assert_loop_vmap_jit_agree(fun, (s0, w, omega))


def test_critical_point_is_where_fold_becomes_continuous():
    """w0 = sqrt(L/D) = 1/sqrt(2) for D = 2 (eq. criticalPoint): d theta_eq/d s0 at s0 = 1
    changes sign there, equal to 1/D - w^2 (eq. thetaPrime), and the P1 -> F fold leaves s0 = 1."""
    scene = jh.Scene("P1")
    theta_c, w_c, ok = jh.critical_point(scene, 2.0)
    assert bool(ok)
    assert_close(w_c, 1 / math.sqrt(2), atol=1e-9, what="w0")
    assert_close(theta_c, math.pi / 2, atol=1e-12, what="theta at critical point")
    assert_close(jh.critical_w(2.0), 1 / math.sqrt(2), atol=1e-15)
    # d theta_eq/d s0 at s0 = 1 for four w: one batched forward-mode call (core_rows).
    ws = np.array([0.4, 0.6, 0.9, 1.3])
    _, d_ds0 = core_rows(scene, [(1.0, w, 2.0, 0.0, math.pi / 2) for w in ws])
    slope = d_ds0[:, 1]
    assert_close(slope, 0.5 - ws**2, atol=1e-8, what=f"d theta_eq/d s0 at s0=1, w={ws}")
    fold = jh.fold_curve(scene, jnp.array([0.5, 0.70, 0.72, 0.8, 1.25]), 2.0)
    assert np.all(np.asarray(fold.valid))
    s0 = np.asarray(fold.s0)
    assert s0[0] == 1.0 and s0[1] == 1.0  # below w0 the maximum of theta_eq is the F end
    assert 0.8 < s0[2] < 1.0 and s0[3] < s0[2] and s0[4] < s0[3]  # continuous departure
    assert_close(fold.theta[:2], math.pi / 2, atol=1e-12)
    assert np.all(np.diff(np.asarray(fold.theta[1:])) > 0)  # P1 -> F moves to higher theta


def test_q1_never_stable():
    """The RHS of eq. depinExplicit decreases monotonically in theta for all lambda/D, so no
    Q1 state is stable (paper, Sec. Singlets)."""
    theta = jnp.linspace(2 * DEG, 89.5 * DEG, 80)
    for lam_over_D in (0.05, 0.2, 0.4, 0.6, 1.0):
        lam = jnp.full_like(theta, lam_over_D)
        rhs = jh.depinning_rhs(theta, lam)
        real = np.asarray(jnp.isfinite(rhs))
        slope = jax.vmap(jax.grad(jh.depinning_rhs))(theta, lam)
        assert real.sum() > 10
        assert np.all(np.asarray(slope)[real] < 0), f"not decreasing at lambda/D={lam_over_D}"


def test_depinning_closed_form_matches_generic_solution_and_ends_at_critical_point():
    """eq. depinExplicit (solved for w) equals the generic depinning curve solved from the
    shape equations, its s0 = 0 end is eq. cusp, and it ends at the critical point."""
    scene = jh.Scene("P1")
    curve = jh.depinning_curve(scene, jnp.array([0.0, 0.2, 0.5, 0.8, 0.95]), 2.0)
    assert np.all(np.asarray(curve.valid))
    closed = jh.depinning_w(curve.theta, 2.0)
    assert_close(closed, curve.w, rtol=1e-9, what="depinExplicit vs generic")
    theta_cusp, w_cusp = jh.cusp(2.0)
    assert_close(curve.theta[0], theta_cusp, atol=1e-9, what="cusp theta")
    assert_close(curve.w[0], w_cusp, atol=1e-9, what="cusp w")
    # Approaching 90 deg the depinning w tends to w0 like sqrt(90 deg - theta).
    deltas = np.array([1.0, 0.1, 0.01])
    gaps = np.abs(np.asarray(jh.depinning_w((90 - deltas) * DEG, 2.0)) - 1 / math.sqrt(2))
    assert abs(observed_order(gaps, 1 / deltas) - 0.5) < 0.1 and gaps[-1] < 0.015


# The P1 equilibria of three tests, from ONE batched jh.equilibria call (one compiled program;
# compiling it is what these tests cost). Rows (theta, w, D, omega). The scene is the tilted
# one for all: with omega = 0 it is the untilted P1 scene exactly (Scene.tilted only decides
# whether omega enters, jaxhair.params.root_angle).
_RIGID_THETAS = (91 * DEG, 93 * DEG, 94.5 * DEG)
_RIGID_WS = (0.02, 0.01)
_P1_EQ_ROWS = {
    **{("rigid", theta, w): (theta, w, 2.0, 5 * DEG) for theta in _RIGID_THETAS for w in _RIGID_WS},
    "free_s0": (math.pi / 2, 1.5, 2.0, 0.0),
    "pinned_barrier": (110 * DEG, 2.25, 2.0, 0.0),
    "depinned": (70 * DEG, 0.25, 2.0, 0.0),
}


@pytest.fixture(scope="module")
def p1_equilibria():
    """name -> the Equilibria of that row (numpy), from one call (tests/helpers.py's
    p1_tilted_equilibria: the program tests/test_dynamics.py uses too)."""
    rows = np.array(list(_P1_EQ_ROWS.values()))
    return dict(zip(_P1_EQ_ROWS, p1_tilted_equilibria(rows), strict=True))


def test_rigid_inclined_is_small_w_limit_of_p1_plus(p1_equilibria):
    """eq. rigidInclined is the w -> 0 limit of the P1+ equilibrium (90 < theta < 90 + Omega)."""
    omega, D = 5 * DEG, 2.0
    for theta in _RIGID_THETAS:
        expected = float(jh.rigid_inclined_s0(theta, D, omega))
        errs = []
        for w in _RIGID_WS:
            eq = p1_equilibria[("rigid", theta, w)]
            s0 = np.asarray(eq.s0)[np.asarray(eq.valid)]
            assert s0.size == 1
            errs.append(abs(s0[0] - expected))
        assert errs[1] < 1e-3 and errs[1] < 0.5 * errs[0], (theta, errs)


def test_cassie_angle_is_90_near_57_deg():
    """Fig. 8 parameters a = L/32, Dy = 4a: theta_C = 90 deg at theta_Y of about 57 deg."""
    theta_y = float(jh.young_from_cassie(math.pi / 2, 0.25))
    assert abs(theta_y / DEG - 57.0) < 0.5
    assert_close(jh.cassie_angle(theta_y, 0.25), math.pi / 2, atol=1e-12)
    t = np.linspace(0.1, 3.0, 7)
    cos_c = -1 + 0.5 * (np.sin(t) + (np.pi - t) * np.cos(t))
    cos_bar = 1 - 0.5 * (np.sin(t) - t * np.cos(t))
    assert_close(jnp.cos(jh.cassie_angle(t, 0.25)), cos_c, atol=1e-14)
    assert_close(jnp.cos(jh.anti_cassie_angle(t, 0.25)), cos_bar, atol=1e-14)
    assert_close(jh.young_from_anti_cassie(jh.anti_cassie_angle(t, 0.25), 0.25), t, atol=1e-10)


def test_equilibrium_matches_free_s0_discrete_minimum(p1_equilibria):
    """An interior analytic equilibrium that is stable agrees with the discrete minimum over s0."""
    eq = p1_equilibria["free_s0"]  # theta = 90 deg, w = 1.5, D = 2
    stable = np.asarray(eq.stable)
    assert stable.sum() == 1
    s0 = float(np.asarray(eq.s0)[stable][0])
    r1 = ref.minimise_free_s0("P1", 1.5, 2.0, math.pi / 2, n=128, s0_init=0.5)
    r2 = ref.minimise_free_s0("P1", 1.5, 2.0, math.pi / 2, n=256, s0_init=0.5)
    assert_close(s0, ref.richardson(r1["s0"], r2["s0"]), atol=1e-7, what="s0")
    energy = float(np.asarray(eq.energy)[stable][0])
    assert_close(energy, ref.richardson(r1["energy"], r2["energy"]), atol=1e-8, what="F")


def test_equilibria_classification_at_known_points(p1_equilibria):
    """theta = 110 deg, w = 2.25: an unstable maximum near s0 = 1 (the barrier) and a stable
    pinned P1 (Fig. 3b); theta = 70 deg, w = 0.25 is depinned (Fig. 3c, dotted)."""
    eq = p1_equilibria["pinned_barrier"]  # theta = 110 deg, w = 2.25, D = 2
    valid = np.asarray(eq.valid)
    assert valid.sum() == 2
    stable = np.asarray(eq.stable)[valid]
    s0 = np.asarray(eq.s0)[valid]
    assert stable.tolist() == [True, False] and s0[1] > s0[0]
    assert bool(np.asarray(eq.pinned)[valid][0])
    assert bool(eq.suspended_metastable)
    eq = p1_equilibria["depinned"]  # theta = 70 deg, w = 0.25, D = 2
    valid = np.asarray(eq.valid)
    assert valid.sum() == 1 and not bool(np.asarray(eq.pinned)[valid][0])
    assert not bool(eq.suspended_metastable)


def test_doublet_boundaries():
    """P2 -> U at theta = 90 deg for every w (theta_eq(0) = 90 deg, paper Sec. Doublets), the
    P2 shape does not depend on D, and U -> C lies below 90 deg."""
    scene = jh.Scene("P2")
    w = jnp.array([0.5, 1.0, 2.0, 3.0])
    unzip = jh.collapse_curve(scene, w, 2.0)
    assert_close(unzip.theta, math.pi / 2, atol=1e-12)
    # theta and s0 as arrays of the shape of w (the shape does not depend on theta): the same
    # compiled shape solve as unzip_collapse_curve's below
    theta, s0 = jnp.full_like(w, 2.0), jnp.full_like(w, 0.3)
    for D in (2.0, 5.0):
        sh = jh.shape_fixed_s0(scene, jh.HairParams(theta=theta, w=w, D=D), s0)
        assert_close(sh.psi_tip, jh.shape_fixed_s0(scene, jh.HairParams(theta, w, 3.0), s0).psi_tip)
    uc = jh.unzip_collapse_curve(scene, w)
    assert np.all(np.asarray(uc.valid)) and np.all(np.asarray(uc.theta) < math.pi / 2)
    assert np.all(np.diff(np.asarray(uc.theta)) < 0)  # floppier hairs hold U to lower theta
    fold = jh.fold_curve(scene, w, 2.0)
    assert np.all(np.asarray(fold.theta) > math.pi / 2)


def test_failures_are_flagged_not_nan():
    """No physical root (hairs too close for P1 at s0 = 0) comes back as a flag with a readable
    reason; w (1 - s0) = 50, once beyond float64's m (issue 14), is now solved (finite F)."""
    scene = jh.Scene("P1")
    sh = jh.shape_fixed_s0(scene, jh.HairParams(theta=1.0, w=2.0, D=0.2), 0.0)
    assert not bool(sh.ok) and int(sh.reason) & an.SHAPE_NO_ROOT
    assert "no physical root" in jh.shape_failure_reason(sh.reason)
    sh = jh.shape_fixed_s0(scene, jh.HairParams(theta=1.0, w=50.0, D=2.0), 0.0)
    assert bool(sh.ok) and int(sh.reason) == 0
    assert jh.shape_failure_reason(0) == "ok"
    assert np.isfinite(float(jh.free_energy(scene, jh.HairParams(1.0, 50.0, 2.0), 0.0)))


def test_state_energies():
    p = jh.HairParams(theta=100 * DEG, w=1.0, D=2.0)
    assert_close(jh.collapsed_energy(jh.Scene("P1"), p), -2 - math.cos(100 * DEG) * 4)
    assert_close(jh.suspended_energy(p), 0.0)
    u = jh.unzipped_energy(jh.Scene("P2"), p)
    f0 = jh.free_energy(jh.Scene("P2"), p, 0.0)
    assert_close(u, f0 - 1.0 * (1 + math.cos(100 * DEG)), atol=1e-14)


def test_make_params_validates_with_readable_errors():
    with pytest.raises(ValueError, match=r"theta = 4\.0 is outside the allowed range \(0, pi\)"):
        jh.make_params(4.0, 1.0, 2.0)
    with pytest.raises(ValueError, match="w = -1"):
        jh.make_params(1.0, [1.0, -1.0], 2.0)
    with pytest.raises(ValueError, match="D = nan"):
        jh.make_params(1.0, 1.0, float("nan"))
    with pytest.raises(ValueError, match="a_over_dy"):
        jh.make_params(1.0, 1.0, 2.0, a_over_dy=0.7, scene=jh.Scene("P1", three_d=True))
    with pytest.raises(ValueError, match="state must be one of"):
        jh.Scene("Q1")
    p = jh.make_params(1.0, [1.0, 2.0], 2.0)
    assert p.w.shape == (2,)


def test_buckling_threshold_solves_the_laplace_shape_equation():
    """At w = w_B the straight F state under Laplace pressure admits the buckled branch: eq.
    fullySuspendedLaplace with Omega = 0 and psi_tip -> 0 needs cn(w sqrt(2 sin beta) | 0) = 0."""
    beta = jh.laplace_beta(2.0, jnp.array([5.0, 20.0, 100.0]))
    assert_close(jnp.sin(beta), 2.0 / (2 * jnp.array([5.0, 20.0, 100.0])), rtol=1e-15)
    w_b = jh.buckling_w(beta)
    _, cn, _, _ = jh.ellipj(w_b * jnp.sqrt(2 * jnp.sin(beta)), 0.0)
    assert_close(cn, 0.0, atol=1e-15)
    _, cn_below, _, _ = jh.ellipj(0.9 * w_b * jnp.sqrt(2 * jnp.sin(beta)), 0.0)
    assert np.all(np.asarray(cn_below) > 0.1)


@pytest.mark.parametrize(
    "state,omega",
    [("P1", 0.0), ("P1", -5 * DEG), ("P2", 0.0)],
)
def test_closed_form_geometry_matches_integrated_profile(state, omega):
    """The closed-form contact and tip positions equal the trapezoid integral of the exact
    psi(s) (O(h^2) with 4001 nodes: ~1e-8), and for P1 the interface direction alpha is the
    direction of Lambda = D e_x - (r(1) - r(s0)): the shape closes geometrically."""
    scene = _scene(state, omega)
    p = jh.HairParams(theta=1.8, w=jnp.array([0.6, 1.4, 2.6]), D=2.0, omega=omega)
    s0 = jnp.array([0.7, 0.4, 0.15])
    geo = an.hair_geometry(scene, p, s0)
    s = jnp.linspace(0.0, 1.0, 4001)
    psi = jh.psi_profile(scene, p, s0, jnp.broadcast_to(s, (3, s.size)))
    x, z = jh.hair_curve(psi, jnp.broadcast_to(s, (3, s.size)))
    idx = np.rint(np.asarray(s0) * 4000).astype(int)
    assert_close(geo.x_tip, x[:, -1], atol=2e-7, what="x_tip")
    assert_close(geo.z_tip, z[:, -1], atol=2e-7, what="z_tip")
    assert_close(geo.x_s0, np.asarray(x)[np.arange(3), idx], atol=2e-7, what="x(s0)")
    assert_close(geo.z_s0, np.asarray(z)[np.arange(3), idx], atol=2e-7, what="z(s0)")
    if state == "P1":
        lam_x = 2.0 - (geo.x_tip - geo.x_s0)
        lam_z = -(geo.z_tip - geo.z_s0)
        alpha = jh.shape_fixed_s0(scene, p, s0).alpha
        assert_close(jnp.arctan2(lam_x, lam_z), alpha, atol=1e-12, what="alpha = dir(Lambda)")


def test_touching_doublet_is_flagged():
    """A doublet at small spacing whose facing tips would overlap is reported as touching and
    not as an equilibrium; at larger spacing the same state is valid (P2 does not depend on D)."""
    scene = jh.Scene("P2")
    # float64 scalar arrays, as tests/test_floppy.py passes them: the same compiled program
    # (shared through the persistent compilation cache)
    base = dict(theta=jnp.asarray(110 * DEG), w=jnp.asarray(2.5))
    wide = jh.equilibria(scene, jh.HairParams(D=jnp.asarray(3.0), **base))
    narrow = jh.equilibria(scene, jh.HairParams(D=jnp.asarray(0.3), **base))
    assert np.asarray(wide.valid).sum() >= 1 and not np.asarray(wide.touching).any()
    assert np.asarray(narrow.touching).any() and not np.asarray(narrow.valid).any()


def test_p1_tip_past_the_next_hair_is_flagged():
    """The P1 interface condition fixes only D cos(alpha), so a root can leave the tip at or
    beyond the next hair, D - int_{s0}^1 sin(psi) ds <= 0 (e.g. eq. cusp's configuration for
    D < 0.811). Such shapes carry SHAPE_CLEARANCE (with SHAPE_NO_ROOT: not a physical root),
    are not ok (theta_eq, F(s0) and equilibria are then NaN / invalid); the clearance sign is
    checked against an independent 4001-node trapezoid polyline of psi_profile (error ~1e-8;
    points with |clearance| < 1e-6 are not asserted)."""
    scene = jh.Scene("P1")
    Ds = np.array([0.5, 0.7, 0.8, 0.82, 1.0, 2.0])
    th_c, w_c = (np.asarray(x) for x in jh.cusp(jnp.asarray(Ds)))
    # cusp configurations (s0 = 0) plus a grid of interior contact points at small spacing
    grid = np.array(list(itertools_product((0.1, 0.4), (1.5, 3.0), (0.3, 0.6))))
    s0 = np.r_[np.zeros(Ds.size), grid[:, 0]]
    w = np.r_[w_c, grid[:, 1]]
    D = np.r_[Ds, grid[:, 2]]
    p = jh.HairParams(theta=1.0, w=jnp.asarray(w), D=jnp.asarray(D))
    sh = an.shape_fixed_s0(scene, p, jnp.asarray(s0))
    reason = np.asarray(sh.reason)
    s = jnp.linspace(0.0, 1.0, 4001)
    ss = jnp.broadcast_to(s, (s0.size, s.size))
    psi = jh.psi_profile(scene, p, jnp.asarray(s0), ss)
    x, _ = jh.hair_curve(psi, ss)
    i0 = np.rint(s0 * 4000).astype(int)
    clear = D - (np.asarray(x)[:, -1] - np.asarray(x)[np.arange(s0.size), i0])
    flagged = (reason & an.SHAPE_CLEARANCE) > 0
    solved = ~((reason & an.SHAPE_NO_ROOT) > 0) | flagged  # a root of the equations was found
    decided = solved & (np.abs(clear) > 1e-6)
    assert decided.sum() >= 8
    assert np.array_equal(flagged[decided], clear[decided] <= 0), (clear, reason)
    assert np.all(reason[flagged] & an.SHAPE_NO_ROOT) and not np.any(np.asarray(sh.ok)[flagged])
    # eq. cusp's own configuration: flagged exactly for D < 0.811 (clearance changes sign there)
    assert flagged[: Ds.size].tolist() == [True, True, True, False, False, False]
    assert "next hair" in jh.shape_failure_reason(int(reason[0]))
    assert np.all(np.isfinite(th_c))  # the closed form itself knows nothing of the clearance
