"""Bad input to the Python API: ValueError naming the parameter, its value and the allowed range
(jaxhair.params validators), raised on the host before anything is traced; traced values pass
unchecked so that batched and differentiated code pays nothing."""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxhair as jh
from jaxhair import params as pm

DEG = math.pi / 180.0
P1_3D = jh.Scene("P1", three_d=True)

# (keyword, bad value, scene, text of the allowed range as the message must give it)
BAD_NUMBERS = [
    ("theta", 0.0, None, "(0, pi) rad"),
    ("theta", math.pi, None, "(0, pi) rad"),
    ("theta", -0.1, None, "(0, pi) rad"),
    ("theta", float("nan"), None, "(0, pi) rad"),
    ("theta", float("inf"), None, "(0, pi) rad"),
    ("w", 0.0, None, "(0, inf)"),
    ("w", -1.5, None, "(0, inf)"),
    ("w", float("inf"), None, "(0, inf)"),
    ("w", float("nan"), None, "(0, inf)"),
    ("D", -2.0, None, "(0, inf)"),
    ("D", 0.0, None, "(0, inf)"),
    ("D", float("-inf"), None, "(0, inf)"),
    ("omega", math.pi / 2, None, "(-pi/2, pi/2) rad"),
    ("omega", -2.0, None, "(-pi/2, pi/2) rad"),
    ("omega", float("nan"), None, "(-pi/2, pi/2) rad"),
    ("omega", 0.1, jh.Scene("P2"), "{0} for state 'P2'"),
    ("a_over_dy", 0.0, P1_3D, "(0, 0.5]"),
    ("a_over_dy", 0.51, P1_3D, "(0, 0.5]"),
    ("a_over_dy", -0.2, P1_3D, "(0, 0.5]"),
    ("a_over_dy", float("nan"), P1_3D, "(0, 0.5]"),
]


def _kwargs(name, value):
    kw = dict(theta=1.5, w=1.0, D=2.0, omega=0.0, a_over_dy=0.25)
    kw[name] = value
    return kw


@pytest.mark.parametrize("name, value, scene, allowed", BAD_NUMBERS)
def test_make_params_names_parameter_value_and_range(name, value, scene, allowed):
    """Scalar and batched input: the first bad element is quoted with the allowed range."""
    msg = rf"^{name} = {re.escape(repr(float(value)))} is outside the allowed range "
    msg += re.escape(allowed)
    with pytest.raises(ValueError, match=msg):
        pm.make_params(**_kwargs(name, value), scene=scene)
    good = _kwargs("theta", 1.5)[name]  # a valid value first: the bad element is found
    batch = np.array([good, value])
    with pytest.raises(ValueError, match=msg):
        pm.make_params(**_kwargs(name, batch), scene=scene)


def test_validate_params_checks_directly_built_params():
    """HairParams built without make_params can be checked at an API entry point."""
    scene = jh.Scene("P1", tilted=True)
    ok = jh.HairParams(theta=jnp.array([1.0, 2.0]), w=1.0, D=2.0, omega=0.1)
    assert pm.validate_params(scene, ok) is ok
    bad = jh.HairParams(theta=jnp.array([1.0, 2.0]), w=jnp.array([1.0, -3.0]), D=2.0)
    with pytest.raises(ValueError, match=r"^w = -3\.0 is outside the allowed range \(0, inf\)"):
        pm.validate_params(scene, bad)
    with pytest.raises(ValueError, match=r"^D = inf is outside"):
        pm.validate_params(scene, jh.HairParams(1.0, 1.0, float("inf")))


@pytest.mark.parametrize("value", ["abc", 1.0 + 2.0j, [1.0, [2.0, 3.0]], None])
def test_non_real_input_is_named(value):
    with pytest.raises(ValueError, match=r"^w = .* is not an array of real numbers"):
        pm.make_params(1.0, value, 2.0)


def test_traced_values_pass_unchecked():
    """Validation is host-side: under jit the (traced) values are not inspected, so a NaN
    flows through to the computation's own flags instead of raising inside traced code."""
    out = jax.jit(lambda t: pm.make_params(t, 1.0, 2.0).theta)(jnp.nan)
    assert np.isnan(float(out))
    g = jax.grad(lambda w: pm.make_params(1.0, w, 2.0).w * 2.0)(1.0)
    assert float(g) == 2.0


