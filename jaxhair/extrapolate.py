"""Richardson extrapolation in the number of segments: trade run time for accuracy.

The discrete energy and the observables s0, alpha, psi0 and psi_tip converge as
c2 h^2 + c4 h^4 + ... with h proportional to 1/n_upper (the segments above s0; the single
segment below s0 is exact at a minimum, see :mod:`jaxhair.discrete`). Solving on a sequence of
meshes N/2^(L-1), ..., N/2, N -- each level warm-started from the previous one, so the finer
solves need fewer iterations -- and eliminating the leading error terms gives values accurate
to O(h^(2L)) and an error estimate from the same solves.

Error estimates (per point, same units as the value):

* extrapolated value (``extrapolate=True``): the change made by the last elimination, i.e.
  |R_L - R_(L-1)| with R_k the extrapolation from the k finest levels (R_1 = the finest
  value). This estimates the error of R_(L-1) (for L = 2: of the finest unextrapolated
  value), so it is conservative for R_L itself, typically by orders of magnitude (measured
  in ``benchmarks/RESULTS.md``).
* unextrapolated value (``extrapolate=False``): |R_L - R_1|, the estimated discretisation
  error of the finest solve (NaN for a single level).
"""

from __future__ import annotations

import math
import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import discrete, minimise
from jaxhair.params import HairParams, Scene

__all__ = [
    "FIELDS",
    "ExtrapolatedResult",
    "level_meshes",
    "observed_order",
    "richardson",
    "solve",
]

FIELDS = ("energy", "s0", "alpha", "psi0", "psi_tip")


class ExtrapolatedResult(NamedTuple):
    """Result of :func:`solve` for a batch (fields have the batch shape).

    Attributes:
        energy, s0, alpha, psi0, psi_tip: the values (extrapolated unless
            ``extrapolate=False``); units as in :class:`jaxhair.minimise.MinimiseResult`.
        energy_error, s0_error, alpha_error, psi0_error, psi_tip_error: error estimates
            (module docstring).
        state: state code of the finest level (``minimise.state_name``); ``STATE_NONE`` unless
            ``converged``.
        converged: every level converged to the same state.
        failure: ``minimise.OK``, the first failure of a level, or ``LEVELS_DISAGREE``.
        n_segments: segments per hair of the levels, coarse to fine (host tuple).
        levels: the :class:`MinimiseResult` of every level, coarse to fine.
        wall_time: seconds for the whole call, all levels and interpolations, compilation
            excluded.
        compile_time: compilation seconds paid by this call.
    """

    energy: object
    s0: object
    alpha: object
    psi0: object
    psi_tip: object
    energy_error: object
    s0_error: object
    alpha_error: object
    psi0_error: object
    psi_tip_error: object
    state: object
    converged: object
    failure: object
    n_segments: tuple
    levels: tuple
    wall_time: object
    compile_time: object


def richardson(values, h):
    """Extrapolate ``values[k]`` computed at mesh sizes ``h[k]`` (leading axis: levels, any
    order) to h = 0, assuming an error expansion in even powers c2 h^2 + c4 h^4 + ...

    Returns the value of the interpolating polynomial in h^2 at 0 (Neville's scheme). With two
    levels at ratio r this is the classic f_fine + (f_fine - f_coarse)/(r^2 - 1).
    """
    values = jnp.asarray(values)
    x = jnp.asarray(h, values.dtype) ** 2
    x = x.reshape(x.shape + (1,) * (values.ndim - x.ndim))
    p = list(values)
    L = len(p)
    for k in range(1, L):  # Neville: p[i] becomes the degree-k extrapolation of levels i..i+k
        p = [(x[i + k] * p[i] - x[i] * p[i + 1]) / (x[i + k] - x[i]) for i in range(L - k)]
    return p[0]


def observed_order(errors, h):
    """Least-squares slope of log|error| against log h (an observed convergence order)."""
    e = np.log(np.abs(np.asarray(errors, float)))
    return float(np.polyfit(np.log(np.asarray(h, float)), e, 1)[0])


