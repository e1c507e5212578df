"""The chain of hairs under a Laplace pressure (jaxhair.chain with ``pressure=True``, issue 12):
its energy against the single-hair pressure energy and against an independent polygon area,
P = 0 against the flat chain, the straight F chain's Bloch band (k = 0 at Euler's w_B, k = pi
first), the Gibbs margins of F against the exact F lines, P1's band under pressure, and the
critical point's w.

Cheap on purpose: N = 8 + 8 (or 16) meshes, a few batched calls; the full grids and the
N-convergence tables are in benchmarks/bench_chain_pressure.py (benchmarks/PRESSURE.md)."""

from __future__ import annotations

import dataclasses
import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_loop_vmap_jit_agree, liquid_interface_energy

from jaxhair import chain as ch
from jaxhair import discrete as dd
from jaxhair import laplace
from jaxhair.params import HairParams, Scene

D = 2.0
DEG = math.pi / 180.0


def _params(w, theta=0.5 * math.pi, omega=0.0, P=0.0, D=D):
    w = jnp.asarray(w, float)
    full = lambda v: jnp.broadcast_to(jnp.asarray(v, float), w.shape)  # noqa: E731
    return HairParams(full(theta), w, full(D), full(omega), full(0.0), full(P))


def _random_cell(spec, rng, scale=0.3):
    """Random cell variables: contacts in (0.2, 0.8) (lower first), curvatures ~ N(0, scale)."""
    x = rng.normal(size=spec.n_vars) * scale
    for lay in spec.layouts:
        c = np.sort(rng.uniform(0.2, 0.8, size=len(lay.free)))
        x[lay.offset : lay.offset + len(lay.free)] = c
    return jnp.asarray(x)


SPECS = {
    "P1": lambda pr: ch.p1_spec(8, 8, pressure=pr),
    "P2": lambda pr: ch.p2_spec(8, 8, pressure=pr),
    "U": lambda pr: ch.u_spec(12, pressure=pr),
    "F": lambda pr: ch.f_spec(12, pressure=pr),
}


@pytest.mark.parametrize("P, omega", [(0.3, 0.0), (-0.3, 0.1), (0.05, -0.2)])
def test_one_hair_cell_is_the_discrete_pressure_energy(P, omega):
    """One hair per cell under pressure is discrete.energy of Scene(pressure=True) with the
    midpoint rule (two codes for the same functional: same values and gradients to rounding)."""
    spec = ch.p1_spec(8, 8, pressure=True)
    mesh = dd.Mesh(8, 8, "midpoint")
    scene = Scene("P1", tilted=True, pressure=True)
    p = _params(1.7, theta=2.0, omega=omega, P=P)
    rng = np.random.default_rng(3)
    for _ in range(4):
        x = _random_cell(spec, rng)
        y = x.at[0].set(jnp.arcsin(jnp.sqrt(x[0])))  # discrete uses s0 = sin(zeta)^2
        e_chain, g_chain = jax.value_and_grad(ch.energy)(x, spec, p)
        e_disc, g_disc = jax.value_and_grad(lambda v: dd.energy(scene, p, mesh, v))(y)
        assert abs(float(e_chain) - float(e_disc)) < 1e-14
        # the chain's contact variable is s0, the discrete one zeta: dE/dzeta = dE/ds0 sin(2 zeta)
        np.testing.assert_allclose(g_chain[1:], g_disc[1:], rtol=0, atol=1e-13)
        assert abs(float(g_chain[0]) * float(jnp.sin(2.0 * y[0])) - float(g_disc[0])) < 1e-13


@pytest.mark.parametrize("name", list(SPECS))
def test_zero_pressure_is_the_flat_chain(name):
    """P = 0 in a pressure spec gives the flat chain's energy and gradient (the arc's series
    form at small chord P); at small P the difference is linear in P."""
    flat, with_p = SPECS[name](False), SPECS[name](True)
    rng = np.random.default_rng(7)
    x = _random_cell(flat, rng, 0.2)
    p_flat = dataclasses.replace(_params(1.3, theta=1.9, omega=0.05), pressure=None)
    e0, g0 = jax.value_and_grad(ch.energy)(x, flat, p_flat)
    e, g = jax.value_and_grad(ch.energy)(x, with_p, _params(1.3, theta=1.9, omega=0.05, P=0.0))
    assert abs(float(e) - float(e0)) < 1e-14
    np.testing.assert_allclose(g, g0, rtol=0, atol=1e-13)
    de = [
        float(ch.energy(x, with_p, _params(1.3, 1.9, 0.05, P=h))) - float(e0) for h in (1e-4, 2e-4)
    ]
    assert abs(de[1] / de[0] - 2.0) < 1e-3  # linear: the P^2 term is 1e-4 of the linear one


