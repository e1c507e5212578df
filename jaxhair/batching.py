"""The one vectorising helper: apply a scalar function elementwise over broadcast arrays.

"Broadcast the inputs, flatten them to one batch axis, ``jax.vmap`` the scalar function over it,
restore the shape" is how every batched entry point of jaxhair runs its scalar solves (one
compiled body, whatever the batch shape). This module imports nothing from jaxhair.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["vectorize"]


def vectorize(fun, *args):
    """``fun`` (scalars -> pytree of arrays) applied over the broadcast shape of ``args``.

    Non-float inputs (ints, bools) are cast to the default float type; float inputs keep their
    dtype. Each output leaf has shape ``broadcast_shape + leaf_shape`` (the leaf shape of one
    scalar call, usually ``()``)."""
    arrs = []
    for a in args:
        a = jnp.asarray(a)
        if not jnp.issubdtype(a.dtype, jnp.inexact):
            a = a.astype(jnp.result_type(float))
        arrs.append(a)
    arrs = jnp.broadcast_arrays(*arrs)
    shape = arrs[0].shape
    out = jax.vmap(fun)(*[a.reshape(-1) for a in arrs])
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), out)
