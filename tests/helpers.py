"""Shared comparisons for the test suite."""

from __future__ import annotations

import math

import jax
import numpy as np


def rel_abs_error(actual, expected, floor=1e-2):
    """Elementwise ``|actual - expected| / max(|expected|, floor)``.

    I.e. the relative error, except where the reference is smaller than ``floor`` in
    magnitude, where it is the absolute error divided by ``floor`` (so a tolerance of 1e-13
    means 1e-15 absolute near zeros of the function). Equal values (including equal
    infinities and NaN == NaN) count as exact; a NaN on one side only gives NaN, which
    fails any ``<=`` check.
    """
    actual = np.asarray(actual, dtype=np.float64)
    expected = np.asarray(expected, dtype=np.float64)
    same = (actual == expected) | (np.isnan(actual) & np.isnan(expected))
    with np.errstate(invalid="ignore"):
        err = np.abs(actual - expected) / np.maximum(np.abs(expected), floor)
    return np.where(same, 0.0, err)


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


# One compiled program per scene for the value/derivative checks of the exact core: several
# tests (tests/test_analytic.py, tests/test_extremes_analytic.py) pad their points to the same
# batch size, so that the program is compiled once and then reused (in process and through the
# persistent compilation cache). Compiling the elliptic core is what these tests cost. The
# derivative is in s0 only: a full Jacobian in (s0, w, D, omega, theta) compiles to a program
# about three times larger (measured 126 s against 46 s on a loaded 2-core machine).
CORE_BATCH = 16


def _core_rows_impl(scene, x):
    import jax.numpy as jnp

    import jaxhair as jh

    def one(xi):
        p = jh.HairParams(theta=xi[4], w=xi[1], D=xi[2], omega=xi[3])

        def outputs(s0):
            return jnp.stack([jh.free_energy(scene, p, s0), jh.theta_eq(scene, p, s0)])

        return jax.jvp(outputs, (xi[0],), (jnp.ones_like(xi[0]),))

    return jax.vmap(one)(x)


_core_rows_jit = jax.jit(_core_rows_impl, static_argnums=0)


def core_rows(scene, rows):
    """(F, theta_eq) and their s0-derivative by forward mode (jax.jvp), per row.

    ``rows``: shape (n, 5), columns (s0, w, D, omega, theta), n <= CORE_BATCH (padded with the
    first row, so every call compiles the same program). Returns numpy ``(values, d_ds0)``,
    both of shape (n, 2): column 0 is F, column 1 theta_eq."""
    import jax.numpy as jnp

    rows = np.atleast_2d(np.asarray(rows, float))
    n = rows.shape[0]
    if n > CORE_BATCH or rows.shape[1] != 5:
        raise ValueError(f"core_rows takes <= {CORE_BATCH} rows of 5 columns, got {rows.shape}")
    padded = np.concatenate([rows, np.repeat(rows[:1], CORE_BATCH - n, axis=0)])
    values, d_ds0 = _core_rows_jit(scene, jnp.asarray(padded))
    return np.asarray(values)[:n], np.asarray(d_ds0)[:n]


def minor_arc(xa, za, xb, zb, P, n):
    """Independent reference geometry (numpy only, nothing from jaxhair.pressure): the minor
    arc of radius 1/|P| from (xa, za) to (xb, zb), bulging to the right of the directed chord
    for P > 0 (its centre on the chord's perpendicular bisector, on the other side), sampled at
    ``n`` points. Returns ``(x, z, length, (cx, cz))``."""
    R = 1.0 / abs(P)
    c = math.hypot(xb - xa, zb - za)
    h = math.sqrt(R * R - 0.25 * c * c)
    left = np.array([-(zb - za), xb - xa]) / c
    cx, cz = np.array([0.5 * (xa + xb), 0.5 * (za + zb)]) + math.copysign(h, P) * left
    t0 = math.atan2(za - cz, xa - cx)
    dt = (math.atan2(zb - cz, xb - cx) - t0 + math.pi) % (2.0 * math.pi) - math.pi
    t = t0 + dt * np.linspace(0.0, 1.0, n)
    return cx + R * np.cos(t), cz + R * np.sin(t), R * abs(dt), (cx, cz)


