"""The fully suspended state F of the discrete model (tips pinned, s0 = 1, hairs possibly bent).

In F the interface runs from tip to tip, so s0 sits at its bound 1 and only the ``n_lower``
curvatures of the hair are free (:func:`jaxhair.discrete.free_variables`). Without pressure F is
the straight hair and nothing needs solving; under a Laplace pressure (``Scene(pressure=True)``)
the tips carry the dead load P D and the hairs bend (buckle above w_B for Omega = 0), so F is
found here by Newton's method on the lower curvatures with zeta fixed at pi/2, started from the
exact elastica (:func:`jaxhair.laplace.psi_profile`). Its verdict uses
:func:`jaxhair.stability.free_hessian` (KKT at s0 = 1: the face the tip leans away from; Hessian
on the curvatures: buckling) and the Gibbs test of :func:`jaxhair.discrete.observables` (the
arc's angle at the tip).

Use a mesh with all segments below s0, :func:`f_mesh` (``n_upper = 1``, whose zero-length
segment carries no geometry at s0 = 1). Units as in :mod:`jaxhair.discrete`.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxhair import discrete, laplace, stability
from jaxhair.params import HairParams, Scene, pressure_value, root_angle

__all__ = ["N_NEWTON", "FState", "f_mesh", "f_start", "f_state"]

# Newton steps from the exact elastica: the discrete F differs from it by O(h^2), well inside
# Newton's quadratic basin; 12 steps reach rounding from much further away.
N_NEWTON = 12  # Newton steps of f_state (fixed: one compiled program for every point)
_GTOL = 1e-9


def f_mesh(n_segments: int, rule: str = "trapezoid") -> discrete.Mesh:
    """Mesh for F: ``n_segments`` segments on [0, s0 = 1] and one (zero-length) above."""
    return discrete.Mesh(n_lower=int(n_segments), n_upper=1, rule=rule)


def f_start(scene: Scene, params: HairParams, mesh: discrete.Mesh):
    """Variables of the exact F hair at s0 = 1 (straight at the root angle without pressure or
    for P <= 0, the compressed elastica for P > 0). One point (scalar leaves)."""
    s = jnp.arange(mesh.n_lower + 1) / mesh.n_lower
    om = root_angle(scene, params)
    if scene.pressure:
        P = pressure_value(params)
        bent = laplace.psi_profile(s, params.w, jnp.where(P > 0, P, 0.1), params.D, om)
        psi = jnp.where((P > 0) & jnp.all(jnp.isfinite(bent)), bent, om + 0.0 * s)
    else:
        psi = om + 0.0 * s
    dpsi = jnp.diff(psi)
    q_lo = dpsi * math.sqrt(mesh.n_lower)  # h1 = 1 / n_lower at s0 = 1
    return jnp.concatenate(
        [jnp.full((1,), 0.5 * math.pi), q_lo, jnp.zeros((mesh.n_upper,), q_lo.dtype)]
    )


class FState(NamedTuple):
    """Discrete F state and its verdict (one point; vmap for batches).

    Attributes:
        y: variables (s0 = 1).
        energy: free energy relative to straight F at the same P [gamma L].
        psi_tip: tip angle [rad].
        grad_norm: |dE/dq| on the free curvatures at ``y``.
        converged: grad_norm below 1e-9.
        min_eigenvalue: smallest Hessian eigenvalue on the free curvatures [gamma L]
            (:func:`jaxhair.stability.free_hessian`); <= 0: F buckles.
        kkt_multiplier: derivative of the energy into s0 < 1 [gamma L per L]; <= 0: the contact
            line slides down the face the tip leans away from (F -> P1, or -> C).
        pinned: Gibbs test at the tip with the arc's angle.
        metastable: converged, kkt > 0, min_eigenvalue > 0, pinned, not ``touching`` and not
            ``floods``.
        reason: :data:`jaxhair.stability.REASONS` code (UPPER_BOUND when metastable;
            HAIRS_TOUCH where the arc would cross the hair: a tip bent past 90 deg - beta, whose
            arc arrives from the hair's dry side, so 90 deg + beta + psi_tip >= 180 deg; FLOODS
            where the arc between the tips reaches the substrate: the sag transition, F -> C).
    """

    y: jax.Array
    energy: jax.Array
    psi_tip: jax.Array
    grad_norm: jax.Array
    converged: jax.Array
    min_eigenvalue: jax.Array
    kkt_multiplier: jax.Array
    pinned: jax.Array
    metastable: jax.Array
    reason: jax.Array


# jitted (scene and mesh static): eager callers (a script, a test) would otherwise trace the
# Newton loop's Hessians op by op, ~5x slower than compiling it once (measured)
@partial(jax.jit, static_argnums=(0, 2))
def f_state(scene: Scene, params: HairParams, mesh: discrete.Mesh, y0=None) -> FState:
    """Discrete F state: Newton on the lower curvatures at s0 = 1 from ``y0`` (default
    :func:`f_start`), then the verdict. One point (scalar leaves); jitted here (``scene`` and
    ``mesh`` static) and vmap-able."""
    y0 = f_start(scene, params, mesh) if y0 is None else jnp.asarray(y0)
    n1 = mesh.n_lower
    head, tail = y0[:1], y0[1 + n1 :]

    def e(q):
        return discrete.energy(
            y=jnp.concatenate([head, q, tail]), scene=scene, params=params, mesh=mesh
        )

    grad = jax.grad(e)
    hess = jax.hessian(e)

    def body(_, q):
        return q - jnp.linalg.solve(hess(q), grad(q))

    q = jax.lax.fori_loop(0, N_NEWTON, body, y0[1 : 1 + n1])
    y = jnp.concatenate([head, q, tail])
    gn = jnp.linalg.norm(grad(q))
    st = stability.free_hessian(y=y, scene=scene, params=params, mesh=mesh)
    ob = discrete.observables(y=y, scene=scene, params=params, mesh=mesh)
    converged = gn < _GTOL
    kkt_ok = st.kkt_multiplier > 0
    hess_ok = st.min_eigenvalue > 0
    reason = jnp.where(
        ob.touching,
        stability.HAIRS_TOUCH,
        jnp.where(
            ob.floods,
            stability.FLOODS,
            jnp.where(
                ~converged,
                stability.NOT_CONVERGED,
                jnp.where(
                    ~kkt_ok,
                    stability.KKT_WRONG_SIGN,
                    jnp.where(
                        ~hess_ok,
                        stability.UNSTABLE,
                        jnp.where(~ob.pinned, stability.DEPINNED, stability.UPPER_BOUND),
                    ),
                ),
            ),
        ),
    ).astype(jnp.int32)
    return FState(
        y=y,
        energy=discrete.energy(y=y, scene=scene, params=params, mesh=mesh),
        psi_tip=ob.psi_tip,
        grad_norm=gn,
        converged=converged,
        min_eigenvalue=st.min_eigenvalue,
        kkt_multiplier=st.kkt_multiplier,
        pinned=ob.pinned,
        metastable=reason == stability.UPPER_BOUND,
        reason=reason,
    )
