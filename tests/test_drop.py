"""Finite drops on a row of hairs (jaxhair.drop): the cap's geometry against mpmath, the
structured Hessian against autodiff through the implicit cap angle, the rigid limit's receding
angle against its closed form, the linear cantilever at small loads, interior hairs against the
exact F state under the same pressure, mirror symmetry, the area constraint along a protocol,
loop = vmap, one program per row, and the command's bad input.

Every solve uses one row shape (M = 12 hairs, N = 8 segments), so the suite compiles the drop
solver once."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest

from jaxhair import drop, laplace, pressure
from jaxhair.params import HairParams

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


def test_structured_hessian_against_autodiff_and_differences():
    """The solver's gradient and Hessian (the Lagrangian's on the constraint's tangent space,
    assembled through the tips) at a random bent row under a drop, tilted: the gradient equals
    autodiff of the reduced energy through the implicit cap angle (jax.grad of drop.energy, its
    custom_jvp) to 1e-13, and central differences of the energy (step 1e-6: error ~1e-9); the
    Hessian times four random directions equals central differences of the gradient (step
    1e-6, error ~1e-9 relative to |H| ~ 1), and is symmetric."""
    import importlib

    solve_mod = importlib.import_module("jaxhair.drop.solve")
    m, n = 5, 4
    p = _params(115.0, 1.3, 2.0, 7.0)
    where = drop.layout(m, 1, 3, 6.0)
    x = 0.1 * jax.random.normal(jax.random.PRNGKey(3), (m * n,))
    _, derivatives = solve_mod._reduced(p, where, (m, n))
    derivatives = jax.jit(derivatives)
    e, g, h = derivatives(x)
    f = jax.jit(lambda v: drop.energy(v.reshape(m, n), p, where))
    assert float(e) == pytest.approx(float(f(x)), rel=1e-14)
    np.testing.assert_allclose(g, jax.jit(jax.grad(f))(x), atol=1e-13)
    eps = 1e-6
    basis = np.eye(m * n)
    fd = [(f(x + eps * b) - f(x - eps * b)) / (2 * eps) for b in basis[:6]]
    np.testing.assert_allclose(np.asarray(fd), np.asarray(g[:6]), atol=1e-8)
    np.testing.assert_allclose(h, h.T, atol=1e-13)
    dirs = jax.random.normal(jax.random.PRNGKey(4), (4, m * n))
    for v in dirs:
        fd_h = (derivatives(x + eps * v)[1] - derivatives(x - eps * v)[1]) / (2 * eps)
        np.testing.assert_allclose(fd_h, h @ v, atol=1e-7)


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
    before = drop.solve._cache_size()
    _solve(_params(118.0, 0.7), 4, 7, 20.0)
    assert drop.solve._cache_size() == before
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
