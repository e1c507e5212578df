"""The doublet, U and C under a Laplace pressure (issue 12): the discrete P2 energy against the
chain's two-hair cell, its Gibbs test against the chain's pinning margin, the exact lowest point
of an arc, the sag transition of F against its closed form, the outcome codes (floods -> C or
U), U's verdict against the paper's U -> C line at P = 0, and `jaxhair point --state P2
--pressure` end to end.

Independent references: the chain model (a second implementation of the same functional, itself
checked against a shoelace polygon in tests/test_chain_pressure.py), dense sampling of the
circle, the closed-form sag line 8 cos(Omega) / (4 cos^2 Omega + D^2), and the exact
zero-pressure U -> C curve of jaxhair.boundaries."""

from __future__ import annotations

import json
import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import minor_arc

from jaxhair import boundaries, laplace, pressure, results, stability, suspended
from jaxhair import chain as ch
from jaxhair import discrete as dd
from jaxhair.params import HairParams, Scene, make_params
from jaxhair.results import RESULTS, STATES

D = 2.0
DEG = math.pi / 180.0
P2P = Scene("P2", pressure=True)
MESH = dd.Mesh(8, 8, "midpoint")
SPEC2 = ch.p2_spec(8, 8, pressure=True)


def _mirror_cell(y):
    """The chain's two-hair doublet cell of the discrete doublet variables ``y``."""
    s0 = jnp.sin(y[0]) ** 2
    q = y[1:]
    return jnp.concatenate([s0[None], q, s0[None], -q])


def _random_y(rng, scale=0.2):
    s0 = rng.uniform(0.2, 0.8)
    return jnp.asarray(np.concatenate([[np.arcsin(np.sqrt(s0))], rng.normal(size=16) * scale]))


@pytest.mark.parametrize("P", [0.3, -0.2, 0.0])
def test_doublet_pressure_energy_is_the_chain_cell(P):
    """Per hair, the discrete doublet under pressure is half the chain's mirror-symmetric
    two-hair cell (midpoint rule both): energies to rounding; at P = 0 both are the flat
    doublet (-(x(1) - x(s0)))."""
    rng = np.random.default_rng(2)
    p = make_params(2.0, 1.5, D, 0.0, pressure=P)
    for _ in range(3):
        y = _random_y(rng)
        e_disc = float(dd.energy(P2P, p, MESH, y))
        e_chain = float(ch.energy(_mirror_cell(y), SPEC2, p))
        assert abs(e_chain - 2.0 * e_disc) < 1e-14
        if P == 0.0:
            flat = float(dd.energy(Scene("P2"), make_params(2.0, 1.5, D), MESH, y))
            assert abs(e_disc - flat) < 1e-15


def test_doublet_gibbs_test_is_the_chain_margin():
    """The discrete doublet's tip test (alpha = pi/2 + the tip arc's half angle) agrees with
    the chain's Gibbs margin at the tips of gap 0 (arc end tangents): theta - (alpha - psi_tip)
    equals that margin, and the s0 arc floods exactly where the chain's lower arc does."""
    rng = np.random.default_rng(4)
    for P in (0.25, -0.15):
        p = make_params(1.9, 1.5, D, 0.0, pressure=P)
        for _ in range(3):
            y = _random_y(rng, 0.4)
            ob = dd.observables(P2P, p, MESH, y)
            margin = ch.pinning(_mirror_cell(y), SPEC2, p)
            assert abs(float(p.theta - (ob.alpha - ob.psi_tip)) - float(margin[0])) < 1e-13
            assert abs(float(margin[0]) - float(margin[1])) < 1e-13  # mirror symmetry
            floods = ch.gap_floods(_mirror_cell(y), SPEC2, p)
            assert bool(ob.floods) == bool(floods[1])


