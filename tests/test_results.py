"""The one table of result codes (jaxhair.results): unique codes with messages, the precedence
of combined codes, the old per-module constants and decoders as aliases, and the ``outcome``
of a found minimum (Python, ``jaxhair point --json``, the sweep verdicts)."""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic, cli, implicit, minimise, results, stability, sweep
from jaxhair.params import HairParams, Scene
from jaxhair.results import PRECEDENCE, RESULTS, STATES

MEMBERS = {k: v for k, v in vars(RESULTS).items() if not k.startswith("_")}


def test_codes_unique_powers_of_two_with_messages():
    codes = list(MEMBERS.values())
    assert len(codes) == len(set(codes))
    assert RESULTS.successful == 0
    for name, c in MEMBERS.items():
        if c:
            assert c & (c - 1) == 0, f"{name} = {c} is not a single bit"
        text = results.message(c)
        assert text and "unknown" not in text, name
    # the precedence lists every non-zero member exactly once
    assert sorted(PRECEDENCE) == sorted(c for c in codes if c)


def test_combination_and_precedence():
    # documented order: touching > not converged > KKT sign > unstable > depinned > notes
    order = [
        RESULTS.hairs_touch,
        RESULTS.not_converged,
        RESULTS.kkt_wrong_sign,
        RESULTS.unstable,
        RESULTS.depinned,
        RESULTS.upper_bound,
    ]
    for hi, lo in itertools.combinations(order, 2):
        both = results.combine(lo, hi)
        assert results.primary(both) == hi
        assert results.members(both) == (hi, lo)
        assert results.message(both) == results.message(hi) + "; " + results.message(lo)
    # the traced primary agrees with the host one on every pair of members
    pairs = [a | b for a, b in itertools.combinations(PRECEDENCE, 2)] + [0]
    traced = np.asarray(results.primary(jnp.asarray(pairs, jnp.int32)))
    assert traced.tolist() == [results.primary(int(c)) for c in pairs]
    assert results.primary(0) == RESULTS.successful
    assert "unknown" in results.message(1 << 30)


def test_old_constants_alias_the_table():
    assert minimise.HAIRS_TOUCH == stability.HAIRS_TOUCH == RESULTS.hairs_touch
    assert minimise.OK == stability.INTERIOR == implicit.IMPLICIT_OK == analytic.SHAPE_OK == 0
    assert stability.DEPINNED == RESULTS.depinned
    assert stability.NOT_CONVERGED == RESULTS.not_converged
    assert implicit.IMPLICIT_NEAR_FOLD == RESULTS.near_fold
    assert implicit.IMPLICIT_NOT_FINITE == analytic.SHAPE_NOT_FINITE == minimise.NONFINITE
    # the shape codes kept their values (stored in Shape.reason)
    assert (analytic.SHAPE_NO_ROOT, analytic.SHAPE_SATURATED, analytic.SHAPE_IMPRECISE) == (1, 2, 8)
    assert analytic.SHAPE_CLEARANCE == 16
    # decoders: the table's messages; family-specific texts for 0 and foreign codes
    assert minimise.failure_reason(minimise.MAX_ITER) == results.message(RESULTS.max_iter)
    assert minimise.failure_reason(0) == "converged"
    assert "unknown" in minimise.failure_reason(RESULTS.depinned)  # not a minimiser code
    assert analytic.shape_failure_reason(0) == "ok"
    both = analytic.SHAPE_NO_ROOT | analytic.SHAPE_CLEARANCE
    assert analytic.shape_failure_reason(both) == results.message(both)
    assert "unknown" in analytic.shape_failure_reason(RESULTS.max_iter)
    assert implicit.implicit_reason(implicit.IMPLICIT_SADDLE) == results.message(RESULTS.saddle)
    assert stability.reason_text(stability.DEPINNED) == results.message(RESULTS.depinned)
    # one state table behind both state_name functions
    assert minimise.state_name is stability.state_name is results.state_name
    names = [results.state_name(c) for c in range(8)]
    assert names == ["none", "P1", "P2", "F", "C", "U", "P1+", "P1-"]


