"""Self-tests of the independent numpy/scipy hair reference in ``tests/reference_rod.py``."""

import math

import numpy as np
import pytest
from scipy import optimize, special

try:  # tests/ has no __init__.py: pytest puts tests/ itself on sys.path
    from reference_rod import (
        _Problem,
        energy_derivative_s0,
        minimise_fixed_s0,
        minimise_free_s0,
        observed_order,
        richardson,
    )
except ImportError:  # pragma: no cover - tests/ made a package
    from tests.reference_rod import (
        _Problem,
        energy_derivative_s0,
        minimise_fixed_s0,
        minimise_free_s0,
        observed_order,
        richardson,
    )

DEG = math.pi / 180.0
ORDER_CASES = [
    ("P1", 0.6, 1.5, 2.0, 0.0),
    ("P1", 0.5, 1.0, 2.0, 5 * DEG),
    ("P2", 0.4, 2.0, 2.0, 0.0),
]


def _exact_fixed_s0(state, s0, w, D, theta, omega, guess):
    """Elliptic-function solution of PHYSICS.md at fixed s0 (root polished from ``guess``)."""
    u = w * (1.0 - s0)

    def unpack(x):
        if state == "P1":
            return x[0], x[1], x[2]
        return x[0], x[1], 0.5 * math.pi

    def eqs(x):
        k, psi0, alpha = unpack(x)
        sn, cn, dn, _ = special.ellipj(u, k * k)
        r = [
            alpha - psi0 - 2.0 * math.acos(k * cn / dn),
            psi0 - omega - 2.0 * s0 * w * k * math.sqrt(1.0 - k * k) * abs(sn / dn),
        ]
        if state == "P1":
            r.append(math.cos(alpha) + (psi0 - omega) / (w * w * D * s0))
        return r

    x, _, ier, msg = optimize.fsolve(eqs, guess, xtol=1e-13, full_output=True)
    assert max(abs(v) for v in eqs(x)) < 1e-12, msg
    k, psi0, alpha = unpack(x)
    m = k * k
    psi_tip = alpha - 2.0 * math.acos(k)
    chi0 = special.ellipj(special.ellipk(m) - u, m)[3]
    energy = (
        math.cos(alpha - psi_tip)
        - s0 * math.cos(alpha - psi0)
        - (1.0 - s0) * (math.cos(theta) + 2.0)
        + 4.0 / w * (special.ellipe(m) - special.ellipeinc(chi0, m))
        - D * (1.0 - math.sin(alpha))
    )
    return {"energy": energy, "alpha": alpha, "psi0": psi0, "psi_tip": psi_tip}


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_gradient_and_hessian_match_finite_differences(state):
    prob = _Problem(state, 0.6, 1.5, 2.0, 100 * DEG, 0.1, 16)
    q = np.random.default_rng(1).normal(size=16) * 0.3
    eye, eps = np.eye(16), 1e-6
    fd_g = [(prob.energy(q + eps * e) - prob.energy(q - eps * e)) / (2 * eps) for e in eye]
    fd_h = [(prob.grad(q + eps * e) - prob.grad(q - eps * e)) / (2 * eps) for e in eye]
    np.testing.assert_allclose(prob.grad(q), fd_g, atol=1e-8)
    np.testing.assert_allclose(prob.hess(q), np.array(fd_h), atol=1e-8)


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_s0_one_gives_straight_hair_with_zero_energy(state):
    bent = 0.5 * np.linspace(0.0, 1.0, 65)  # start away from the answer
    for theta in (70 * DEG, 110 * DEG):
        r = minimise_fixed_s0(state, 1.0, 1.5, 2.0, theta, 0.0, n=64, psi_init=bent)
        assert r["success"]
        assert abs(r["energy"]) < 1e-14
        assert np.max(np.abs(r["psi"])) < 1e-12
        assert r["alpha"] == pytest.approx(0.5 * math.pi, abs=1e-14)


@pytest.mark.parametrize("state,s0,w,D,omega", ORDER_CASES)
def test_second_order_convergence(state, s0, w, D, omega):
    runs = [minimise_fixed_s0(state, s0, w, D, 100 * DEG, omega, n=n) for n in (32, 64, 128, 256)]
    assert all(r["success"] and r["grad_norm"] < 1e-10 for r in runs)
    keys = ["energy", "psi_tip"] + (["alpha"] if state == "P1" else [])
    for key in keys:
        v = [r[key] for r in runs]
        for i in range(2):
            assert observed_order(*v[i : i + 3]) == pytest.approx(2.0, abs=0.3), (key, v)
    if state == "P2":
        assert all(r["alpha"] == 0.5 * math.pi for r in runs)


@pytest.mark.parametrize(
    "state,s0,w,D,omega", ORDER_CASES + [("P2", 0.4, 2.0, 2.0, 0.1), ("P1", 0.3, 3.0, 2.0, 0.0)]
)
def test_richardson_limit_matches_elliptic_solution(state, s0, w, D, omega):
    theta = 100 * DEG
    a = minimise_fixed_s0(state, s0, w, D, theta, omega, n=128)
    b = minimise_fixed_s0(state, s0, w, D, theta, omega, n=256)
    guess = [math.cos((b["alpha"] - b["psi_tip"]) / 2), b["psi0"]]
    if state == "P1":
        guess.append(b["alpha"])
    exact = _exact_fixed_s0(state, s0, w, D, theta, omega, guess)
    for key in ("energy", "alpha", "psi0", "psi_tip"):
        assert abs(b[key] - exact[key]) < 2e-5  # plain n = 256
        assert abs(richardson(a[key], b[key]) - exact[key]) < 2e-9, key