@pytest.mark.parametrize("name", ["P1", "P2", "U"])
@pytest.mark.parametrize("P", [0.3, -0.25])
def test_pressure_energy_against_liquid_polygon(name, P):
    """The pressure spec's interface + pressure energy (bending and wetting removed) equals
    sum(arc length) - P x (liquid area) of an explicit polygon (tests/helpers.py, shoelace on
    densely sampled arcs), relative to the straight F row. Checks the path bookkeeping (wetted
    sides down and up, flooded gaps, the F reference) independently of jaxhair.pressure.
    Tolerance 1e-8: the polygon's chord error for 20001 samples per arc (~1e-10) with margin."""
    spec = SPECS[name](True)
    rng = np.random.default_rng(11)
    p = _params(1.2, theta=0.5 * math.pi, P=P)  # cos(theta) = 0: no wetting terms
    for _ in range(2):
        x = _random_cell(spec, rng, 0.25)
        bending = sum(
            0.5
            * float(jnp.sum(x[lay.offset + len(lay.free) : lay.offset + lay.size] ** 2))
            / 1.2**2
            for lay in spec.layouts
        )
        got = float(ch.energy(x, spec, p)) - bending
        geo = ch.geometry(x, spec, p)
        hairs = [(np.asarray(g.x), np.asarray(g.z)) for g in geo]
        gaps = [
            None if gap.flooded else (geo[j].node[1], geo[(j + 1) % spec.n_hairs].node[0])
            for j, gap in enumerate(spec.gaps)
        ]
        n = geo[0].x.shape[0]
        straight = [(np.zeros(n), np.linspace(0.0, 1.0, n))] * spec.n_hairs
        tips = [(n - 1, n - 1)] * spec.n_hairs
        want = liquid_interface_energy(hairs, gaps, D, P) - liquid_interface_energy(
            straight, tips, D, P
        )
        assert abs(got - want) < 1e-8, (got, want)


def test_loop_vmap_jit_agree_under_pressure():
    spec = ch.p2_spec(8, 8, pressure=True)
    x = _random_cell(spec, np.random.default_rng(5), 0.2)
    P = jnp.array([0.0, 0.1, -0.2, 0.35])
    w = jnp.array([0.8, 1.2, 2.0, 3.0])
    assert_loop_vmap_jit_agree(
        lambda wi, pi: jax.value_and_grad(ch.energy)(x, spec, _params(wi, 1.9, 0.0, pi)), (w, P)
    )


@partial(jax.jit, static_argnums=0)
def _straight_f_band(spec, w, P, k):
    """Lowest eigenvalue of the straight F (x = 0) at every w (rows) and wavenumber k."""
    x0 = jnp.zeros(spec.n_vars)
    return jax.vmap(lambda wi: ch.bloch_spectrum(x0, spec, _params(wi, P=P), k)[:, 0])(w)


def _f_crossings(spec, P, k, lo, hi):
    """Per wavenumber in ``k``, the w where the straight F (x = 0) loses stability at k."""
    lo, hi = np.full(len(k), lo), np.full(len(k), hi)
    for _ in range(6):
        w = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 12)
        lam = _straight_f_band(spec, jnp.asarray(w.ravel()), P, k)
        lam = np.asarray(lam).reshape(len(k), 12, len(k))[np.arange(len(k)), :, np.arange(len(k))]
        i = np.maximum(np.argmax(lam < 0, axis=1), 1)
        lo, hi = w[np.arange(len(k)), i - 1], w[np.arange(len(k)), i]
    return 0.5 * (lo + hi)


