"""A long sequence of library calls in one process keeps its memory-map count bounded.

Every compiled XLA:CPU executable holds memory maps of the process until it is released, and
a process that reaches the kernel's ``vm.max_map_count`` (65530 by default) dies inside XLA
(issue 15: the slow tests crashed after ~53 tests, the count growing by ~800 per test). The
release paths: ``jax.clear_caches()`` for jitted programs (tests/conftest.py calls it after
every module; a user's long session can do the same), and a bounded cache of ``minimise``
executables (``minimise.MAX_COMPILED``), which ``jax.clear_caches()`` does not reach.
Measured on this machine: ~75 maps per round of the small programs below, ~500 per minimise
executable; both return to their level after release (exactly, for jitted programs).
"""

from __future__ import annotations

import gc

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import discrete as dd
from jaxhair import minimise as mm
from jaxhair import runtime
from jaxhair.params import HairParams, Scene, make_params

SCENE = Scene("P1")
MESH = dd.mesh(8)
OPTIONS = mm.SolverOptions(hessian_check="none")  # a smaller program, quicker to compile


@jax.jit
def _gradients(y, p):
    return jax.vmap(jax.grad(lambda y_, p_: dd.energy(SCENE, p_, MESH, y_)))(y, p)


def _maps():
    n = runtime.memory_map_count()
    assert n is not None  # CI runs on Linux (/proc/self/maps)
    return n


def _release():
    jax.clear_caches()
    gc.collect()


def test_jitted_programs_are_released_by_clear_caches():
    """Ten rounds, each compiling two fresh programs (a new batch size for the minimiser's
    starting points and for a jitted gradient of the discrete energy: what a sweep over new
    shapes does), released every five rounds. The count after the second release is within
    200 maps of the first (measured: equal), against ~375 that five unreleased rounds add; a
    leak of one program per round would exceed the bound."""
    at_release = []
    for b in range(1, 11):
        p = HairParams(*(jnp.full(b, v) for v in (1.7, 1.2, 2.0, 0.0, 0.0)))
        y = mm._default_starts(SCENE, MESH, p, jnp.full(b, 0.5))
        assert np.all(np.isfinite(np.asarray(_gradients(y, p))))
        if b % 5 == 0:
            grown = _maps()
            _release()
            at_release.append((grown, _maps()))
    (grown0, after0), (grown1, after1) = at_release
    assert grown1 - after1 > 150, at_release  # the rounds did compile (and hold maps)
    assert after1 - after0 < 200, at_release


def test_minimise_keeps_a_bounded_number_of_executables(monkeypatch):
    """Three batch sizes through ``minimise`` with the executable cache capped at one: the
    cache never holds more than one, and the count after the third executable is within 250
    maps (half an executable) of that after the first, against ~1000 for two more kept ones."""
    monkeypatch.setattr(mm, "MAX_COMPILED", 1)
    _release()
    counts = []
    for b in range(1, 4):
        p = make_params(np.linspace(95.0, 100.0, b) * np.pi / 180, 1.5, 2.0)
        r = mm.minimise(SCENE, p, MESH, options=OPTIONS)
        assert np.all(np.asarray(r.converged)) and float(r.compile_time) > 0.0
        assert len(mm._COMPILED) == 1
        _release()
        counts.append(_maps())
    assert counts[2] - counts[0] < 250, counts
