"""Finite drops on a row of hairs (jaxhair.drop): the cap's geometry against mpmath, the
structured Hessian against autodiff through the implicit cap angle, the rigid limit's receding
angle against its closed form, the linear cantilever at small loads, interior hairs against the
exact F state under the same pressure, mirror symmetry, the area constraint along a protocol,
loop = vmap, one program per row, and the command's bad input.

Every solve uses one row shape (M = 12 hairs, N = 8 segments), so the suite compiles the drop
solver once."""

from __future__ import annotations

import importlib
import math

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest

from jaxhair import drop, laplace, pressure
from jaxhair.params import HairParams
from jaxhair.results import RESULTS

M, N = 12, 8
DEG = math.pi / 180.0


def _params(theta_deg, w, D=2.0, omega_deg=0.0):
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    return HairParams(f(theta_deg * DEG), f(w), f(D), f(omega_deg * DEG))


def _solve(p, il, ir, area, q0=None):
    q0 = jnp.zeros((M, N)) if q0 is None else q0
    return drop.solve(q0, p, drop.layout(M, il, ir, area))


@pytest.mark.parametrize("phi", [1e-3, 0.05, 0.7, math.pi / 2, 2.5, 3.1])
def test_cap_against_mpmath(phi):
    """Cap length, area and curvature on a chord against mpmath's R = c / (2 sin phi),
    2 R phi, R^2 (phi - sin phi cos phi) at 40 digits; relative 1e-9 (the closed forms lose
    eps / phi^2 at phi = 1e-3, module docstring), 1e-13 elsewhere."""
    mp.mp.dps = 40
    c = 3.7
    R = mp.mpf(c) / (2 * mp.sin(phi))
    tol = 1e-9 if phi < 0.01 else 1e-13
    assert float(drop.cap_length(c, phi)) == pytest.approx(float(2 * R * phi), rel=tol)
    want = R**2 * (phi - mp.sin(phi) * mp.cos(phi))
    assert float(drop.cap_area(c, phi)) == pytest.approx(float(want), rel=tol)
    assert float(drop.cap_curvature(c, phi)) == pytest.approx(float(1 / R), rel=1e-14)


@pytest.mark.parametrize("u", [0.0, 1e-5, 5e-4, 2e-3, 0.3, 0.9])
def test_gap_arc_against_mpmath(u):
    """The gap arcs' length and sag area (half-angle form, series below alpha = 1e-3) against
    mpmath's 2 R alpha and R^2 (alpha - sin alpha cos alpha), alpha = arcsin(u), u = kappa c / 2,
    at 40 digits: relative 1e-12 (1e-9 for the area at alpha = 2e-3, where the closed form
    loses eps / alpha^2); exactly 0 area at u = 0. jaxhair.pressure's arc_length agrees to
    1e-12 as well (its segment_area is a difference of two O(c) numbers: not compared)."""
    mp.mp.dps = 40
    c = 2.0
    kappa = 2.0 * u / c
    length, area = drop.gap_arc(jnp.asarray(c), jnp.asarray(kappa))
    assert float(length) == pytest.approx(float(pressure.arc_length(c, kappa)), rel=1e-12)
    if u == 0.0:
        assert float(area) == 0.0 and float(length) == c
        return
    a = mp.asin(u)
    R = mp.mpf(c) / (2 * mp.mpf(u))
    assert float(length) == pytest.approx(float(2 * R * a), rel=1e-12)
    tol = 1e-9 if 1e-3 <= u < 0.01 else 1e-12
    assert float(area) == pytest.approx(float(R**2 * (a - mp.sin(a) * mp.cos(a))), rel=tol)


_HM, _HN = 5, 4  # the small row of the Hessian test: its programs take the layout as an argument


def _reduced_energy(x, where):
    solve_mod = importlib.import_module("jaxhair.drop.solve")
    q, c = solve_mod._split(x, _HM, _HN)
    return drop.energy(q, _params(115.0, 1.3, 2.0, 7.0), where, c)


