"""Stored one-point computations of the drivers (figures, ``jaxhair reproduce``, the command line).

A driver that evaluates the exact core or the discrete verdict at a few points pays, in every new
process, Python tracing and lowering of the whole program (seconds for the elliptic functions)
before the persistent compilation cache can answer. Each function here runs its computation as
one stored program (:func:`jaxhair.programs.run_stored`): traced once per package version and
input shape, then deserialised and loaded from the cache. Results come back as numpy arrays, so
that the driver's bookkeeping (masks, picks, JSON) compiles no further small programs.

These are host-level entry points (not jittable, not differentiable); the library functions they
wrap (:func:`jaxhair.analytic.equilibria`, :func:`jaxhair.suspended.f_state`,
:func:`jaxhair.minimise.minimise_batch` with :func:`jaxhair.stability.classify`) are the ones to
compose with jit, vmap and grad.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxhair import (
    analytic,
    chain,
    discrete,
    fast_equilibria,
    laplace,
    minimise,
    programs,
    stability,
    suspended,
)
from jaxhair.params import HairParams, Scene

__all__ = [
    "chain_edges",
    "discrete_point",
    "equilibria",
    "f_lines",
    "f_state",
    "pressure_critical_point",
    "prepare_discrete_point",
    "profile",
    "u_state",
]

_FIELDS = ("theta", "w", "D", "omega", "a_over_dy")


def _leaves(params: HairParams, with_pressure: bool):
    """The traced numbers of ``params`` as float arrays (strong types, so that a stored program's
    input signature does not depend on whether the caller passed Python floats)."""
    out = [jnp.asarray(getattr(params, f), float) for f in _FIELDS]
    out.append(jnp.asarray(params.pressure if with_pressure else 0.0, float))
    return tuple(out)


def _params(leaves, with_pressure: bool) -> HairParams:
    *five, pressure = leaves
    return HairParams(*five, pressure if with_pressure else None)


def _host(tree):
    return jax.tree.map(np.asarray, tree)


def equilibria(
    scene: Scene, params: HairParams, *, n_scan: int = 64, max_roots: int = 4
) -> analytic.Equilibria:
    """:func:`jaxhair.analytic.equilibria` (any broadcast shape of ``params``) as a stored
    program, with numpy fields: the certified Newton path
    (:func:`jaxhair.fast_equilibria.equilibria_newton`, the same roots to rounding) where it
    certifies every point, else the bracketed solver. The exact core has no pressure:
    ``params.pressure`` is ignored and ``scene.pressure`` dropped."""
    sc = Scene(scene.state, tilted=scene.tilted, three_d=scene.three_d)
    leaves = _leaves(params, False)

    # The Newton path first (a smaller program: compiled in about half the time); where it does
    # not certify every point, the bracketed solver's program answers for the whole input.
    def newton(*leaves):
        res = fast_equilibria.equilibria_newton(
            sc, _params(leaves, False), n_scan=n_scan, max_roots=max_roots
        )
        return {"certified": res.certified, **res.equilibria._asdict()}

    key = f"stored.equilibria_newton/{sc!r}/{n_scan}/{max_roots}"
    out = _host(programs.run_stored(key, newton, *leaves))
    if out.pop("certified").all():
        return analytic.Equilibria(**out)

    def program(*leaves):
        p = _params(leaves, False)
        return analytic.equilibria(sc, p, n_scan=n_scan, max_roots=max_roots)._asdict()

    key = f"stored.equilibria/{sc!r}/{n_scan}/{max_roots}"
    out = programs.run_stored(key, program, *leaves)
    return analytic.Equilibria(**_host(out))


def f_state(scene: Scene, params: HairParams, mesh: discrete.Mesh) -> suspended.FState:
    """:func:`jaxhair.suspended.f_state` at one point (scalar ``params``) from its default start,
    as a stored program, with numpy fields."""
    with_pressure = scene.pressure

    def program(*leaves):
        return suspended.f_state(scene, _params(leaves, with_pressure), mesh)._asdict()

    key = f"stored.f_state/{scene!r}/{mesh!r}"
    out = programs.run_stored(key, program, *_leaves(params, with_pressure))
    return suspended.FState(**_host(out))


def _discrete_program(scene: Scene, mesh: discrete.Mesh, options: minimise.SolverOptions):
    with_pressure = scene.pressure

    def program(*leaves):
        *param_leaves, s0, exact = leaves
        q = _params(param_leaves, with_pressure)
        y0 = jnp.where(
            exact,
            stability.exact_start(scene, q, mesh, s0),
            discrete.initial_guess(scene, q, mesh, s0),
        )
        batch = jax.tree.map(lambda x: x[None], q)
        res = minimise.minimise_batch(scene, batch, mesh, y0[None], options=options)
        cl = stability.classify(scene, batch, mesh, res)
        ob = discrete.observables(y=res.y[0], scene=scene, params=q, mesh=mesh)
        out = jax.tree.map(lambda x: x[0], cl._asdict())
        return {**out, "y": res.y[0], "psi_tip": ob.psi_tip}

    return f"stored.discrete_point/{scene!r}/{mesh!r}/{options!r}", program


def _discrete_args(scene, params, s0_start, exact_start):
    leaves = _leaves(params, scene.pressure)
    return (*leaves, jnp.asarray(s0_start, float), jnp.asarray(exact_start))


def discrete_point(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    s0_start,
    *,
    exact_start: bool = True,
    options: minimise.SolverOptions | None = None,
):
    """Start, minimise and classify the discrete model at one point (scalar ``params``), as one
    stored program. The start is :func:`jaxhair.stability.exact_start` at ``s0_start`` if
    ``exact_start`` (the exact fixed-s0 shape), else :func:`jaxhair.discrete.initial_guess`.
    Returns ``(Classification, y, psi_tip)`` with numpy fields: the verdict, the found variables
    and their tip angle [rad]."""
    options = minimise.default_options() if options is None else options
    key, program = _discrete_program(scene, mesh, options)
    args = _discrete_args(scene, params, s0_start, exact_start)
    out = _host(programs.run_stored(key, program, *args))
    y, psi_tip = out.pop("y"), out.pop("psi_tip")
    return stability.Classification(**out), y, psi_tip


def prepare_discrete_point(
    scene: Scene,
    params: HairParams,
    mesh: discrete.Mesh,
    *,
    options: minimise.SolverOptions | None = None,
) -> None:
    """Compile (or load) the program of :func:`discrete_point` for these shapes without running
    it: the command line does this in a second thread while the exact core computes the start."""
    options = minimise.default_options() if options is None else options
    key, program = _discrete_program(scene, mesh, options)
    programs.compile_stored(key, program, *_discrete_args(scene, params, 0.5, True))


def profile(scene: Scene, params: HairParams, mesh: discrete.Mesh, y):
    """Node positions of the hair at variables ``y`` (:func:`jaxhair.discrete.rule_positions`)
    and its contact point s0, as a stored program: returns numpy ``(x, z, s0)``."""
    with_pressure = scene.pressure

    def program(*leaves):
        *param_leaves, y_ = leaves
        q = _params(param_leaves, with_pressure)
        x, z = discrete.rule_positions(y=y_, scene=scene, params=q, mesh=mesh)
        return x, z, discrete.observables(y=y_, scene=scene, params=q, mesh=mesh).s0

    args = (*_leaves(params, with_pressure), jnp.asarray(y, float))
    return _host(programs.run_stored(f"stored.profile/{scene!r}/{mesh!r}", program, *args))


def chain_edges(spec: chain.ChainSpec, params: HairParams, s0):
    """:func:`jaxhair.chain.edges_at_contact` (1-D batch of ``params`` leaves and ``s0``) as a
    stored program, with numpy results ``(theta, lam_0, lam_pi, pin_margin, grad_norm)``."""
    with_p = spec.pressure
    leaves = (*_leaves(params, with_p), jnp.asarray(s0, float))

    def program(*leaves):
        return chain.edges_at_contact(spec, _params(leaves[:-1], with_p), leaves[-1])

    return _host(programs.run_stored(f"stored.chain_edges/{spec!r}", program, *leaves))


def pressure_critical_point(P, D, omega=0.0, **options) -> chain.CriticalPoint:
    """:func:`jaxhair.chain.pressure_critical_point` with its batched solves as one stored
    program (:func:`chain_edges`); the same numbers."""
    return chain.pressure_critical_point(P, D, omega, edges=chain_edges, **options)


def f_lines(w, P, D, omega=0.0):
    """The exact F lines under pressure on a 1-D grid of ``w`` (one stored program per grid
    size): ``{"depinning_theta": F -> P by tip depinning [rad] (jaxhair.laplace.depinning_theta),
    "floods": the F arc reaches the substrate (jaxhair.laplace.f_floods)}``, numpy arrays."""
    w = jnp.asarray(w, float)
    args = (w, *(jnp.asarray(v, float) for v in (P, D, omega)))

    def program(w, P, D, om):
        return {
            "depinning_theta": laplace.depinning_theta(w, P, D, om),
            "floods": laplace.f_floods(w, P, D, om),
        }

    return _host(programs.run_stored("stored.f_lines", program, *args))


def u_state(params: HairParams, n_segments: int):
    """:func:`jaxhair.chain.u_stability` of the unzipped doublet under pressure (one point,
    ``u_spec(n_segments, pressure=True)``, wavenumbers 0 and pi) as a stored program. Returns
    ``(Stability, psi_tip, energy per hair)`` with numpy fields."""
    spec = chain.u_spec(n_segments, pressure=True)

    def program(*leaves):
        p = _params(leaves, True)
        pol, st = chain.u_stability(spec, p, jnp.asarray([0.0, jnp.pi]))
        psi_tip = chain.geometry(pol.x, spec, p)[0].psi[-1]
        return st._asdict(), psi_tip, 0.5 * chain.energy(pol.x, spec, p)

    key = f"stored.u_state/{n_segments}"
    st, psi_tip, energy = _host(programs.run_stored(key, program, *_leaves(params, True)))
    return chain.Stability(**st), psi_tip, energy
