"""Shared comparisons for the test suite."""

from __future__ import annotations

import jax
import numpy as np


def max_rel_or_abs_error(actual, expected, abs_floor):
    """Worst error where each point counts relative to ``|expected|``, or absolute where
    ``|expected| < abs_floor`` (near zeros of the function)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    err = np.abs(actual - expected)
    scale = np.where(np.abs(expected) < abs_floor, abs_floor, np.abs(expected))
    return float(np.max(err / scale) * 1.0) if err.size else 0.0


def assert_close(actual, expected, *, rtol=0.0, atol=0.0, what=""):
    """numpy.testing.assert_allclose with a label in the failure message."""
    np.testing.assert_allclose(
        np.asarray(actual, float), np.asarray(expected, float), rtol=rtol, atol=atol, err_msg=what
    )


def central_difference(fun, x, h):
    """Second-order central difference of a scalar function of a scalar."""
    return (float(fun(x + h)) - float(fun(x - h))) / (2.0 * h)


def observed_order(errors, ns):
    """Least-squares slope of log|error| against log(1/n): the observed convergence order."""
    errors, ns = np.abs(np.asarray(errors, float)), np.asarray(ns, float)
    slope = np.polyfit(np.log(ns), np.log(errors), 1)[0]
    return float(-slope)


def assert_loop_vmap_jit_agree(fun, batched_args, *, rtol=1e-12, atol=1e-14):
    """``fun`` (taking scalars, returning a pytree) gives the same answer as a Python loop,
    under ``jax.vmap`` and under ``jax.jit(jax.vmap)``."""
    n = len(batched_args[0])
    looped = [fun(*(a[i] for a in batched_args)) for i in range(n)]
    looped = jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *looped)
    vmapped = jax.vmap(fun)(*batched_args)
    jitted = jax.jit(jax.vmap(fun))(*batched_args)
    for a, b, c in zip(
        jax.tree_util.tree_leaves(looped),
        jax.tree_util.tree_leaves(vmapped),
        jax.tree_util.tree_leaves(jitted),
        strict=True,
    ):
        np.testing.assert_allclose(np.asarray(b, float), a.astype(float), rtol=rtol, atol=atol)
        np.testing.assert_allclose(np.asarray(c, float), a.astype(float), rtol=rtol, atol=atol)
