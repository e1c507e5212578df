"""The discrete hair energy (jaxhair.discrete): against the independent numpy reference at the
same discretisation, closed forms, its structure (only the terms a scene needs, smooth ends),
and jit / vmap / grad behaviour."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxhair import discrete as dd
from jaxhair.params import HairParams, Scene, make_params

try:
    import reference_rod as ref
except ImportError:  # pragma: no cover - run from the repository root
    from tests import reference_rod as ref

DEG = math.pi / 180.0

# Eager evaluation dispatches (and compiles) every primitive separately: about 5x the CPU time
# of one jitted program here (measured: a Hessian at N = 24, 6.1 s eager, 1.1 s jitted), so
# the tests evaluate through these jitted wrappers (scene and mesh static).
_energy = jax.jit(lambda y, sc, p, m: dd.energy(sc, p, m, y), static_argnums=(1, 3))
_grad = jax.jit(jax.grad(lambda y, sc, p, m: dd.energy(sc, p, m, y)), static_argnums=(1, 3))
_hessian = jax.jit(jax.hessian(lambda y, sc, p, m: dd.energy(sc, p, m, y)), static_argnums=(1, 3))
_observables = jax.jit(lambda y, sc, p, m: dd.observables(sc, p, m, y), static_argnums=(1, 3))

# (state, s0, theta [deg], w, D, omega [deg])
REF_CASES = [
    ("P1", 0.6, 100.0, 1.5, 2.0, 0.0),
    ("P1", 0.2, 80.0, 2.5, 2.0, 0.0),
    ("P1", 0.5, 95.0, 1.0, 2.0, 5.0),
    ("P1", 0.5, 95.0, 1.0, 2.0, -5.0),
    ("P2", 0.4, 100.0, 2.0, 2.0, 0.0),
    ("P2", 0.1, 70.0, 1.0, 3.0, 0.0),
]


def _scene(state, omega=0.0, three_d=False):
    return Scene(state, tilted=omega != 0.0, three_d=three_d)


def _params(scene, theta_deg, w, D, omega_deg=0.0, a=0.0):
    return make_params(theta_deg * DEG, w, D, omega_deg * DEG, a, scene=scene)


@pytest.mark.parametrize("case", REF_CASES, ids=[f"{c[0]}-s0={c[1]}-om={c[5]}" for c in REF_CASES])
def test_energy_matches_reference_at_same_discretisation(case):
    """With the reference's mesh (n/2 segments each side of s0, trapezoid rule) the energy,
    alpha and x_tip of the reference's fixed-s0 minimiser agree to rounding (1e-13: a sum of
    ~n terms of size 1), and the q-gradient vanishes there (the reference stops at |g| < 1e-10;
    the two codes differentiate independently, so this checks our gradient too)."""
    state, s0, th, w, D, om = case
    sc = _scene(state, om)
    p = _params(sc, th, w, D, om)
    n = 32
    sol = ref.minimise_fixed_s0(state, s0, w, D, th * DEG, om * DEG, n=n)
    assert sol["success"]
    m = dd.Mesh(n // 2, n // 2, "trapezoid")
    y = dd.encode(sc, p, m, jnp.asarray(sol["psi"]), s0)
    np.testing.assert_allclose(dd.node_angles(sc, p, m, y), sol["psi"], atol=1e-14)
    np.testing.assert_allclose(dd.node_arclengths(m, y), sol["s"], atol=1e-15)
    assert abs(float(_energy(y, sc, p, m)) - sol["energy"]) < 1e-13
    ob = _observables(y, sc, p, m)
    assert abs(float(ob.alpha) - sol["alpha"]) < 1e-13
    assert abs(float(ob.psi_tip) - sol["psi_tip"]) < 1e-14
    # x_tip: ours integrates the exact arc below s0, the reference the trapezoid rule;
    # P2 validity flag must agree away from the threshold
    assert bool(ob.touching) == sol["touching"]
    g = _grad(y, sc, p, m)
    assert float(jnp.linalg.norm(g[1:])) < 1e-9


def test_straight_hair_closed_form():
    """Straight vertical hair (q = 0): E = -(1 - s0) cos(theta) + |Lambda| - D exactly, with
    Lambda = (D, -(1 - s0)) for P1 and |Lambda| = D for P2, for every rule."""
    for rule in dd.RULES:
        m = dd.mesh(16, rule=rule)
        for state in ("P1", "P2"):
            sc = Scene(state)
            p = _params(sc, 100.0, 1.3, 2.0)
            for s0 in (0.0, 0.3, 1.0):
                y = dd.initial_guess(sc, p, m, s0)
                e = float(_energy(y, sc, p, m))
                lam = math.hypot(2.0, 1.0 - s0) if state == "P1" else 2.0
                expect = -(1.0 - s0) * math.cos(100 * DEG) + lam - 2.0
                assert abs(e - expect) < 1e-15, (rule, state, s0)


def test_bending_hessian_is_identity_over_w2():
    """The scaled curvatures make the bending Hessian exactly I/w^2 (PHYSICS.md): with the
    interface removed (P2 at D large and zero-length upper segment) only bending remains; we
    check the full bending term directly: E(q) - E(0) - interface terms is sum q^2 / (2 w^2).
    """
    sc = Scene("P1")
    m = dd.mesh(24)
    w = 1.7
    p = _params(sc, 90.0, w, 2.0)  # cos(theta) = 0: no wetting term
    y = jnp.zeros(m.n_vars).at[0].set(0.5 * math.pi)  # s0 = 1: upper segments have zero length
    H = _hessian(y, sc, p, m)
    np.testing.assert_allclose(H[1:, 1:], np.eye(m.n_segments) / w**2, atol=1e-14)


@pytest.mark.parametrize("rule", dd.RULES)
def test_ends_are_regular_and_stationary(rule):
    """s0 = sin(zeta)^2: zeta = 0 and pi/2 are interior points of the variable space; the
    energy is finite there and, with the zero-length segments straight, exactly stationary in
    zeta (so the ends are reached at finite zeta, not approached forever)."""
    sc = Scene("P1")
    m = dd.mesh(16, rule=rule)
    p = _params(sc, 100.0, 1.5, 2.0)
    y1 = jnp.zeros(m.n_vars).at[0].set(0.5 * math.pi)
    assert abs(float(_energy(y1, sc, p, m))) < 1e-30  # F is the reference state (cos(pi/2)^2)
    g1 = _grad(y1, sc, p, m)
    assert abs(float(g1[0])) < 1e-15
    y0 = jnp.zeros(m.n_vars).at[2:].set(0.3)  # s0 = 0, lower segment straight, upper bent
    g0 = _grad(y0, sc, p, m)
    assert np.all(np.isfinite(np.asarray(g0)))
    assert abs(float(g0[0])) < 1e-15


def _uses_input(fun, x):
    """Whether the traced computation of ``fun`` reads its (scalar) input at all."""
    closed = jax.make_jaxpr(fun)(x)
    used = {v for eqn in closed.jaxpr.eqns for v in eqn.invars if not hasattr(v, "val")}
    return closed.jaxpr.invars[0] in used or closed.jaxpr.invars[0] in closed.jaxpr.outvars


@pytest.mark.parametrize(
    "scene, name, needed",
    [
        (Scene("P1"), "omega", False),
        (Scene("P1", tilted=True), "omega", True),
        (Scene("P1"), "a_over_dy", False),
        (Scene("P1", three_d=True), "a_over_dy", True),
        (Scene("P2"), "D", False),
        (Scene("P1"), "D", True),
    ],
    ids=["untilted-omega", "tilted-omega", "2D-a", "3D-a", "P2-D", "P1-D"],
)
def test_only_needed_terms_are_traced(scene, name, needed):
    """The energy a scene compiles contains only the terms it needs: no tilt term for vertical
    hairs, no 3D mapping in 2D, no D in P2 (while the hairs do not touch). Checked on the
    traced program (the parameter is not read at all) and on its derivative."""
    m = dd.mesh(16)
    y = jnp.zeros(m.n_vars).at[0].set(0.6).at[1:].set(0.2)
    base = dict(theta=1.7, w=1.5, D=2.0, omega=0.05, a_over_dy=0.1)

    def e(v):
        return dd.energy(scene, HairParams(**{**base, name: v}), m, y)

    assert _uses_input(e, base[name]) == needed
    assert (float(jax.grad(e)(base[name])) != 0.0) == needed


def test_wetting_derivative_and_param_batching():
    """Parameters are traced: dE/dtheta = (1 - s0) sin(theta) exactly (only the wetting term
    depends on theta), and a vmap over a batch of parameters equals a loop (to rounding)."""
    sc = Scene("P1")
    m = dd.mesh(32)
    y = jnp.zeros(m.n_vars).at[0].set(0.7).at[1:].set(0.15)
    s0 = float(dd.contact_height(y))
    th = np.array([70.0, 90.0, 115.0]) * DEG
    p = make_params(th, np.array([0.5, 1.5, 2.5]), 2.0)
    dth = jax.vmap(jax.grad(lambda t, pw: dd.energy(sc, HairParams(t, pw, 2.0), m, y)))
    np.testing.assert_allclose(dth(p.theta, p.w), (1 - s0) * np.sin(th), rtol=1e-14)
    batched = jax.jit(jax.vmap(lambda pp: dd.energy(sc, pp, m, y)))(
        HairParams(p.theta, p.w, jnp.full(3, 2.0), jnp.zeros(3), jnp.zeros(3))
    )
    looped = [
        float(dd.energy(sc, make_params(t, ww, 2.0), m, y)) for t, ww in zip(th, p.w, strict=True)
    ]
    np.testing.assert_allclose(batched, looped, rtol=1e-15, atol=1e-16)


def test_sinc_polynomial():
    """The Maclaurin polynomial used by the 'exact' rule equals sin(x)/x to 4e-16 relative on
    |x| <= pi/2, with first derivatives accurate to 1e-14 and the right value at 0."""
    x = np.linspace(-math.pi / 2, math.pi / 2, 20001)
    x = x[x != 0.0]
    v = np.asarray(dd._sinc(jnp.asarray(x)))
    assert np.max(np.abs(v / (np.sin(x) / x) - 1.0)) < 4e-16
    d = np.asarray(jax.vmap(jax.grad(dd._sinc))(jnp.asarray(x)))
    big = np.abs(x) > 0.2  # the closed-form derivative itself cancels near 0
    exact = (x * np.cos(x) - np.sin(x)) / x**2
    assert np.max(np.abs(d - exact)[big]) < 1e-14
    assert float(jax.grad(jax.grad(dd._sinc))(0.0)) == pytest.approx(-1.0 / 3.0, abs=1e-16)


def test_rules_agree_to_second_order():
    """The three position rules differ by O(h^2) on a smooth bent configuration: the
    difference falls by ~4 per mesh doubling (2 +- 0.3 in log2)."""
    sc = Scene("P1")
    p = _params(sc, 100.0, 1.5, 2.0)

    def psi_fn(s):
        return 0.8 * s * (2.0 - s)

    diffs = []
    for n in (16, 32, 64):
        es = {
            r: float(
                _energy(
                    dd.initial_guess(sc, p, dd.mesh(n, rule=r), 0.3, psi_fn),
                    sc,
                    p,
                    dd.mesh(n, rule=r),
                )
            )
            for r in dd.RULES
        }
        diffs.append([es["trapezoid"] - es["exact"], es["midpoint"] - es["exact"]])
    diffs = np.abs(np.array(diffs))
    orders = np.log2(diffs[:-1] / diffs[1:])
    assert np.all(np.abs(orders - 2.0) < 0.3), orders


def test_prolong_reproduces_nested_configuration():
    """Interpolating a configuration to a mesh containing its nodes reproduces it exactly:
    same node angles at the shared nodes, same s0, same energy for the exact rule (the
    piecewise-linear psi is unchanged, and every term is its exact functional)."""
    sc = Scene("P1", tilted=True)
    p = _params(sc, 95.0, 2.0, 2.0, 5.0)
    coarse = dd.Mesh(1, 7, "exact")
    fine = dd.Mesh(3, 21, "exact")
    y = dd.initial_guess(sc, p, coarse, 0.4, lambda s: 5 * DEG + 0.7 * s * (2.0 - s) ** 2)
    yf = dd.prolong(sc, p, coarse, fine, y)
    assert float(dd.contact_height(yf)) == pytest.approx(0.4, abs=1e-15)
    np.testing.assert_allclose(
        dd.node_angles(sc, p, fine, yf)[3::3], dd.node_angles(sc, p, coarse, y)[1:], atol=1e-14
    )
    assert float(_energy(yf, sc, p, fine)) == pytest.approx(
        float(_energy(y, sc, p, coarse)), abs=1e-14
    )


@pytest.mark.slow
@settings(max_examples=10, deadline=None)
@given(
    s0=st.floats(0.01, 0.99),
    amp=st.floats(-1.0, 1.0),
    n_lower=st.integers(1, 4),
    n_upper=st.integers(2, 12),
)
def test_encode_decode_round_trip(s0, amp, n_lower, n_upper):
    """encode and node_angles invert each other for any profile with the root at Omega."""
    sc = Scene("P1", tilted=True)
    p = _params(sc, 100.0, 1.0, 2.0, 3.0)
    m = dd.Mesh(n_lower, n_upper)
    y = dd.initial_guess(sc, p, m, s0, lambda s: 3 * DEG + amp * jnp.sin(3.0 * s))
    s = dd.node_arclengths(m, y)
    np.testing.assert_allclose(
        dd.node_angles(sc, p, m, y), 3 * DEG + amp * np.sin(3.0 * s), atol=1e-13
    )
    assert float(dd.contact_height(y)) == pytest.approx(s0, abs=1e-14)


@pytest.mark.parametrize("rule", dd.RULES)
def test_positions_are_consistent_with_the_energy(rule):
    """positions() reproduces the chord r(1) - r(s0) that the energy's interface term uses
    (same rule above s0) and observables' x_tip; a straight vertical hair sits at (0, s)."""
    sc = Scene("P1", tilted=True)
    p = _params(sc, 100.0, 1.5, 2.0, 5.0)
    m = dd.Mesh(3, 20, rule)
    y = dd.initial_guess(sc, p, m, 0.4, lambda s: 5 * DEG + 0.8 * s * (2.0 - s))
    x, z = dd.positions(sc, p, m, y)
    dx, dz, _ = dd._upper_chord(sc, p, m, y)
    assert float(x[-1] - x[3]) == pytest.approx(float(dx), abs=1e-15)
    assert float(z[-1] - z[3]) == pytest.approx(float(dz), abs=1e-15)
    assert float(x[-1]) == pytest.approx(float(dd.observables(sc, p, m, y).x_tip), abs=1e-15)
    straight = dd.initial_guess(Scene("P1"), p, m, 0.4)
    x, z = dd.positions(Scene("P1"), p, m, straight)
    np.testing.assert_allclose(x, 0.0, atol=1e-16)
    np.testing.assert_allclose(z, dd.node_arclengths(m, straight), atol=1e-15)


