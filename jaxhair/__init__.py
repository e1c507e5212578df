"""jaxhair: differentiable elastocapillary wetting of hairy surfaces in JAX.

Reproduces and extends Blow & Yeomans, "Superhydrophobicity on hairy surfaces": elastic hairs
supporting a liquid interface in partially suspended states. Lengths are in units of the hair
length L, energies in gamma L per hair, angles in radians. jaxhair never enables float64 itself;
call ``jax.config.update("jax_enable_x64", True)`` for double precision.
"""

from jaxhair import analytic, boundaries, closed_forms, elliptic
from jaxhair.analytic import (
    Equilibria,
    Geometry,
    Shape,
    collapsed_energy,
    equilibria,
    free_energy,
    hair_curve,
    hair_geometry,
    psi_profile,
    shape_failure_reason,
    shape_fixed_s0,
    suspended_energy,
    theta_eq,
    unzipped_energy,
)
from jaxhair.boundaries import (
    Curve,
    collapse_curve,
    critical_point,
    depinning_curve,
    fold_curve,
    suspended_limit,
    unzip_collapse_curve,
)
from jaxhair.closed_forms import (
    anti_cassie_angle,
    buckling_w,
    cassie_angle,
    critical_w,
    cusp,
    depinning_rhs,
    depinning_w,
    laplace_beta,
    rigid_inclined_s0,
    young_from_anti_cassie,
    young_from_cassie,
)
from jaxhair.elliptic import ellipe, ellipeinc, ellipj, ellipk, ellipkinc
from jaxhair.params import HairParams, Scene, make_params

__version__ = "0.1.0"

__all__ = [
    "Curve",
    "Equilibria",
    "Geometry",
    "HairParams",
    "Scene",
    "Shape",
    "analytic",
    "anti_cassie_angle",
    "boundaries",
    "buckling_w",
    "cassie_angle",
    "closed_forms",
    "collapse_curve",
    "collapsed_energy",
    "critical_point",
    "critical_w",
    "cusp",
    "depinning_curve",
    "depinning_rhs",
    "depinning_w",
    "ellipe",
    "ellipeinc",
    "ellipj",
    "ellipk",
    "ellipkinc",
    "elliptic",
    "equilibria",
    "fold_curve",
    "free_energy",
    "hair_curve",
    "hair_geometry",
    "laplace_beta",
    "make_params",
    "psi_profile",
    "rigid_inclined_s0",
    "shape_failure_reason",
    "shape_fixed_s0",
    "suspended_energy",
    "suspended_limit",
    "theta_eq",
    "unzip_collapse_curve",
    "unzipped_energy",
    "young_from_anti_cassie",
    "young_from_cassie",
]