def test_straight_F_chain_buckles_first_in_antiphase():
    """Straight F under P = 0.2 (D = 2): the k = 0 block loses stability at Euler's
    w_B = 2.48365 with an O(h^2) error, the alternating mode k = pi first, ~7% lower (2.300 at
    N = 32, benchmarks/PRESSURE.md), and w(k) falls monotonically from k = 0 to pi; the Bloch
    minimum equals the dense Hessian of a 4-hair chain."""
    P, w_b = 0.2, float(laplace.buckling_w(0.2, D))
    k = jnp.linspace(0.0, math.pi, 5)
    errs = []
    for n in (8, 16):
        w_k = _f_crossings(ch.f_spec(n, pressure=True), P, k, 1.5, 3.0)
        errs.append(w_k[0] - w_b)
        assert np.all(np.diff(w_k) < 0)  # shorter wavelengths buckle earlier
        assert w_k[-1] < 0.95 * w_b
    print("F chain k = 0 crossing errors, N = 8, 16:", errs)
    assert abs(errs[1]) < 3e-3 and 3.5 < errs[0] / errs[1] < 4.5  # O(h^2)
    spec = ch.f_spec(8, pressure=True)
    p = _params(2.4, P=P)
    x0 = jnp.zeros(spec.n_vars)
    dense = np.linalg.eigvalsh(np.asarray(ch.chain_hessian(ch.replicate(x0, 4), spec, p)))[0]
    bloch = float(jnp.min(ch.bloch_spectrum(x0, spec, p, ch.chain_wavenumbers(4))[:, 0]))
    assert abs(dense - bloch) < 1e-12 and bloch < 0  # unstable at w = 2.4 < w_B (antiphase)


def test_F_chain_gibbs_margins_are_the_exact_F_lines():
    """The F chain's Gibbs margin (both tip faces, arc tangents at the tips): straight vertical
    hairs below w_B give theta - (90 deg + beta) to rounding (F -> C); bent F (Omega = 5 deg,
    and buckled above w_B) gives theta - depinning_theta(w) (F -> P) with an O(h^2) error."""
    P, theta = 0.15, 2.6
    k = jnp.asarray([0.0, math.pi])
    # straight, tilted, buckled (w_B = 2.87; psi_tip + 90 + beta < 180 deg, else the arc would
    # meet the hair from its dry side: gap_arcs_clear, checked below at w = 3.3)
    cases = [(1.0, 0.0), (2.0, 5 * DEG), (3.0, 0.0)]
    w = jnp.asarray([c[0] for c in cases])
    om = jnp.asarray([c[1] for c in cases])
    exact = np.asarray(theta - laplace.depinning_theta(w, P, D, om))
    err = []
    for n in (16, 32):
        pol, st = ch.f_stability(ch.f_spec(n, pressure=True), _params(w, theta, om, P), k)
        assert np.all(np.asarray(pol.grad_norm) < 1e-10)
        err.append(np.asarray(st.pin_margin) - exact)
    assert abs(err[1][0]) < 1e-13  # straight: the arc angle beta only
    ratio = err[0][1:] / err[1][1:]
    # N = 32: 3.8e-5 (tilted), 1.6e-3 (buckled, where psi_tip ~ 4 sqrt(w/w_B - 1) is steep)
    assert np.all(np.abs(err[1][1:]) < [1e-4, 3e-3]) and np.all((3.5 < ratio) & (ratio < 4.5)), err
    # the buckled uniform F is stable at k = 0 and pi (benchmarks/PRESSURE.md)
    assert float(st.lam_min[2]) > 0 and bool(st.arcs_clear[2])
    # at w = 3.3 the buckled tip turns past 90 deg - beta: its left-face arc would wrap onto
    # the dry side (the angle pi/2 + beta + psi_tip > pi): flagged, not a pinned F
    spec = ch.f_spec(16, pressure=True)
    _, st = ch.f_stability(spec, _params(jnp.asarray([3.3]), theta, 0.0, P), k)
    assert float(laplace.depinning_theta(3.3, P, D)) > math.pi
    assert not bool(st.arcs_clear[0]) and not bool(st.stable[0])


