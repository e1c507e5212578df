"""Discrete model under Laplace pressure (jaxhair.pressure, the discrete energy's pressure term,
jaxhair.suspended) against independent computations.

Independent references: closed-form circle geometry in numpy; the virtual work of hand-written
loads (arc tensions at both ends and a normal pressure P on every wetted segment) for the
autodiff loads; the exact elastica of jaxhair.laplace (itself tested against scipy's ODE solver
in tests/test_laplace.py) for the discrete F state, with its O(h^2) convergence.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_loop_vmap_jit_agree, minor_arc, observed_order
from scipy import optimize

from jaxhair import discrete, laplace, pressure, stability, suspended
from jaxhair.params import HairParams, Scene, make_params

FLAT = Scene(tilted=True)
PRES = Scene(tilted=True, pressure=True)
MESH = discrete.Mesh(n_lower=6, n_upper=10)


@jax.jit
def _energies(y, p):
    """(flat, pressure) energies of one configuration: one compiled program for the tests."""
    return (
        discrete.energy(y=y, scene=FLAT, params=p, mesh=MESH),
        discrete.energy(y=y, scene=PRES, params=p, mesh=MESH),
    )


def _p(theta, w, D, om=0.0, P=0.0):
    return make_params(theta, w, D, om, pressure=P)


def _y(seed, s0=0.6, amp=0.3):
    rng = np.random.default_rng(seed)
    zeta = math.asin(math.sqrt(s0))
    return jnp.asarray(np.concatenate([[zeta], amp * rng.standard_normal(MESH.n_segments)]))


def test_arc_geometry_against_circle():
    """arc_energy = 2 R phi - P R^2 (phi - sin phi cos phi); series and closed form agree across
    their switch (u = 0.25); arc points lie on the circle of radius 1/P through both ends."""
    for c, P in [(2.0, 0.2), (2.0, 0.249), (2.0, 0.251), (1.3, 0.9), (2.0, -0.6), (0.5, 1e-3)]:
        R = 1.0 / abs(P)
        phi = math.asin(c * abs(P) / 2)
        length = 2 * R * phi
        seg = R * R * (phi - math.sin(phi) * math.cos(phi)) * math.copysign(1.0, P)
        # 1e-14: both sides are rounding-level evaluations of the same closed form
        assert abs(float(pressure.arc_energy(c, P)) - (length - P * seg)) < 1e-14
        assert abs(float(pressure.arc_length(c, P)) - length) < 1e-14
        # segment_area is a difference of two O(c) numbers divided by P: rounding / |P|
        assert abs(float(pressure.segment_area(c, P)) - seg) < 1e-14 / abs(P)
        sag = math.copysign(2 * R * math.sin(phi / 2) ** 2, P)  # R (1 - cos phi), no cancellation
        assert abs(float(pressure.arc_sag(c, P)) - sag) < 1e-14
    assert float(pressure.arc_energy(2.0, 0.0)) == 2.0
    xa, za, xb, zb, P = 0.1, 0.9, 2.05, 0.4, 0.3
    x, z = (np.asarray(v) for v in pressure.arc_points(xa, za, xb, zb, P, n=17))
    assert abs(x[0] - xa) + abs(z[0] - za) + abs(x[-1] - xb) + abs(z[-1] - zb) < 1e-14
    # centre on the LEFT of the directed chord (the arc bulges right, into the gas)
    _, _, _, (cx, cz) = minor_arc(xa, za, xb, zb, P, 2)
    np.testing.assert_allclose(np.hypot(x - cx, z - cz), 1 / P, rtol=1e-13)


def _dry_side_reference(hair_x, hair_z, k, D, P, n=4001):
    """Independent check of arc_leaves_gap for hairs that are graphs x(z): sample the exact
    circle densely (its centre from the chord's perpendicular bisector) and look for a point,
    away from the two ends, below the substrate or on the dry side of hair n+1 (right of
    D + x(z)) or of hair n (left of x(z))."""
    xa, za, xb, zb = float(hair_x[-1]), float(hair_z[-1]), D + float(hair_x[k]), float(hair_z[k])
    px, pz, _, _ = minor_arc(xa, za, xb, zb, P, n)  # centre from the perpendicular bisector
    px, pz = px[5:-5], pz[5:-5]
    inside = (pz >= 0.0) & (pz <= 1.0)
    x_hair = np.interp(pz, np.asarray(hair_z), np.asarray(hair_x))
    dry = inside & ((px > D + x_hair) | (px < x_hair))
    return bool(np.any(pz < 0.0) or np.any(dry))


def test_arc_leaving_its_gap_is_flagged():
    """pressure.arc_leaves_gap against the dense-sampling reference above, on hairs bowed into
    the gap (x = -a sin(pi z), contact at z = 29/32 on hair n+1) and on straight vertical hairs
    with a low contact (the arc sags below the substrate at large P): the same verdict at every
    case, both outcomes present. In the discrete model the flag sets ``touching`` (outside the
    model) wherever the arc leaves its gap."""
    n = 32
    z = jnp.linspace(0.0, 1.0, n + 1)
    cases = [(a, 29, P) for a in (0.3, 0.5, 0.7) for P in (0.3, 0.6, 0.9)]
    cases += [(0.0, 2, 0.3), (0.0, 2, 0.85), (0.0, 16, 0.1)]
    got, ref = [], []
    for a, k, P in cases:
        x = -a * jnp.sin(jnp.pi * z)
        got.append(bool(pressure.arc_leaves_gap(x, z, k, 2.0, P)))
        ref.append(_dry_side_reference(x, z, k, 2.0, P))
    assert got == ref
    assert any(got) and not all(got)


def test_no_pressure_scene_compiles_no_pressure_terms():
    p = make_params(2.0, 1.5, 2.0, 0.1, pressure=0.0)
    y = _y(0)
    flat = str(jax.make_jaxpr(lambda v: discrete.energy(y=v, scene=FLAT, params=p, mesh=MESH))(y))
    pres = str(jax.make_jaxpr(lambda v: discrete.energy(y=v, scene=PRES, params=p, mesh=MESH))(y))
    assert "asin" not in flat and "asin" in pres


def test_zero_pressure_limit():
    """P = 0 in a pressure scene is the flat energy to rounding; P -> 0 is continuous, O(P)."""
    y = _y(1)
    for om in (0.0, 0.1):
        e0, e_p0 = (float(e) for e in _energies(y, _p(2.0, 1.5, 2.0, om, 0.0)))
        assert abs(e_p0 - e0) < 1e-14
        d = [float(_energies(y, _p(2.0, 1.5, 2.0, om, P))[1]) - e0 for P in (1e-4, 2e-4)]
        assert abs(d[1] / d[0] - 2.0) < 1e-3  # linear in P: the P x area term leads
    # the F reference: straight hairs have zero energy at any P
    yF = jnp.zeros(MESH.n_vars).at[0].set(0.5 * math.pi)
    for om, P in [(0.0, 0.3), (0.2, 0.2), (0.1, -0.4)]:
        e = float(_energies(yF, _p(2.0, 1.5, 2.0, om, P))[1])
        assert abs(e) < 1e-15


@jax.jit
def _positions_jvp(y, dy, p):
    """Node positions of the pressure scene and their variation along ``dy`` (one compiled
    call for every variation of the virtual-work test)."""
    return jax.jvp(
        lambda v: discrete.rule_positions(y=v, scene=PRES, params=p, mesh=MESH), (y,), (dy,)
    )


@jax.jit
def _interface_energy(v, p):
    """The pressure scene's energy minus its bending and wetting terms: the interface (arc) and
    pressure part, whose loads the virtual-work test checks (compiled once for every call)."""
    q = v[1:]
    bend = 0.5 * jnp.sum(q * q) / p.w**2
    wet = -(jnp.cos(v[0]) ** 2) * jnp.cos(p.theta)
    return discrete.energy(y=v, scene=PRES, params=p, mesh=MESH) - bend - wet


def _wetted_virtual_work(y, dy, p):
    """-(virtual work) of the loads on hair n (tip) and hair n+1 (contact point and wetted
    segments) for the variation dy: the arc's tension at its two ends and a pressure P normal
    to each straight wetted segment (liquid on its left, pushing right)."""
    P, D = float(p.pressure), float(p.D)
    (x, z), (dx, dz) = _positions_jvp(y, dy, p)
    x, z, dx, dz = (np.asarray(a) for a in (x, z, dx, dz))
    n1 = MESH.n_lower
    tip = np.array([x[-1], z[-1]])
    C = np.array([D + x[n1], z[n1]])
    chord = C - tip
    c = np.linalg.norm(chord)
    phi = math.asin(c * P / 2)

    def rot(v, a):  # rotate v clockwise by a (x right, z up)
        ca, sa = math.cos(a), math.sin(a)
        return np.array([v[0] * ca + v[1] * sa, -v[0] * sa + v[1] * ca])

    t_start = rot(chord / c, phi)  # the arc leaves the tip turned into the gas
    t_end = rot(chord / c, -phi)
    work = t_start @ np.array([dx[-1], dz[-1]])  # tension pulls the tip along the arc
    work += -t_end @ np.array([dx[n1], dz[n1]])  # and C back along it
    for i in range(n1, MESH.n_segments):
        seg = np.array([x[i + 1] - x[i], z[i + 1] - z[i]])
        normal = np.array([seg[1], -seg[0]])  # |seg| times the unit normal into the gas
        mean_d = 0.5 * np.array([dx[i] + dx[i + 1], dz[i] + dz[i + 1]])
        work += P * normal @ mean_d
    return -work


@pytest.mark.parametrize("seed", [2, 3])
def test_pressure_loads_are_virtual_work(seed):
    """Central differences of the interface + pressure energy (energy minus bending and wetting)
    along random variations equal the virtual work of hand-written arc tensions and normal
    pressure on the wetted hair."""
    p = make_params(1.7, 1.4, 2.0, 0.05, pressure=0.35)
    y = _y(seed)
    rng = np.random.default_rng(10 + seed)

    def e_int(v):
        return float(_interface_energy(v, p))

    for _ in range(3):
        dy = jnp.asarray(rng.standard_normal(MESH.n_vars))
        h = 1e-5
        fd = (e_int(y + h * dy) - e_int(y - h * dy)) / (2 * h)
        vw = _wetted_virtual_work(y, dy, p)
        # O(h^2) ~ 1e-10 difference error plus rounding 1e-16/h
        assert abs(fd - vw) < 1e-8 * max(1.0, abs(vw)), (fd, vw)


def test_loop_vmap_jit_agree():
    y = _y(4)
    Ps = jnp.array([0.0, 0.1, 0.3, -0.2])
    ths = jnp.array([1.5, 1.8, 2.0, 2.2])

    def f(th, P):
        p = HairParams(theta=th, w=1.3, D=2.0, omega=0.1, a_over_dy=0.0, pressure=P)
        return discrete.energy(y=y, scene=PRES, params=p, mesh=MESH), discrete.observables(
            y=y, scene=PRES, params=p, mesh=MESH
        ).alpha

    assert_loop_vmap_jit_agree(f, (ths, Ps))


def test_validation():
    for bad in (1.0, -1.0, 1.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"pressure = .* outside the allowed range \(-1, 1\)"):
            make_params(2.0, 1.0, 2.0, pressure=bad)
    make_params(2.0, 1.0, 2.0, pressure=-0.99)
    assert Scene(state="P2", pressure=True).pressure  # the doublet under pressure (issue 12)
    with pytest.raises(ValueError, match="tilted"):
        Scene(state="P2", pressure=True, tilted=True)


# ---------------------------------------------------------------- the discrete F state

NS = (8, 16, 32)
# theta, w, D, omega, P; the last is bent past 90 deg - beta (the arc would cross the hair)
F_CASES = np.array(
    [[2.0, 3.0, 2.0, 0.0, 0.2], [2.0, 2.0, 2.0, 0.1, 0.15], [2.9, 3.5, 2.0, 0.0, 0.2]]
)


@pytest.fixture(scope="module")
def f_runs():
    """Discrete F on three nested meshes from the exact start (sampled on the finest nodes)."""
    n_max = NS[-1]
    s = jnp.arange(n_max + 1) / n_max
    cases = jnp.asarray(F_CASES)

    @jax.jit
    def exact_fn(c):
        return jax.vmap(
            lambda x: (
                laplace.f_solution(w=x[1], P=x[4], D=x[2], omega=x[3]),
                laplace.psi_profile(s, x[1], x[4], x[2], x[3]),
            )
        )(c)

    ex, psi_all = jax.tree_util.tree_map(np.asarray, exact_fn(cases))
    exact = [laplace.FSolution(*(f[i] for f in ex)) for i in range(len(F_CASES))]
    psi = list(psi_all)
    out = {}
    for n in NS:
        mesh = suspended.f_mesh(n)
        run = jax.jit(jax.vmap(lambda p, y0, mesh=mesh: suspended.f_state(PRES, p, mesh, y0)))
        ys, ps = [], []
        for c, ps_ in zip(F_CASES, psi, strict=True):
            sub = ps_[:: n_max // n]
            q = np.diff(sub) * math.sqrt(n)
            ys.append(np.concatenate([[0.5 * math.pi], q, [0.0]]))
            ps.append(c)
        pa = np.array(ps)
        p = HairParams(
            *(jnp.asarray(pa[:, i]) for i in range(4)), jnp.zeros(len(pa)), jnp.asarray(pa[:, 4])
        )
        out[n] = jax.tree_util.tree_map(np.asarray, run(p, jnp.asarray(np.array(ys))))
    return out, exact


def test_discrete_F_converges_to_exact(f_runs):
    runs, exact = f_runs
    for i in range(len(F_CASES)):
        assert all(bool(runs[n].converged[i]) for n in NS)
        err_psi = [runs[n].psi_tip[i] - float(exact[i].psi_tip) for n in NS]
        err_e = [runs[n].energy[i] - float(exact[i].energy) for n in NS]
        # trapezoid positions + piecewise-linear psi: O(h^2) (observed 2.00 +- 0.01)
        assert abs(observed_order(err_psi, NS) - 2.0) < 0.1, err_psi
        assert abs(observed_order(err_e, NS) - 2.0) < 0.1, err_e
        assert abs(err_psi[-1]) < 1e-3


def test_F_lines_from_the_kkt_multiplier(f_runs):
    """At s0 = 1 the KKT multiplier is -(cos theta + sin(beta + psi_tip)): the contact line
    slides down the face the tip leans away from for theta < 90 deg + beta + psi_tip (the F -> P
    line; F -> C at 90 deg + beta for straight hairs). Gibbs on the other face uses the arc."""
    runs, _ = f_runs
    r = runs[NS[-1]]
    for i, c in enumerate(F_CASES):
        theta, _, D, _, P = c
        b = math.asin(P * D / 2)
        ref = -(math.cos(theta) + math.sin(b + r.psi_tip[i]))
        # the discrete tip tangent differs from the node angle by O(h^2): 1e-4 at N = 32
        assert abs(r.kkt_multiplier[i] - ref) < 1e-4
        assert bool(r.pinned[i]) == (0.5 * math.pi + b - r.psi_tip[i] < theta)
        crosses = 0.5 * math.pi + b + r.psi_tip[i] >= math.pi
        assert (int(r.reason[i]) == stability.HAIRS_TOUCH) == crosses
        # metastable exactly where theta lies above the F -> P line and the arc is valid
        assert bool(r.metastable[i]) == (not crosses and theta > 0.5 * math.pi + b + r.psi_tip[i])
    assert int(r.reason[2]) == stability.HAIRS_TOUCH  # psi_tip = 124 deg at w = 3.5


def test_straight_F_verdict_and_buckling():
    """Straight vertical F: KKT = -(cos theta + sin beta) exactly (F -> C at 90 + beta); its
    smallest Hessian eigenvalue crosses zero at w_B, with O(h^2) convergence."""
    P, D = 0.2, 2.0
    wb = float(laplace.buckling_w(P, D))
    crossings = []
    for n in NS:
        mesh = suspended.f_mesh(n)
        yF = jnp.zeros(mesh.n_vars).at[0].set(0.5 * math.pi)

        @jax.jit
        def ev(w, theta, mesh=mesh, yF=yF):
            p = HairParams(theta, w, D, 0.0, 0.0, P)
            st = stability.free_hessian(y=yF, scene=PRES, params=p, mesh=mesh)
            return st.min_eigenvalue, st.kkt_multiplier

        for theta in (1.6, 2.0):
            kkt = float(ev(1.0, theta)[1])
            assert abs(kkt + (math.cos(theta) + P * D / 2)) < 1e-14
        crossings.append(
            optimize.brentq(lambda w, ev=ev: float(ev(w, 2.0)[0]), 0.8 * wb, 1.2 * wb, xtol=1e-14)
        )
    err = np.array(crossings) - wb
    assert abs(observed_order(err, NS) - 2.0) < 0.1, err
    assert abs(err[-1]) < 1e-3 * wb


# ---------------------------------------------------------------- command line


@pytest.mark.parametrize(
    "cmd",
    [
        ["point", "--theta", "120", "--w", "1", "--pressure", "1.0"],
        ["point", "--state", "F", "--theta", "120", "--w", "1", "--pressure", "nan"],
        ["boundaries", "--D", "4", "--pressure", "-0.5"],
        ["shape", "--theta", "120", "--w", "1", "--pressure", "inf", "--out", "x.png"],
        ["phase", "--pressure", "2", "--out", "x.png"],
        ["phase", "--state", "P2", "--pressure", "0.1", "--discrete", "--out", "x.png"],
    ],
)
def test_cli_bad_pressure_exits_2_with_one_line(cmd, capsys):
    from jaxhair import cli

    assert cli.main(cmd) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--pressure" in err[0]
    assert "allowed range" in err[0] or "--state P2" in err[0]


def test_cli_boundary_lines_under_pressure():
    """The pressure block of `boundaries`: buckling w, the F -> P line (F -> C at 90 + beta
    below w_B), the critical point at this pressure (the stored program's answer equals
    jaxhair.chain.pressure_critical_point; its w below the zero-pressure 1/sqrt(2), its theta
    90 + beta for vertical hairs) and the sag transition (D = 2: P_sag = 1, the bound; buckled
    tips sink onto the arc above w_B)."""
    import argparse

    from jaxhair import chain, cli

    args = argparse.Namespace(pressure=0.1, D=2.0, omega=0.0, w_max=3.0, state="P1", three_d=False)
    out = {"critical_point": {"theta_deg": 90.0, "w": 0.7}, "curves": {}}
    cli._pressure_lines(args, out)
    b = math.degrees(math.asin(0.1))
    assert abs(out["buckling_w"] - float(laplace.buckling_w(0.1, 2.0))) < 1e-14
    assert abs(out["critical_point"]["theta_deg"] - (90.0 + b)) < 1e-9
    assert abs(out["critical_point"]["w"] - chain.pressure_critical_point(0.1, 2.0).w) < 1e-12
    assert 0.69 < out["critical_point"]["w"] < 1.0 / math.sqrt(2.0)
    pts = np.array(out["curves"]["F->P (tip depinning)"])
    below = pts[:, 1] < out["buckling_w"]
    np.testing.assert_allclose(pts[below, 0], 90.0 + b, atol=1e-12)  # F -> C at 90 + beta
    assert np.all(np.diff(pts[~below, 0]) > 0)  # buckled tips depin at ever larger theta
    sag = out["F->C (sag)"]
    assert sag["sag_pressure_straight"] == pytest.approx(1.0)
    assert sag["floods_from_w"] > out["buckling_w"]
    assert bool(laplace.f_floods(sag["floods_from_w"] * 1.001, 0.1, 2.0))
    assert not bool(laplace.f_floods(sag["floods_from_w"] * 0.999, 0.1, 2.0))


def test_cli_point_state_F_under_pressure(capsys):
    """`point --state F` reports the F block with psi_tip_deg next to the exact value (N small:
    cheap). (`phase --pressure`, which needs the boundary programs that tests/test_cli.py
    compiles, is tested there: test_phase_under_pressure_writes_the_f_line.)"""
    import json

    from jaxhair import cli

    args = ["point", "--state", "F", "--theta", "160", "--w", "2.6", "--pressure", "0.2"]
    assert cli.main([*args, "--n", "16", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    d = out["discrete"]
    keys = {"state", "outcome", "psi_tip_deg", "energy", "min_eigenvalue", "metastable"}
    assert keys | {"pinned", "reason"} <= set(d)
    assert d["state"] == "F" and d["metastable"]  # 160 deg > 90 + beta + psi_tip = 150 deg
    # O(h^2): measured 0.21 deg at N = 16 and 0.052 deg at N = 32 for this point
    assert abs(d["psi_tip_deg"] - out["exact"]["psi_tip_deg"]) < 0.5
