"""Exact F state under Laplace pressure (jaxhair.laplace) against independent references.

References: scipy's ODE solver (solve_ivp) for the elastica with a dead tip load, shot from the
tip, scipy.special.ellipk for Euler's buckled branch, and the small-load cantilever limit. All
jaxhair evaluations go through ONE jitted, vmapped program with a fixed batch of 8 points.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, optimize, special

from jaxhair import closed_forms, laplace

# (w, P, D, omega): compressive (P > 0) vertical below/above w_B, tilted both signs, a heavy
# load, zero pressure, and tension (P < 0)
CASES = np.array(
    [
        [1.0, 0.2, 2.0, 0.0],  # below w_B = 2.48: straight
        [3.0, 0.2, 2.0, 0.0],  # above w_B: buckled
        [1.5, 0.1, 2.0, math.radians(5.0)],
        [2.5, 0.1, 2.0, -math.radians(5.0)],
        [2.0, 0.4, 1.5, math.radians(10.0)],
        [4.0, 0.2, 2.0, math.radians(3.0)],  # strongly bent, psi_tip > 90 deg
        [1.2, 0.0, 2.0, math.radians(5.0)],
        [2.0, -0.2, 2.0, math.radians(10.0)],
    ]
)


@jax.jit
def _batch(c):
    return jax.vmap(lambda x: laplace.f_solution(w=x[0], P=x[1], D=x[2], omega=x[3]))(c)


@pytest.fixture(scope="module")
def sol():
    return jax.tree_util.tree_map(np.asarray, _batch(jnp.asarray(CASES)))


def _shoot(psi_l, w, P, D):
    """Integrate psi'' = -w^2 P D sin(psi) from the tip (psi = psi_l, psi' = 0) to the root;
    returns psi(0), z(1) - z(0), x(1) - x(0) and int psi'^2 ds (scipy, rtol 1e-12)."""
    load = w * w * P * D

    def rhs(s, y):
        psi, dpsi, _, _, _ = y
        return [dpsi, -load * math.sin(psi), math.cos(psi), math.sin(psi), dpsi * dpsi]

    out = integrate.solve_ivp(
        rhs, (1.0, 0.0), [psi_l, 0.0, 0.0, 0.0, 0.0], rtol=1e-12, atol=1e-13, method="DOP853"
    )
    psi0, _, z, x, b = out.y[:, -1]
    return psi0, -z, -x, -b


def _reference_psi_tip(w, P, D, omega):
    """Fundamental F solution by shooting: the largest tip angle psi_l (same sign as omega, or
    >= 0 for omega = 0) whose backward integration ends at psi(0) = omega; 0 if none."""
    sgn = -1.0 if omega < 0 else 1.0
    om = abs(omega)
    if P < 0:
        grid = np.linspace(1e-9, om, 200)  # tension straightens: 0 < psi_tip <= |omega|
    else:
        grid = np.linspace(om, math.pi - 1e-6, 400)
    res = np.array([_shoot(g, w, P, D)[0] - om for g in grid])
    change = np.flatnonzero(np.sign(res[1:]) != np.sign(res[:-1]))
    change = change[np.abs(grid[change]) > 1e-6] if om == 0 else change  # drop the straight root
    if change.size == 0:
        return 0.0
    i = change[-1]
    root = optimize.brentq(
        lambda g: _shoot(g, w, P, D)[0] - om, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15
    )
    return sgn * root


def test_psi_tip_against_ode_shooting(sol):
    # tolerance: the ODE is solved at rtol 1e-12 and the root to 1e-15; 1e-9 leaves room for the
    # sensitivity of the root to the integration error (d psi(0)/d psi_l can be ~1e-2)
    ref = np.array([_reference_psi_tip(*c) for c in CASES])
    np.testing.assert_allclose(sol.psi_tip, ref, rtol=0, atol=1e-9)
    assert sol.psi_tip[0] == 0.0 and sol.psi_tip[1] > 0.5  # straight / buckled around w_B
    assert sol.psi_tip[5] > math.pi / 2
    assert sol.psi_tip[3] < 0  # odd in omega
    assert 0 < sol.psi_tip[7] < CASES[7, 3]  # tension straightens the hair
    assert sol.psi_tip[6] == CASES[6, 3]  # no load: straight tilted hair


def test_tip_position_and_energy_against_ode(sol):
    for i in (1, 2, 3, 4, 5):
        w, P, D, om = CASES[i]
        psi0, z, x, b = _shoot(float(sol.psi_tip[i]), w, P, D)
        assert abs(psi0 - om) < 1e-9
        # 1e-9: same integration accuracy as above
        np.testing.assert_allclose([sol.x_tip[i], sol.z_tip[i]], [x, z], atol=1e-9)
        e_ref = 0.5 * b / w**2 + P * D * (z - math.cos(om))
        np.testing.assert_allclose(sol.energy[i], e_ref, atol=1e-9)
        assert sol.energy[i] < 0  # bending lowers the energy of loaded F hairs


def test_residual_with_scipy_ellipj(sol):
    """eq. fullySuspendedLaplace evaluated with scipy.special at the returned roots."""
    for i in range(6):
        w, P, D, om = CASES[i]
        k = math.sin(abs(sol.psi_tip[i]) / 2)
        sn, cn, dn, _ = special.ellipj(w * math.sqrt(P * D), k * k)
        assert abs(k * cn / dn - math.sin(abs(om) / 2)) < 1e-13  # root to rounding


def test_euler_buckling_branch():
    """Omega = 0 above w_B: K(k^2) = w sqrt(P D) (scipy.special.ellipk inverted by brentq); w_B
    = pi / sqrt(8 sin beta); straight below it."""
    P, D = 0.2, 2.0
    wb = float(laplace.buckling_w(P, D))
    assert abs(wb - math.pi / math.sqrt(8 * math.sin(math.asin(P * D / 2)))) < 1e-14
    assert abs(wb - float(closed_forms.buckling_w(laplace.beta(P, D)))) < 1e-14
    ws = np.array([0.999 * wb, 1.001 * wb, 1.3 * wb, 2.0 * wb])
    got = np.asarray(laplace.psi_tip(w=ws, P=P, D=D, omega=0.0))
    assert got[0] == 0.0
    for w, g in zip(ws[1:], got[1:], strict=True):
        lam = w * math.sqrt(P * D)
        m = optimize.brentq(lambda m, lam=lam: special.ellipk(m) - lam, 0.0, 1 - 1e-15, xtol=1e-16)
        assert abs(g - 2 * math.asin(math.sqrt(m))) < 1e-9
    # just above w_B: psi_tip ~ 4 sqrt(w/w_B - 1) (K(m) = pi/2 (1 + m/4 + ...))
    assert abs(got[1] / (4 * math.sqrt(0.001)) - 1) < 2e-3


def test_small_load_limit():
    """Cantilever with a small dead load P D: psi_tip = Omega + lam^2 sin(Omega)/2 + O(lam^4)."""
    om = math.radians(20.0)
    P = np.array([1e-4, 1e-3])
    got = np.asarray(laplace.psi_tip(w=1.0, P=P, D=2.0, omega=om))
    lam2 = 2.0 * P
    err = np.abs(got - (om + lam2 * math.sin(om) / 2))
    assert np.all(err < 0.5 * lam2**2)  # O(lam^4) remainder, coefficient < 0.5 at Omega = 20 deg


def test_gradients_against_differences():
    """Implicit-function derivatives of psi_tip in w, P and omega vs central differences."""
    x0 = np.array([2.0, 0.15, 2.0, 0.1])

    def f(x):
        return laplace.psi_tip(w=x[0], P=x[1], D=x[2], omega=x[3])

    g = np.asarray(jax.grad(f)(jnp.asarray(x0)))
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        fd = (float(f(jnp.asarray(x0 + e))) - float(f(jnp.asarray(x0 - e)))) / (2 * h)
        assert abs(g[j] - fd) < 1e-7 * max(1.0, abs(fd))  # O(h^2) ~ 1e-12 plus rounding/h


def test_lines():
    P, D, om = 0.1, 2.0, math.radians(5.0)
    b = math.asin(P * D / 2)
    assert abs(float(laplace.f_collapse_theta(P, D)) - (math.pi / 2 + b)) < 1e-15
    assert abs(float(laplace.critical_theta(P, D, om)) - (math.pi / 2 + b + om)) < 1e-15
    # depinning line: 90 + beta + psi_tip, -> critical point as w -> 0
    th = np.asarray(laplace.depinning_theta(w=np.array([1e-3, 1.0, 3.0]), P=P, D=D, omega=om))
    assert abs(th[0] - (math.pi / 2 + b + om)) < 1e-6
    assert th[0] < th[1] < th[2]
    assert math.isnan(float(laplace.psi_tip(w=1.0, P=1.0, D=2.0)))  # P D / 2 = 1: no arc
    assert float(laplace.buckling_w(-0.1, 2.0)) == math.inf
