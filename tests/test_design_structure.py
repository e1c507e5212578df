"""The design package's plumbing, cheaply (no design objective is compiled here): frozen,
validated configurations built through the public API, the typed verification records, the
one Adam best-so-far loop, and the one home of the energy and x-extent formulas."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxhair import analytic, design
from jaxhair.design import _common, optimise
from jaxhair.params import HairParams, Scene


def test_configs_are_frozen_validated_pytrees():
    cfg = design.RobustConfig(barrier_weight=5.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.tau = 1.0
    assert cfg["barrier_weight"] == cfg.barrier_weight == 5.0  # the objectives read cfg[...]
    leaves, tree = jax.tree_util.tree_flatten(cfg)
    assert len(leaves) == 12  # every number is a traced leaf: changing one does not recompile
    again = jax.tree_util.tree_unflatten(tree, [jnp.asarray(x, float) for x in leaves])
    assert isinstance(again, design.RobustConfig) and float(again.tau) == cfg.tau
    for bad in (
        dict(tau=0.0),
        dict(omega_max=math.pi / 2),
        dict(constraint_width=-1e-3),
        dict(tilt=2.0),
        dict(penalty=float("nan")),
    ):
        with pytest.raises(ValueError, match="outside the allowed range"):
            design.RobustConfig(**bad)
    with pytest.raises(ValueError, match="CuspConfig.min_clearance"):
        design.CuspConfig(min_clearance=-0.1)
    assert len(jax.tree_util.tree_leaves(design.CuspConfig())) == 5


def test_verification_records_have_ok():
    good = {k: True for k in design.WindowVerification.CHECKS} | {"min_hair_distance": 0.3}
    v = design.WindowVerification(good)
    assert v.ok and v["min_hair_distance"] == 0.3 and dict(v) == good
    assert not design.WindowVerification({**good, "hairs_clear": False}).ok
    assert not design.WindowVerification({}).ok  # nothing verified is not ok
    # a check that could not be made (None) does not fail a cusp design
    cusp = {k: True for k in design.CuspVerification.CHECKS} | {"matches_closed_form_cusp": None}
    assert design.CuspVerification(cusp).ok


def test_adam_loop_keeps_the_best_iterate():
    # minimise (u - 1)^2 by maximising -(u - 1)^2; the score refuses u > 1.2 (a "constraint")
    def vg(u):
        return (u[0] - 1.0) ** 2, 2.0 * (u - 1.0), float(u[0])

    best, rows = optimise._adam_best(
        vg,
        jnp.array([3.0]),
        200,
        0.1,
        lambda u, val, aux: (aux, float(val)),
        lambda val, aux: -float(val) if aux <= 1.2 else None,
    )
    assert len(rows) == 201 and rows[0] == (3.0, 4.0)
    score, u, val, aux = best
    assert aux <= 1.2 and abs(aux - 1.0) < 1e-2  # Adam with a decayed rate settles near 1
    assert score == max(-v for a, v in rows if a <= 1.2)


def test_design_energy_and_extent_come_from_the_analytic_core():
    scene = Scene("P1", tilted=True)
    s0 = jnp.array([0.2, 0.5, 0.8])
    w, D, om, th = 1.3, 2.0, 0.05, math.radians(100.0)
    sh = _common._shape("P1", s0, jnp.full(3, w), jnp.full(3, D), jnp.full(3, om))
    f = _common._energy_from_shape(sh, s0, w, D, th)
    ref = analytic.free_energy(scene, HairParams(th, w, D, om), s0)
    # same formula (analytic._energy); only m = k^2 instead of the solver's m: rounding
    assert np.allclose(np.asarray(f), np.asarray(ref), rtol=0, atol=1e-12)
    x = _common._x_upper_from_shape(sh, s0, w)
    geo = analytic.hair_geometry(scene, HairParams(th, w, D, om), s0)
    # the closed-form extent against the closed-form positions: rounding
    assert np.allclose(np.asarray(x), np.asarray(geo.x_tip - geo.x_s0), rtol=0, atol=1e-12)
