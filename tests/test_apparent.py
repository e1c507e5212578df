"""The large-drop apparent angle (jaxhair.apparent): Wenzel for C, F at 180 deg, the clamps and
their flags, derivatives, and loop = vmap = jit."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic, apparent
from jaxhair.params import HairParams, Scene

DEG = math.pi / 180.0


def _params(theta, D):
    return HairParams(theta=jnp.asarray(theta), w=jnp.asarray(1.0), D=jnp.asarray(D))


@pytest.mark.parametrize("D", [1.0, 2.0, 5.0])
def test_collapsed_state_gives_wenzel(D):
    # E_C from the analytic core, Wenzel's r cos(theta_Y) written independently (r = (D + 2)/D);
    # both sides are a few float64 operations: 1e-13
    theta = jnp.linspace(5.0, 175.0, 35) * DEG
    e_c = jax.vmap(lambda t: analytic.collapsed_energy(Scene("P1"), _params(t, D)))(theta)
    got = apparent.apparent_cos(e_c, D)
    np.testing.assert_allclose(got, (1.0 + 2.0 / D) * np.cos(theta), atol=1e-13)
    np.testing.assert_allclose(got, apparent.wenzel_cos(theta, D), atol=1e-13)
    res = apparent.apparent_angle(e_c, D)
    inside = np.abs(got) <= 1.0
    np.testing.assert_array_equal(res.in_range, inside)
    np.testing.assert_allclose(np.cos(res.theta_app)[inside], got[inside], atol=1e-13)
    # Wenzel past its range: a hydrophilic C spreads (0 deg), a hydrophobic one sits at 180 deg
    assert np.all(res.theta_app[~inside & (got > 1.0)] == 0.0)
    assert np.all(res.theta_app[~inside & (got < -1.0)] == math.pi)


def test_suspended_state_is_180_and_states_above_f_are_flagged():
    res = apparent.apparent_angle(jnp.array([0.0, 0.3, -2.0 * 2.0 - 1.0, -1.0]), 2.0)
    assert float(res.theta_app[0]) == math.pi and bool(res.in_range[0])  # F itself, cos = -1
    assert float(res.theta_app[1]) == math.pi and not bool(res.in_range[1])  # above F
    assert float(res.theta_app[2]) == 0.0 and not bool(res.in_range[2])  # spreads
    # E = -1, D = 2: cos = -1/2 exactly, 120 deg
    assert abs(float(res.theta_app[3]) - 2.0 * math.pi / 3.0) < 1e-15


def test_derivative_is_arccos_inside_and_zero_on_the_clamps():
    f = jax.grad(lambda e, d: apparent.apparent_angle(e, d).theta_app, argnums=(0, 1))
    e, d = -0.7, 2.0
    c = -1.0 - e / d
    de, dd = f(e, d)
    # d arccos(c)/dc = -1/sqrt(1 - c^2); dc/dE = -1/D, dc/dD = E/D^2
    s = -1.0 / math.sqrt(1.0 - c * c)
    assert abs(float(de) - s * (-1.0 / d)) < 1e-14
    assert abs(float(dd) - s * (e / d**2)) < 1e-14
    for e_clamp in (0.0, 0.5, -10.0):  # F itself (cos = -1), above F, spreading
        g = f(e_clamp, d)
        assert all(float(x) == 0.0 for x in g)


def test_loop_vmap_and_jit_agree():
    rng = np.random.default_rng(3)
    e = rng.uniform(-6.0, 1.0, 64)
    d = rng.uniform(0.5, 4.0, 64)
    pairs = zip(e, d, strict=True)
    loop = np.array([float(apparent.apparent_angle(a, b).theta_app) for a, b in pairs])
    vm = jax.vmap(lambda a, b: apparent.apparent_angle(a, b).theta_app)(e, d)
    jt = jax.jit(lambda a, b: apparent.apparent_angle(a, b).theta_app)(e, d)
    np.testing.assert_array_equal(loop, np.asarray(vm))
    np.testing.assert_array_equal(loop, np.asarray(jt))