@pytest.mark.parametrize(
    "n, n_lower, pattern",
    [
        (1, 1, r"^n_segments = 1 is outside the allowed range \[2, 65536\]"),
        (0, 1, r"^n_segments = 0 is outside the allowed range \[2, 65536\]"),
        (-8, 1, r"^n_segments = -8 is outside"),
        (1 << 17, 1, r"^n_segments = 131072 is outside the allowed range \[2, 65536\]"),
        (2.5, 1, r"^n_segments = 2\.5 is not an integer; allowed range \[2, 65536\]"),
        (True, 1, r"^n_segments = True is not an integer"),
        ("32", 1, r"^n_segments = '32' is not an integer"),
        (16, 0, r"^n_lower = 0 is outside the allowed range \[1, 15\]"),
        (16, 16, r"^n_lower = 16 is outside the allowed range \[1, 15\]"),
    ],
)
def test_check_segments(n, n_lower, pattern):
    with pytest.raises(ValueError, match=pattern):
        pm.check_segments(n, n_lower)


def test_check_segments_accepts_and_normalises():
    assert pm.check_segments(8) == (8, 1)
    assert pm.check_segments(np.int64(1024), 4) == (1024, 4)
    assert pm.check_segments(64.0) == (64, 1)  # an integral float is an integer count


@pytest.mark.parametrize(
    "grid, pattern",
    [
        ((1, 10), r"^n_theta = 1 is outside the allowed range \[2, 2001\]"),
        ((10, 3000), r"^n_w = 3000 is outside the allowed range \[2, 2001\]"),
        ((10.5, 10), r"^n_theta = 10\.5 is not an integer"),
    ],
)
def test_check_grid(grid, pattern):
    with pytest.raises(ValueError, match=pattern):
        pm.check_grid(*grid)
    assert pm.check_grid(101, 2001) == (101, 2001)


@pytest.mark.parametrize("state", ["Q1", "p1", "", 1, None])
def test_unknown_states(state):
    with pytest.raises(ValueError, match=r"^state = .* is not allowed: state must be one of"):
        pm.check_state(state)
    with pytest.raises(ValueError, match="state must be one of"):
        jh.Scene(state)


@pytest.mark.parametrize("s0", [-1e-3, 1.0 + 1e-12, float("nan"), [0.5, 2.0]])
def test_check_s0(s0, recwarn):
    with pytest.raises(ValueError, match=r"^s0 = .* is outside the allowed range \[0, 1\]"):
        pm.check_s0(s0)


def test_overlapping_doublet_is_rejected_with_the_allowed_spacing():
    """P2 at theta = 100 deg, w = 2: the tips at s0 = 0.3 reach x_tip = 0.67 (test_minimise),
    so D = 1 overlaps; the message gives the allowed range (2 x_tip, inf), and D just above
    that passes. P1 scenes are not affected."""
    scene = jh.Scene("P2")
    p = pm.make_params(100 * DEG, 2.0, 1.0, scene=scene)
    with pytest.raises(ValueError, match=r"^D = 1\.0 is outside the allowed range \((\S+), inf\)"):
        pm.check_doublet_clearance(scene, p, 0.3)
    try:
        pm.check_doublet_clearance(scene, p, 0.3)
    except ValueError as err:
        lim = float(re.search(r"range \((\S+), inf\)", str(err)).group(1))
    x_tip = float(jh.hair_geometry(scene, p, 0.3).x_tip)
    assert abs(lim - 2 * x_tip) < 1e-5 * lim  # 6 significant digits in the message
    assert 1.0 < lim < 2.0
    pm.check_doublet_clearance(scene, pm.make_params(100 * DEG, 2.0, lim * 1.001), 0.3)
    # batched: the first overlapping point is named
    pb = pm.make_params(100 * DEG, np.array([0.1, 2.0]), np.array([2.0, 1.0]), scene=scene)
    with pytest.raises(ValueError, match=r"D = 1\.0 .* at w = 2\.0, s0 = 0\.3"):
        pm.check_doublet_clearance(scene, pb, 0.3)
    pm.check_doublet_clearance(jh.Scene("P1"), p, 0.3)  # no doublet, nothing to check
    with pytest.raises(ValueError, match=r"^s0 = 1\.5 is outside"):
        pm.check_doublet_clearance(scene, p, 1.5)