def test_P1_loses_its_all_wavelength_stability_under_pressure():
    """At P = 0.1, w = 0.80 (D = 2, N = 16) the P1 branch has pinned states, clear of every
    hair, that are stable with periodicity enforced (k = 0) but unstable at k = pi, over a
    band wider than 0.05 deg in theta (0.12 deg at N = 32; at P = 0 it is 7e-4 deg and closes
    at w* = 0.88, benchmarks/CHAIN_RESULTS.md). Same states at P = 0: no such band at these
    contact points."""
    spec = ch.p1_spec(8, 8, pressure=True)
    s0 = jnp.linspace(0.80, 0.90, 21)
    band, theta_band = {}, {}
    for P in (0.0, 0.1):
        theta, lam0, lam_pi, margin, g = ch.edges_at_contact(spec, _params(0.8 + 0 * s0, P=P), s0)
        assert np.all(np.asarray(g) < 1e-10)
        inside = (np.asarray(lam0) > 0) & (np.asarray(lam_pi) < 0) & (np.asarray(margin) > 0)
        band[P] = np.flatnonzero(inside)
        theta_band[P] = np.degrees(np.asarray(theta))[inside]
    assert band[0.0].size <= 1  # the N = 16 band at P = 0: s0 in (0.8870, 0.8914)
    assert band[0.1].size >= 3 and np.ptp(theta_band[0.1]) > 0.05
    # the middle band state through the full driver (9 wavenumbers): periodic-stable, not
    # stable, every arc inside its gap
    s_in = s0[band[0.1][band[0.1].size // 2]]
    _, st = ch.stability_at_contact(spec, _params(0.8, P=0.1), s_in, ch.wavenumbers(9))
    assert bool(st.periodic_stable) and not bool(st.stable) and bool(st.arcs_clear)
    assert float(st.k_min) == pytest.approx(math.pi)


def test_critical_point_under_pressure():
    """pressure_critical_point: at P = 0 it is 1/sqrt(D) (eq. criticalPoint) for vertical and
    tilted hairs; under pressure its theta is on the exact F -> P line and the discrete
    equilibrium angle at s0 -> 1 approaches it; and its w separates a P1 branch whose theta_eq
    rises to s0 = 1 (continuous P1 <-> F) from one with an interior fold."""
    for om in (0.0, 5 * DEG):
        cp = ch.pressure_critical_point(0.0, D, om, n_lower=8, n_upper=8)
        assert cp.found and abs(cp.w - 1.0 / math.sqrt(D)) < 1e-6
        assert abs(cp.theta - (0.5 * math.pi + om)) < 1e-12
    cp = ch.pressure_critical_point(0.1, D, 5 * DEG, n_lower=8, n_upper=8)
    assert cp.found and 0.69 < cp.w < 0.71
    # the paper's 90 + beta + Omega is low by psi_tip - Omega (the F hair is bent)
    paper = float(laplace.critical_theta(0.1, D, 5 * DEG))
    assert cp.theta - paper > 0.2 * DEG
    # theta_eps - theta is linear in eps (the fold at s0 = 1 - eps sits at w_c + O(eps)): its
    # linear extrapolation from the two smallest eps meets theta to 1e-5 rad (N = 16)
    assert np.all(np.diff(np.abs(cp.theta_eps - cp.theta)) < 0)
    assert abs(2.0 * cp.theta_eps[2] - cp.theta_eps[1] - cp.theta) < 1e-5
    # Omega < 0 (P1-): the tip leans away from the contact, the fold meets s0 = 1 below the
    # paper's theta; the discrete equilibrium angle approaches it from below
    cm = ch.pressure_critical_point(0.1, D, -5 * DEG, n_lower=8, n_upper=8)
    assert cm.found and cm.theta < float(laplace.critical_theta(0.1, D, -5 * DEG)) - 0.2 * DEG
    # ... but that tip is depinned on its other face there, so P1- has no critical point
    # (as boundaries.critical_point at P = 0); vertical and forward-tilted hairs have one
    assert not cm.pinned and cp.pinned
    assert np.all(np.diff(cm.theta_eps) > 0) and np.all(cm.theta_eps < cm.theta)
    assert abs(2.0 * cm.theta_eps[2] - cm.theta_eps[1] - cm.theta) < 1e-5
    spec = ch.p1_spec(8, 8, pressure=True)
    s0 = jnp.asarray(1.0 - np.geomspace(0.1, 1e-3, 12))
    for dw, rises in ((-0.01, True), (0.01, False)):
        theta = ch.edges_at_contact(spec, _params(cp.w + dw + 0 * s0, omega=5 * DEG, P=0.1), s0)[0]
        assert bool(np.all(np.diff(np.asarray(theta)) > 0)) == rises