def test_arc_lowest_point_against_dense_samples():
    """pressure.arc_lowest_z (the circle's bottom if on the arc, else the lower end) against
    the lowest of 200001 points of the circle built independently (helpers.minor_arc), on
    random arcs of both signs of P: agreement to the sampling resolution (< 1e-9), and
    min(za, zb) at P = 0."""
    rng = np.random.default_rng(9)
    worst, n = 0.0, 0
    for _ in range(60):
        xa, za, xb, zb = rng.uniform(-1.0, 1.0, 4)
        P = rng.uniform(-1.4, 1.4)
        if abs(P) * math.hypot(xb - xa, zb - za) / 2 >= 0.99:
            continue
        got = float(pressure.arc_lowest_z(xa, za, xb, zb, P))
        worst = max(worst, abs(got - float(minor_arc(xa, za, xb, zb, P, 200001)[1].min())))
        n += 1
    assert n > 30 and worst < 1e-9
    assert float(pressure.arc_lowest_z(0.0, 1.0, 2.0, 0.5, 0.0)) == 0.5


@partial(jax.jit, static_argnums=0)
def _f_reasons(n, theta, w, D, P):
    """Reason codes and convergence of the discrete F state (suspended.f_state) on a batch."""
    sc = Scene("P1", tilted=True, pressure=True)
    p = HairParams(theta, w, D, 0.0 * w, 0.0 * w, P)
    f = jax.vmap(lambda q: suspended.f_state(sc, q, suspended.f_mesh(n)))(p)
    return f.reason, f.converged


def test_F_sag_transition():
    """F floods (reason FLOODS, outcome C) where its arc reaches the substrate: for straight
    vertical hairs exactly above P_sag = 8 / (4 + D^2) (D = 3: 0.6154, just above and below the
    line, w below w_B; the closed form checked against the arc's sag); laplace.f_floods says the
    same; and buckled hairs (tips sinking) flood above a w where laplace.f_floods starts
    (discrete and exact agree 0.01 away from it)."""
    p_sag = float(laplace.sag_pressure(3.0))
    # the closed form against the sag of the arc itself (f_sag: R (1 - cos beta)): the arc at
    # P_sag sags by exactly the tip height, cos(Omega); tips taller than D/2: never (inf)
    for D_, om in ((3.0, 0.0), (3.0, 0.3), (2.5, 0.0)):
        sag = float(laplace.f_sag(laplace.sag_pressure(D_, om), D_))
        assert abs(sag - math.cos(om)) < 1e-14
    assert math.isinf(float(laplace.sag_pressure(1.0)))
    assert int(results.outcome(STATES.F, RESULTS.floods, STATES.P1)) == STATES.C
    # buckled: the tips sink below the sag. Mostly the tip turns past 90 deg - beta first (its
    # arc would wrap onto the dry side: hairs_touch); near P_sag flooding comes first, in a
    # window just above w_B (D = 3.5, P = 0.487: w_B = 1.2032, flooding from 1.2095, the
    # crossing from ~1.225)
    D_, P_ = 3.5, 0.487
    w = np.linspace(1.19, 1.3, 2000)
    onset = w[np.argmax(np.asarray(jax.jit(laplace.f_floods)(w, P_, D_)))]
    assert float(laplace.buckling_w(P_, D_)) < onset < 1.22
    cases = [  # (D, P, w, floods)
        (3.0, p_sag - 0.005, 0.5, False),
        (3.0, p_sag + 0.005, 0.5, True),
        (D_, P_, onset - 0.01, False),
        (D_, P_, onset + 0.01, True),
    ]
    D, P, w, want = (jnp.asarray([c[i] for c in cases]) for i in range(4))
    reason, converged = _f_reasons(16, jnp.full(4, 2.9), w, D, P)
    assert np.all(np.asarray(converged))
    assert np.array_equal(np.asarray(reason) == stability.FLOODS, np.asarray(want))
    # metastable F on the other side of each line
    assert np.all(np.asarray(reason)[~np.asarray(want)] == stability.UPPER_BOUND)
    assert np.array_equal(np.asarray(laplace.f_floods(w, P, D)), np.asarray(want))


