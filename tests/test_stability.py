"""Hessian stability, KKT ends, pinning and verdict maps of discrete minima (jaxhair.stability),
against the analytic core (jaxhair.analytic, jaxhair.sweep).

Compilation dominates: the single-point checks share one minimise + classify call on a crafted
batch (module fixture ``points``), padded to the batch size of the 2D verdict map so that both
use the same compiled executables (same scene, mesh, options and batch size)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic, discrete, minimise, sweep
from jaxhair import stability as stb
from jaxhair.params import HairParams, Scene

DEG = math.pi / 180.0
D = 2.0
# One tilted P1 scene for the 2D checks (Omega = 0 rows are the vertical hairs).
SCENE = Scene("P1", tilted=True)
MESH = discrete.mesh(32)
W_FOLD = 1.5
# contact heights approaching the P1 -> F fold at w = 1.5 (analytic fold at s0 = 0.6289);
# theta follows as theta_eq(s0), so the stable equilibrium is known exactly
FOLD_S0 = np.array([0.53, 0.56, 0.58, 0.595, 0.605])
W_C = 2.5  # large w: the s0 -> 0 (collapse) side
W_PIN = 0.9  # the depinning curve passes s0 = 0.5 at w = 0.899
PIN_S0 = (0.4, 0.6)
H_FD = 1e-5

GRID_THETA = np.radians(np.linspace(40.0, 140.0, 11) + 0.3)  # off the 90 deg lines
GRID_W = np.array([0.1, 0.45, 0.8, 1.2, 1.9, 3.0])
GRID_OMEGA = np.array([0.0, 5 * DEG, -5 * DEG])
GRID_BATCH = len(GRID_W) * len(GRID_OMEGA) * len(GRID_THETA) * (len(stb.DEFAULT_STARTS) + 1)


def _hp(theta, w, omega=0.0):
    theta, w = np.broadcast_arrays(np.asarray(theta, float), np.asarray(w, float))
    n = theta.shape
    return HairParams(
        jnp.asarray(theta), jnp.asarray(w), jnp.full(n, D), jnp.full(n, omega), jnp.zeros(n)
    )


@pytest.fixture(scope="module")
def exact():
    """Exact shapes (one call) at the fold-approach, pinning and s0 = 0 points and at
    s0 +- H_FD: theta_eq = pi - alpha + psi0, its slope by central difference (truncation
    ~H_FD^2 |theta_eq'''| < 1e-9) and the Gibbs angle beta = alpha - psi_tip."""
    w = np.concatenate([np.full(len(FOLD_S0), W_FOLD), np.full(2, W_PIN), [W_C]])
    s0 = np.concatenate([FOLD_S0, PIN_S0, [0.0]])
    s = np.concatenate([s0, np.maximum(s0 - H_FD, 0.0), s0 + H_FD])
    sh = analytic.shape_fixed_s0(SCENE, _hp(0.0, np.tile(w, 3)), jnp.asarray(s))
    assert np.all(np.asarray(sh.ok))
    teq = np.asarray(math.pi - sh.alpha + sh.psi0).reshape(3, -1)
    beta = np.asarray(sh.alpha - sh.psi_tip).reshape(3, -1)[0]
    slope = (teq[2] - teq[1]) / (s.reshape(3, -1)[2] - s.reshape(3, -1)[1])
    return {"teq": teq[0], "slope": slope, "beta": beta}


@pytest.fixture(scope="module")
def points(exact):
    """One minimisation batch: the fold approach and the two pinning points (theta =
    theta_eq(s0), started from the exact shape at that s0), the four KKT ends (F and C, each
    stable and unstable, started exactly at the bound) and F and C reached from interior
    starts. Returns (theta, w, start s0, Classification as numpy, row index by name)."""
    rows, th, w, s = {}, [], [], []

    def add(name, theta, w_, s0):
        rows[name] = len(th)
        th.append(theta)
        w.append(w_)
        s.append(s0)

    nf = len(FOLD_S0)
    for i in range(nf):
        add(f"fold{i}", exact["teq"][i], W_FOLD, FOLD_S0[i])
    add("pin_a", exact["teq"][nf], W_PIN, PIN_S0[0])
    add("pin_b", exact["teq"][nf + 1], W_PIN, PIN_S0[1])
    add("F_stable", 120 * DEG, 1.0, 1.0)
    add("F_unstable", 70 * DEG, 1.0, 1.0)
    add("C_stable", 50 * DEG, W_C, 0.0)
    add("C_unstable", 100 * DEG, W_C, 0.0)
    add("C_reached", 50 * DEG, W_C, 0.3)
    add("F_reached", 120 * DEG, 1.0, 0.95)
    pad = GRID_BATCH - len(th)  # repeat the last point up to the verdict map's batch size
    th, w, s = (np.concatenate([np.asarray(v, float), np.full(pad, v[-1])]) for v in (th, w, s))
    p = _hp(th, w)
    start = jax.jit(jax.vmap(lambda pp, s0: stb.exact_start(SCENE, pp, MESH, s0)))
    opts = minimise.SolverOptions(hessian_check="none")
    res = minimise.minimise(SCENE, p, MESH, start(p, jnp.asarray(s)), options=opts)
    cl = jax.tree.map(np.asarray, stb.classify(SCENE, p, MESH, res))
    return th, w, s, cl, rows, np.asarray(res.y)


# ---------------------------------------------------------------- KKT ends


def test_kkt_at_s0_one_is_exact(points):
    """F (straight hair at s0 = 1): the one-sided derivative into the interior is exactly
    -cos(theta) (PHYSICS.md: dF/ds0 = cos theta - cos theta_eq(1), theta_eq(1) = pi/2) for any N,
    so the multiplier is compared to rounding (1e-12); 120 deg is a one-sided minimum, 70 deg
    is not (KKT_WRONG_SIGN). The remaining Hessian is pure bending, 1/w^2 (= 1 at w = 1)."""
    th, _, _, cl, rows, _ = points
    for name, reason in (("F_stable", stb.UPPER_BOUND), ("F_unstable", stb.KKT_WRONG_SIGN)):
        i = rows[name]
        assert cl.state[i] == stb.STATE_F, stb.state_name(cl.state[i])
        assert cl.reason[i] == reason, stb.reason_text(cl.reason[i], cl.failure[i])
        assert abs(cl.kkt_multiplier[i] + math.cos(th[i])) < 1e-12
        assert abs(cl.min_eigenvalue[i] - 1.0) < 1e-12
        assert math.isnan(cl.stiffness[i])
    assert cl.metastable[rows["F_stable"]] and not cl.metastable[rows["F_unstable"]]
    i = rows["F_reached"]  # the minimiser itself ends at the stable F from s0 = 0.95
    assert cl.state[i] == stb.STATE_F and cl.reason[i] == stb.UPPER_BOUND


def test_kkt_at_s0_zero_matches_analytic(points, exact):
    """C end (s0 = 0, started there: zeta = 0 is exactly stationary): the multiplier is
    dE_red/ds0 = cos(theta) - cos(theta_eq(0+)) (PHYSICS.md), to O(h^2) at N = 32 (measured
    1.8e-4; tolerance 2e-3). 50 deg at w = 2.5 is a one-sided minimum, also reached by the
    minimiser from s0 = 0.3; 100 deg is not."""
    th, _, _, cl, rows, _ = points
    teq0 = exact["teq"][-1]
    for name, reason, sign in (
        ("C_stable", stb.LOWER_BOUND, 1),
        ("C_unstable", stb.KKT_WRONG_SIGN, -1),
        ("C_reached", stb.LOWER_BOUND, 1),
    ):
        i = rows[name]
        expected = math.cos(th[i]) - math.cos(teq0)
        assert cl.state[i] == stb.STATE_C, stb.state_name(cl.state[i])
        assert cl.reason[i] == reason, stb.reason_text(cl.reason[i], cl.failure[i])
        assert sign * expected > 0.1  # the sign is far from the tolerance
        assert abs(cl.kkt_multiplier[i] - expected) < 2e-3
        assert cl.min_eigenvalue[i] > 0
    assert cl.metastable[rows["C_stable"]] and not cl.metastable[rows["C_unstable"]]


# ---------------------------------------------------------------- pinning


def test_pinning_on_both_sides_of_the_depinning_curve(points, exact):
    """At w = 0.9, the stable equilibria at s0 = 0.4 and 0.6 lie on either side of the
    depinning curve (which passes s0 = 0.5 there): the exact Gibbs test beta < theta fails at
    one and holds at the other (checked first, with margins > 0.5 deg so that the O(h^2)
    discrete shift, ~1e-3 rad at N = 32, cannot flip them). The discrete minima are converged
    and stable in both cases, carry the same pinning flags, and get DEPINNED / INTERIOR; their
    s0 agrees with the exact one to O(h^2) (tolerance 2e-3)."""
    th, _, _, cl, rows, _ = points
    nf = len(FOLD_S0)
    margin = th[[rows["pin_a"], rows["pin_b"]]] - exact["beta"][nf : nf + 2]
    assert np.all(exact["slope"][nf : nf + 2] > 0)  # both equilibria are stable
    assert np.all(np.abs(margin) > 0.5 * DEG) and margin[0] * margin[1] < 0
    for name, m, s0 in zip(("pin_a", "pin_b"), margin, PIN_S0, strict=True):
        i = rows[name]
        assert cl.converged[i] and cl.min_eigenvalue[i] > 0
        assert abs(cl.s0[i] - s0) < 2e-3
        assert bool(cl.pinned[i]) == bool(m > 0)
        assert cl.reason[i] == (stb.INTERIOR if m > 0 else stb.DEPINNED)
        assert bool(cl.metastable[i]) == bool(m > 0)
        assert cl.state[i] == stb.STATE_P1  # Omega = 0 in the tilted scene: plain P1


# ---------------------------------------------------------------- eigenvalues at the fold


def test_eigenvalue_vanishes_at_the_fold_like_dtheta_ds0(points, exact):
    """Approaching the P1 -> F fold at w = 1.5 (s0 = 0.53 .. 0.605, fold at 0.6289):

    * the s0 stiffness (Schur complement, d2E_red/ds0^2) equals sin(theta) d theta_eq/d s0 of
      the exact equilibrium (paper eq. stabilityYoung); the O(h^2) error at N = 32 was
      measured at 3e-4 .. 1.5e-3, growing toward the fold as the fold itself moves by O(h^2);
      tolerance 3e-3 absolute;
    * the smallest Hessian eigenvalue is that stiffness times 1/(1 + |dq/ds0|^2), a smooth
      factor: its ratio to sin(theta) d theta_eq/d s0 stays within 5% of its mean (measured
      0.309 .. 0.319) while both fall by a factor of 4, so it vanishes like d theta_eq/d s0."""
    th, _, _, cl, rows, _ = points
    idx = np.asarray([rows[f"fold{i}"] for i in range(len(FOLD_S0))])
    nf = len(FOLD_S0)
    assert np.all(cl.reason[idx] == stb.INTERIOR)
    np.testing.assert_allclose(cl.s0[idx], FOLD_S0, atol=2e-3)
    expected = np.sin(th[idx]) * exact["slope"][:nf]
    assert np.all(np.diff(expected) < 0) and expected[0] > 3.5 * expected[-1]
    np.testing.assert_allclose(cl.stiffness[idx], expected, atol=3e-3)
    ratio = cl.min_eigenvalue[idx] / expected
    assert np.all(np.abs(ratio / ratio.mean() - 1.0) < 0.05), ratio
    assert np.all(np.diff(cl.min_eigenvalue[idx]) < 0)  # decreasing toward the fold


def test_free_hessian_interior_matches_finite_differences(points):
    """The (s0, q) Hessian of an interior minimum against central differences of the
    gradient in those variables (y = (arcsin sqrt s0, q)), step 1e-5: the O(step^2) error is
    below 1e-8 for entries of order 1 (tolerance 1e-6)."""
    th, w, _, cl, rows, ys = points
    i = rows["fold0"]
    prm = HairParams(jnp.asarray(th[i]), jnp.asarray(w[i]), jnp.asarray(D))

    def grad_phys(v):  # gradient of E(s0, q)
        def e(u):
            zeta = jnp.arcsin(jnp.sqrt(u[0]))
            return discrete.energy(SCENE, prm, MESH, jnp.concatenate([zeta[None], u[1:]]))

        return jax.grad(e)(v)

    y = jnp.asarray(ys[i])
    v0 = jnp.concatenate([jnp.sin(y[:1]) ** 2, y[1:]])
    h = 1e-5
    eye = h * jnp.eye(MESH.n_vars)
    g = jax.jit(jax.vmap(grad_phys))
    fd = np.asarray(g(v0 + eye) - g(v0 - eye)).T / (2 * h)
    st = jax.jit(lambda v: stb.free_hessian(SCENE, prm, MESH, v))(y)
    np.testing.assert_allclose(np.asarray(st.hessian), 0.5 * (fd + fd.T), atol=1e-6)
    assert abs(float(st.min_eigenvalue) - cl.min_eigenvalue[i]) < 1e-12
    assert np.all(np.asarray(st.free)) and int(st.bound) == 0


# ---------------------------------------------------------------- verdict maps vs analytic


def _compare(scene, p, v):
    """Mismatches of the discrete and analytic verdicts at points away from boundaries; the
    mask of such points; where both have a partial state; the largest s0 / energy differences
    there."""
    a = sweep.analytic_verdict_grid(scene, p)
    away = stb.away_from_boundaries(scene, p, n_sub=3)
    pm_a, sm_a = np.asarray(a.partial_metastable), np.asarray(a.suspended_metastable)
    bad = away & ((pm_a != v.partial_metastable) | (sm_a != v.suspended_metastable))
    both = pm_a & v.partial_metastable & away
    ds0 = np.max(np.abs(np.asarray(a.s0) - v.s0)[both], initial=0.0)
    de = np.max(np.abs(np.asarray(a.energy) - v.energy)[both], initial=0.0)
    return bad, away, both, ds0, de


@pytest.mark.parametrize("three_d", [False, True], ids=["2d_tilt", "3d"])
def test_verdict_map_matches_analytic(three_d):
    """Small (theta, w) grids over [40, 140] deg x [0.1, 3] at D/L = 2. 2D: one tilted scene
    whose rows carry Omega = 0, +5 and -5 deg (P1, P1+, P1-); 3D: vertical, a/Dy =
    0.25. Wherever the analytic verdict is the same across the box +-0.5 deg x +-0.02 in w
    (3 x 3 points), the discrete ``partial_metastable`` and ``suspended_metastable`` equal the
    analytic ones; where both have a partial state, s0 agrees to 2e-3 (N = 32 O(h^2) plus the
    analytic s0-grid interpolation; measured 5e-4) and the energy to 1e-3 (measured 2.4e-4)."""
    if three_d:
        scene = Scene("P1", three_d=True)
        w, om = GRID_W, np.zeros_like(GRID_W)
    else:
        scene = SCENE
        w = np.tile(GRID_W, len(GRID_OMEGA))
        om = np.repeat(GRID_OMEGA, len(GRID_W))
    p = HairParams(jnp.asarray(GRID_THETA), jnp.asarray(w), D, jnp.asarray(om), 0.25)
    v = stb.discrete_verdict_grid(scene, p)
    bad, away, both, ds0, de = _compare(scene, p, v)
    assert away.sum() >= 0.6 * away.size  # most of the grid is compared
    assert both.sum() >= 5 and (v.suspended_metastable & away).any()
    assert (~v.partial_metastable & away).sum() >= 5
    assert not bad.any(), [
        (float(w[i]), math.degrees(GRID_THETA[j]), stb.reason_text(v.reason[i, j]))
        for i, j in zip(*np.nonzero(bad), strict=True)
    ]
    assert ds0 < 2e-3 and de < 1e-3, (ds0, de)
    # every partial state found is an interior one, labelled by the sign of Omega
    meta = v.partial_metastable
    assert np.all(v.reason[meta] == stb.INTERIOR)
    want = np.select([om > 0, om < 0], [stb.STATE_P1_PLUS, stb.STATE_P1_MINUS], stb.STATE_P1)
    want = np.broadcast_to(want[:, None], meta.shape)
    np.testing.assert_array_equal(v.state[meta], want[meta])


def test_reason_text_and_state_names():
    assert stb.state_name(stb.STATE_P1_PLUS) == "P1+" and stb.state_name(stb.STATE_U) == "U"
    assert "KKT" in stb.reason_text(stb.KKT_WRONG_SIGN)
    assert "iteration" in stb.reason_text(stb.NOT_CONVERGED, minimise.MAX_ITER)
    assert set(stb.METASTABLE_REASONS) == {stb.INTERIOR, stb.UPPER_BOUND, stb.LOWER_BOUND}