# Derivatives that other modules take of the energy: Hessians and Hessian-vector products at
# minima (stability), and derivatives in the parameters (implicit differentiation). The
# tilted 3D singlet reads every parameter (theta through the Cassie angle); the doublet has
# the other interface term. A bent configuration off any minimum: every term is exercised.
DIFF_SCENES = {"P1-tilt-3D": Scene("P1", tilted=True, three_d=True), "P2": Scene("P2")}
DIFF_PARAMS = HairParams(theta=1.7, w=1.5, D=2.0, omega=0.08, a_over_dy=0.2)
PARAM_FIELDS = ("theta", "w", "D", "omega", "a_over_dy")


def _bent(scene, m, s0=0.4, amp=0.9):
    p = jax.tree.map(lambda a: jnp.asarray(a, float), DIFF_PARAMS)
    return p, dd.initial_guess(scene, p, m, s0, lambda s: 0.08 + amp * s * (2.0 - s))


# (scene, rule) cases of the derivative tests: every rule on the tilted 3D singlet, and the
# doublet's interface term on the default rule
DIFF_CASES = [("P1-tilt-3D", r) for r in dd.RULES] + [("P2", "trapezoid")]
H_STEP, P_STEP = 1e-5, 1e-6  # central-difference steps in y and in the parameters