def test_outcome_of_a_flooding_state():
    """results.outcome: FLOODS sends P1 (and P1+/-) and F to C and the doublet to U; it takes
    precedence after the geometric failure (hairs_touch) and before the verdicts."""
    interior = jnp.asarray([STATES.P1, STATES.P1_plus, STATES.P2, STATES.P2])
    state = jnp.asarray([STATES.P1, STATES.P1_plus, STATES.P2, STATES.U])
    got = results.outcome(state, jnp.full(4, RESULTS.floods), interior)
    assert got.tolist() == [STATES.C, STATES.C, STATES.U, STATES.U]
    prec = results.PRECEDENCE
    assert prec.index(RESULTS.hairs_touch) < prec.index(RESULTS.floods)
    assert prec.index(RESULTS.floods) < min(
        prec.index(c) for c in (RESULTS.unstable, RESULTS.depinned, RESULTS.kkt_wrong_sign)
    )
    assert "floods" in results.message(RESULTS.floods)


def test_U_under_pressure_reduces_to_the_paper_U_to_C_line():
    """U from the chain (u_stability): at P = 0 its Gibbs margin gives theta_U->C = theta -
    margin, the exact zero-pressure line of jaxhair.boundaries (O(h^2): N = 16 and 32, error
    ratio ~4); under pressure it is a converged, stable, pinned state whose margin moves
    smoothly with P (linearly at small P)."""
    w = jnp.asarray([1.0, 2.0])
    theta = 80.0 * DEG
    exact = np.asarray(boundaries.unzip_collapse_curve(Scene("P2"), w).theta)
    k = jnp.asarray([0.0, math.pi])
    err = []
    for n in (16, 32):
        prm = HairParams(theta + 0 * w, w, D + 0 * w, 0 * w, 0 * w, 0 * w)
        pol, st = ch.u_stability(ch.u_spec(n, pressure=True), prm, k)
        assert np.all(np.asarray(pol.grad_norm) < 1e-10)
        err.append(theta - np.asarray(st.pin_margin) - exact)
    ratio = err[0] / err[1]
    # N = 32: 2.2e-5 and 2.1e-4 rad (w = 1, 2)
    assert np.all(np.abs(err[1]) < 5e-4) and np.all((3.5 < ratio) & (ratio < 4.5)), err
    # under pressure: converged, stable, pinned, not flooded; the margin responds linearly
    # at small P (continuous and differentiable through P = 0): m(0.02) - m(0) = 2 (m(0.01) -
    # m(0)) to 2% (the quadratic term)
    margins = {}
    for P in (0.0, 0.01, 0.02, 0.1):
        prm = HairParams(theta + 0 * w, w, D + 0 * w, 0 * w, 0 * w, P + 0 * w)
        _, st = ch.u_stability(ch.u_spec(16, pressure=True), prm, k)
        assert np.all(np.asarray(st.stable)) and not np.any(np.asarray(st.floods))
        margins[P] = np.asarray(st.pin_margin)
    d1, d2 = margins[0.01] - margins[0.0], margins[0.02] - margins[0.0]
    assert np.all(np.abs(d1) > 1e-4) and np.all(np.abs(d2 / d1 - 2.0) < 0.04), (d1, d2)


