"""The P1-metastable edges of ``laplace.png`` (jaxhair.reproduce.laplace_edges): solved points on
curves, each bracketing a change of the discrete verdict itself.

One small grid, that of tests/test_pressure_sweep.py (theta 95..175 deg (9) x w 0.7..3.5 (5),
P = 0.2, N = 16, batches of 45 points), so that the edge solver, the grid sweep it is checked
against and that module share one compiled minimiser / classification / F-state program. The
figure runs the same function on its own grid (reproduce.LAPLACE_GRID_*), batches of 800.
"""

import numpy as np
import pytest

from jaxhair import reproduce, sweep
from jaxhair.params import Scene
from jaxhair.results import RESULTS

THETA = (95.0, 175.0, 9)
W = (0.7, 3.5, 5)
P = 0.2
BATCH = 45  # = 9 x 5: the shape of test_pressure_sweep's sweep (chunk 5)
TOL_DEG, TOL_W = reproduce.LAPLACE_EDGE_TOL


@pytest.fixture(scope="module")
def edge():
    return reproduce.laplace_edges([P], theta_grid=THETA, w_grid=W, batch=BATCH)[P]


@pytest.fixture(scope="module")
def grid():
    """The public sweep's verdict on the same grid (an independent call)."""
    theta, w = np.linspace(*THETA[:2], THETA[2]), np.linspace(*W[:2], W[2])
    v = sweep.sweep(
        Scene("P1"), np.radians(theta), w, 2.0, discrete=True, n_segments=16, pressure=P,
        chunk=5, progress=False,
    )  # fmt: skip
    return theta, w, v["discrete_partial_metastable"]


def test_edge_points_bracket_a_flip_of_the_verdict(edge, grid):
    """At two grid rows (w = 1.4, 2.1; at 2.8 the region reaches past 175 deg): each solved
    theta lies strictly between the two neighbouring grid points whose sweep verdicts differ;
    the verdict, computed again, is True at the bracket's inside end and False at its outside
    end, which are at most LAPLACE_EDGE_TOL apart (0.15 deg), and it differs on the two sides
    of the point at -+ that tolerance. Then the same for the roots in w on two grid columns
    (the bottom of the region; tolerance 0.008 in w)."""
    theta, w, meta = grid
    np.testing.assert_array_equal(edge["grid"]["partial_metastable"], meta)  # the sweep's verdict
    rows = [int(np.argmin(np.abs(w - x))) for x in (1.4, 2.1)]
    on_row = (edge["axis"] == 0) & np.isin(edge["w"], w[rows])
    assert {float(x) for x in edge["w"][on_row]} == {float(w[i]) for i in rows}
    cols = np.flatnonzero(edge["axis"] == 1)[:2]
    assert len(cols) == 2
    picks = np.concatenate([np.flatnonzero(on_row), cols])
    for n in np.flatnonzero(on_row):
        i = int(np.argmin(np.abs(w - edge["w"][n])))
        j = int(np.searchsorted(theta, edge["theta_deg"][n])) - 1
        assert theta[j] < edge["theta_deg"][n] < theta[j + 1]
        assert meta[i, j] != meta[i, j + 1], (w[i], theta[j])
    for n in cols:
        j = int(np.argmin(np.abs(theta - edge["theta_deg"][n])))
        i = int(np.searchsorted(w, edge["w"][n])) - 1
        assert w[i] < edge["w"][n] < w[i + 1]
        assert meta[i, j] != meta[i + 1, j], (theta[j], w[i])
    assert np.all(np.abs(edge["theta_out"] - edge["theta_in"])[edge["axis"] == 0] <= TOL_DEG)
    assert np.all(np.abs(edge["w_out"] - edge["w_in"])[edge["axis"] == 1] <= TOL_W)
    assert edge["converged"].all()

    # the verdict again at: both bracket ends, and the point -+ the tolerance along its line
    k = len(picks)
    row = edge["axis"][picks] == 0
    step_t, step_w = np.where(row, TOL_DEG, 0.0), np.where(row, 0.0, TOL_W)
    th0, w0 = edge["theta_deg"][picks], edge["w"][picks]
    sign = np.where(row, np.sign(edge["theta_out"] - edge["theta_in"])[picks],
                    np.sign(edge["w_out"] - edge["w_in"])[picks])  # fmt: skip
    pts_t = np.concatenate([edge["theta_in"][picks], edge["theta_out"][picks],
                            th0 - sign * step_t, th0 + sign * step_t])  # fmt: skip
    pts_w = np.concatenate([edge["w_in"][picks], edge["w_out"][picks],
                            w0 - sign * step_w, w0 + sign * step_w])  # fmt: skip
    v = reproduce.laplace_verdict(pts_t, pts_w, P, batch=BATCH)["partial_metastable"]
    inside, outside, before, after = v[:k], v[k : 2 * k], v[2 * k : 3 * k], v[3 * k :]
    assert inside.all() and not outside.any()
    assert before.all() and not after.any()


def test_curves_join_the_solved_points_and_name_what_ends_the_region(edge):
    """Every drawn curve is made of solved edge points only (each used once), consecutive points
    one grid cell apart at most; the outside verdicts say what ends the region: F beyond the
    fold (upper bound), C (lower bound), the tip depinning, or hairs touching."""
    lines = reproduce.edge_polylines(edge)
    assert lines
    used = np.concatenate(edge["lines"])
    assert len(used) == len(np.unique(used)) == len(edge["theta_deg"])
    dt = (THETA[1] - THETA[0]) / (THETA[2] - 1)
    dw = (W[1] - W[0]) / (W[2] - 1)
    for line in lines:
        step = np.abs(np.diff(line, axis=0))
        assert np.all((step[:, 0] <= dt + 1e-9) & (step[:, 1] <= dw + 1e-9))
    allowed = {RESULTS.upper_bound, RESULTS.lower_bound, RESULTS.depinned, RESULTS.hairs_touch}
    assert set(edge["reason_out"].tolist()) <= allowed
    assert RESULTS.upper_bound in edge["reason_out"]  # the fold (P1 -> F) bounds it at large theta
