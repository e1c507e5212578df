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
    )
    cfg.update(kw)
    return {k: jnp.asarray(v, float) for k, v in cfg.items()}  # as robust_suspension builds it


def test_robust_objective_gradient_matches_finite_differences():
    """The design objective (soft-min margin + barrier, from the P1 window) and its gradient in
    the unconstrained design variables (log w, log D, atanh(omega/omega_max))."""

    def vg(u):
        zero = jnp.asarray(0.0, float)
        th = jnp.asarray(70 * DEG)
        return ds._robust_value_and_grad(u, th, zero, zero, _cfg(), three_d=False, n_scan=64)

    val, g, win = vg(U0)
    assert bool(win.exists) and int(win.lo_kind) == 1 and int(win.hi_kind) == 0  # depinning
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