def level_meshes(n_segments: int, levels: int, *, n_lower: int = 1, rule: str = "trapezoid"):
    """Meshes N/2^(levels-1), ..., N/2, N (each with ``n_lower`` segments below s0)."""
    if levels < 1:
        raise ValueError(f"levels must be >= 1, got {levels}")
    ns = [int(n_segments) // 2**k for k in range(levels - 1, -1, -1)]
    if ns[0] <= n_lower:
        raise ValueError(
            f"n_segments = {n_segments} is too small for {levels} levels with n_lower = {n_lower}"
        )
    return [discrete.mesh(n, n_lower=n_lower, rule=rule) for n in ns]


def solve(
    scene: Scene,
    params: HairParams,
    n_segments: int = 64,
    *,
    levels: int = 2,
    extrapolate: bool = True,
    y0=None,
    s0=0.5,
    n_lower: int = 1,
    rule: str = "trapezoid",
    options: minimise.SolverOptions | None = None,
) -> ExtrapolatedResult:
    """Minimise on ``levels`` meshes up to ``n_segments`` and extrapolate to N -> infinity.

    The coarsest level starts from ``y0`` (given on the finest mesh and interpolated) or from
    straight hairs at ``s0``; each finer level starts from the previous solution interpolated
    (:func:`jaxhair.discrete.prolong`). See the module docstring for the error estimates.
    """
    t0 = time.perf_counter()
    meshes = level_meshes(n_segments, levels, n_lower=n_lower, rule=rule)
    options = minimise.default_options() if options is None else options
    results = []
    start = None
    if y0 is not None:
        start = _transfer(scene, params, meshes[-1], meshes[0], jnp.asarray(y0))
    for k, m in enumerate(meshes):
        res = minimise.minimise(scene, params, m, start, s0=s0, options=options)
        results.append(res)
        if k + 1 < len(meshes):
            start = _transfer(scene, params, m, meshes[k + 1], res.y)

    h = jnp.asarray([1.0 / m.n_upper for m in meshes])
    out = {}
    for name in FIELDS:
        vals = jnp.stack([getattr(r, name) for r in results])
        fine = vals[-1]
        full = richardson(vals, h) if levels > 1 else fine
        if extrapolate:
            prev = richardson(vals[1:], h[1:]) if levels > 1 else fine
            value, err = full, jnp.abs(full - prev) if levels > 1 else jnp.full_like(fine, jnp.nan)
        else:
            value = fine
            err = jnp.abs(full - fine) if levels > 1 else jnp.full_like(fine, jnp.nan)
        out[name] = value
        out[name + "_error"] = err

    fine = results[-1]
    same = jnp.ones_like(fine.converged)
    failure = jnp.zeros_like(fine.failure)
    for r in results:
        same = same & (r.state == fine.state) & r.converged
        failure = jnp.where(
            (failure == minimise.OK) & (r.failure != minimise.OK), r.failure, failure
        )
    failure = jnp.where((failure == minimise.OK) & ~same, minimise.LEVELS_DISAGREE, failure)
    converged = same & (failure == minimise.OK)
    state = jnp.where(converged, fine.state, minimise.STATE_NONE)
    jax.block_until_ready(out)
    compile_time = sum(float(r.compile_time) for r in results)
    return ExtrapolatedResult(
        **out,
        state=state,
        converged=converged,
        failure=failure,
        n_segments=tuple(m.n_segments for m in meshes),
        levels=tuple(results),
        wall_time=time.perf_counter() - t0 - compile_time,
        compile_time=compile_time,
    )


def _transfer(scene, params, coarse, fine, y):
    """Interpolate solutions ``y`` (batch + (n_vars,)) from mesh ``coarse`` to ``fine``."""
    fields = ("theta", "w", "D", "omega", "a_over_dy")
    shape = jnp.broadcast_shapes(y.shape[:-1], *(jnp.shape(getattr(params, f)) for f in fields))
    B = math.prod(shape)
    y = jnp.broadcast_to(y, shape + y.shape[-1:]).reshape(B, -1)
    flat = {
        f: jnp.broadcast_to(jnp.asarray(getattr(params, f), y.dtype), shape).reshape(B)
        for f in fields
    }
    out = _prolong_batch(scene, coarse, fine, y, HairParams(**flat))
    return out.reshape(shape + (fine.n_vars,))


@partial(jax.jit, static_argnums=(0, 1, 2))
def _prolong_batch(scene, coarse, fine, y, params):
    return jax.vmap(lambda yy, p: discrete.prolong(scene, p, coarse, fine, yy))(y, params)