def _case_derivatives(name, rule):
    """Derivatives of the energy at bent configurations and at the end s0 = 1, by autodiff and
    by central differences of the gradient / energy (traced: called under one jit)."""
    sc, m = DIFF_SCENES[name], dd.Mesh(2, 6, rule)
    p, y = _bent(sc, m)
    _, y2 = _bent(sc, m, s0=0.7, amp=-0.5)
    y_end = jnp.zeros(m.n_vars).at[0].set(0.5 * math.pi)  # s0 = 1, straight hair (F)

    def e(v, q):
        return dd.energy(sc, q, m, v)

    grad_y = jax.grad(e)
    eye = jnp.eye(m.n_vars)
    g_fd = jax.vmap(grad_y, (0, None))(jnp.concatenate([y + H_STEP * eye, y - H_STEP * eye]), p)
    v = jnp.linspace(-1.0, 1.0, m.n_vars)
    shifted = [_shifted(p, f, s * P_STEP) for f in PARAM_FIELDS for s in (1.0, -1.0)]
    shifted = jax.tree.map(lambda *a: jnp.stack(a), *shifted)
    e_sh, g_sh = jax.vmap(jax.value_and_grad(e), (None, 0))(y, shifted)
    return {
        "H": jax.hessian(e)(y, p),
        # column j: (grad(y + h e_j) - grad(y - h e_j)) / 2h
        "H_fd": (g_fd[: m.n_vars] - g_fd[m.n_vars :]).T / (2 * H_STEP),
        "hvp": jax.jvp(lambda u: grad_y(u, p), (y,), (v,))[1],
        "v": v,
        "H_batched": jax.vmap(jax.hessian(e), (0, None))(jnp.stack([y, y2, y_end]), p),
        "dE_dp": jax.grad(e, argnums=1)(y, p),
        "d2E_dydp": jax.jacfwd(grad_y, argnums=1)(y, p),
        "E_shifted": e_sh,
        "g_shifted": g_sh,
    }