@jax.jit
def _structured(x, where):
    solve_mod = importlib.import_module("jaxhair.drop.solve")
    return solve_mod._reduced(_params(115.0, 1.3, 2.0, 7.0), where, (_HM, _HN))[1](x)


# one program each for both layouts of the test (pinned, sliding): the layout is traced
_energy_jit = jax.jit(_reduced_energy)
_grad_jit = jax.jit(jax.grad(_reduced_energy))
_hessian_jit = jax.jit(jax.hessian(_reduced_energy))


@pytest.mark.parametrize("sliding", [False, True], ids=["pinned", "sliding"])
def test_structured_hessian_against_autodiff_and_differences(sliding):
    """The solver's gradient and Hessian (the Lagrangian's on the constraint's tangent space,
    assembled through the hairs' features) at a random bent row under a drop, tilted, with every
    gap end pinned or with three contacts sliding (P1+, P1- and P2 gaps, at random heights):
    the gradient equals autodiff of the reduced energy through the implicit cap angle (jax.grad
    of drop.energy, its custom_jvp) to 1e-13, and central differences of the energy (step 1e-6:
    error ~1e-9); on the variables (curvatures and sliding contacts) the Hessian equals
    jax.hessian of the same reduced energy to 1e-10 and, times four random directions, central
    differences of the gradient (step 1e-6, error ~1e-9 relative to |H| ~ 1); it is
    symmetric; pinned contacts get no gradient and a diagonal above the rest's spectrum."""
    m, n = _HM, _HN
    free_a, free_b = ([0, 1, 0, 0], [0, 1, 1, 0]) if sliding else (None, None)
    where = drop.layout(m, 1, 4, 8.0, free_a=free_a, free_b=free_b)
    key = jax.random.PRNGKey(3)
    q = 0.1 * jax.random.normal(key, (m * n,))
    contacts = 0.6 + 0.3 * jax.random.uniform(jax.random.PRNGKey(5), (2 * (m - 1),))
    x = jnp.concatenate([q, contacts])
    var = np.concatenate([np.ones(m * n, bool), np.asarray(where.free_a) > 0.5])
    var = np.concatenate([var, np.asarray(where.free_b) > 0.5])
    assert var.sum() == m * n + (3 if sliding else 0)
    e, g, h = _structured(x, where)

    def f(v):
        return _energy_jit(v, where)

    assert float(e) == pytest.approx(float(f(x)), rel=1e-14)
    np.testing.assert_allclose(g, _grad_jit(x, where), atol=1e-13)
    assert np.all(np.asarray(g)[~var] == 0.0)
    eps = 1e-6
    basis = np.eye(x.shape[0])[var]
    fd = [(f(x + eps * b) - f(x - eps * b)) / (2 * eps) for b in basis[-6:]]
    np.testing.assert_allclose(np.asarray(fd), np.asarray(g)[var][-6:], atol=1e-8)
    np.testing.assert_allclose(h, h.T, atol=1e-13)
    hv = np.asarray(h)[np.ix_(var, var)]
    np.testing.assert_allclose(hv, np.asarray(_hessian_jit(x, where))[np.ix_(var, var)], atol=1e-10)
    assert np.all(np.diag(np.asarray(h))[~var] > np.abs(np.linalg.eigvalsh(hv)).max())
    dirs = jax.random.normal(jax.random.PRNGKey(4), (4, x.shape[0])) * var
    for v in dirs:
        fd_h = (_structured(x + eps * v, where)[1] - _structured(x - eps * v, where)[1]) / (2 * eps)
        np.testing.assert_allclose(np.asarray(fd_h)[var], (h @ v)[var], atol=1e-7)


