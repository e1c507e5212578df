"""Stiff and extreme inputs to the analytic core: every result is finite or flagged with a
reason, and gradients of flagged-ok results are finite (no NaN or Inf escapes)."""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxhair as jh
from jaxhair import analytic as an

WS = (1e-3, 1e-2, 0.1, 1.0, 3.0, 10.0, 18.0, 25.0, 50.0)
DS = (0.05, 0.5, 2.0, 100.0)
OMEGAS = tuple(math.radians(d) for d in (-30.0, 0.0, 30.0))
S0S = (0.0, 1e-9, 0.3, 1 - 1e-9, 1.0)


@pytest.mark.parametrize("state", ["P1", "P2"])
def test_extreme_grid_is_finite_or_flagged(state):
    pts = np.array(list(itertools.product(WS, DS, OMEGAS, S0S)))
    if state == "P2":
        pts[:, 2] = 0.0
    scene = jh.Scene(state, tilted=state == "P1")
    s0, w, D, om = (jnp.asarray(pts[:, i]) for i in (3, 0, 1, 2))

    def energy(s0_, w_, D_, om_):
        return jh.free_energy(scene, jh.HairParams(1.5, w_, D_, om_), s0_)

    p = jh.HairParams(theta=jnp.full(len(pts), 1.5), w=w, D=D, omega=om)
    sh = jh.shape_fixed_s0(scene, p, s0)
    F = np.asarray(energy(s0, w, D, om))
    grads = jax.vmap(jax.grad(energy, argnums=(0, 1, 2, 3)))(s0, w, D, om)
    grads = np.stack([np.asarray(g) for g in grads], axis=1)
    ok, reason = np.asarray(sh.ok), np.asarray(sh.reason)
    assert ok.mean() > 0.7  # most of this deliberately extreme grid is still solved
    assert np.all(np.isfinite(F[ok])) and np.all(np.isnan(F[~ok]))
    assert np.all(np.isfinite(grads[ok])), pts[ok & ~np.all(np.isfinite(grads), 1)][:5]
    assert np.all(reason[~ok] & (an.SHAPE_NO_ROOT | an.SHAPE_SATURATED))
    for code in np.unique(reason[~ok]):
        assert jh.shape_failure_reason(code) not in ("", "ok")
    # Saturation happens exactly where w (1 - s0) passes K(1 - 4 eps) or close to it.
    u = pts[:, 0] * (1 - pts[:, 3])
    sat = (reason & an.SHAPE_SATURATED) > 0
    assert np.all(u[sat] > 15.7) and np.all(sat[u >= 18.72])


def test_critical_point_itself_is_regular():
    """At (90 deg, w0) the equilibrium sits at the F end; the analytic core stays finite."""
    scene = jh.Scene("P1")
    w0 = float(jh.critical_w(2.0))
    p = jh.HairParams(theta=math.pi / 2, w=w0, D=2.0)
    s0 = jnp.array([0.9, 0.99, 0.999999, 1.0])
    assert np.all(np.isfinite(np.asarray(jh.free_energy(scene, p, s0))))
    slope = jax.vmap(jax.grad(lambda x: jh.theta_eq(scene, p, x)))(s0)
    assert np.all(np.isfinite(np.asarray(slope)))
    assert abs(float(slope[-1])) < 1e-8  # d theta_eq/d s0 = 1/D - w0^2 = 0 there
    eq = jh.equilibria(scene, p)
    # At the critical point the P1 branch merges with F: any equilibrium reported is the F end
    # itself to rounding (s0 -> 1, F -> 0), never a separate P1 state.
    s0_eq = np.asarray(eq.s0)[np.asarray(eq.valid)]
    assert np.all(s0_eq > 1 - 1e-6)
    assert np.all(np.abs(np.asarray(eq.energy)[np.asarray(eq.valid)]) < 1e-12)