def liquid_interface_energy(hairs, gaps, D, P, n_arc=20001):
    """Independent reference for the interface energy of a periodic row of hairs under a Laplace
    pressure P: ``sum(arc lengths) - P x (liquid area per period)``, the area from the shoelace
    formula of an explicit polygon (numpy only, nothing from jaxhair.pressure).

    ``hairs``: per hair of the period, node positions ``(x, z)`` relative to its root (root
    first); ``gaps``: per gap j (between hair j and j + 1, the last reaching hair 0 shifted by
    the period), ``(node_a, node_b)`` of its contacts on hair j and hair j + 1, or ``None`` for
    a flooded gap (liquid down to the substrate). Hair j stands at ``j D``. Each arc is the minor
    arc of radius 1/|P| through its ends, bulging to the right of the chord from its start to its
    end for P > 0 (into the gas), sampled at ``n_arc`` points (the inscribed polygon misses
    R^2 (2 phi)^3 / (12 n_arc^2) of each arc's area, ~5e-10 for the tests' arcs).
    The polygon runs along the liquid's lower boundary from the tip of hair 0 to the tip of hair
    0 of the next period and closes 10 L above; that constant cancels in energy differences.
    """
    m = len(hairs)

    def hair(j):
        x, z = hairs[j % m]
        return np.asarray(x, float) + D * j, np.asarray(z, float)

    px, pz, arcs = [], [], 0.0
    for j, gap in enumerate(gaps):
        (xl, zl), (xr, zr) = hair(j), hair(j + 1)
        if gap is None:  # flooded: down hair j to its root, along z = 0, up hair j + 1
            px += [*xl[::-1], *xr]
            pz += [*zl[::-1], *zr]
            continue
        a, b = gap
        start, end = np.array([xl[a], zl[a]]), np.array([xr[b], zr[b]])
        chord = end - start
        c = np.hypot(*chord)
        px += list(xl[a:][::-1])
        pz += list(zl[a:][::-1])
        if P == 0.0:
            arc = np.linspace(0.0, 1.0, n_arc)[:, None] * chord + start
            arcs += c
        else:
            ax, az, length, _ = minor_arc(*start, *end, P, n_arc)
            arc = np.stack([ax, az], 1)
            arcs += length
        px += list(arc[1:-1, 0])
        pz += list(arc[1:-1, 1])
        px += list(xr[b:])
        pz += list(zr[b:])
    top = 10.0
    px += [px[-1], px[0]]
    pz += [top, top]
    x, z = np.asarray(px), np.asarray(pz)
    area = 0.5 * abs(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))
    return arcs - P * area


# One compiled analytic.equilibria for the tilted P1 scene's small checks across files
# (tests/test_analytic.py, tests/test_dynamics.py): rows padded to this batch (the persistent
# compilation cache then serves whichever file runs second, on either worker).
P1T_EQ_BATCH = 9


def p1_tilted_equilibria(rows):
    """analytic.equilibria of ``Scene("P1", tilted=True)`` at ``rows`` (theta, w, D, omega),
    at most P1T_EQ_BATCH of them (padded with the first row), as numpy: a list of per-row
    Equilibria."""
    import jax.numpy as jnp

    import jaxhair as jh

    rows = np.atleast_2d(np.asarray(rows, float))
    n = rows.shape[0]
    if n > P1T_EQ_BATCH or rows.shape[1] != 4:
        raise ValueError(f"takes <= {P1T_EQ_BATCH} rows of 4 columns, got {rows.shape}")
    padded = np.concatenate([rows, np.repeat(rows[:1], P1T_EQ_BATCH - n, axis=0)])
    p = jh.HairParams(*(jnp.asarray(padded[:, i]) for i in range(4)))
    eq = jax.tree_util.tree_map(np.asarray, jh.equilibria(jh.Scene("P1", tilted=True), p))
    return [jax.tree_util.tree_map(lambda a, i=i: a[i], eq) for i in range(n)]