def test_shoelace_to_the_tip_against_quadrature():
    """A hair's shoelace integral int_c^1 (x dz - z dx) from a contact to its tip (the liquid
    area above a sliding contact), exact for the mesh's circular-arc segments, against the
    trapezoid rule on 20001 points of the same curve (error ~1e-10 at this bending): 1e-9,
    for contacts at a node, inside segments, at the root and at the tip (0); the contact
    points are the curve's points and the wetted lengths 1 - c."""
    from jaxhair.chain import fixed_mesh
    from jaxhair.drop import model

    q = 0.6 * jax.random.normal(jax.random.PRNGKey(0), (N,))
    omega = 0.1
    geo = fixed_mesh.geometry(q[None], omega)
    for c in (0.0, 0.33, 0.5, 0.875, 0.99, 1.0):
        f = model.hair_features(q, jnp.asarray(c), jnp.asarray(0.25), omega)
        s = np.linspace(c, 1.0, 20001)
        many = fixed_mesh.Geometry(*(jnp.repeat(a, s.size, 0) for a in geo))
        xs, zs = (np.asarray(v) for v in fixed_mesh.contact_points(many, jnp.asarray(s)))
        trap = np.sum(
            0.5 * (xs[:-1] + xs[1:]) * np.diff(zs) - 0.5 * (zs[:-1] + zs[1:]) * np.diff(xs)
        )
        assert float(f[6]) == pytest.approx(trap, abs=1e-9)
        np.testing.assert_allclose(np.asarray(f[2:4]), [xs[0], zs[0]], atol=1e-15)
        assert float(f[8]) == pytest.approx(1.0 - c, abs=1e-15)
        assert float(f[9]) == pytest.approx(0.75, abs=1e-15)
    assert float(model.hair_features(q, 1.0, 1.0, omega)[6]) == 0.0


@pytest.fixture(scope="module")
def depinned_drop():
    """A drop on flexible, mildly hydrophobic hairs (theta_Y = 105 deg, w = 2): placed on F
    tips, its gaps' ends fail the Gibbs test at the tips and slide down (P1 gaps), and the
    protocol relaxes it to a state where every gap holds."""
    d = drop.equilibrium(105.0 * DEG, 2.0, 2.0, n_hairs=M, area=50.0, n_segments=N)
    pinned = _solve(_params(105.0, 2.0), d.i_left, d.i_right, 50.0)
    return d, pinned


def test_gaps_depin_into_partially_suspended_states(depinned_drop):
    """The drop ends metastable with sliding contacts (P1+ on its left half, P1- on its right
    half, F between them: the symmetric row breaks its symmetry in the middle pair of gaps,
    where one gap's release relieves its mirror's), at its area to 1e-12; the same drop with
    every gap end pinned at the tips fails the Gibbs test (depinned) and has the higher
    energy."""
    d, pinned = depinned_drop
    r = d.result
    assert d.stopped == "" and bool(r.metastable), int(r.reason)
    codes = d.gap_codes[d.gap_codes >= 0]
    half = codes.size // 2
    assert np.any(codes[:half] == 1) and np.any(codes[half:] == 2)
    assert set(codes[:half]) <= {0, 1} and set(codes[half:]) <= {0, 2}
    assert abs(float(r.area) - 50.0) < 1e-12
    assert int(pinned.reason) & RESULTS.depinned
    assert float(r.energy) < float(pinned.energy)
    hairs, gaps = drop.states(d.i_left, d.i_right, d.gap_codes)
    assert hairs[d.i_left] == "edge" and gaps[d.i_left - 1] == "dry"
    assert set(gaps) <= {"dry", *drop.GAP_STATES}


