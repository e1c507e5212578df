"""The Newton path (jaxhair.fast_equilibria) gives the bracketed solver's equilibria."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import jaxhair as jh
from jaxhair import analytic as an
from jaxhair import fast_equilibria as fe

# A P1 point (small D) whose branch leaves the P1 geometry at small s0 and has no shape at
# s0 = 0: the continuation cannot certify it, the repair tier does. It has two equilibria,
# one of them stable.
_UNCERTIFIABLE = (1.728877853076659, 1.7966590997444616, 0.7509895659103019)


def test_newton_path_matches_bracketed_solver_on_random_points():
    """16 P1 points (15 random, w log-uniform in 0.1 .. 100, and one the continuation cannot
    certify): the Newton path certifies most, not the known one, and equilibria_fast (with
    its repair tiers) gives the same valid, stable, pinned, touching and complete flags as
    analytic.equilibria at every point, s0, energy, alpha and psi_tip to 1e-12 (both solve
    the same equations to rounding; measured <= 4e-13 on 2048 points) and d theta_eq / d s0 to
    1e-8 relative (the bracketed slope comes through its multisection-solved z; measured
    1e-10)."""
    rng = np.random.default_rng(1)
    n = 16
    th, w, D = (rng.uniform(0.3, 2.9, n), np.exp(rng.uniform(np.log(0.1), np.log(100.0), n)),
                rng.uniform(0.5, 4.0, n))  # fmt: skip
    th[0], w[0], D[0] = _UNCERTIFIABLE
    p = jh.HairParams(theta=jnp.asarray(th), w=jnp.asarray(w), D=jnp.asarray(D))
    scene = jh.Scene("P1")
    # the reference point by point, with the leaf types the command builds (scalar arrays): the
    # compiled an.equilibria of tests/test_sweep.py and tests/test_stored.py (persistent cache)
    singles = []
    for i in range(n):
        q = jh.HairParams(*(jnp.asarray(float(x)) for x in (th[i], w[i], D[i], 0.0, 0.0)))
        singles.append(an.equilibria(scene, q))
    ref = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *singles)
    eq, cert = fe.equilibria_fast(scene, p)
    cert = np.asarray(cert)
    assert not cert[0]
    assert cert[1:].mean() >= 0.9
    for f in ("valid", "stable", "pinned", "touching", "complete", "reason"):
        assert np.array_equal(np.asarray(getattr(eq, f)), np.asarray(getattr(ref, f))), f
    v = np.asarray(ref.valid)
    assert v[~cert].any() and v[cert].any()  # both tiers deliver equilibria here
    for f in ("s0", "energy", "alpha", "psi_tip"):
        np.testing.assert_allclose(
            np.asarray(getattr(eq, f))[v], np.asarray(getattr(ref, f))[v], atol=1e-12
        )
    np.testing.assert_allclose(
        np.asarray(eq.dtheta_ds0)[v], np.asarray(ref.dtheta_ds0)[v], rtol=1e-8
    )


def test_schedule_covers_the_scan_grid():
    """The continuation path runs from s0 = 1 down to 0 through every grid node (so sign
    changes are those of the bracketed scan) plus the boundary-layer nodes, with at least
    one Newton correction per node and more where the measured need is higher."""
    path = fe._schedule(64)
    assert path.nodes[-1] == 1.0 and path.nodes[0] == 0.0
    assert np.all(np.diff(path.nodes) > 0)
    np.testing.assert_array_equal(path.nodes[path.grid_pos], np.linspace(0.0, 1.0, 65))
    assert np.all(np.diff(path.s0) <= 0)  # descending, repeated per correction
    assert path.first.sum() == len(path.nodes) - 1
    np.testing.assert_array_equal(path.s0[path.node_entry], path.nodes[:-1])
    counts = np.diff(np.flatnonzero(np.append(path.first, True)))
    assert counts.min() == fe._N_CORRECT and counts.max() == fe._N_CORRECT_HARD
    assert counts[0] == fe._N_CORRECT_HARD and counts[-1] == fe._N_CORRECT_HARD


def test_threaded_split_equals_the_chunks():
    """A batch of 64 points is split over two threads (chunks of 32): the merged result equals
    equilibria_newton on each chunk (the same compiled program), field by field."""
    rng = np.random.default_rng(2)
    n = 64
    p = jh.HairParams(
        theta=jnp.asarray(rng.uniform(0.3, 2.9, n)),
        w=jnp.asarray(np.exp(rng.uniform(np.log(0.1), np.log(100.0), n))),
        D=jnp.asarray(rng.uniform(0.5, 4.0, n)),
    )
    scene = jh.Scene("P2")
    kw = dict(n_scan=64, max_roots=4)
    old = fe._n_workers
    fe._n_workers = lambda: 2  # the split even where the test runs on one core
    try:
        got = fe._newton_threaded(scene, p, kw)
    finally:
        fe._n_workers = old
    for lo in (0, 32):
        part = fe.equilibria_newton(scene, fe._subset(p, (n,), np.arange(lo, lo + 32)))
        for g, r in zip(
            jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(part), strict=True
        ):
            np.testing.assert_array_equal(np.asarray(g)[lo : lo + 32], np.asarray(r))
