"""Stiff and extreme inputs to the batched minimiser (reduced version of
benchmarks/bench_extremes.py, whose verdict comparison it reuses): every point converges with
finite fields and gradients or carries a failure code with a readable reason; no NaN/Inf
escapes; where both the minimiser and the analytic core claim success their verdicts agree."""

from __future__ import annotations

import importlib.util
import itertools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import discrete as dd
from jaxhair import minimise as mm
from jaxhair.params import HairParams, Scene

DEG = math.pi / 180.0
_BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_extremes.py"
_spec = importlib.util.spec_from_file_location("bench_extremes", _BENCH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

# one compiled batch per (state, N): 4 theta x 4 w x 3 D (x 2 tilts for P1), all extremes
THETAS = (1.0, 60.0, 120.0, 179.0)
WS = (1e-3, 0.5, 5.0, 50.0)
DS = (0.05, 2.0, 100.0)


def _points(state):
    oms = (-30.0, 30.0) if state == "P1" else (0.0,)
    return np.array(list(itertools.product(THETAS, WS, DS, oms, (0.5,))), float)


# The reduced grid (96 + 48 points): one minimiser batch and one analytic verdict batch per
# state, computed once and asserted on by the two tests below. (A 16-point P1 version of the
# same check, test_small_batch_default_run, was a subset of this grid and is merged into it.)
@pytest.fixture(scope="module", params=["P1", "P2"])
def run16(request):
    state = request.param
    pts = _points(state)
    return state, pts, bench.minimiser_check(state, pts, 16)


def test_every_point_converges_finite_or_is_flagged(run16):
    """No unflagged failure (bench_extremes.minimiser_check: a converged point with a non-finite
    field or gradient of discrete.energy, |grad| > gtol, an analytic verdict contradicting it,
    or a non-converged point without a failure code)."""
    state, pts, r = run16
    res = r["res"]
    conv = np.asarray(res.converged)
    assert not r["unflagged"].any(), pts[r["unflagged"]]
    assert conv.mean() > 0.5, mm.summary(res)  # most of the extreme grid still converges
    for code in np.unique(np.asarray(res.failure)[~conv]):
        assert code != mm.OK and "unknown" not in mm.failure_reason(code)
    assert np.all(np.asarray(res.state)[~conv] == mm.STATE_NONE)
    # failures are where the model or the mesh ends: tight spacing with floppy hairs (no P1/P2
    # with hairs apart) or a segment turning by > pi/2 at N = 16
    fail = ~conv
    assert np.all((pts[fail, 2] < 1.0) | (pts[fail, 1] > 1.0)), pts[fail]


def test_verdicts_agree_with_analytic_core(run16):
    """Where the analytic core can decide (bench_extremes.verdicts: every shape solve of its s0
    scan ok and the point farther than 2e-3 + 0.1 (w/N)^2 rad, the bound on the O(h^2) shift,
    from the deciding boundary), the minimiser's state is a local minimum of the exact reduced
    energy; a good share of the grid is decided."""
    state, pts, r = run16
    decided, agree = r["decided"], r["agree"]
    assert decided.sum() >= 0.3 * len(pts)
    assert np.all(agree[decided]), pts[decided & ~agree]


def test_extreme_segment_counts():
    """N = 8 and N = 1024 (the ends of the issue's range) on the same points: converged points
    agree in state, and their energies differ by no more than the O(h^2) discretisation error
    of N = 8 (measured below 5e-3 gamma L on moderate points, RESULTS.md)."""
    scene = Scene("P1", tilted=True)
    th = np.array([60.0, 95.0, 120.0, 80.0]) * DEG
    w = np.array([0.5, 1.5, 1.0, 2.0])
    p = HairParams(
        *(jnp.asarray(x) for x in (th, w, np.full(4, 2.0), np.full(4, 5 * DEG))), jnp.zeros(4)
    )
    out = {}
    # the gradient of discrete.energy at every point, one compiled call per mesh (eagerly,
    # the vmapped gradient dispatches op by op)
    grad_e = jax.grad(dd.energy, argnums=3)
    grads = jax.jit(jax.vmap(grad_e, in_axes=(None, 0, None, 0)), static_argnums=(0, 2))
    for n in (8, 1024):
        res = mm.minimise(scene, p, dd.mesh(n), s0=0.3)
        assert np.all(np.isfinite(np.asarray(res.energy)))
        assert np.all(np.asarray(res.converged)), mm.summary(res)
        g = grads(scene, p, dd.mesh(n), res.y)
        assert np.all(np.isfinite(np.asarray(g)))
        out[n] = res
    assert np.all(np.asarray(out[8].state) == np.asarray(out[1024].state))
    assert np.max(np.abs(np.asarray(out[8].energy) - np.asarray(out[1024].energy))) < 5e-3


def test_p1_tip_beyond_next_hair_is_flagged():
    """Rigid hairs tilted 30 deg at D = 0.05, theta = 30 deg: the minimum puts the tip past the
    next hair's contact point (x(1) - x(s0) >= D, where the interface would run backwards). It
    is flagged HAIRS_TOUCH and carries no state, as the analytic core flags the same geometry
    (SHAPE_CLEARANCE); at D = 2 the same wet (30 deg) hairs collapse to an ordinary converged C."""
    scene = Scene("P1", tilted=True)
    p = HairParams(jnp.asarray([30 * DEG] * 2), 1e-2, jnp.asarray([0.05, 2.0]), 30 * DEG)
    res = mm.minimise(scene, p, dd.mesh(16), s0=0.9)
    dx = np.asarray(res.x_tip) - np.asarray(res.s0) * np.sin(30 * DEG)  # rigid: x(s0) exact
    assert dx[0] >= 0.05 and dx[1] < 2.0
    assert int(res.state[0]) == mm.STATE_NONE and int(res.failure[0]) == mm.HAIRS_TOUCH
    assert bool(res.converged[1]) and int(res.state[1]) == mm.STATE_C