def test_sliding_contacts_meet_their_hair_at_young_angle(depinned_drop):
    """At every sliding contact the gap's arc (curvature P) meets the hair at theta_Y through
    the liquid, Young's law, which the minimisation never imposes (it follows from the energy's
    stationarity in the contact): angle between the arc's direction at the contact and the
    hair's tangent there (toward the tip, the wet side) equal to theta_Y to 1e-7 rad (the
    gradient is below 1e-10)."""
    from jaxhair.chain import fixed_mesh

    d, _ = depinned_drop
    r = d.result
    kappa = float(r.margins.pressure)
    q = np.asarray(r.q)
    geo = fixed_mesh.geometry(jnp.asarray(q), 0.0)
    psi = np.asarray(geo.psi)
    roots = 2.0 * np.arange(M)
    cont = np.asarray(r.contacts)

    def point(hair, s):
        x, z = fixed_mesh.contact_points(
            fixed_mesh.Geometry(*(a[hair : hair + 1] for a in geo)), jnp.asarray([s])
        )
        i = min(int(s * N), N - 1)
        tangent_angle = psi[hair, i] + (psi[hair, i + 1] - psi[hair, i]) * (s * N - i)
        return roots[hair] + float(x[0]), float(z[0]), tangent_angle

    checked = 0
    for g in np.nonzero(d.gap_codes > 0)[0]:
        (xa, za, ta), (xb, zb, tb) = point(g, cont[g, 0]), point(g + 1, cont[g, 1])
        chord = math.hypot(xb - xa, zb - za)
        alpha = math.asin(0.5 * kappa * chord)
        ex, ez = (xb - xa) / chord, (zb - za) / chord
        for end, free in ((0, d.gap_codes[g] >= 2), (1, d.gap_codes[g] % 2 == 1)):
            if not free:
                continue
            if end == 0:  # the arc leaves a turned clockwise from the chord (it sags)
                ux, uz = (
                    ex * math.cos(alpha) + ez * math.sin(alpha),
                    ez * math.cos(alpha) - ex * math.sin(alpha),
                )
                t = ta
            else:
                ux, uz = (
                    -ex * math.cos(alpha) + ez * math.sin(alpha),
                    -ez * math.cos(alpha) - ex * math.sin(alpha),
                )
                t = tb
            angle = math.acos(ux * math.sin(t) + uz * math.cos(t))
            assert angle == pytest.approx(105.0 * DEG, abs=1e-7)
            checked += 1
    assert checked >= 2


def test_rigid_receding_angle_closed_form():
    """Rigid hairs (w = 0.02), Omega = 0: shrinking a drop makes both edges recede together,
    one pitch each, where chi = theta_R + alpha = 2 theta_Y - 180 deg, alpha = arcsin(sin
    theta_R / K) the gap arcs' half-angle on a span of K gaps (straight tips at one height).
    Tolerance 0.02 deg: the bisection leaves the area to ~1e-3 L^2 (12 halvings of a 2.7 L^2
    step, d theta / dA < 5 deg / L^2), the hairs deflect by ~w^2 / 3 ~ 1e-4."""
    theta_y = 120.0
    loop = drop.hysteresis(
        theta_y * DEG,
        0.02,
        2.0,
        n_hairs=M,
        area_min=6.0,
        area_max=60.0,
        steps=20,
        n_segments=N,
    )
    assert loop.stopped == ""
    recedes = [j for j in loop.jumps if j["kind"] == "recede"]
    assert len(recedes) >= 2
    spans = loop.i_right - loop.i_left
    for j in recedes:
        before = int(spans[j["step"] - 1])  # the span of the step before the jump
        want = _receding_closed_form(theta_y, before)
        assert j["theta_deg"] == pytest.approx(want, abs=0.02)
    # both edges at once, with equal angles (symmetric row and drop)
    by_step = {}
    for j in recedes:
        by_step.setdefault(j["step"], []).append(j)
    for js in by_step.values():
        assert sorted(j["edge"] for j in js) == ["left", "right"]
        assert js[0]["theta_deg"] == pytest.approx(js[1]["theta_deg"], abs=1e-9)
    # one pitch per edge per jump
    il = loop.i_left
    assert set(np.abs(np.diff(il))) <= {0, 1}
    np.testing.assert_allclose(loop.theta_left, loop.theta_right, atol=1e-9)
    # the area constraint held along the whole protocol
    assert loop.area_error.max() < 1e-10


def _receding_closed_form(theta_y, k):
    target = (2.0 * theta_y - 180.0) * DEG
    lo, hi = 1e-6, target
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if mid + math.asin(math.sin(mid) / k) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi) / DEG


