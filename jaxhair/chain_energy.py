"""The old import path of :mod:`jaxhair.chain.fixed_mesh` (the chain energy of the dynamics:
per-gap moving contacts on a fixed mesh, flooding), kept so that ``jaxhair.chain_energy`` and
``from jaxhair.chain_energy import ...`` go on working."""

from jaxhair.chain.fixed_mesh import (
    ChainState,
    Geometry,
    contact_points,
    energy,
    energy_terms,
    flat_state,
    geometry,
    sinc,
    straight_state,
    unflatten,
)

__all__ = [
    "ChainState",
    "Geometry",
    "contact_points",
    "energy",
    "energy_terms",
    "flat_state",
    "geometry",
    "sinc",
    "straight_state",
    "unflatten",
]