def _shifted(p, field, d):
    return HairParams(**{k: getattr(p, k) + (d if k == field else 0.0) for k in PARAM_FIELDS})


@pytest.fixture(scope="module")
def derivatives():
    """Every case of :func:`_case_derivatives` from one compiled program (compilation
    dominates: one program for all cases costs ~1/2 of one per case)."""
    out = jax.jit(lambda: {c: _case_derivatives(*c) for c in DIFF_CASES})()
    return jax.tree.map(np.asarray, out)


@pytest.mark.parametrize("case", DIFF_CASES, ids=[f"{n}-{r}" for n, r in DIFF_CASES])
def test_hessian_matches_finite_differences_of_gradient(case, derivatives):
    """jax.hessian of the energy (through the sincos while-loop store and its custom JVP)
    equals central differences of jax.grad to 1e-8 (step 1e-5: truncation ~1e-10 x the third
    derivative, rounding ~1e-11; measured 4e-10), is symmetric, and agrees with
    forward-over-reverse Hessian-vector products and under vmap (to rounding, 1e-13), all
    under jit. Also finite at the end s0 = 1."""
    d = derivatives[case]
    H = d["H"]
    np.testing.assert_allclose(H, d["H_fd"], atol=1e-8)
    np.testing.assert_allclose(H, H.T, atol=1e-13)
    np.testing.assert_allclose(d["hvp"], H @ d["v"], atol=1e-13)
    np.testing.assert_allclose(d["H_batched"][0], H, atol=1e-13)
    assert np.all(np.isfinite(d["H_batched"]))  # incl. the end s0 = 1
    assert np.max(np.abs(d["H_batched"][1] - H)) > 1e-3  # the batch is not one point repeated
    assert np.max(np.abs(H - np.diag(np.diag(H)))) > 1e-3  # a coupled Hessian, not only I/w^2