@pytest.mark.parametrize("w", [0.05, 0.1, 0.2])
def test_edge_hair_linear_cantilever(w):
    """Small loads: the edge hair's tip deflection equals the linear cantilever's F L^3 / 3K,
    i.e. delta / L = F_x w^2 / 3 with F_x (units gamma) the net horizontal pull of the cap and
    the edge gap's arc on the tip (Dev, Dey & Mugele 2019). Relative 3 w^2 + 2e-3: the large-
    deflection correction is O(delta^2) ~ (F w^2)^2 and the mesh's O(h^2) with N = 8."""
    p = _params(120.0, w)
    r = _solve(p, 3, 8, 30.0)
    assert bool(r.metastable)
    m = r.margins
    phi, c = float(m.phi), float(r.tip_x[8] - r.tip_x[3])
    kappa = 2 * math.sin(phi) / c
    cg = float(r.tip_x[4] - r.tip_x[3])
    alpha = math.asin(0.5 * kappa * cg)
    f_x = math.cos(float(m.theta_left)) + math.cos(alpha)
    delta = float(r.tip_x[3]) - 3 * 2.0
    want = f_x * w * w / 3.0
    assert delta == pytest.approx(want, rel=3 * w * w + 2e-3)


def test_edge_hair_departs_from_linear_at_large_load():
    """At w = 2 the linear cantilever overestimates the tip deflection of the edge hair by
    more than 10 % (large deflection: the pull turns with the tip)."""
    p = _params(120.0, 2.0)
    r = _solve(p, 3, 8, 30.0)
    m = r.margins
    f_x = math.cos(float(m.theta_left)) + 1.0
    delta = float(r.tip_x[3]) - 6.0
    assert delta < 0.9 * f_x * 4.0 / 3.0


def test_interior_hairs_match_the_exact_f_state_under_pressure():
    """The middle hair of a wide drop (8 gaps) feels the same load as the periodic F state
    under the drop's pressure: its tip angle equals jaxhair.laplace.psi_tip(w, P, D) (the exact
    elliptic solution) to 2e-3 rad (the N = 8 mesh's O(h^2) error, measured 1e-3), and the
    hairs next to the edges differ from it (the edge's pull)."""
    p = _params(130.0, 1.2)
    r = _solve(p, 1, 9, 40.0)
    assert bool(r.converged)
    P = float(r.margins.pressure)
    exact = float(laplace.psi_tip(1.2, P, 2.0))
    assert float(r.tip_psi[5]) == pytest.approx(exact, abs=2e-3)
    assert abs(float(r.tip_psi[1]) - exact) > 1e-2


def test_mirror_symmetry_swaps_edges():
    """Omega -> -Omega on a span centred in the row swaps the left and right edges: angles,
    margins and tip angles mirrored to 1e-10."""
    a = _solve(_params(125.0, 1.0, 2.0, 8.0), 3, 8, 30.0)
    b = _solve(_params(125.0, 1.0, 2.0, -8.0), 3, 8, 30.0)
    assert float(a.margins.theta_left) == pytest.approx(float(b.margins.theta_right), abs=1e-10)
    assert float(a.margins.theta_right) == pytest.approx(float(b.margins.theta_left), abs=1e-10)
    assert float(a.margins.advance_left) == pytest.approx(float(b.margins.advance_right), abs=1e-10)
    np.testing.assert_allclose(np.asarray(a.tip_psi), -np.asarray(b.tip_psi)[::-1], atol=1e-10)
    # the tilt makes the edges differ (anisotropy), by much more than the tolerance
    assert abs(float(a.margins.advance_left - a.margins.advance_right)) > 0.1


def test_tilt_shifts_the_rigid_advancing_margin():
    """Rigid tilted hairs: the advance margin of the left edge is theta_Y + 90 deg - Omega -
    theta_app and of the right one theta_Y + 90 deg + Omega - theta_app (the tip's inner normal
    turns with the hair), to w^2 rad = 0.023 deg at w = 0.02: the edge hair's tip turns by
    F_x w^2 / 2 with the net pull F_x < 2."""
    om, w = 12.0, 0.02
    r = _solve(_params(110.0, w, 2.0, om), 3, 8, 30.0)
    m = r.margins
    tl, tr = float(m.theta_left) / DEG, float(m.theta_right) / DEG
    tol = w * w / DEG
    assert float(m.advance_left) / DEG == pytest.approx(110 + 90 - om - tl, abs=tol)
    assert float(m.advance_right) / DEG == pytest.approx(110 + 90 + om - tr, abs=tol)


