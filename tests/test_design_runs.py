"""The design objectives (their gradients against central finite differences) and the optax
design runs with their fresh forward verification.

Split from tests/test_design.py (the boundary and equilibrium derivatives) so that the two halves
run on different pytest-xdist workers; the runs here share one set of compiled programs (the 2D
designs differ only in traced numbers, so the short runs compile what the converged ones reuse).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import rel_abs_error

import jaxhair as jh
from jaxhair import boundaries as bd
from jaxhair import design as ds

DEG = math.pi / 180.0
SC = jh.Scene("P1", tilted=True)
D0, OM0 = 2.0, -0.05


U0 = ds._from_design(1.5, 2.0, -3 * DEG, 30 * DEG)


def _cfg(**kw):
    cfg = dict(
        omega_max=30 * DEG,
        tilt=1.0,
        tau=DEG,
        barrier_weight=5.0,
        min_clearance=0.02,
        penalty=5.0,
        constraint_width=0.002,
        margin_weight=1.0,
        apparent_weight=0.0,
        min_margin=0.0,
        margin_penalty=0.0,
        max_spacing=1e6,
    )
    cfg.update(kw)
    return {k: jnp.asarray(v, float) for k, v in cfg.items()}  # as robust_suspension builds it


# the robust objective, and the repellent one (apparent angle, margin constraint, spacing bound
# active at D0 = 2 > 1.9): traced weights of one compiled program
OBJECTIVES = {
    "robust": {},
    "repellent": dict(
        margin_weight=0.0,
        apparent_weight=1.0,
        min_margin=8 * DEG,
        margin_penalty=5.0,
        max_spacing=1.999,
        barrier_weight=0.0,
    ),
}


@pytest.mark.parametrize("objective", sorted(OBJECTIVES))
def test_window_objective_gradient_matches_finite_differences(objective):
    """The design objectives from the P1 window (robust: soft-min margin + barrier; repellent:
    the P1's apparent angle with its margin and spacing constraints) and their gradients in the
    unconstrained design variables (log w, log D, atanh(omega/omega_max))."""
    cfg = _cfg(**OBJECTIVES[objective])

    def vg(u):
        zero = jnp.asarray(0.0, float)
        th = jnp.asarray(70 * DEG)
        return ds._robust_value_and_grad(u, th, zero, zero, cfg, three_d=False, n_scan=64)

    val, g, win = vg(U0)
    assert bool(win.exists) and int(win.lo_kind) == 1 and int(win.hi_kind) == 0  # depinning
    # the window's P1 energy and apparent angle against the exact core at its s0 (1e-10: the
    # root's accuracy times dF/ds0 = 0 there, plus rounding)
    w, D, om = ds._to_design(U0, 30 * DEG, 1.0)
    p = jh.HairParams(theta=jnp.asarray(70 * DEG), w=w, D=D, omega=om)
    e_core = float(jh.analytic.free_energy(SC, p, win.s_star))
    assert abs(float(win.energy) - e_core) < 1e-10
    assert abs(math.cos(float(win.apparent_angle)) - (-1.0 - e_core / float(D))) < 1e-10
    h = 1e-5
    fd = [
        (float(vg(U0.at[k].add(h))[0]) - float(vg(U0.at[k].add(-h))[0])) / (2 * h) for k in range(3)
    ]
    assert np.all(rel_abs_error(np.asarray(g), np.asarray(fd), floor=1e-2) < 1e-5), (g, fd)


def test_cusp_objective_gradient_matches_finite_differences():
    """The most-hydrophilic objective (cusp Young angle + clearance penalty) and its gradient in
    (log D, atanh(omega/omega_max)); the cusp equals the s0 = 0 depinning point."""
    cfg = {
        k: jnp.asarray(v, float)
        for k, v in dict(
            omega_max=30 * DEG, min_clearance=0.02, penalty=5.0, constraint_width=0.002, tilt=1.0
        ).items()
    }
    zero = jnp.asarray(0.0, float)

    def vg(u):
        return ds._cusp_value_and_grad(u, zero, zero, cfg, three_d=False)

    u0 = jnp.array([math.log(D0), math.atanh(OM0 / (30 * DEG))])
    val, g, (cp, D, om) = vg(u0)
    # the curve's value (the program most_hydrophilic's verification compiles anyway)
    dep = bd.depinning_curve(SC, jnp.zeros(1), D0, OM0)
    assert bool(dep.valid[0])
    assert float(rel_abs_error(cp.theta, dep.theta[0])) < 1e-10
    assert float(rel_abs_error(cp.w, dep.w[0])) < 1e-8
    h = 1e-5
    fd = [
        (float(vg(u0.at[k].add(h))[0]) - float(vg(u0.at[k].add(-h))[0])) / (2 * h) for k in (0, 1)
    ]
    assert np.all(rel_abs_error(np.asarray(g), np.asarray(fd), floor=1e-2) < 1e-6), (g, fd)


def test_short_optax_run_improves_and_verifies():
    """A few Adam steps lower the cusp (most hydrophilic design), and the fresh forward solves at
    the result agree (analytic: equilibria above the cusp, sweep verdicts below it for 15 w, the
    s0 = 0 depinning point, hairs clear; discrete: minimiser + Hessian find the same P1)."""
    mh = ds.most_hydrophilic(tilt=True, n_steps=6, learning_rate=0.05)
    assert mh.path["objective"][-1] < mh.path["objective"][0] - 5 * DEG
    assert mh.theta_cusp < mh.path["theta_cusp"][0]
    assert mh.verified, mh.verification
    assert mh.verification["no_p1_below_cusp"] and mh.verification["p1_above_cusp"]
    # the discrete forward solve (minimise, N = 128, + Hessian): the same P1, a strict minimum,
    # its equilibrium angle within 0.25 deg of the analytic one (measured ~2e-5 rad here)
    v = mh.verification
    assert v["discrete_ok"] and v["discrete_state"] == "P1" and v["discrete_eig_min"] > 0
    assert v["discrete_theta_shift"] < 0.25 * DEG


def test_short_robust_run_improves_and_verifies():
    """The same for the robust-suspension design (margin to the nearest P1 boundary at
    theta_Y = 70 deg), with physical units from the elastocapillary length."""
    rs = ds.robust_suspension(70 * DEG, 1e-3, n_steps=5, learning_rate=0.05)
    assert rs.path["objective"][-1] > rs.path["objective"][0] + 2 * DEG
    assert rs.verified, rs.verification
    assert rs.verification["discrete_ok"] and rs.verification["discrete_theta_shift"] < 0.25 * DEG
    assert rs.L == pytest.approx(rs.w * 1e-3) and rs.spacing == pytest.approx(rs.D * rs.w * 1e-3)


def test_short_repellent_run_raises_the_apparent_angle_and_verifies():
    """The most water-repellent P1 on a hydrophilic material (theta_Y = 70 deg): a few Adam steps
    raise the large-drop apparent angle of the P1, keeping its margin, and the fresh forward
    solves confirm that P1 (analytic and discrete, as for the robust design)."""
    rs = ds.most_repellent(70 * DEG, n_steps=5, learning_rate=0.05)
    app = rs.path["apparent_angle"]
    assert app[-1] > app[0] + 3 * DEG, app
    assert rs.window.apparent_angle > app[0] and rs.window.margin > 2 * DEG - 0.5 * DEG
    assert rs.verified, rs.verification
    # the verified discrete P1's energy gives the same apparent angle to its O(h^2) (N = 128)
    e_d = rs.verification["discrete_energy"]
    assert abs(math.acos(-1.0 - e_d / rs.D) - float(rs.window.apparent_angle)) < 0.05 * DEG


def test_most_hydrophilic_results():
    """Converged designs: 2D vertical (eq. cusp) with the clearance bound, 2D tilted lower still,
    3D (a/Dy = 1/4, a = L/32) with tilt approaching theta_Y = 0."""
    vert = ds.most_hydrophilic(tilt=False, n_steps=120)
    assert vert.verified and abs(vert.clearance - 0.02) < 0.01
    assert 26 * DEG < vert.theta_cusp < 31 * DEG
    tilt = ds.most_hydrophilic(tilt=True, n_steps=120)
    assert tilt.verified and tilt.theta_cusp < vert.theta_cusp - 10 * DEG and tilt.omega < 0
    three = ds.most_hydrophilic(three_d=True, n_steps=120)
    assert three.verified and three.theta_cusp < 5 * DEG