def test_p2_independent_of_spacing_while_hairs_do_not_touch():
    r2 = minimise_fixed_s0("P2", 0.4, 2.0, 2.0, 100 * DEG, 0.0, n=128)
    r3 = minimise_fixed_s0("P2", 0.4, 2.0, 3.0, 100 * DEG, 0.0, n=128)
    assert not r2["touching"] and not r3["touching"]
    assert 2.0 * r2["x"][-1] < 2.0
    assert r2["energy"] == pytest.approx(r3["energy"], abs=1e-14)
    np.testing.assert_allclose(r2["psi"], r3["psi"], atol=1e-12)
    # P1 does depend on D
    p2 = minimise_fixed_s0("P1", 0.4, 2.0, 2.0, 100 * DEG, 0.0, n=128)
    p3 = minimise_fixed_s0("P1", 0.4, 2.0, 3.0, 100 * DEG, 0.0, n=128)
    assert abs(p2["energy"] - p3["energy"]) > 1e-3


@pytest.mark.parametrize("state,s0,w,D,omega", ORDER_CASES + [("P1", 0.5, 1.0, 2.0, -5 * DEG)])
def test_lower_segment_constant_curvature_and_interface_direction(state, s0, w, D, omega):
    """PHYSICS.md: psi linear on [0, s0]; for P1 cos(alpha) = -(psi0 - Omega)/(w^2 D s0).

    Both hold exactly for this discretisation's Euler-Lagrange equations, so they test that
    the minimiser really reached the discrete minimum.
    """
    r = minimise_fixed_s0(state, s0, w, D, 100 * DEG, omega, n=128)
    n1 = r["n1"]
    s_low, psi_low = r["s"][: n1 + 1], r["psi"][: n1 + 1]
    linear = omega + (r["psi0"] - omega) * s_low / s0
    assert np.max(np.abs(psi_low - linear)) < 1e-10
    assert abs(r["psi0"] - omega) > 0.05  # the hair really bends
    if state == "P1":
        assert 0.5 * math.pi < r["alpha"] < math.pi
        assert math.cos(r["alpha"]) == pytest.approx(
            -(r["psi0"] - omega) / (w * w * D * s0), abs=1e-10
        )


@pytest.mark.parametrize("state,s0,w,omega", [("P1", 0.6, 1.5, 0.0), ("P2", 0.4, 2.0, 0.1)])
def test_energy_derivative_in_s0(state, s0, w, omega):
    """Envelope dE/ds0 equals the finite difference of the discrete minimum energy, and tends to
    cos(theta) - cos(theta_eq) (PHYSICS.md)."""
    theta, D, n, eps = 80 * DEG, 2.0, 128, 1e-5
    r = minimise_fixed_s0(state, s0, w, D, theta, omega, n=n)
    g = energy_derivative_s0(state, r, w, D, theta, omega)
    e_plus = minimise_fixed_s0(state, s0 + eps, w, D, theta, omega, n=n)["energy"]
    e_minus = minimise_fixed_s0(state, s0 - eps, w, D, theta, omega, n=n)["energy"]
    assert g == pytest.approx((e_plus - e_minus) / (2 * eps), abs=1e-8)
    theta_eq = math.pi - r["alpha"] + r["psi0"]
    assert g == pytest.approx(math.cos(theta) - math.cos(theta_eq), abs=1e-4)  # O(h^2)


def test_free_s0_interior_minimum_satisfies_young():
    theta = 90 * DEG
    r = minimise_free_s0("P1", 1.5, 2.0, theta, n=128)
    assert r["success"] and 0.05 < r["s0"] < 0.95
    assert abs(r["dE_ds0"]) < 1e-12
    assert math.pi - r["alpha"] + r["psi0"] == pytest.approx(theta, abs=1e-4)
    for ds in (-0.01, 0.01):
        other = minimise_fixed_s0("P1", r["s0"] + ds, 1.5, 2.0, theta, n=128)
        assert other["energy"] > r["energy"]


def test_free_s0_boundary_minima():
    # P2 with theta < 90 deg unzips (s0 -> 0); P1 below w0 = 1/sqrt(2) at theta > 90 stays in F.
    u = minimise_free_s0("P2", 1.5, 2.0, 80 * DEG, n=64)
    assert u["s0"] == 0.0 and u["dE_ds0"] > 0 and u["success"]
    f = minimise_free_s0("P1", 0.5, 2.0, 100 * DEG, n=64)
    assert f["s0"] == 1.0 and f["dE_ds0"] < 0 and abs(f["energy"]) < 1e-14


def test_large_w_default_start_finds_unwound_branch():
    """For w >~ 5 the fixed-s0 problem has extra local minima (hair wound by > pi)."""
    args = ("P2", 0.5, 5.0, 2.0, 100 * DEG, 0.0)
    s = np.linspace(0.0, 1.0, 65)
    default = minimise_fixed_s0(*args, n=64)
    wound = minimise_fixed_s0(*args, n=64, psi_init=-6.0 * s * (2.0 - s))
    assert default["success"] and wound["success"]
    assert 0 < default["psi_tip"] < math.pi and wound["psi_tip"] < -math.pi
    assert default["energy"] < wound["energy"] - 0.1


def test_richardson_and_observed_order():
    h = np.array([0.1, 0.05, 0.025])
    f = 1.0 + 3.0 * h**2 + h**4
    assert observed_order(*f) == pytest.approx(2.0, abs=0.01)
    assert abs(richardson(f[1], f[2]) - 1.0) < 2e-6  # leaves the O(h^4) term
    g = 1.0 + 3.0 * h**2
    assert richardson(g[1], g[2]) == pytest.approx(1.0, abs=1e-14)
    assert richardson(2.0, 1.0, ratio=3, order=1) == pytest.approx(0.5)