def test_energy_decreases_and_constraint_holds():
    """From several starts (straight, and two random bent rows) Newton ends below the start's
    energy (within 64 ulp, the line search's allowance), converged, at the target area to
    1e-12 L^2."""
    p = _params(120.0, 0.8)
    where = drop.layout(M, 3, 8, 30.0)
    for seed in (None, 0, 1):
        q0 = (
            jnp.zeros((M, N))
            if seed is None
            else 0.05 * jax.random.normal(jax.random.PRNGKey(seed), (M, N))
        )
        r = drop.solve(q0, p, where)
        assert bool(r.converged)
        e0 = float(drop.energy(q0, p, where))
        assert float(r.energy) <= e0 + 64 * np.finfo(float).eps * (1 + abs(e0))
        assert abs(float(r.area) - 30.0) < 1e-12


def test_loop_vmap_and_one_program():
    """solve_batch over areas and spans equals a loop of solve (to 1e-12) on a small row
    (5 hairs, 4 segments: the vmapped program is compiled for this test alone), and solve
    does not recompile for new areas, spans or angles (one program per row shape)."""
    p = _params(120.0, 0.8)
    _solve(p, 3, 8, 30.0)
    program = importlib.import_module("jaxhair.drop.solve")._solve
    before = program._cache_size()
    _solve(_params(118.0, 0.7), 4, 7, 20.0)
    # sliding contacts are traced too
    where = drop.layout(M, 3, 8, 30.0, free_a=[0, 0, 0, 1] + [0] * 7)
    drop.solve(jnp.zeros((M, N)), p, where, 0.9 * drop.pinned_contacts(M))
    assert program._cache_size() == before
    m, n = 5, 4
    areas, spans = [5.0, 9.0], [(1, 3), (0, 4)]
    loop = [
        drop.solve(jnp.zeros((m, n)), p, drop.layout(m, il, ir, a))
        for (il, ir), a in zip(spans, areas, strict=True)
    ]
    wheres = [drop.layout(m, il, ir, a) for (il, ir), a in zip(spans, areas, strict=True)]
    stack = lambda *xs: jnp.stack(xs)  # noqa: E731
    batch = drop.solve_batch(
        jnp.zeros((2, m, n)),
        jax.tree_util.tree_map(lambda v: jnp.stack([v, v]), p),
        jax.tree_util.tree_map(stack, *wheres),
    )
    for k, r in enumerate(loop):
        np.testing.assert_allclose(batch.q[k], r.q, atol=1e-12)
        assert float(batch.margins.theta_left[k]) == pytest.approx(
            float(r.margins.theta_left), abs=1e-12
        )


@pytest.mark.parametrize(
    "argv, word",
    [
        (["drop", "--theta", "120", "--w", "1", "--area", "20", "--hairs", "2"], "--hairs"),
        (["drop", "--theta", "120", "--w", "1", "--area", "1e6"], "--area"),
        (["drop", "--theta", "120", "--w", "1", "--area", "-1"], "--area"),
        (["drop", "--theta", "120", "--w", "1", "--area", "20", "--span", "40"], "--span"),
        (
            [
                "hysteresis",
                "--theta",
                "120",
                "--w",
                "1",
                "--area-min",
                "5",
                "--area-max",
                "20",
                "--steps",
                "0",
            ],
            "--steps",
        ),
        (
            ["hysteresis", "--theta", "120", "--w", "1", "--area-min", "30", "--area-max", "20"],
            "--area-max",
        ),
    ],
)
def test_cli_bad_input(argv, word, tmp_path, capsys):
    """Bad input exits 2 with one line naming the parameter and its range; nothing written."""
    from jaxhair.cli import main

    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err
    assert "range" in err or "exceed" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"theta": 4.0}, "theta"),
        ({"w": -1.0}, "w"),
        ({"n_hairs": 2}, "hairs"),
        ({"area": 0.0}, "area"),
        ({"span": 0}, "span"),
    ],
)
def test_api_bad_input_names_the_parameter(kwargs, word):
    """The Python entry point validates on the host: ValueError naming the parameter."""
    args = {"theta": 2.0, "w": 1.0, "D": 2.0, "n_hairs": M, "area": 20.0, **kwargs}
    with pytest.raises(ValueError, match=word):
        drop.equilibrium(args.pop("theta"), args.pop("w"), args.pop("D"), **args)


