"""Discrete phase sweeps under Laplace pressure (jaxhair.sweep with ``pressure``, `phase
--pressure --discrete`): the F verdict against the exact F lines of jaxhair.laplace, the limit
P -> 0 against the flat sweep, and the refusals.

One grid for all tests (and the command line's `phase` run), so that they share the compiled
minimiser and F-state programs: theta 95..175 deg (9), w = 0.7..3.5 (5), D = 2, N = 16, one
chunk of 5 rows.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import cli, laplace, runtime, suspended, sweep
from jaxhair.params import HairParams, Scene
from jaxhair.results import STATES

THETA_DEG = np.linspace(95.0, 175.0, 9)
W = np.linspace(3.5 / 5, 3.5, 5)
N = 16
P = 0.2  # beta = asin(P D / 2) = 11.5 deg, Euler's w_B = 2.48
KW = dict(discrete=True, n_segments=N, chunk=5, progress=False)


@pytest.fixture(scope="module")
def pressure_sweep():
    return sweep.sweep(Scene("P1"), np.radians(THETA_DEG), W, 2.0, 0.0, 0.0, pressure=P, **KW)


def test_f_verdict_is_the_f_state_and_matches_the_exact_f_lines(pressure_sweep):
    v = pressure_sweep
    # the exact F line (paper, Laplace section): F is metastable above theta = |psi_tip| + 90
    # deg + beta (straight hairs below w_B: 90 deg + beta = 101.5 deg; bent ones above: the tip
    # depins unless theta exceeds the line, which at w >= 2.8 lies beyond 180 deg)
    line = np.degrees(np.asarray(laplace.depinning_theta(w=jnp.asarray(W), P=P, D=2.0)))
    exact = THETA_DEG[None, :] > line[:, None]
    assert np.min(np.abs(THETA_DEG[None, :] - line[:, None])) > 3.0  # no point on a line
    f_ok = v["discrete_suspended_metastable"] & v["discrete_suspended_pinned"]
    np.testing.assert_array_equal(f_ok, exact)
    assert exact.any() and not exact.all()
    # the sweep's F fields are jaxhair.suspended's F state at each point (independent call;
    # jitted: eagerly its Hessians and verdict dispatch op by op, measured 47 s against 9 s of
    # CPU for these three points)
    T, Wg = np.meshgrid(np.radians(THETA_DEG), W)
    f_state = jax.jit(suspended.f_state, static_argnums=(0, 2))
    for i, j in [(0, 0), (1, 4), (4, 8)]:
        p = HairParams(*(jnp.asarray(x) for x in (T[i, j], Wg[i, j], 2.0, 0.0, 0.0, P)))
        f = f_state(Scene("P1", tilted=True, pressure=True), p, suspended.f_mesh(N))
        assert bool(v["discrete_suspended_pinned"][i, j]) == bool(f.pinned)
        assert bool(f_ok[i, j]) == bool(f.metastable)
        if v["discrete_state"][i, j] == STATES.F:  # F chosen: its energy is the F state's
            assert abs(v["discrete_energy"][i, j] - float(f.energy)) < 1e-12 or np.isnan(
                v["discrete_energy"][i, j]
            )


def test_interior_minima_under_pressure_are_pinned_p1_states(pressure_sweep):
    v = pressure_sweep
    found = v["discrete_partial_metastable"]
    assert found.sum() >= 10  # the hydrophilic corner of the grid holds P1
    assert np.all(v["discrete_state"][found] == STATES.P1)
    s0 = v["discrete_s0"][found]
    assert np.all((s0 > 0.0) & (s0 < 1.0))
    assert np.all(v["discrete_pinned"][found])
    # more wettable (smaller theta) at fixed w: the contact line sits lower
    for i in range(len(W)):
        row = v["discrete_s0"][i][found[i]]
        assert np.all(np.diff(row) > 0), (i, row)


def test_vanishing_pressure_gives_the_flat_verdicts():
    """P = 1e-9 (the pressure scene: arcs, area term, the split mesh n_lower = N/2, the F state by
    Newton) against P = 0 (the flat scene, n_lower = 1): the same verdict at every grid point, and
    both discrete contact heights close to the exact s0 (the analytic fields of the same sweep,
    O(1/257^2) from the root). The discretisation errors are O(1/N^2) with different constants:
    measured max |s0 - exact| = 0.0102 (pressure mesh) and 0.0026 (flat) at N = 16, 0.0022 and
    0.00056 at N = 32 (order 2.2 for both); the bounds below are those N = 16 values plus 20 %."""
    flat = sweep.sweep(Scene("P1"), np.radians(THETA_DEG), W, 2.0, 0.0, 0.0, **KW)
    tiny = sweep.sweep(Scene("P1"), np.radians(THETA_DEG), W, 2.0, 0.0, 0.0, pressure=1e-9, **KW)
    for key in ("partial_metastable", "suspended_metastable", "suspended_pinned", "state"):
        np.testing.assert_array_equal(tiny["discrete_" + key], flat["discrete_" + key], key)
    both = flat["discrete_partial_metastable"] & flat["partial_metastable"]
    assert both.sum() >= 10
    exact = flat["s0"][both]
    assert np.abs(tiny["discrete_s0"][both] - exact).max() < 0.0125
    assert np.abs(flat["discrete_s0"][both] - exact).max() < 0.0032


@pytest.mark.parametrize(
    "kwargs, state",
    [(dict(discrete=False), "P1"), (dict(discrete=True, n_segments=N), "P2")],
)
def test_pressure_needs_a_discrete_p1_sweep(kwargs, state):
    with pytest.raises(ValueError, match="pressure"):
        sweep.sweep(Scene(state), [1.5], [1.0], 2.0, pressure=0.1, progress=False, **kwargs)


def test_cli_phase_discrete_under_pressure(tmp_path, pressure_sweep):
    png = tmp_path / "pp.png"
    argv = ["phase", "--pressure", str(P), "--discrete", "--n", str(N), "--grid", "9x5"]
    argv += ["--theta-min", "95", "--theta-max", "175", "--w-max", "3.5", "--chunk", "5"]
    assert cli.main(argv + ["--out", str(png), "--quiet"]) == 0
    meta = json.loads(png.with_suffix(".json").read_text())
    assert meta["pressure"] == P and "discrete verdicts under pressure" in meta["source"]
    with np.load(png.with_suffix(".npz")) as f:
        for key in ("discrete_partial_metastable", "discrete_suspended_metastable"):
            np.testing.assert_array_equal(f[key], pressure_sweep[key])
        assert len(f["curves/F->P_(tip_depinning)"]) > 0
        np.testing.assert_allclose(f["theta_deg"], THETA_DEG)
    assert math.isclose(float(W[0]), 0.7)


@pytest.mark.parametrize(
    "kwargs,user_flags,expected",
    [
        ("", "", ["SCHEDULER"]),
        ("", "--xla_cpu_enable_concurrency_optimized_scheduler=true", ["USER"]),
        ("fusion_emitters=False", "", ["SCHEDULER", "FUSION"]),
        ("fusion_emitters=False", "--xla_cpu_use_fusion_emitters=true", ["USER", "SCHEDULER"]),
    ],
)
def test_configure_turns_the_deadlocking_scheduler_off_unless_the_user_chose(
    kwargs, user_flags, expected
):
    """The sweeps above deadlocked inside XLA:CPU with its concurrency-optimized scheduler on
    (jaxhair.runtime docstring); configure() turns it off before the backend starts (and the
    fusion emitters where asked to), and leaves a user's own choice of either flag alone."""
    import os
    import subprocess
    import sys

    code = (
        f"import os; from jaxhair import runtime; runtime.configure(compile_cache=False, "
        f"{kwargs}); print(os.environ['XLA_FLAGS'])"
    )
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if user_flags:
        env["XLA_FLAGS"] = user_flags
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    names = {"USER": user_flags, "SCHEDULER": runtime.SCHEDULER_FLAG, "FUSION": runtime.FUSION_FLAG}
    assert out.stdout.split() == [names[k] for k in expected]
