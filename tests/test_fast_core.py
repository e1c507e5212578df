"""The Newton path (jaxhair.fast_equilibria) gives the bracketed solver's equilibria."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import jaxhair as jh
from jaxhair import analytic as an
from jaxhair import fast_equilibria as fe


def _leaf(a, n=16):
    """A parameter leaf as the fallback of equilibria_fast builds it: float, shape (n,)."""
    return jnp.broadcast_to(jnp.asarray(a, float), (n,))


def test_newton_path_matches_bracketed_solver_on_random_points():
    """16 random P1 points (w log-uniform in 0.1 .. 100): wherever the Newton path certifies a
    point, the same slots are valid, stable, pinned and touching as in
    analytic.equilibria, s0 and energy agree to 1e-12 (both solve the same equations to
    rounding; measured 4e-15 / 6e-16 on 128 points), and most points are certified.
    equilibria_fast (with its bracketed fallback) then agrees on every point."""
    rng = np.random.default_rng(1)
    n = 16
    p = jh.HairParams(
        theta=jnp.asarray(rng.uniform(0.3, 2.9, n)),
        w=jnp.asarray(np.exp(rng.uniform(np.log(0.1), np.log(100.0), n))),
        D=jnp.asarray(rng.uniform(0.5, 4.0, n)),
    )
    scene = jh.Scene("P1")
    # The reference in two halves of 8 points: equilibria_fast's bracketed fallback pads its
    # batch to 8 (<= 4 uncertified points here), so both run ONE compiled program of
    # an.equilibria (compiling it is most of this test's cost).
    halves = []
    for i in (0, 8):
        half = jax.tree_util.tree_map(lambda a, i=i: _leaf(a)[i : i + 8], p)
        halves.append(an.equilibria(scene, half))
    ref = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), *halves)
    eq, cert = fe.equilibria_fast(scene, p)
    cert = np.asarray(cert)
    assert cert.mean() >= 0.75
    for f in ("valid", "stable", "pinned", "touching", "complete"):
        assert np.array_equal(np.asarray(getattr(eq, f)), np.asarray(getattr(ref, f))), f
    v = np.asarray(ref.valid)
    assert v.any()
    for f in ("s0", "energy", "alpha", "psi_tip"):
        np.testing.assert_allclose(
            np.asarray(getattr(eq, f))[v], np.asarray(getattr(ref, f))[v], atol=1e-12
        )