def test_cli_drop_and_hysteresis_json(tmp_path, capsys):
    """`jaxhair drop --json` reports the drop's gap and hair states and its contacts (the
    depinned drop of the fixture: P1 gaps under it), matching the library's equilibrium to
    1e-9; `jaxhair hysteresis --json` records every step's gap states; `--out` writes the
    figures."""
    import json

    from jaxhair.cli import main

    common = ["--theta", "105", "--w", "2", "--D", "2", "--hairs", str(M), "--n", str(N)]
    assert main(["drop", *common, "--area", "50", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    d = drop.equilibrium(105.0 * DEG, 2.0, 2.0, n_hairs=M, area=50.0, n_segments=N)
    hairs, gaps = drop.states(d.i_left, d.i_right, d.gap_codes)
    assert out["gap_states"] == gaps and out["hair_states"] == hairs
    assert "P1+" in gaps and "P1-" in gaps
    np.testing.assert_allclose(out["contacts"], np.asarray(d.result.contacts), atol=1e-9)
    assert out["theta_app_left_deg"] == pytest.approx(float(d.result.margins.theta_left) / DEG)
    assert (tmp_path / "drop.png").is_file()
    argv = ["hysteresis", *common, "--area-min", "44", "--area-max", "50", "--steps", "2"]
    assert main([*argv, "--json", "--quiet"]) == 0
    loop = json.loads(capsys.readouterr().out)["loop"]
    assert len(loop["gap_states"]) == len(loop["area"]) == 5
    assert all(len(g) == M - 1 for g in loop["gap_states"])
    assert "P1+" in loop["gap_states"][0]


def test_interior_p1_hairs_match_the_periodic_p1_under_the_drops_pressure():
    """A wide drop (12 gaps, A = 230 L^2) on floppy hairs (theta_Y = 95 deg, w = 2) depins into
    P1+ under its left half and P1- under its right half (a tip-tip doublet pair in the
    middle, where the two meet). A hair in the middle of the P1+ region carries the periodic
    P1 state under the drop's own pressure: its contact s0 and tip angle against the discrete
    single-hair P1 under the same P (jaxhair.stored.discrete_point, N = 64; its own mesh error
    5e-6 in s0, from N = 16 / 64 / 256) to 3e-3 in s0 and 0.3 deg (measured 1.6e-3 and 0.17 deg:
    the region is six gaps wide and the drop's mesh N = 8; at N = 16 the angle moves 0.11 deg
    closer, s0 by 1e-4, so what is left of s0 is the region's finite width)."""
    from jaxhair import discrete, stored
    from jaxhair.params import Scene, make_params

    d = drop.equilibrium(95.0 * DEG, 2.0, 2.0, n_hairs=24, area=230.0, n_segments=N)
    r = d.result
    assert d.stopped == "" and bool(r.metastable), int(r.reason)
    codes = d.gap_codes[d.i_left : d.i_right]
    assert list(codes[:5]) == [1] * 5 and list(codes[-5:]) == [2] * 5
    hair = d.i_left + 3  # its left contact is gap (hair - 1)'s b
    s0_drop = float(r.contacts[hair - 1, 1])
    scene = Scene("P1", pressure=True)
    p = make_params(95.0 * DEG, 2.0, 2.0, scene=scene, pressure=float(r.margins.pressure))
    verdict, _, psi_tip = stored.discrete_point(scene, p, discrete.mesh(64), 0.2)
    assert bool(verdict.metastable)
    assert s0_drop == pytest.approx(float(verdict.s0), abs=3e-3)
    assert float(r.tip_psi[hair]) / DEG == pytest.approx(float(psi_tip) / DEG, abs=0.3)