def test_outcome_rules():
    S, R = STATES, RESULTS
    cases = [  # (state, reason, interior state) -> outcome
        ((S.P1, R.successful, S.P1), S.P1),
        ((S.F, R.upper_bound, S.P1), S.F),
        ((S.C, R.lower_bound, S.P1), S.C),
        ((S.U, R.lower_bound, S.P2), S.U),
        ((S.P1, R.depinned, S.P1), S.C),  # a P1 minimum that depinned collapses
        ((S.F, R.depinned, S.P1), S.C),
        ((S.F, R.kkt_wrong_sign, S.P1_plus), S.P1_plus),  # leaves the bound into the interior
        ((S.P1, R.unstable, S.P1), S.none),
        ((S.none, R.not_converged, S.P1), S.none),
        ((S.P2, R.hairs_touch, S.P2), S.none),
    ]
    for (state, reason, inner), want in cases:
        assert int(results.outcome(state, reason, inner)) == want, (state, reason)
    # elementwise on arrays (inside jit the same code runs on tracers)
    st, rs, inner = (jnp.asarray([c[0][i] for c in cases]) for i in range(3))
    got = np.asarray(results.outcome(st, rs, inner))
    assert got.tolist() == [want for _, want in cases]


def test_analytic_sweep_outcome():
    # 3 w x 4 theta: outcome is the interior state where P1 is metastable, else F where F is,
    # else C (P1 scene)
    p = HairParams(np.radians([60.0, 80.0, 100.0, 130.0]), np.array([0.4, 1.0, 2.0]), 2.0)
    v = sweep.analytic_verdict_grid(Scene("P1"), p, n_s0=65)
    part, susp, out = (
        np.asarray(x) for x in (v.partial_metastable, v.suspended_metastable, v.outcome)
    )
    want = np.where(part, STATES.P1, np.where(susp, STATES.F, STATES.C))
    assert out.tolist() == want.tolist()
    assert {STATES.F, STATES.C} <= set(out.ravel().tolist())  # the grid covers both ends


def test_point_json_carries_outcome():
    # the README's example point (also tests/test_cli.py): a stable, pinned P1
    buf = io.StringIO()
    argv = ["point", "--theta", "70.0", "--w", "1.5", "--D", "2.0", "--n", "16", "--json"]
    with contextlib.redirect_stdout(buf):
        assert cli.main(argv) == 0
    out = json.loads(buf.getvalue())
    dis = out["discrete"]
    assert dis["metastable"] and dis["state"] == "P1"
    assert dis["outcome"] == out["outcome"] == "P1"
    assert math.isfinite(dis["s0"])


@pytest.mark.parametrize("reason", [RESULTS.depinned, RESULTS.kkt_wrong_sign])
def test_discrete_verdict_outcome_follows_its_minimum(reason):
    # best_over_starts passes the chosen minimum's outcome through (host-side reduction)
    n = 2
    cl = stability.Classification(
        state=np.array([[STATES.P1, STATES.F]] * n),
        metastable=np.zeros((n, 2), bool),
        min_eigenvalue=np.ones((n, 2)),
        kkt_multiplier=np.ones((n, 2)),
        stiffness=np.ones((n, 2)),
        pinned=np.zeros((n, 2), bool),
        reason=np.full((n, 2), reason),
        s0=np.array([[0.5, 1.0]] * n),
        energy=np.array([[-1.0, 0.0]] * n),
        converged=np.ones((n, 2), bool),
        iterations=np.ones((n, 2), int),
        failure=np.zeros((n, 2), int),
        outcome=np.asarray(
            results.outcome(np.array([[STATES.P1, STATES.F]] * n), reason, STATES.P1)
        ),
    )
    v = stability.best_over_starts(cl)
    want = STATES.C if reason == RESULTS.depinned else STATES.P1
    assert v.outcome.tolist() == [want] * n


def test_interior_state_by_scene_and_root_angle():
    """One rule for the interior state, shared by classify, the analytic verdict grid and the
    sweep's F column under pressure: P2; P1 for vertical roots; P1+ / P1- by the sign of omega."""
    import numpy as np

    from jaxhair.results import STATES, interior_state

    assert int(interior_state("P2", False, 0.1)) == STATES.P2
    assert int(interior_state("P1", False, 0.1)) == STATES.P1  # untilted: omega ignored
    got = np.asarray(interior_state("P1", True, np.array([0.1, 0.0, -0.1])))
    np.testing.assert_array_equal(got, [STATES.P1_plus, STATES.P1, STATES.P1_minus])
