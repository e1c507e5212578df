"""Properties checked with hypothesis (few examples, fixed batch shapes so that every example
reuses one compiled executable): mirror symmetry of P1 (Omega -> -Omega maps P1+ to P1-),
invariance of P2 under D while the hairs do not touch, first- and second-order optimality of
every reported discrete minimum, and reproducibility."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxhair as jh
from jaxhair import discrete as dd
from jaxhair import minimise as mm

DEG = math.pi / 180.0
B = 8  # examples per hypothesis draw, evaluated as one batch
MESH = dd.mesh(16)
SETTINGS = settings(max_examples=10, deadline=None, derandomize=True)


def _floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _batch(*elements):
    return st.lists(st.tuples(*elements), min_size=B, max_size=B).map(
        lambda rows: np.array(rows, float).T
    )


# ---------------------------------------------------------------- mirror symmetry


def _mirrored_reference_energy(psi_mirror, s0, w, D, theta):
    """Independent numpy energy of a hair whose interface runs to the neighbour at -D (the
    mirror image of jaxhair's P1): same moving mesh and trapezoid rule as discrete.Mesh, with
    Lambda = -D e_x - (r(1) - r(s0)) (PHYSICS.md, eq. freeEnergyZeroP)."""
    n1, n2 = MESH.n_lower, MESH.n_upper
    h = np.concatenate([np.full(n1, s0 / n1), np.full(n2, (1 - s0) / n2)])
    dpsi = np.diff(psi_mirror)
    pos = h > 0
    bending = 0.5 * np.sum(dpsi[pos] ** 2 / h[pos]) / w**2
    up = psi_mirror[n1:]
    h2 = (1 - s0) / n2
    dx = h2 * (np.sum(np.sin(up)) - 0.5 * (np.sin(up[0]) + np.sin(up[-1])))
    dz = h2 * (np.sum(np.cos(up)) - 0.5 * (np.cos(up[0]) + np.cos(up[-1])))
    lam = math.hypot(-D - dx, -dz)
    return bending - (1 - s0) * math.cos(theta) + lam - D


_P1T = jh.Scene("P1", tilted=True)


@jax.jit
def _energies_and_angles(Y, p):
    e = jax.vmap(lambda y, q: dd.energy(_P1T, q, MESH, y))(Y, p)
    psi = jax.vmap(lambda y, q: dd.node_angles(_P1T, q, MESH, y))(Y, p)
    return e, psi


@SETTINGS
@given(
    _batch(_floats(0.05, 1.5), _floats(0.2, 3.0), _floats(0.5, 4.0), _floats(-0.5, 0.5)),
    st.integers(0, 2**31 - 1),
)
def test_discrete_mirror_maps_p1_plus_to_p1_minus(cols, seed):
    """For random configurations y, jaxhair's P1 energy at root tilt -Omega (the P1- of a
    surface tilted by +Omega) equals the independent energy of the mirrored hair (psi -> -psi,
    root tilt +Omega) pulled toward the neighbour on the other side, to 1e-13 gamma L
    (rounding of O(1) sums)."""
    theta, w, D, om = cols
    rng = np.random.default_rng(seed)
    Y = np.column_stack([rng.uniform(0.2, 1.3, B), 0.3 * rng.standard_normal((B, MESH.n_segments))])
    p = jh.HairParams(*(jnp.asarray(x) for x in (theta, w, D, -om)), jnp.zeros(B))
    e, psi = (np.asarray(a) for a in _energies_and_angles(jnp.asarray(Y), p))
    for i in range(B):
        s0 = math.sin(Y[i, 0]) ** 2
        assert abs(psi[i, 0] - (-om[i])) < 1e-15
        ref = _mirrored_reference_energy(-psi[i], s0, w[i], D[i], theta[i])
        assert abs(e[i] - ref) < 1e-13, (i, e[i], ref)


@pytest.mark.slow
def test_analytic_mirror_maps_p1_plus_to_p1_minus():
    """The exact P1- (analytic core at -Omega), mirrored (psi -> -psi, root tilt +Omega), has the
    reduced energy F(s0) of the analytic core when evaluated with the interface pulled toward
    -D: checked by quadrature of the exact profile (psi_profile) on 4000 + 4000 segments with the
    independent mirrored energy above (trapezoid error ~1e-7 at this resolution; tolerance
    1e-6 gamma L)."""
    scene = _P1T
    cases = [(100 * DEG, 1.5, 2.0, 5 * DEG, 0.3), (80 * DEG, 0.8, 1.0, 20 * DEG, 0.6)]
    n = 4000
    for theta, w, D, om, s0 in cases:
        p = jh.HairParams(theta, w, D, -om)
        s = np.concatenate([np.linspace(0, s0, n + 1), np.linspace(s0, 1, n + 1)[1:]])
        psi = np.asarray(jh.psi_profile(scene, p, s0, jnp.asarray(s)))
        h = np.diff(s)
        bending = 0.5 * np.sum(np.diff(-psi) ** 2 / h) / w**2
        up = -psi[n:]
        su = s[n:]
        dx = np.trapezoid(np.sin(up), su)
        dz = np.trapezoid(np.cos(up), su)
        ref = bending - (1 - s0) * math.cos(theta) + math.hypot(-D - dx, -dz) - D
        F = float(jh.free_energy(scene, p, s0))
        assert abs(F - ref) < 1e-6, (theta, w, D, om, F, ref)
        assert abs(-psi[0] - om) < 1e-15  # the mirror of P1- is rooted at +Omega


# ---------------------------------------------------------------- P2 does not see D


_P2 = jh.Scene("P2")


@jax.jit
def _p2_analytic(p, s0, y):
    e = jax.vmap(lambda yy, q: dd.energy(_P2, q, MESH, yy))(y, p)
    geo = jh.hair_geometry(_P2, p, s0)
    return jh.free_energy(_P2, p, s0), jh.theta_eq(_P2, p, s0), e, geo


@SETTINGS
@given(_batch(_floats(0.3, 2.8), _floats(0.02, 0.98), _floats(1.0, 50.0), _floats(1.0, 50.0)))
def test_doublet_is_independent_of_spacing(cols):
    """P2 with 2 x_tip < D for both spacings: F(s0), theta_eq(s0) (analytic) and the discrete
    energy of a random configuration do not depend on D -- exactly, since the doublet's
    interface term |Lambda| - D = -(x(1) - x(s0)) has no D (PHYSICS.md)."""
    w, s0, f1, f2 = cols
    zero = jnp.zeros(B)
    base = jh.HairParams(jnp.full(B, 1.7), jnp.asarray(w), jnp.full(B, 1e3), zero, zero)
    y = jnp.concatenate([jnp.arcsin(jnp.sqrt(jnp.asarray(s0)))[:, None],
                         0.1 * jnp.ones((B, MESH.n_segments))], axis=1)  # fmt: skip
    x_tip = np.asarray(_p2_analytic(base, jnp.asarray(s0), y)[3].x_tip)
    out = []
    for f in (f1, f2):
        D = 2.0 * np.abs(x_tip) * 1.01 + f  # clear of touching (and at least 1)
        p = jh.HairParams(jnp.full(B, 1.7), jnp.asarray(w), jnp.asarray(D), zero, zero)
        F, T, e, geo = _p2_analytic(p, jnp.asarray(s0), y)
        assert np.all(2.0 * np.asarray(geo.x_tip) < D)
        out.append([np.asarray(a) for a in (F, T, e)])
    for a, b in zip(out[0], out[1], strict=True):
        ok = np.isfinite(a)
        assert ok.mean() > 0.5
        np.testing.assert_array_equal(a[ok], b[ok])
        assert np.all(np.isnan(b[~ok]))


# ---------------------------------------------------------------- optimality of minima

_OPTS = mm.SolverOptions()


def _minimise_batch(theta, w, om):
    p = jh.HairParams(*(jnp.asarray(x) for x in (theta, w, np.full(B, 2.0), om)), jnp.zeros(B))
    return p, mm.minimise(_P1T, p, MESH, s0=0.4, options=_OPTS)


@jax.jit
def _perturbed_energies(Y, p, dY):
    """Energies at y and at y + each of the perturbations dY (B, K, n)."""

    def one(y, q, d):
        e0 = dd.energy(_P1T, q, MESH, y)
        ek = jax.vmap(lambda dk: dd.energy(_P1T, q, MESH, y + dk))(d)
        g = jax.grad(dd.energy, argnums=3)(_P1T, q, MESH, y)
        return e0, ek, g

    return jax.vmap(one)(Y, p, dY)


@SETTINGS
@given(
    _batch(_floats(60 * DEG, 120 * DEG), _floats(0.3, 3.0), _floats(-10 * DEG, 10 * DEG)),
    st.integers(0, 2**31 - 1),
)
def test_reported_minima_are_stationary_and_not_lowered_by_perturbations(cols, seed):
    """At every converged point (P1, F or C): |dE/dy| <= gtol = 1e-9 recomputed by jax.grad, and
    no random perturbation of size 1e-3 (8 directions, plus their negatives) lowers the energy
    by more than rounding (1e-13 gamma L): to second order the change is d.H.d/2 >= 0 at a
    minimum, and |g| |d| <= 1e-12 bounds the first-order term."""
    theta, w, om = cols
    p, res = _minimise_batch(theta, w, om)
    conv = np.asarray(res.converged)
    assert conv.mean() >= 0.75, mm.summary(res)
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((B, 8, MESH.n_vars))
    d *= 1e-3 / np.linalg.norm(d, axis=2, keepdims=True)
    d = np.concatenate([d, -d], axis=1)
    e0, ek, g = (np.asarray(a) for a in _perturbed_energies(res.y, p, jnp.asarray(d)))
    assert np.all(np.linalg.norm(g[conv], axis=1) <= 1e-9 * (1 + 1e-6))
    assert np.all(ek[conv] >= e0[conv, None] - 1e-13)
    np.testing.assert_allclose(e0[conv], np.asarray(res.energy)[conv], atol=1e-15)


def test_same_input_twice_gives_identical_results():
    """The same batch run twice (same compiled executable) is bitwise identical, and the analytic
    core's shape solve is too."""
    rng = np.random.default_rng(3)
    theta = rng.uniform(60, 120, B) * DEG
    w = rng.uniform(0.3, 3.0, B)
    om = rng.uniform(-0.1, 0.1, B)
    (_, a), (_, b) = _minimise_batch(theta, w, om), _minimise_batch(theta, w, om)
    for f in ("energy", "s0", "psi", "state", "failure", "iterations", "y"):
        np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)))
    p = jh.HairParams(jnp.asarray(theta), jnp.asarray(w), 2.0, jnp.asarray(om))
    s0 = jnp.asarray(rng.uniform(0.05, 0.95, B))
    e1, e2 = jh.shape_fixed_s0(_P1T, p, s0), jh.shape_fixed_s0(_P1T, p, s0)
    for x, y in zip(e1, e2, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.fixture(autouse=True, scope="module")
def _x64():
    assert jnp.zeros(()).dtype == jnp.float64  # the properties are stated in float64