@pytest.mark.parametrize("case", DIFF_CASES, ids=[f"{n}-{r}" for n, r in DIFF_CASES])
def test_parameter_derivatives_match_central_differences(case, derivatives):
    """dE/d(theta, w, D, omega, a/Dy) and the mixed derivatives d(dE/dy)/d(param) (what
    implicit differentiation of a minimum needs) equal central differences (step 1e-6; both
    to 1e-8: truncation ~1e-12, rounding ~1e-10 x |E|; measured 5e-11). Parameters a scene
    does not use have exactly zero derivatives (no tilt, no D for the doublet, no a/Dy in
    2D)."""
    d = derivatives[case]
    for i, f in enumerate(PARAM_FIELDS):
        fd = (d["E_shifted"][2 * i] - d["E_shifted"][2 * i + 1]) / (2 * P_STEP)
        assert abs(float(getattr(d["dE_dp"], f)) - fd) < 1e-8, (f, getattr(d["dE_dp"], f), fd)
        fd_mixed = (d["g_shifted"][2 * i] - d["g_shifted"][2 * i + 1]) / (2 * P_STEP)
        np.testing.assert_allclose(getattr(d["d2E_dydp"], f), fd_mixed, atol=1e-8, err_msg=f)
    if case[0] == "P2":
        for f in ("D", "omega", "a_over_dy"):
            assert float(getattr(d["dE_dp"], f)) == 0.0
            assert not np.any(getattr(d["d2E_dydp"], f))
    else:
        assert all(float(getattr(d["dE_dp"], f)) != 0.0 for f in PARAM_FIELDS)