def test_cli_point_P2_under_pressure(capsys):
    """`jaxhair point --state P2 --pressure`: at theta = 120 deg (w = 2, D = 2, P = 0.1) the
    doublet is a metastable P2 (its s0 below the zero-pressure one: the pressure pushes the
    liquid down); at 100 deg its lower arc reaches the substrate before a P2 minimum exists, so
    it floods to U, which the U block finds metastable (pinned bridging arc)."""
    from jaxhair import cli

    out = {}
    for theta in (120, 100):
        cmd = ["point", "--state", "P2", "--theta", str(theta), "--w", "2", "--D", "2"]
        assert cli.main([*cmd, "--pressure", "0.1", "--n", "16", "--json"]) in (0, None)
        out[theta] = json.loads(capsys.readouterr().out)
    hi, lo = out[120], out[100]
    assert hi["discrete"]["state"] == "P2" and hi["discrete"]["metastable"]
    assert hi["outcome"] == "P2"
    s0_flat = max(r["s0"] for r in hi["analytic_zero_pressure"] if r["stable"])
    assert hi["discrete"]["s0"] < s0_flat
    assert lo["discrete"]["outcome"] == "U" and "floods" in lo["discrete"]["reason"]
    assert lo["U"]["metastable"] and lo["U"]["pin_margin_deg"] > 0 and lo["outcome"] == "U"


def test_doublet_pressure_terms_are_traced_and_vmap():
    """The doublet's pressure is a traced, differentiable parameter: dE/dP by autodiff equals
    a central difference, and a vmapped batch over P equals the loop."""
    y = _random_y(np.random.default_rng(1))

    def e(P):
        return dd.energy(P2P, make_params(2.0, 1.5, D, 0.0, pressure=P), MESH, y)

    h = 1e-5
    fd = (float(e(0.2 + h)) - float(e(0.2 - h))) / (2 * h)
    assert abs(float(jax.grad(e)(0.2)) - fd) < 1e-8
    Ps = jnp.asarray([-0.3, 0.0, 0.1, 0.4])
    np.testing.assert_allclose(jax.vmap(e)(Ps), [float(e(q)) for q in Ps], rtol=0, atol=1e-14)


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_implicit_derivatives_in_pressure(state):
    """The pressure is a design parameter of the discrete model: jaxhair.implicit's IFT
    derivatives of a minimiser under pressure (d s0/dP, and dE/dP by the envelope theorem)
    equal central differences of re-minimised solutions (h = 1e-4: agreement to ~1e-6,
    the differences' own error)."""
    from jaxhair import implicit

    sc = Scene(state, tilted=state == "P1", pressure=True)
    mesh = dd.mesh(16, n_lower=8)
    theta = 2.0 if state == "P1" else 2.1

    @jax.jit
    def s0_energy(P):
        p = make_params(theta, 2.0, D, 0.0, pressure=P)
        _, sol = implicit.minimise_differentiable(sc, p, mesh, s0=0.5)
        return sol.s0, sol.energy

    (s0, _), (ds0, de) = jax.jvp(s0_energy, (0.1,), (1.0,))
    h = 1e-4
    (sp, ep), (sm, em) = s0_energy(0.1 + h), s0_energy(0.1 - h)
    assert 0.05 < float(s0) < 0.95  # an interior minimum
    assert abs(float(ds0) - float(sp - sm) / (2 * h)) < 1e-6
    assert abs(float(de) - float(ep - em) / (2 * h)) < 1e-6


def test_stored_u_state_is_the_library():
    """stored.u_state (the command line's U block, a stored program) returns what
    chain.u_stability returns for the same point (N = 8)."""
    from jaxhair import stored

    p = make_params(1.5, 2.0, D, 0.0, pressure=0.1)
    st, psi_tip, energy = stored.u_state(p, 8)
    spec = ch.u_spec(8, pressure=True)
    pol, ref = ch.u_stability(spec, p, jnp.asarray([0.0, math.pi]))
    for name in ("lam_min", "pin_margin", "grad_norm", "stable", "floods", "arcs_clear"):
        np.testing.assert_allclose(getattr(st, name), getattr(ref, name), rtol=1e-12, atol=1e-15)
    assert abs(float(psi_tip) - float(ch.geometry(pol.x, spec, p)[0].psi[-1])) < 1e-13
    assert abs(float(energy) - 0.5 * float(ch.energy(pol.x, spec, p))) < 1e-13
